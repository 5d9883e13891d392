"""Verification figures of probabilistic forecasts from a results Dataset
(``oceanlab.protocol.evaluation``, with its verification arrays): rank and PIT histograms,
spread against skill, the band event's Brier score and reliability diagram, and the width a
calibrated band pays for its coverage.

Every figure has one trace per model in ``skill.model_color``'s colours; reference lines (the
flat histogram, the diagonal) are layout shapes, not traces. ``lead=None`` pools the leads,
weighting each by its scored cells.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
import xarray as xr
from plotly.subplots import make_subplots

from oceanlab.models.calibrated import CALIBRATED_BASELINES
from oceanlab.viz.skill import FIGURE_HEIGHT, _layout, _models, lead_title, log_axis, model_color

RAW_AND_CALIBRATED = ("ensemble-raw", "ensemble",  # each raw model beside its calibrated self
                      *(name for cal, raw in CALIBRATED_BASELINES.items() for name in (raw, cal)))


def _at_lead(ds: xr.Dataset, name: str, lead: int | None) -> xr.DataArray:
    """``ds[name]`` at one lead, or its mean over leads weighted by the scored cells."""
    values = ds[name]
    if lead is not None:
        return values.sel(lead=lead)
    weights = ds["count"].fillna(0) if "count" in ds else xr.ones_like(ds["rmse"])
    return (values * weights).sum("lead") / weights.sum("lead")


def _which(lead: int | None) -> str:
    return "all leads" if lead is None else f"lead {lead}"


def rank_histogram(ds: xr.Dataset, lead: int | None = None) -> go.Figure:
    """Rank of the truth among the members (0: below every member), as a fraction of cells,
    for the models with members (a note under the title names the others); a flat histogram
    at 1 / (members + 1) is the ideal."""
    ranks = _at_lead(ds, "ranks", lead)
    everyone = _models(ds)
    models = [m for m in everyone if np.isfinite(ds["ranks"].sel(model=m).values).any()]
    fig = go.Figure()
    for model in models:
        fig.add_trace(go.Bar(x=ds["rank"].values, y=ranks.sel(model=model).values, name=model,
                             marker_color=model_color(model, everyone),
                             hovertemplate=f"{model}<br>rank %{{x}}<br>%{{y:.3f}}<extra></extra>"))
    fig.add_hline(y=1 / ds.sizes["rank"], line_dash="dash", line_color="black",
                  annotation_text="flat")
    fig.update_xaxes(dtick=1)
    fig.update_layout(barmode="group", showlegend=True)
    others = [m for m in everyone if m not in models]
    note = f"no members, so no ranks: {', '.join(others)}" if others else ""
    return _layout(fig, _with_note(f"Rank of the truth among the members ({_which(lead)})",
                                   note), "members below the truth", "fraction of cells")


def _with_note(title: str, note: str) -> str:
    """A figure title with ``note`` in small type on a second line (none when empty)."""
    return f"{title}<br><sup>{note}</sup>" if note else title


def pit_histogram(ds: xr.Dataset, lead: int | None = None) -> go.Figure:
    """Histogram of the probability integral transform F(truth) as a density (1: uniform, the
    calibrated ideal; a U shape: too narrow; a hump: too wide)."""
    pit = _at_lead(ds, "pit", lead) * ds.sizes["pit_bin"]
    models = _models(ds)
    fig = go.Figure()
    for model in models:
        fig.add_trace(go.Scatter(
            x=ds["pit_bin"].values, y=pit.sel(model=model).values, name=model,
            mode="lines+markers", line={"shape": "hvh", "color": model_color(model, models)},
            hovertemplate=f"{model}<br>F(truth) %{{x:.3f}}<br>density %{{y:.3f}}<extra></extra>"))
    fig.add_hline(y=1.0, line_dash="dash", line_color="black", annotation_text="uniform")
    fig.update_xaxes(range=[0, 1])
    fig.update_yaxes(**log_axis(pit.values))
    return _layout(fig, f"PIT histogram ({_which(lead)})", "F(truth)", "density")


def spread_skill(ds: xr.Dataset) -> go.Figure:
    """Predicted RMS error (``spread``) against the RMSE per model, marker size growing with
    lead; on the diagonal the spread matches the skill."""
    models = _models(ds)
    leads = ds["lead"].values
    sizes = 6 + 14 * (leads - leads.min()) / max(leads.max() - leads.min(), 1)
    fig = go.Figure()
    for model in models:
        row = ds.sel(model=model)
        fig.add_trace(go.Scatter(
            x=row["rmse"].values, y=row["spread"].values, name=model, mode="lines+markers",
            marker={"size": sizes, "color": model_color(model, models)},
            line={"color": model_color(model, models), "width": 1}, customdata=leads,
            hovertemplate=(f"{model}<br>lead %{{customdata}}<br>RMSE %{{x:.3f}} °C"
                           "<br>spread %{y:.3f} °C<extra></extra>")))
    values = np.concatenate([ds["rmse"].values.ravel(), ds["spread"].values.ravel()])
    values = values[np.isfinite(values) & (values > 0)]
    low, top = float(values.min()), float(values.max())  # the diagonal within the log axes
    fig.add_shape(type="line", x0=low, y0=low, x1=top, y1=top,
                  line={"dash": "dash", "color": "black"})
    fig.update_xaxes(**log_axis(ds["rmse"].values))
    fig.update_yaxes(**log_axis(ds["spread"].values))
    return _layout(fig, "Spread against skill (marker size: lead)", "RMSE (°C)",
                   "spread: predicted RMS error (°C)")


def brier_per_lead(ds: xr.Dataset, lead_unit: str | None = None) -> go.Figure:
    """Brier score of the band event ``tmin <= T <= tmax`` against lead (smaller is better);
    ``lead_unit``: the data's steps, e.g. 'months' (``skill.lead_title``)."""
    models = _models(ds)
    fig = go.Figure()
    for model in models:
        fig.add_trace(go.Scatter(
            x=ds["lead"].values, y=ds["brier"].sel(model=model).values, name=model,
            mode="lines+markers", line={"color": model_color(model, models)},
            hovertemplate=f"{model}<br>lead %{{x}}<br>Brier %{{y:.4g}}<extra></extra>"))
    fig.update_xaxes(dtick=1)
    fig.update_yaxes(**log_axis(ds["brier"].values))
    return _layout(fig, f"Brier score of the band event ({_band(ds)})", lead_title(lead_unit),
                   "Brier score")


