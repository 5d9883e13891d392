"""Plotly figures of forecast fields for the forecast explorer.

``forecast_maps`` draws one lead of one init's forecasts as a grid of maps: the truth, then per
model its mean, std and coverage map (truth inside mean +/- std or not). Maps are drawn on
lat/lon axes (``MapGrid``; cell indices where the grid is not regular), land (NaN) grey
(``land_layer``). Every water cell carries an invisible marker, so a
click on a map selects the cell (``st.plotly_chart(on_select=...)`` reports its
``customdata`` ``[y, x, value]``); the markers also give the hover text.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import plotly.colors
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from oceanlab.viz.skill import model_color, shared_label

LAND_GREY = "#b0b0b0"
TEMPERATURE_SCALE = "RdYlBu_r"
STD_SCALE = "Viridis"
COVERAGE_SCALE = [[0.0, "#d62728"], [0.5, "#d62728"], [0.5, "#2ca02c"], [1.0, "#2ca02c"]]
COVERAGE_TITLE = "truth inside<br>the 68% band"
PANEL_PX = 250
COLORBAR_PX = 200
CELL_TRACE = "cells"


@dataclass(frozen=True)
class MapGrid:
    """Where the cells of a (y, x) grid are drawn: ``xs`` (nx,) and ``ys`` (ny,) the plot
    coordinates of the columns and rows (longitude / latitude in degrees on a regular grid,
    else the indices), the axis titles and tick suffixes, and ``scaleratio`` (pixels of one
    y unit per pixel of one x unit, so a degree of latitude looks longer than one of
    longitude)."""

    xs: np.ndarray
    ys: np.ndarray
    x_title: str
    y_title: str
    x_suffix: str = ""
    y_suffix: str = ""
    scaleratio: float = 1.0

    @property
    def geographic(self) -> bool:
        return self.x_suffix != ""

    def heatmap_coords(self) -> dict:
        """Heatmap placement as ``x0, dx, y0, dy``: even cells, which plotly draws as one
        image filling the axes (an ``x`` array draws cells rounded to whole pixels, leaving
        a margin of the background)."""
        dx = float(self.xs[1] - self.xs[0]) if self.xs.size > 1 else 1.0
        dy = float(self.ys[1] - self.ys[0]) if self.ys.size > 1 else 1.0
        return {"x0": float(self.xs[0]), "dx": dx, "y0": float(self.ys[0]), "dy": dy}

    def cell_xy(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Plot coordinates (x, y) of cells given as (n, 2) int (y, x)."""
        cells = np.asarray(cells, dtype=int).reshape(-1, 2)
        return self.xs[cells[:, 1]], self.ys[cells[:, 0]]

    def cell_name(self, y: int, x: int) -> str:
        """'32.51°N -117.20°E (y=24, x=24)' or 'y=24, x=24'."""
        if not self.geographic:
            return f"y={y}, x={x}"
        return f"{self.ys[y]:.2f}°N {self.xs[x]:.2f}°E (y={y}, x={x})"


