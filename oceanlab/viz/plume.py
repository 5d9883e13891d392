"""Figures of an index plume (``oceanlab.protocol.plume``): the forecasts from one init drawn
against the observed index, and the skill per lead.

``plume`` draws the observed index over the test months (showing the year before the init),
and for the chosen init each model's mean from the observed value at the init, its calibrated
68% band and, for models with members, each member's line. ``plume_skill`` draws RMSE,
anomaly correlation and band coverage per lead, one trace per model.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.colors
import plotly.graph_objects as go
import xarray as xr
from plotly.subplots import make_subplots

from oceanlab.data.labels import time_step
from oceanlab.viz.skill import FIGURE_HEIGHT, TARGET_PICP, lead_title, model_color

OBSERVED_COLOR = "#222222"
CONTEXT_MONTHS = 12  # the observed months shown before the init (the rest is a pan away)


def init_position(ds: xr.Dataset, init) -> int:
    """The position along ``init`` of ``init``: a position (int), an init time, or a month
    holding exactly one init; a ValueError naming the range when the plume has no such init."""
    times = ds["init"].values
    if isinstance(init, (int, np.integer)):
        if not 0 <= init < times.size:
            raise ValueError(f"init position {init} is outside 0..{times.size - 1}")
        return int(init)
    match = np.flatnonzero(times == np.datetime64(init, "ns"))
    if match.size == 0:  # a month names the init of that month, where there is one
        match = np.flatnonzero(times.astype("datetime64[M]") == np.datetime64(init, "M"))
    if match.size != 1:
        raise ValueError(f"the plume has no init at {init}; its inits run "
                         f"{_month(times[0])}..{_month(times[-1])}")
    return int(match[0])


def _month(time) -> str:
    return str(np.datetime64(time, "M"))


def _rgba(color: str, alpha: float) -> str:
    """``color`` ('#rrggbb' or 'rgb(r, g, b)') with opacity ``alpha``."""
    rgb = plotly.colors.convert_colors_to_same_type([color], colortype="rgb")[0][0]
    r, g, b = (round(v) for v in plotly.colors.unlabel_rgb(rgb))
    return f"rgba({r},{g},{b},{alpha})"


def plume(ds: xr.Dataset, init=0, models: list[str] | None = None) -> go.Figure:
    """The plume from one init (a position or an init time) of the models named (default
    all): observed index line, per model the mean, the band and the members (degC)."""
    position = init_position(ds, init)
    names = [str(m) for m in ds["model"].values] if models is None else list(models)
    unknown = [m for m in names if m not in ds["model"].values]
    if unknown:
        raise ValueError(f"the plume has no models {unknown}; it has "
                         f"{[str(m) for m in ds['model'].values]}")
    one = ds.isel(init=position)
    start = one["init"].values
    times = np.concatenate([[start], one["target_time"].values])
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=ds["time"].values, y=ds["index"].values, name="observed",
                             mode="lines+markers", line={"color": OBSERVED_COLOR, "width": 2},
                             marker={"size": 4}))
    at_init = float(one["at_init"])
    for name in names:
        color = model_color(name, names)
        model = one.sel(model=name)
        low, high = model["low"].values, model["high"].values
        fig.add_trace(go.Scatter(
            x=np.concatenate([times[1:], times[:0:-1]]), y=np.concatenate([high, low[::-1]]),
            mode="lines", fill="toself", fillcolor=_rgba(color, 0.15), line={"width": 0},
            hoverinfo="skip",
            name=f"{name} 68% band", legendgroup=name, showlegend=False))
        members = model["members"].values  # (member, lead)
        for m, member in enumerate(members[np.isfinite(members).all(axis=1)]):
            fig.add_trace(go.Scatter(
                x=times, y=np.concatenate([[at_init], member]), mode="lines",
                line={"color": _rgba(color, 0.45), "width": 1}, legendgroup=name,
                name=f"{name} members", showlegend=m == 0, hoverinfo="skip"))
        fig.add_trace(go.Scatter(x=times, y=np.concatenate([[at_init], model["mean"].values]),
                                 mode="lines+markers", name=name, legendgroup=name,
                                 line={"color": color, "width": 2.5}))
    fig.add_vline(x=pd.Timestamp(start), line={"color": "#999999", "dash": "dot"})
    fig.add_hline(y=0, line={"color": "#cccccc", "width": 1})
    window = [pd.Timestamp(np.datetime64(start, "M") - CONTEXT_MONTHS),
              pd.Timestamp(np.datetime64(times[-1], "M") + 1)]
    fig.update_layout(title=f"{ds.attrs.get('index', 'index')} plume from {_month(start)}",
                      xaxis={"title": "month", "range": window}, yaxis_title="index anomaly (°C)",
                      height=FIGURE_HEIGHT, template="plotly_white", legend_title_text="model",
                      margin={"l": 60, "r": 20, "t": 50, "b": 50})
    return fig


SKILL_PANELS = (("rmse", "RMSE (°C)"), ("acc", "anomaly correlation"),
                ("coverage", "68% band coverage"))


def plume_skill(ds: xr.Dataset, models: list[str] | None = None) -> go.Figure:
    """RMSE, anomaly correlation and band coverage of the index per lead, one line per model
    (the 68% target as a dotted line); leads in the index's steps ('lead (months)')."""
    names = [str(m) for m in ds["model"].values] if models is None else list(models)
    lead_axis = lead_title(time_step(ds["time"].values).units)
    fig = make_subplots(rows=1, cols=len(SKILL_PANELS),
                        subplot_titles=[label for _, label in SKILL_PANELS])
    leads = ds["lead"].values
    for col, (metric, _) in enumerate(SKILL_PANELS, start=1):
        for name in names:
            fig.add_trace(go.Scatter(x=leads, y=ds[metric].sel(model=name).values,
                                     mode="lines+markers", name=name, legendgroup=name,
                                     showlegend=col == 1,
                                     line={"color": model_color(name, names)}), row=1, col=col)
        fig.update_xaxes(title_text=lead_axis, dtick=1, row=1, col=col)
    fig.add_hline(y=TARGET_PICP, line={"color": "#999999", "dash": "dot"}, row=1, col=3)
    fig.update_layout(title=f"{ds.attrs.get('index', 'index')} skill per lead",
                      height=FIGURE_HEIGHT, template="plotly_white", legend_title_text="model",
                      margin={"l": 60, "r": 20, "t": 70, "b": 50})
    return fig



def skill_table(ds: xr.Dataset, metric: str, models: list[str] | None = None) -> pd.DataFrame:
    """One score of ``SKILL_PANELS`` (``rmse`` °C, ``acc`` or ``coverage``) per model (rows)
    and lead (columns 1..L)."""
    names = [str(m) for m in ds["model"].values] if models is None else list(models)
    values = ds[metric].sel(model=names).values
    return pd.DataFrame(values, index=pd.Index(names, name="model"),
                        columns=pd.Index([int(k) for k in ds["lead"].values], name="lead"))
