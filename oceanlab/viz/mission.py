"""Plotly figures of a glider mission: the field it flies over, its path and plan, and scores.

Maps are drawn on lat/lon axes (``oceanlab.viz.fields.MapGrid``; cell indices where the grid
is not regular); land (NaN) is grey in both panels (``land_layer``). Each
thing on the map has its own colour (``MISSION_COLORS``).
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
import xarray as xr
from plotly.subplots import make_subplots

from oceanlab.viz.fields import TEMPERATURE_SCALE, MapGrid, land_layer, map_grid

PROBABILITY_SCALE = "Blues"
MISSION_COLORS = {
    "path": "black",
    "planned": "#ff00ff",
    "perfect": "#7b2cbf",
    "band": "#1a9641",
    "start": "#ffd700",
    "glider": "white",
}


def band_region(field: np.ndarray, tmin: float, tmax: float) -> np.ndarray:
    """1.0 where ``tmin <= field <= tmax``, 0.0 elsewhere on water, NaN on land; (y, x)."""
    inside = (field >= tmin) & (field <= tmax)
    return np.where(np.isfinite(field), inside.astype(np.float32), np.nan)


def mission_figure(field: np.ndarray, band_probability: np.ndarray | None, tmin: float,
                   tmax: float, path: np.ndarray, planned: np.ndarray | None = None,
                   perfect_path: np.ndarray | None = None, grid: MapGrid | None = None,
                   title: str = "") -> go.Figure:
    """Two panels: the true field with the band region outlined, and the forecast's band
    probability (grey on land); both carry the start, the path so far, the planned next steps
    and, when given, perfect knowledge's path.

    field: (y, x) degC at the current frame. band_probability: (y, x) in [0, 1] at lead 1,
    or None before any forecast (the right panel then says so).
    path: (n, 2) int cells (y, x) visited so far, path[0] the start, the last one the glider.
    planned: (m, 2) int cells (y, x) of the planned next steps, or None.
    perfect_path: (k, 2) int cells (y, x) of the perfect-knowledge glider so far, or None.
    grid: where cells are drawn (default ``map_grid`` of the field's shape: cell indices).
    """
    grid = grid or map_grid(field.shape)
    places = grid.places() if grid.geographic else None  # the heatmaps' hover text
    where = "%{text}<br>" if grid.geographic else "y=%{y} x=%{x}<br>"
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.1, subplot_titles=(
        f"true temperature, band {tmin:g}–{tmax:g} °C outlined in green",
        "forecast P(Tmin ≤ T ≤ Tmax), lead 1"))
    field = np.asarray(field, dtype=np.float32)
    land = ~np.isfinite(field)
    for col in (1, 2):
        fig.add_trace(land_layer(land, grid), row=1, col=col)
    fig.add_trace(go.Heatmap(
        z=field, **grid.heatmap_coords(), colorscale=TEMPERATURE_SCALE, name="truth", text=places,
        colorbar={"title": {"text": "°C"}, "x": 0.46, "len": 0.9},  # past the map's end
        hovertemplate=where + "%{z:.2f} °C<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Contour(
        z=band_region(field, tmin, tmax), x=grid.xs, y=grid.ys,
        contours={"start": 0.5, "end": 0.5, "size": 1, "coloring": "none"},
        line={"color": MISSION_COLORS["band"], "width": 2.5}, showscale=False,
        name="band region", showlegend=True, hoverinfo="skip"), row=1, col=1)
    if band_probability is not None:
        probability = np.where(np.isfinite(field), band_probability, np.nan).astype(np.float32)
        fig.add_trace(go.Heatmap(
            z=probability, **grid.heatmap_coords(), colorscale=PROBABILITY_SCALE, zmin=0, zmax=1,
            name="band probability", text=places,
            colorbar={"title": {"text": "P"}, "x": 1.02, "len": 0.9},  # past the map's end
            hovertemplate=where + "P=%{z:.2f}<extra></extra>"), row=1, col=2)
    else:
        fig.add_annotation(text="no forecast yet", showarrow=False, xref="x2 domain",
                           yref="y2 domain", x=0.5, y=0.5, font={"size": 16})
    path = np.asarray(path, dtype=int).reshape(-1, 2)
    for col in (1, 2):
        first = col == 1
        if perfect_path is not None and len(perfect_path):
            px, py = grid.cell_xy(perfect_path)
            fig.add_trace(go.Scatter(x=px, y=py, mode="lines", name="perfect knowledge",
                                     line={"color": MISSION_COLORS["perfect"], "width": 2.5,
                                           "dash": "dash"}, showlegend=first,
                                     legendgroup="perfect", hoverinfo="skip"), row=1, col=col)
        x, y = grid.cell_xy(path)
        fig.add_trace(go.Scatter(x=x, y=y, mode="lines", name="path",
                                 line={"color": MISSION_COLORS["path"], "width": 3},
                                 showlegend=first, legendgroup="path", hoverinfo="skip"),
                      row=1, col=col)
        if planned is not None and len(planned):
            plan = np.vstack([path[-1:], np.asarray(planned, dtype=int).reshape(-1, 2)])
            qx, qy = grid.cell_xy(plan)
            fig.add_trace(go.Scatter(x=qx, y=qy, mode="lines+markers", name="planned",
                                     line={"color": MISSION_COLORS["planned"], "dash": "dot",
                                           "width": 2}, marker={"size": 5},
                                     showlegend=first, legendgroup="planned",
                                     hoverinfo="skip"), row=1, col=col)
        fig.add_trace(go.Scatter(x=x[:1], y=y[:1], mode="markers", name="start",
                                 marker={"color": MISSION_COLORS["start"], "size": 15,
                                         "symbol": "star", "line": {"color": "black",
                                                                    "width": 1.5}},
                                 showlegend=first, legendgroup="start",
                                 hovertemplate="start<extra></extra>"), row=1, col=col)
        fig.add_trace(go.Scatter(x=x[-1:], y=y[-1:], mode="markers", name="glider",
                                 marker={"color": MISSION_COLORS["glider"], "size": 12,
                                         "symbol": "diamond",
                                         "line": {"color": "black", "width": 2}},
                                 showlegend=first, legendgroup="glider",
                                 hovertemplate="glider<extra></extra>"), row=1, col=col)
    ny, nx = field.shape
    dx = float(grid.xs[1] - grid.xs[0]) if nx > 1 else 1.0
    dy = float(grid.ys[1] - grid.ys[0]) if ny > 1 else 1.0
    fig.update_xaxes(range=[grid.xs[0] - dx / 2, grid.xs[-1] + dx / 2], showgrid=False,
                     zeroline=False, constrain="domain", title_text=grid.x_title,
                     **grid.axis_ticks("x"))
    fig.update_yaxes(range=[grid.ys[0] - dy / 2, grid.ys[-1] + dy / 2], showgrid=False,
                     zeroline=False, constrain="domain", **grid.axis_ticks("y"))
    # one y title and one set of y ticks: the right panel has the same latitudes, and its
    # title and tick labels would sit on the °C bar (a wide map fills its panel's width)
    fig.update_yaxes(title_text=grid.y_title, row=1, col=1)
    fig.update_yaxes(showticklabels=False, row=1, col=2)
    for axis in ("yaxis", "yaxis2"):
        fig.layout[axis].scaleanchor = "x" + axis.removeprefix("yaxis")
        fig.layout[axis].scaleratio = grid.scaleratio
    fig.update_layout(title=title or None, height=500, plot_bgcolor="white",
                      legend={"orientation": "h", "y": -0.15},
                      margin={"l": 10, "r": 10, "t": 60, "b": 10})
    return fig


def score_trace_figure(running: np.ndarray, perfect: np.ndarray | None = None) -> go.Figure:
    """Running score (cells in band, not revisited) after each step 1..n, with perfect
    knowledge's beside."""
    steps = np.arange(1, len(running) + 1)
    fig = go.Figure(go.Scatter(x=steps, y=running, mode="lines", name="mission",
                               line={"color": MISSION_COLORS["path"]}))
    if perfect is not None:
        fig.add_trace(go.Scatter(x=np.arange(1, len(perfect) + 1), y=perfect, mode="lines",
                                 name="perfect knowledge",
                                 line={"dash": "dash", "color": MISSION_COLORS["perfect"]}))
    fig.update_layout(height=260, xaxis_title="step", yaxis_title="score",
                      margin={"l": 10, "r": 10, "t": 20, "b": 10})
    return fig


def comparison_bars(labels: list[str], scores: list[float], yardstick: float,
                    title: str = "") -> go.Figure:
    """Bar chart of mission scores on one video, each as a share of one yardstick score
    (``yardstick``: the exact planner on the truth, the same for every bar); the scores
    are written on the bars."""
    share = [s / yardstick if yardstick > 0 else np.nan for s in scores]
    top = np.nanmax(np.array(share + [1.0], dtype=float))
    fig = go.Figure(go.Bar(x=labels, y=share, text=[f"{s:g}" for s in scores],
                           textposition="outside", name="score / perfect knowledge"))
    fig.add_hline(y=1.0, line_dash="dot", line_color="black",
                  annotation_text=f"perfect knowledge (exact planner on the truth): {yardstick:g}",
                  annotation_position="top left")
    fig.update_layout(title=title or None, height=360,
                      yaxis_title="score / perfect knowledge's", yaxis_tickformat=".0%",
                      yaxis_range=[0, top * 1.2], margin={"l": 10, "r": 10, "t": 40, "b": 10})
    return fig


PLANNER_COLORS = {"mcts": "#1f77b4", "mcts-scenarios": "#17becf", "exhaustive": "#ff7f0e",
                  "greedy": "#2ca02c", "lawnmower": "#7f7f7f", "random": "#bcbd22"}


def benchmark_figure(summary: xr.Dataset, blind: tuple[str, ...], title: str = "") -> go.Figure:
    """The mission benchmark (paper fig. 6): per model, one bar per forecast-using planner and
    a dashed line per forecast-blind planner (``blind``, from ``planning.forecast_blind``: the
    same score for every model), all as score / one yardstick, the exhaustive planner on the
    true frames: the pooled ratio ±
    its SEM (``pooled_ratio_exh(_sem)``) where the summaries have it, else the mean ratio to
    each planner's own perfect knowledge ± SEM (``ratio_mean``, ``ratio_sem``). summary:
    (model, planner) summaries, as ``protocol.missions.summary_dataset`` gives."""
    common = "pooled_ratio_exh_sem" in summary
    value, error = (("pooled_ratio_exh", "pooled_ratio_exh_sem") if common
                    else ("ratio_mean", "ratio_sem"))
    models = [str(m) for m in summary["model"].values]
    fig = go.Figure()
    for planner in (str(p) for p in summary["planner"].values):
        mean = summary[value].sel(planner=planner).values
        sem = summary[error].sel(planner=planner).values
        color = PLANNER_COLORS.get(planner, "black")
        if planner in blind:  # a line across the models, named in the legend
            fig.add_trace(go.Scatter(
                x=models, y=np.full(len(models), np.nanmean(mean)), mode="lines",
                name=f"{planner} (ignores the forecast)",
                line={"color": color, "dash": "dash"},
                hovertemplate=planner + ": %{y:.3f}<extra></extra>"))
            continue
        fig.add_trace(go.Bar(
            x=models, y=mean, name=planner, marker_color=color,
            error_y={"type": "data", "array": np.nan_to_num(sem), "visible": True},
            hovertemplate="%{x}, " + planner + ": %{y:.3f}<extra></extra>"))
    fig.add_hline(y=1.0, line_dash="dot", line_color="black",
                  annotation_text="perfect knowledge", annotation_position="top left")
    fig.update_layout(title=title or None, barmode="group", height=420,
                      yaxis_title=("score / exhaustive planner on the truth" if common
                                   else "score / perfect knowledge"),
                      yaxis_tickformat=".0%", yaxis_range=[0, 1.12],
                      legend_title_text="planner",
                      margin={"l": 10, "r": 10, "t": 40 if title else 20, "b": 10})
    return fig