def map_grid(shape: tuple[int, int], lat: np.ndarray | None = None,
             lon: np.ndarray | None = None) -> MapGrid:
    """The MapGrid of a (y, x) grid with 2-D ``lat``/``lon`` (degrees): geographic when
    latitude varies only along y and longitude only along x (both monotonic), else indices."""
    ny, nx = shape
    index = MapGrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float), "x (column)",
                    "y (row)")
    if lat is None or lon is None or np.shape(lat) != (ny, nx) or min(ny, nx) < 2:
        return index
    lat, lon = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
    ys, xs = lat[:, nx // 2], lon[ny // 2, :]
    regular = (np.allclose(lat, ys[:, None], atol=1e-6) and np.allclose(lon, xs[None, :], atol=1e-6)
               and np.all(np.diff(ys) > 0) and np.all(np.diff(xs) > 0))
    if not regular:
        return index
    ratio = 1.0 / max(np.cos(np.deg2rad(float(ys.mean()))), 0.1)
    return MapGrid(xs, ys, "longitude", "latitude", "°E", "°N", ratio)


LAND_NAME = "land"


def land_layer(land: np.ndarray, grid: MapGrid) -> go.Heatmap:
    """Land cells (``land``: (y, x) bool) drawn grey, water left transparent: put it under a
    field's heatmap (the plot background stays white, so a rounding margin is not grey)."""
    return go.Heatmap(z=np.where(land, 1.0, np.nan).astype(np.float32), **grid.heatmap_coords(),
                      colorscale=[[0, LAND_GREY], [1, LAND_GREY]], showscale=False,
                      name=LAND_NAME, hoverinfo="skip")


def coverage_map(truth: np.ndarray, mean: np.ndarray, std: np.ndarray,
                 edges: tuple[float, float] = (-1.0, 1.0)) -> np.ndarray:
    """1.0 where ``truth`` lies inside the band ``mean + edges * std`` (mean +/- std for a
    Gaussian forecast, the calibrated band's edges in std otherwise), 0.0 outside, NaN on land
    (any shape)."""
    inside = (truth >= mean + edges[0] * std) & (truth <= mean + edges[1] * std)
    return np.where(np.isfinite(truth) & np.isfinite(mean), inside.astype(np.float32), np.nan)


def finite_range(arrays: list[np.ndarray]) -> tuple[float, float]:
    """(min, max) of the finite values of ``arrays`` ((0, 1) when none; widened when flat)."""
    values = np.concatenate([np.asarray(a)[np.isfinite(a)].ravel() for a in arrays])
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = float(values.min()), float(values.max())
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def forecast_maps(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]],
                  grid: MapGrid, temperature_range: tuple[float, float],
                  std_ranges: dict[str, tuple[float, float]],
                  shared_means: dict[str, str] | None = None,
                  chosen: tuple[int, int] | None = None, title: str = "",
                  edges: dict[str, tuple[float, float]] | None = None) -> go.Figure:
    """The maps of one lead: one row per model (columns truth | mean | std | coverage; the
    truth only in the first row).

    truth: (y, x) degC, NaN land. forecasts: model -> (mean, std), each (y, x) degC.
    temperature_range: (lo, hi) degC of the truth and mean colour scale. std_ranges: model ->
    (lo, hi) degC of its std colour scale; models with the same range share one colour bar.
    shared_means: model -> the earlier model whose mean it shares (its mean map is not drawn
    again). chosen: (y, x) marked on every map. edges: model -> this lead's band edges in std
    (``forecast.band_edges``; -1, 1 when not given): where coverage counts the truth inside.
    """
    edges = edges or {}
    names = list(forecasts)
    if not names:
        raise ValueError("forecast_maps needs at least one model")
    for name, (mean, std) in forecasts.items():
        if mean.shape != truth.shape or std.shape != truth.shape:
            raise ValueError(f"{name}: mean/std {mean.shape}/{std.shape} do not match the truth "
                             f"{truth.shape} (y, x)")
    shared_means = shared_means or {}
    rows = len(names)
    specs = [[{} for _ in range(4)] for _ in range(rows)]
    for r in range(1, rows):
        specs[r][0] = None
    titles = ["truth"]
    for name in names:
        mean_title = (f"{name} mean = {shared_means[name]} mean" if name in shared_means
                      else f"{name} mean")
        titles += [mean_title, f"{name} std", f"{name} coverage"]
    fig = make_subplots(rows=rows, cols=4, specs=specs, subplot_titles=titles,
                        horizontal_spacing=0.065, vertical_spacing=0.16 / max(rows, 1) + 0.04)
    std_axes = _std_axes(names, std_ranges)
    water = np.argwhere(np.isfinite(truth))
    land = ~np.isfinite(truth)
    panel = 0

    def add_map(z, coloraxis, label, unit, row, col, clickable=False) -> None:
        nonlocal panel
        panel += 1
        fig.add_trace(land_layer(land, grid), row=row, col=col)
        fig.add_trace(go.Heatmap(z=np.asarray(z, dtype=np.float32), **grid.heatmap_coords(),
                                 coloraxis=coloraxis, name=label,
                                 hovertemplate=_map_hover(grid, label, unit)),
                      row=row, col=col)
        if clickable:  # one invisible SVG marker per cell: costly in the browser, so one map
            fig.add_trace(_cell_markers(z, water, grid, label, unit), row=row, col=col)
        if chosen is not None:
            cx, cy = grid.cell_xy(np.array([chosen]))
            fig.add_trace(go.Scatter(x=cx, y=cy, mode="markers", name="chosen cell",
                                     marker={"symbol": "square-open", "size": 9,
                                             "color": "black", "line": {"width": 2}},
                                     hoverinfo="skip", showlegend=False), row=row, col=col)

    add_map(truth, "coloraxis", "truth", "°C", 1, 1, clickable=True)
    for r, name in enumerate(names, start=1):
        mean, std = forecasts[name]
        if name in shared_means:
            fig.add_annotation(text=f"same mean as<br>{shared_means[name]}", showarrow=False,
                               xref=f"x{_axis_number(fig, r, 2)} domain",
                               yref=f"y{_axis_number(fig, r, 2)} domain", x=0.5, y=0.5,
                               font={"size": 13})
        else:
            add_map(mean, "coloraxis", f"{name} mean", "°C", r, 2)
        add_map(std, std_axes[name], f"{name} std", "°C", r, 3)
        add_map(coverage_map(truth, mean, std, edges.get(name, (-1.0, 1.0))), "coloraxis2",
                f"{name} coverage", "", r, 4)

    t_lo, t_hi = temperature_range
    layout = {
        "coloraxis": {"colorscale": TEMPERATURE_SCALE, "cmin": t_lo, "cmax": t_hi,
                      "colorbar": _colorbar("°C", 1.01, _row_centre(fig, 1))},
        "coloraxis2": {"colorscale": COVERAGE_SCALE, "cmin": 0, "cmax": 1,
                       "colorbar": {**_colorbar(COVERAGE_TITLE, 1.17, _row_centre(fig, rows)),
                                    "tickvals": [0.25, 0.75], "ticktext": ["no", "yes"]}},
    }
    placed = set()
    for r, name in enumerate(names, start=1):
        axis = std_axes[name]
        if axis in placed:
            continue
        placed.add(axis)
        lo, hi = std_ranges[name]
        layout[axis] = {"colorscale": STD_SCALE, "cmin": lo, "cmax": hi,
                        "colorbar": _colorbar("std °C", 1.09, _row_centre(fig, r))}
    fig.update_layout(title=title or None, height=PANEL_PX * rows + 120,
                      plot_bgcolor="white", margin={"l": 10, "r": 10, "t": 70, "b": 10},
                      showlegend=False, hovermode="closest", **layout)
    _map_axes(fig, grid, truth.shape)
    return fig


