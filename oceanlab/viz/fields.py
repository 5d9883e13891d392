"""Plotly figures of forecast fields for the forecast explorer.

``forecast_animation`` draws one init's forecasts as an animated grid (lead 1..L as frames):
the truth, then per model its mean, std and coverage map (truth inside mean +/- std or not).
Land (NaN) is left transparent over a grey plot background, so it shows as grey. Colour
scales are fixed across frames: one for temperatures, one for standard deviations.
"""

from __future__ import annotations

import numpy as np
import plotly.colors
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from oceanlab.viz.skill import model_color

LAND_GREY = "#b0b0b0"
TEMPERATURE_SCALE = "RdYlBu_r"
STD_SCALE = "Viridis"
COVERAGE_SCALE = [[0.0, "#d62728"], [0.5, "#d62728"], [0.5, "#2ca02c"], [1.0, "#2ca02c"]]
PANEL_PX = 230


def coverage_map(truth: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """1.0 where ``truth`` lies inside ``mean +/- std``, 0.0 outside, NaN on land (any shape)."""
    inside = np.abs(truth - mean) <= std
    return np.where(np.isfinite(truth) & np.isfinite(mean), inside.astype(np.float32), np.nan)


def _finite_range(arrays: list[np.ndarray]) -> tuple[float, float]:
    values = np.concatenate([a[np.isfinite(a)].ravel() for a in arrays])
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = float(values.min()), float(values.max())
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def forecast_animation(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]],
                       title: str = "", frame_duration_ms: int = 700) -> go.Figure:
    """Animated grid of one init's forecasts.

    truth: (lead, y, x) degC, NaN land: the true frames init+1..init+L.
    forecasts: model name -> (mean, std), each (lead, y, x) degC.
    Returns a figure with one row per model (columns truth | mean | std | coverage; the truth
    only in the first row), play/pause buttons and a lead slider; frame k is lead k.
    """
    names = list(forecasts)
    if not names:
        raise ValueError("forecast_animation needs at least one model")
    n_lead = truth.shape[0]
    for name, (mean, std) in forecasts.items():
        if mean.shape != truth.shape or std.shape != truth.shape:
            raise ValueError(f"{name}: mean/std {mean.shape}/{std.shape} do not match the truth "
                             f"{truth.shape} (lead, y, x)")
    t_lo, t_hi = _finite_range([truth] + [m for m, _ in forecasts.values()])
    s_lo, s_hi = _finite_range([s for _, s in forecasts.values()])
    coverages = {n: coverage_map(truth, m, s) for n, (m, s) in forecasts.items()}

    rows = len(names)
    specs = [[{} for _ in range(4)] for _ in range(rows)]
    for r in range(1, rows):
        specs[r][0] = None
    fig = make_subplots(rows=rows, cols=4, specs=specs, subplot_titles=_grid_titles(names),
                        horizontal_spacing=0.03, vertical_spacing=0.22 / max(rows, 1))

    def traces(k: int) -> list[go.Heatmap]:
        out = [_heatmap(truth[k], "coloraxis", "truth", "°C")]
        for name in names:
            mean, std = forecasts[name]
            out += [_heatmap(mean[k], "coloraxis", f"{name} mean", "°C"),
                    _heatmap(std[k], "coloraxis2", f"{name} std", "°C"),
                    _heatmap(coverages[name][k], "coloraxis3", f"{name} coverage", "")]
        return out

    places = [(1, 1)] + [(r + 1, c) for r in range(rows) for c in (2, 3, 4)]
    for trace, (r, c) in zip(traces(0), places, strict=True):
        fig.add_trace(trace, row=r, col=c)
    fig.frames = [go.Frame(data=traces(k), name=str(k + 1), traces=list(range(len(places))))
                  for k in range(n_lead)]

    fig.update_layout(
        title=title or None,
        height=PANEL_PX * rows + 170,
        plot_bgcolor=LAND_GREY,
        margin={"l": 10, "r": 10, "t": 60, "b": 10},
        coloraxis={"colorscale": TEMPERATURE_SCALE, "cmin": t_lo, "cmax": t_hi,
                   "colorbar": {"title": {"text": "°C"}, "x": 1.0, "len": 0.45, "y": 0.78}},
        coloraxis2={"colorscale": STD_SCALE, "cmin": s_lo, "cmax": s_hi,
                    "colorbar": {"title": {"text": "std °C"}, "x": 1.07, "len": 0.45, "y": 0.78}},
        coloraxis3={"colorscale": COVERAGE_SCALE, "cmin": 0, "cmax": 1,
                    "colorbar": {"title": {"text": "in band"}, "x": 1.0, "len": 0.3, "y": 0.2,
                                 "tickvals": [0.25, 0.75], "ticktext": ["outside", "inside"]}},
        updatemenus=[_play_pause(frame_duration_ms)],
        sliders=[_lead_slider(n_lead)],
    )
    ny, nx = truth.shape[1:]
    fig.update_xaxes(showticklabels=False, showgrid=False, zeroline=False, constrain="domain",
                     range=[-0.5, nx - 0.5])
    fig.update_yaxes(showticklabels=False, showgrid=False, zeroline=False, constrain="domain",
                     range=[-0.5, ny - 0.5])
    for i in range(1, len(places) + 1):
        suffix = "" if i == 1 else str(i)
        fig.layout[f"yaxis{suffix}"].scaleanchor = f"x{suffix}"
    return fig