def _band(ds: xr.Dataset) -> str:
    tmin, tmax = ds.attrs.get("tmin"), ds.attrs.get("tmax")
    return "T in the band" if tmin is None else f"{tmin:g} ≤ T ≤ {tmax:g} °C"


def band_reliability(ds: xr.Dataset, lead: int | None = None) -> go.Figure:
    """Reliability diagram of the band event: observed frequency against the forecast
    probability, per probability bin (bins with no cell are left out)."""
    if lead is None:
        count = ds["event_count"].sum("lead")
        forecast = (ds["event_forecast"] * ds["event_count"]).sum("lead") / count
        observed = (ds["event_observed"] * ds["event_count"]).sum("lead") / count
    else:
        count, forecast, observed = (ds[v].sel(lead=lead) for v in (
            "event_count", "event_forecast", "event_observed"))
    models = _models(ds)
    fig = go.Figure()
    for model in models:
        n = count.sel(model=model).values
        keep = n > 0
        fig.add_trace(go.Scatter(
            x=forecast.sel(model=model).values[keep], y=observed.sel(model=model).values[keep],
            name=model, mode="lines+markers", customdata=n[keep],
            line={"color": model_color(model, models)},
            hovertemplate=(f"{model}<br>forecast %{{x:.3f}}<br>observed %{{y:.3f}}"
                           "<br>%{customdata} cells<extra></extra>")))
    fig.add_shape(type="line", x0=0, y0=0, x1=1, y1=1, line={"dash": "dash", "color": "black"})
    fig.update_xaxes(range=[0, 1])
    fig.update_yaxes(range=[0, 1])
    return _layout(fig, f"Band event reliability ({_band(ds)}, {_which(lead)})",
                   "forecast probability", "observed frequency")