def _std_axes(names: list[str], std_ranges: dict[str, tuple[float, float]]) -> dict[str, str]:
    """Colour axis name per model: one per distinct std range, from 'coloraxis3' on."""
    axes, by_range = {}, {}
    for name in names:
        key = tuple(float(v) for v in std_ranges[name])
        by_range.setdefault(key, f"coloraxis{3 + len(by_range)}")
        axes[name] = by_range[key]
    return axes


def _colorbar(title: str, x: float, y: float) -> dict:
    return {"title": {"text": title}, "x": x, "y": y, "yanchor": "middle",
            "lenmode": "pixels", "len": COLORBAR_PX, "thickness": 14, "nticks": 6}


def _axis_number(fig: go.Figure, row: int, col: int) -> str:
    """The suffix ('' or '2', '3', ...) of the axes of subplot (row, col)."""
    ref = fig.get_subplot(row, col).xaxis.plotly_name  # 'xaxis' or 'xaxis7'
    return ref.removeprefix("xaxis")


def _row_centre(fig: go.Figure, row: int) -> float:
    """The paper y of the middle of a row of subplots."""
    lo, hi = fig.get_subplot(row, 2).yaxis.domain
    return (lo + hi) / 2


def _map_hover(grid: MapGrid, label: str, unit: str) -> str:
    """A heatmap's hover: the map, where, and the value (coverage as 1 = yes / 0 = no)."""
    where = ("%{y:.2f}°N %{x:.2f}°E" if grid.geographic else "y=%{y:.0f} x=%{x:.0f}")
    value = "%{z:.2f} " + unit if unit else "%{z:.0f} (1 = yes)"
    return f"{label}<br>{where}<br>{value}<extra></extra>"


def _cell_markers(z: np.ndarray, water: np.ndarray, grid: MapGrid, label: str,
                  unit: str) -> go.Scatter:
    """Invisible markers on the water cells: they carry the hover text and make a click
    select a cell (customdata [y, x, value])."""
    x, y = grid.cell_xy(water)
    values = np.asarray(z, dtype=np.float32)[water[:, 0], water[:, 1]]
    custom = np.column_stack([water.astype(np.float32), values])
    where = ("%{y:.2f}°N %{x:.2f}°E<br>" if grid.geographic else "")
    value = "%{customdata[2]:.2f} " + unit if unit else "%{customdata[2]:.0f} (1 = yes)"
    return go.Scatter(
        x=x.astype(np.float32), y=y.astype(np.float32), mode="markers", name=CELL_TRACE,
        marker={"size": 6, "opacity": 0}, customdata=custom, showlegend=False,
        hovertemplate=(f"{label}<br>{where}y=%{{customdata[0]:.0f}} x=%{{customdata[1]:.0f}}"
                       f"<br>{value}<extra></extra>"))