def _grid_titles(names: list[str]) -> list[str]:
    """Subplot titles in the order make_subplots walks the non-empty cells."""
    titles = ["truth"]
    for name in names:
        titles += [f"{name} mean", f"{name} std", f"{name} coverage"]
    return titles


def _heatmap(z: np.ndarray, coloraxis: str, name: str, unit: str) -> go.Heatmap:
    return go.Heatmap(
        z=np.asarray(z, dtype=np.float32), coloraxis=coloraxis, name=name,
        hovertemplate=f"{name}<br>y=%{{y}} x=%{{x}}<br>%{{z:.2f}} {unit}<extra></extra>",
    )


def _play_pause(frame_duration_ms: int) -> dict:
    play = {"frame": {"duration": frame_duration_ms, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}}
    pause = {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
             "transition": {"duration": 0}}
    return {"type": "buttons", "direction": "left", "x": 0.0, "y": -0.02, "xanchor": "left",
            "yanchor": "top", "pad": {"r": 10, "t": 10}, "showactive": False,
            "buttons": [{"label": "▶ play", "method": "animate", "args": [None, play]},
                        {"label": "❚❚ pause", "method": "animate", "args": [[None], pause]}]}


def _lead_slider(n_lead: int) -> dict:
    step = {"frame": {"duration": 0, "redraw": True}, "mode": "immediate",
            "transition": {"duration": 0}}
    return {"active": 0, "x": 0.2, "len": 0.8, "y": -0.02, "yanchor": "top",
            "currentvalue": {"prefix": "lead ", "suffix": " (6-hourly steps)"},
            "steps": [{"label": str(k), "method": "animate", "args": [[str(k)], step]}
                      for k in range(1, n_lead + 1)]}


def cell_band_figure(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]],
                     history: np.ndarray | None = None, title: str = "") -> go.Figure:
    """The band mean +/- std of each model against the truth at one cell, over the leads.

    truth: (lead,) degC at the cell for leads 1..L. forecasts: model -> (mean, std), each (lead,).
    history: optional (h,) degC of the observed frames up to the init (drawn at leads 1-h..0).
    """
    leads = np.arange(1, truth.shape[0] + 1)
    fig = go.Figure()
    for name, (mean, std) in forecasts.items():
        colour = model_color(name, list(forecasts))
        fig.add_trace(go.Scatter(
            x=np.concatenate([leads, leads[::-1]]),
            y=np.concatenate([mean + std, (mean - std)[::-1]]),
            fill="toself", fillcolor=_transparent(colour), line={"width": 0},
            name=f"{name} ± std", hoverinfo="skip", legendgroup=name))
        fig.add_trace(go.Scatter(x=leads, y=mean, mode="lines", line={"color": colour},
                                 name=f"{name} mean", legendgroup=name))
    if history is not None and len(history):
        past = np.arange(1 - len(history), 1)
        fig.add_trace(go.Scatter(x=past, y=history, mode="lines+markers", name="observed",
                                 line={"color": "grey", "dash": "dot"}))
    fig.add_trace(go.Scatter(x=leads, y=truth, mode="lines+markers", name="truth",
                             line={"color": "black"}))
    fig.update_layout(title=title or None, height=360, xaxis_title="lead (6-hourly steps)",
                      yaxis_title="temperature (°C)", margin={"l": 10, "r": 10, "t": 40, "b": 10})
    return fig


def _transparent(colour: str, alpha: float = 0.2) -> str:
    """A hex or 'rgb(...)' colour as 'rgba(...)' with opacity ``alpha``."""
    rgb = plotly.colors.convert_colors_to_same_type(colour, "rgb")[0][0]
    return rgb.replace("rgb(", "rgba(").replace(")", f", {alpha})")
