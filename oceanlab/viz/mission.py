"""Plotly figures of a glider mission: the field it flies over, its path and plan, and scores.

Cells are drawn at (x, y) = (column, row), the same indices the planner uses; land (NaN) is
transparent over a grey background.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from oceanlab.viz.fields import LAND_GREY, TEMPERATURE_SCALE

PROBABILITY_SCALE = "Blues"


def band_region(field: np.ndarray, tmin: float, tmax: float) -> np.ndarray:
    """1.0 where ``tmin <= field <= tmax``, 0.0 elsewhere on water, NaN on land; (y, x)."""
    inside = (field >= tmin) & (field <= tmax)
    return np.where(np.isfinite(field), inside.astype(np.float32), np.nan)


def mission_figure(field: np.ndarray, band_probability: np.ndarray | None, tmin: float,
                   tmax: float,
                   path: np.ndarray, planned: np.ndarray | None = None,
                   title: str = "") -> go.Figure:
    """Two panels: the true field with the band region outlined, and the forecast's band
    probability; both carry the path so far and the planned next steps.

    field: (y, x) degC at the current frame. band_probability: (y, x) in [0, 1] at lead 1,
    or None before any forecast (the right panel then says so).
    path: (n, 2) int cells (y, x) visited so far, the last one the glider's position.
    planned: (m, 2) int cells (y, x) of the planned next steps, or None.
    """
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.08, subplot_titles=(
        f"true temperature, band {tmin:g}–{tmax:g} °C outlined",
        "forecast P(Tmin ≤ T ≤ Tmax), lead 1"))
    fig.add_trace(go.Heatmap(
        z=np.asarray(field, dtype=np.float32), colorscale=TEMPERATURE_SCALE, name="truth",
        colorbar={"title": {"text": "°C"}, "x": 0.45},
        hovertemplate="y=%{y} x=%{x}<br>%{z:.2f} °C<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Contour(
        z=band_region(field, tmin, tmax), contours={"start": 0.5, "end": 0.5, "size": 1,
                                                    "coloring": "none"},
        line={"color": "black", "width": 2}, showscale=False, name="band region",
        hoverinfo="skip"), row=1, col=1)
    if band_probability is not None:
        fig.add_trace(go.Heatmap(
            z=np.asarray(band_probability, dtype=np.float32), colorscale=PROBABILITY_SCALE,
            zmin=0, zmax=1, name="band probability", colorbar={"title": {"text": "P"}, "x": 1.0},
            hovertemplate="y=%{y} x=%{x}<br>P=%{z:.2f}<extra></extra>"), row=1, col=2)
    else:
        fig.add_annotation(text="no forecast yet", showarrow=False, xref="x2 domain",
                           yref="y2 domain", x=0.5, y=0.5, font={"size": 16})
    path = np.asarray(path, dtype=int).reshape(-1, 2)
    for col in (1, 2):
        first = col == 1
        fig.add_trace(go.Scatter(x=path[:, 1], y=path[:, 0], mode="lines", name="path",
                                 line={"color": "black", "width": 3}, showlegend=first,
                                 legendgroup="path"), row=1, col=col)
        if planned is not None and len(planned):
            plan = np.vstack([path[-1:], np.asarray(planned, dtype=int).reshape(-1, 2)])
            fig.add_trace(go.Scatter(x=plan[:, 1], y=plan[:, 0], mode="lines+markers",
                                     name="planned", line={"color": "magenta", "dash": "dot"},
                                     marker={"size": 4}, showlegend=first,
                                     legendgroup="planned"), row=1, col=col)
        fig.add_trace(go.Scatter(x=path[-1:, 1], y=path[-1:, 0], mode="markers", name="glider",
                                 marker={"color": "white", "size": 12, "symbol": "diamond",
                                         "line": {"color": "black", "width": 2}},
                                 showlegend=first, legendgroup="glider"), row=1, col=col)
    ny, nx = field.shape
    fig.update_xaxes(range=[-0.5, nx - 0.5], showgrid=False, zeroline=False, constrain="domain")
    fig.update_yaxes(range=[-0.5, ny - 0.5], showgrid=False, zeroline=False, constrain="domain")
    fig.layout.yaxis.scaleanchor = "x"
    fig.layout.yaxis2.scaleanchor = "x2"
    fig.update_layout(title=title or None, height=460, plot_bgcolor=LAND_GREY,
                      legend={"orientation": "h", "y": -0.08},
                      margin={"l": 10, "r": 10, "t": 60, "b": 10})
    return fig


def score_trace_figure(running: np.ndarray, perfect: np.ndarray | None = None) -> go.Figure:
    """Running score (cells in band, not revisited) after each step 1..n, with perfect
    knowledge's beside."""
    steps = np.arange(1, len(running) + 1)
    fig = go.Figure(go.Scatter(x=steps, y=running, mode="lines", name="mission"))
    if perfect is not None:
        fig.add_trace(go.Scatter(x=np.arange(1, len(perfect) + 1), y=perfect, mode="lines",
                                 name="perfect knowledge", line={"dash": "dash"}))
    fig.update_layout(height=260, xaxis_title="step", yaxis_title="score",
                      margin={"l": 10, "r": 10, "t": 20, "b": 10})
    return fig


def comparison_bars(labels: list[str], scores: list[float], perfect: list[float],
                    title: str = "") -> go.Figure:
    """Bar chart of mission scores on one video, each as a share of its perfect-knowledge
    score (``perfect``, one per bar); the raw scores are written on the bars."""
    share = [s / p if p > 0 else np.nan for s, p in zip(scores, perfect, strict=True)]
    top = np.nanmax(np.array(share + [1.0], dtype=float))
    fig = go.Figure(go.Bar(x=labels, y=share, text=[f"{s:g}/{p:g}" for s, p in
                                                    zip(scores, perfect, strict=True)],
                           textposition="outside", name="score / perfect"))
    fig.add_hline(y=1.0, line_dash="dot", line_color="black")
    fig.update_layout(title=title or None, height=340, yaxis_title="score / perfect knowledge",
                      yaxis_range=[0, top * 1.15], margin={"l": 10, "r": 10, "t": 40, "b": 10})
    return fig