def band_width_trade(ds: xr.Dataset, level: float = 0.68,
                     lead_unit: str | None = None) -> go.Figure:
    """What a band's coverage costs in width: per lead, each model's band width (MPIW, °C)
    over the width of its central ``level`` interval; the band's coverage (PICP) in the
    hover. ``lead_unit``: as ``brier_per_lead``."""
    models = _models(ds)
    nominal = ds["width"].sel(level=level, method="nearest")
    fig = go.Figure()
    for model in models:
        ratio = (ds["mpiw"] / nominal).sel(model=model).values
        fig.add_trace(go.Scatter(
            x=ds["lead"].values, y=ratio, name=model, mode="lines+markers",
            line={"color": model_color(model, models)},
            customdata=np.stack([ds["picp"].sel(model=model).values,
                                 ds["mpiw"].sel(model=model).values], axis=-1),
            hovertemplate=(f"{model}<br>lead %{{x}}<br>band / {level:.0%} width %{{y:.3f}}"
                           "<br>PICP %{customdata[0]:.3f}<br>MPIW %{customdata[1]:.3f} °C"
                           "<extra></extra>")))
    fig.add_hline(y=1.0, line_dash="dot", line_color="black")
    fig.update_xaxes(dtick=1)
    return _layout(fig, f"Band width over the width of the central {level:.0%} interval",
                   lead_title(lead_unit), "width ratio")


def reliability_per_lead(ds: xr.Dataset, models: list[str] | None = None) -> go.Figure:
    """Observed minus nominal coverage of each model's own central intervals, one panel per
    lead, with the zero line. Default models: those of ``RAW_AND_CALIBRATED`` in ``ds`` (each
    raw model beside its calibrated self), else every model; a note under the title names
    the models left out."""
    everyone = _models(ds)
    if models is None:
        models = [m for m in RAW_AND_CALIBRATED if m in everyone] or everyone
    names = [m for m in models if m in everyone]
    leads = [int(k) for k in ds["lead"].values]
    cols = min(5, len(leads))
    rows = -(-len(leads) // cols)
    fig = make_subplots(rows=rows, cols=cols, shared_xaxes=True, shared_yaxes=True,
                        subplot_titles=[f"lead {k}" for k in leads],
                        horizontal_spacing=0.03, vertical_spacing=0.12)
    levels = ds["level"].values
    deviation = ds["coverage"].sel(model=names) - ds["level"]
    limit = 1.1 * float(np.nanmax(np.abs(deviation.values))) or 0.05
    for i, lead in enumerate(leads):
        r, c = i // cols + 1, i % cols + 1
        for model in names:
            fig.add_trace(go.Scatter(
                x=levels, y=(ds["coverage"].sel(model=model, lead=lead) - levels).values,
                name=model, legendgroup=model, showlegend=i == 0, mode="lines",
                line={"color": model_color(model, everyone)},
                hovertemplate=(f"{model}<br>lead {lead}<br>nominal %{{x:.2f}}"
                               "<br>observed - nominal %{y:.3f}<extra></extra>")), row=r, col=c)
        fig.add_hline(y=0.0, line_dash="dash", line_color="black", row=r, col=c)
    fig.update_xaxes(range=[0, 1])
    fig.update_yaxes(range=[-limit, limit])
    left_out = [m for m in everyone if m not in names]
    note = (f"not drawn: {', '.join(left_out)} (no calibrated version beside them here; "
            "every model is in the reliability diagram)" if left_out else "")
    _layout(fig, _with_note("Reliability per lead: observed minus nominal coverage", note),
            "", "")
    for c in range(1, cols + 1):  # axis titles under each column's last panel, left of rows
        last = rows if (rows - 1) * cols + c <= len(leads) else rows - 1
        fig.update_xaxes(title_text="nominal coverage", row=last, col=c)
    for r in range(1, rows + 1):
        fig.update_yaxes(title_text="observed − nominal", row=r, col=1)
    fig.update_layout(height=max(FIGURE_HEIGHT, 260 * rows) + 60,
                      margin={"l": 60, "r": 20, "t": 80, "b": 50})
    return fig