def _map_axes(fig: go.Figure, grid: MapGrid, shape: tuple[int, int]) -> None:
    """Ticks in degrees (or cells) on every map, equal aspect, the grid's extent."""
    ny, nx = shape
    dx = float(grid.xs[1] - grid.xs[0]) if nx > 1 else 1.0
    dy = float(grid.ys[1] - grid.ys[0]) if ny > 1 else 1.0
    common = {"showgrid": False, "zeroline": False, "constrain": "domain", "nticks": 4,
              "tickfont": {"size": 9}}
    updates = {}  # one layout update (per-axis property sets are slow in plotly)
    for key in fig.layout:
        if key.startswith("xaxis"):
            updates[key] = {**common, "range": [grid.xs[0] - dx / 2, grid.xs[-1] + dx / 2],
                            "ticksuffix": grid.x_suffix}
        elif key.startswith("yaxis"):
            updates[key] = {**common, "range": [grid.ys[0] - dy / 2, grid.ys[-1] + dy / 2],
                            "ticksuffix": grid.y_suffix,
                            "scaleanchor": "x" + key.removeprefix("yaxis"),
                            "scaleratio": grid.scaleratio}
    fig.update_layout(updates)


def cell_band_figure(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]],
                     history: np.ndarray | None = None, title: str = "",
                     shared_means: dict[str, str] | None = None,
                     edges: dict[str, np.ndarray] | None = None) -> go.Figure:
    """The 68% band of each model against the truth at one cell, over the leads.

    truth: (lead,) degC at the cell for leads 1..L. forecasts: model -> (mean, std), each (lead,).
    history: optional (h,) degC of the observed frames up to the init (drawn at leads 1-h..0).
    shared_means: model -> the earlier model whose mean it shares; that mean is drawn once,
    named after every model sharing it. edges: model -> (lead, 2) band edges in std
    (``forecast.band_edges``); a model not in it is drawn mean +/- std.
    """
    shared_means, edges = shared_means or {}, edges or {}
    n_leads = truth.shape[0]
    leads = np.arange(1, n_leads + 1)
    fig = go.Figure()
    names = list(forecasts)
    for name, (mean, std) in forecasts.items():
        colour = model_color(name, names)
        lo_hi = edges.get(name, np.tile([-1.0, 1.0], (n_leads, 1)))
        low, high = mean + lo_hi[:, 0] * std, mean + lo_hi[:, 1] * std
        fig.add_trace(go.Scatter(
            x=np.concatenate([leads, leads[::-1]]), y=np.concatenate([high, low[::-1]]),
            fill="toself", fillcolor=_transparent(colour), line={"width": 1, "color": colour},
            name=f"{name} 68% band", hoverinfo="skip", legendgroup=name))
        if name in shared_means:
            continue
        sharing = [name] + [m for m, first in shared_means.items() if first == name]
        fig.add_trace(go.Scatter(x=leads, y=mean, mode="lines", line={"color": colour},
                                 name=f"{shared_label(sharing)} mean", legendgroup=name))
    if history is not None and len(history):
        past = np.arange(1 - len(history), 1)
        fig.add_trace(go.Scatter(x=past, y=history, mode="lines+markers", name="observed",
                                 line={"color": "grey", "dash": "dot"}))
    fig.add_trace(go.Scatter(x=leads, y=truth, mode="lines+markers", name="truth",
                             line={"color": "black"}))
    fig.update_layout(title=title or None, height=380, xaxis_title="lead (6-hourly steps)",
                      yaxis_title="temperature (°C)", margin={"l": 10, "r": 10, "t": 40, "b": 10})
    return fig


def _transparent(colour: str, alpha: float = 0.2) -> str:
    """A hex or 'rgb(...)' colour as 'rgba(...)' with opacity ``alpha``."""
    rgb = plotly.colors.convert_colors_to_same_type(colour, "rgb")[0][0]
    return rgb.replace("rgb(", "rgba(").replace(")", f", {alpha})")
