"""Plotly figures of a glider mission: the field it flies over, its path and plan, and scores.

Maps are drawn on lat/lon axes (``oceanlab.viz.fields.MapGrid``; cell indices where the grid
is not regular); land (NaN) is grey in both panels (``land_spec``). Each
thing on the map has its own colour (``MISSION_COLORS``).
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
import xarray as xr

from oceanlab.viz.fields import TEMPERATURE_SCALE, MapGrid, land_spec, map_grid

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


MISSION_PANELS = ([0.0, 0.4], [0.5, 0.9])  # paper x of the two maps; their colour bars
COLORBAR_X = (0.41, 0.91)  # right of each map, inside the paper
# Fixed margins (no autoexpand) that hold the legend and the axes' titles: a colour bar or
# legend pushing the margins made plotly draw each live tick twice (40% of its time).
MISSION_MARGIN = {"l": 60, "r": 50, "t": 60, "b": 95, "autoexpand": False}


def mission_figure(field: np.ndarray, band_probability: np.ndarray | None, tmin: float,
                   tmax: float, path: np.ndarray, planned: np.ndarray | None = None,
                   perfect_path: np.ndarray | None = None, grid: MapGrid | None = None,
                   title: str = "") -> go.Figure:
    """Two panels: the true field with the band region outlined, and the forecast's band
    probability (grey on land); both carry the start, the path so far, the planned next steps
    and, when given, perfect knowledge's path. Built from plain dicts in one construction (a
    live mission draws one per step).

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
    field = np.asarray(field, dtype=np.float32)
    land = land_spec(~np.isfinite(field), grid)
    coords = grid.heatmap_coords()
    left, right = {"xaxis": "x", "yaxis": "y"}, {"xaxis": "x2", "yaxis": "y2"}
    data = [{**land, **left}, {**land, **right},
            {"type": "heatmap", "z": field, **coords, "colorscale": TEMPERATURE_SCALE,
             "name": "truth", "text": places, **left,
             "colorbar": {"title": {"text": "°C"}, "x": COLORBAR_X[0], "len": 0.9},
             "hovertemplate": where + "%{z:.2f} °C<extra></extra>"},
            {"type": "contour", "z": band_region(field, tmin, tmax), "x": grid.xs,
             "y": grid.ys, "contours": {"start": 0.5, "end": 0.5, "size": 1,
                                        "coloring": "none"},
             "line": {"color": MISSION_COLORS["band"], "width": 2.5}, "showscale": False,
             "name": "band region", "showlegend": True, "hoverinfo": "skip", **left}]
    titles = [f"true temperature, band {tmin:g}–{tmax:g} °C outlined in green",
              "forecast P(Tmin ≤ T ≤ Tmax), lead 1"]
    notes = [{"text": text, "showarrow": False, "xref": "paper", "yref": "paper",
              "x": sum(panel) / 2, "y": 1.0, "xanchor": "center", "yanchor": "bottom",
              "font": {"size": 16}} for text, panel in zip(titles, MISSION_PANELS, strict=True)]
    if band_probability is not None:
        probability = np.where(np.isfinite(field), band_probability, np.nan).astype(np.float32)
        data.append({"type": "heatmap", "z": probability, **coords,
                     "colorscale": PROBABILITY_SCALE, "zmin": 0, "zmax": 1,
                     "name": "band probability", "text": places, **right,
                     "colorbar": {"title": {"text": "P"}, "x": COLORBAR_X[1], "len": 0.9},
                     "hovertemplate": where + "P=%{z:.2f}<extra></extra>"})
    else:
        notes.append({"text": "no forecast yet", "showarrow": False, "xref": "x2 domain",
                      "yref": "y2 domain", "x": 0.5, "y": 0.5, "font": {"size": 16}})
    path = np.asarray(path, dtype=int).reshape(-1, 2)
    x, y = grid.cell_xy(path)
    for axes in (left, right):
        first = axes is left
        if perfect_path is not None and len(perfect_path):
            px, py = grid.cell_xy(perfect_path)
            data.append({"type": "scatter", "x": px, "y": py, "mode": "lines",
                         "name": "perfect knowledge", "showlegend": first,
                         "line": {"color": MISSION_COLORS["perfect"], "width": 2.5,
                                  "dash": "dash"},
                         "legendgroup": "perfect", "hoverinfo": "skip", **axes})
        data.append({"type": "scatter", "x": x, "y": y, "mode": "lines", "name": "path",
                     "line": {"color": MISSION_COLORS["path"], "width": 3},
                     "showlegend": first, "legendgroup": "path", "hoverinfo": "skip", **axes})
        if planned is not None and len(planned):
            plan = np.vstack([path[-1:], np.asarray(planned, dtype=int).reshape(-1, 2)])
            qx, qy = grid.cell_xy(plan)
            data.append({"type": "scatter", "x": qx, "y": qy, "mode": "lines+markers",
                         "name": "planned", "marker": {"size": 5}, "showlegend": first,
                         "line": {"color": MISSION_COLORS["planned"], "dash": "dot",
                                  "width": 2},
                         "legendgroup": "planned", "hoverinfo": "skip", **axes})
        data.append({"type": "scatter", "x": x[:1], "y": y[:1], "mode": "markers",
                     "name": "start", "showlegend": first, "legendgroup": "start",
                     "marker": {"color": MISSION_COLORS["start"], "size": 15, "symbol": "star",
                                "line": {"color": "black", "width": 1.5}},
                     "hovertemplate": "start<extra></extra>", **axes})
        data.append({"type": "scatter", "x": x[-1:], "y": y[-1:], "mode": "markers",
                     "name": "glider", "showlegend": first, "legendgroup": "glider",
                     "marker": {"color": MISSION_COLORS["glider"], "size": 12,
                                "symbol": "diamond", "line": {"color": "black", "width": 2}},
                     "hovertemplate": "glider<extra></extra>", **axes})
    x_axis = {"range": grid.extent("x"), "showgrid": False, "zeroline": False,
              "constrain": "domain", "title": {"text": grid.x_title}, **grid.axis_ticks("x")}
    y_axis = {"range": grid.extent("y"), "showgrid": False,
              "zeroline": False, "constrain": "domain", "scaleratio": grid.scaleratio,
              "domain": [0.0, 1.0], **grid.axis_ticks("y")}
    # one y title and one set of y ticks: the right panel has the same latitudes, and its
    # title and tick labels would sit on the °C bar (a wide map fills its panel's width)
    layout = {
        "xaxis": {**x_axis, "anchor": "y", "domain": MISSION_PANELS[0]},
        "xaxis2": {**x_axis, "anchor": "y2", "domain": MISSION_PANELS[1]},
        "yaxis": {**y_axis, "anchor": "x", "scaleanchor": "x",
                  "title": {"text": grid.y_title}},
        "yaxis2": {**y_axis, "anchor": "x2", "scaleanchor": "x2", "showticklabels": False},
        "annotations": notes, "title": {"text": title} if title else None, "height": 500,
        "plot_bgcolor": "white", "legend": {"orientation": "h", "y": -0.15},
        "margin": MISSION_MARGIN}
    return go.Figure(data=data, layout=layout)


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
