"""Plotly figures of forecast fields for the forecast explorer.

``forecast_maps`` draws one init's forecasts as a grid of maps: the truth, then per model its
mean, std and coverage map (truth inside mean +/- std or not), one plotly frame per lead,
animated in the browser by plotly's own Play / Pause buttons and lead slider. Maps are drawn on
lat/lon axes (``MapGrid``; cell indices where the grid is not regular), land (NaN) grey
(``land_spec``). Every water cell carries an invisible marker, so a
click on a map selects the cell (``st.plotly_chart(on_select=...)`` reports its
``customdata`` ``[y, x, value, lead]``); the markers also give the hover text.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass

import numpy as np
import plotly.colors
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from oceanlab.data.labels import latitude_text, longitude_text, place_text
from oceanlab.viz.skill import lead_title, model_color, shared_label

LAND_GREY = "#b0b0b0"
TEMPERATURE_SCALE = "RdYlBu_r"
STD_SCALE = "Viridis"
COVERAGE_SCALE = [[0.0, "#d62728"], [0.5, "#d62728"], [0.5, "#2ca02c"], [1.0, "#2ca02c"]]
COVERAGE_TITLE = "truth inside<br>the 68% band"
PANEL_PX = 250
MIN_PANEL_PX = 150  # a row of wide maps still holds its titles and colour bars
COLORBAR_PX = 200
CELL_TRACE = "cells"


@dataclass(frozen=True)
class MapGrid:
    """Where the cells of a (y, x) grid are drawn: ``xs`` (nx,) and ``ys`` (ny,) the plot
    coordinates of the columns and rows (longitude / latitude in degrees on a regular grid,
    ``geographic``, else the indices), the axis titles, and ``scaleratio`` (pixels of one y
    unit per pixel of one x unit, so a degree of latitude looks longer than one of
    longitude)."""

    xs: np.ndarray
    ys: np.ndarray
    x_title: str
    y_title: str
    geographic: bool = False
    scaleratio: float = 1.0

    def heatmap_coords(self) -> dict:
        """Heatmap placement as ``x0, dx, y0, dy``: even cells, which plotly draws as one
        image filling the axes (an ``x`` array draws cells rounded to whole pixels, leaving
        a margin of the background)."""
        return {"x0": float(self.xs[0]), "dx": _step(self.xs), "y0": float(self.ys[0]),
                "dy": _step(self.ys)}

    def extent(self, axis: str) -> list[float]:
        """[lo, hi] plot coordinates of the ``axis`` ('x' or 'y'): the outer edges of its
        first and last cells (an axis range that shows every cell whole)."""
        coords = self.xs if axis == "x" else self.ys
        half = _step(coords) / 2
        return [float(coords[0]) - half, float(coords[-1]) + half]

    def cell_xy(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Plot coordinates (x, y) of cells given as (n, 2) int (y, x)."""
        cells = np.asarray(cells, dtype=int).reshape(-1, 2)
        return self.xs[cells[:, 1]], self.ys[cells[:, 0]]

    def cell_name(self, y: int, x: int) -> str:
        """'32.51°N 117.20°W (y=24, x=24)' or 'y=24, x=24'."""
        if not self.geographic:
            return f"y={y}, x={x}"
        return f"{place_text(self.ys[y], self.xs[x])} (y={y}, x={x})"

    def places(self) -> np.ndarray:
        """(ny, nx) str: each cell's place, '32.51°N 117.20°W' (a geographic grid's hover
        text)."""
        lats = [latitude_text(lat) for lat in self.ys]
        lons = [longitude_text(lon) for lon in self.xs]
        return np.array([[f"{lat} {lon}" for lon in lons] for lat in lats])

    def axis_ticks(self, axis: str) -> dict:
        """Plotly tick settings of the ``axis`` ('x' or 'y') of a map: degrees with their
        hemispheres on a geographic grid (``_degree_ticks``), else plotly's own."""
        if not self.geographic:
            return {}
        return _degree_ticks(*self.extent(axis), longitude_text if axis == "x" else latitude_text)


MAP_TICKS = 4  # about this many ticks on each axis of a map


def _degree_ticks(lo: float, hi: float, text) -> dict:
    """``tickvals`` / ``ticktext`` of an axis spanning ``lo``..``hi`` degrees: multiples of a
    round step (1, 2, 2.5 or 5 times a power of ten), about ``MAP_TICKS`` of them, written by
    ``text`` (``latitude_text`` or ``longitude_text``) with the decimals the step needs."""
    wanted = (hi - lo) / MAP_TICKS
    power = 10.0 ** np.floor(np.log10(wanted))
    step = next(m * power for m in (1, 2, 2.5, 5, 10) if m * power >= wanted)
    values = np.arange(np.ceil(lo / step), np.floor(hi / step) + 1) * step
    digits = next(d for d in range(8) if abs(round(step, d) - step) < 1e-9 * step)
    return {"tickvals": values.tolist(), "ticktext": [text(v, digits) for v in values]}


def map_grid(shape: tuple[int, int], lat: np.ndarray | None = None,
             lon: np.ndarray | None = None) -> MapGrid:
    """The MapGrid of a (y, x) grid with 2-D ``lat``/``lon`` (degrees): geographic when
    latitude varies only along y and longitude only along x (both monotonic, longitudes
    read on eastward over the date line: 175, -180 as 175, 180), else indices."""
    ny, nx = shape
    index = MapGrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float), "x (column)",
                    "y (row)")
    if lat is None or lon is None or np.shape(lat) != (ny, nx) or min(ny, nx) < 2:
        return index
    lat = np.asarray(lat, dtype=float)
    lon = np.unwrap(np.asarray(lon, dtype=float), period=360.0, axis=1)
    ys, xs = lat[:, nx // 2], lon[ny // 2, :]
    regular = (np.allclose(lat, ys[:, None], atol=1e-6) and np.allclose(lon, xs[None, :], atol=1e-6)
               and np.all(np.diff(ys) > 0) and np.all(np.diff(xs) > 0))
    if not regular:
        return index
    ratio = 1.0 / max(np.cos(np.deg2rad(float(ys.mean()))), 0.1)
    return MapGrid(xs, ys, "longitude", "latitude", geographic=True, scaleratio=ratio)


LAND_NAME = "land"


def land_spec(land: np.ndarray, grid: MapGrid) -> dict:
    """The trace (a plain dict) drawing land cells (``land``: (y, x) bool) grey, water left
    transparent: put it under a field's heatmap (the plot background stays white, so a
    rounding margin is not grey)."""
    return {"type": "heatmap", "z": np.where(land, 1.0, np.nan).astype(np.float32),
            **grid.heatmap_coords(), "colorscale": [[0, LAND_GREY], [1, LAND_GREY]],
            "showscale": False, "name": LAND_NAME, "hoverinfo": "skip"}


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
                  chosen: tuple[int, int] | None = None, titles: list[str] | None = None,
                  edges: dict[str, np.ndarray] | None = None, start: int = 1) -> go.Figure:
    """The maps of one init, animated over its leads in the browser: one row per model
    (columns truth | mean | std | coverage; the truth only in the first row), one plotly frame
    per lead (named ``"1"``, ``"2"``, ...) and plotly's own Play / Pause buttons and lead
    slider, so playing never waits on the server.

    truth: (lead, y, x) degC, NaN land. forecasts: model -> (mean, std), each (lead, y, x)
    degC. temperature_range: (lo, hi) degC of the truth and mean colour scale. std_ranges:
    model -> (lo, hi) degC of its std colour scale (the same at every lead); models with the
    same range share one colour bar. shared_means: model -> the earlier model whose mean it
    shares (its mean map is not drawn again). chosen: (y, x) marked on every map. titles: the
    figure title at each lead (default 'lead k'). edges: model -> (lead, 2) band edges in std
    (``forecast.band_edges``; -1, 1 when not given): where coverage counts the truth inside.
    start: the lead (1-based) shown first. The truth map's cell markers carry
    ``customdata`` ``[y, x, value, lead]``, so a click says which lead it was made on.
    """
    edges = edges or {}
    shared_means = shared_means or {}
    names = list(forecasts)
    if not names:
        raise ValueError("forecast_maps needs at least one model")
    truth = np.asarray(truth)
    if truth.ndim != 3:
        raise ValueError(f"forecast_maps needs the truth as (lead, y, x), not {truth.shape}")
    for name, (mean, std) in forecasts.items():
        if mean.shape != truth.shape or std.shape != truth.shape:
            raise ValueError(f"{name}: mean/std {mean.shape}/{std.shape} do not match the truth "
                             f"{truth.shape} (lead, y, x)")
    n_leads = truth.shape[0]
    titles = titles or [f"lead {k}" for k in range(1, n_leads + 1)]
    if len(titles) != n_leads:
        raise ValueError(f"{len(titles)} titles for {n_leads} leads")
    if not 1 <= start <= n_leads:
        raise ValueError(f"start lead {start} is not in 1..{n_leads}")
    band = {name: np.broadcast_to(np.asarray(edges.get(name, (-1.0, 1.0)), dtype=float),
                                  (n_leads, 2)) for name in names}
    water = np.argwhere(np.isfinite(truth[0]))

    def lead_maps(k: int) -> list[np.ndarray]:
        """The drawn arrays of lead index ``k``, in the order of ``dynamic`` below: the truth,
        its cell markers' customdata, then per model its mean (unless shared), std and
        coverage."""
        values = truth[k][water[:, 0], water[:, 1]]
        out = [truth[k], np.column_stack([water, values, np.full(len(water), k + 1)])]
        for name in names:
            mean, std = forecasts[name][0][k], forecasts[name][1][k]
            out += [] if name in shared_means else [mean]
            out += [std, coverage_map(truth[k], mean, std, tuple(band[name][k]))]
        return [np.asarray(a, dtype=np.float32) for a in out]

    data, layout = _map_panels(names, grid, lead_maps(start - 1), truth[0].shape, water,
                               temperature_range, std_ranges, shared_means, chosen)
    dynamic = [i for i, t in enumerate(data) if t.get("meta") == DYNAMIC]
    frames = [{"name": str(k + 1), "traces": dynamic, "layout": {"title": {"text": titles[k]}},
               "data": [{"type": "scatter", "customdata": a} if i == MARKERS
                        else {"type": "heatmap", "z": a} for i, a in enumerate(lead_maps(k))]}
              for k in range(n_leads)]
    layout.update(title={"text": titles[start - 1]}, updatemenus=[_play_buttons()],
                  sliders=[_lead_slider(n_leads, start)])
    # One construction from plain dicts: building it by add_trace / update_layout took
    # 0.4 s of a 0.5 s figure (plotly validates each call).
    return go.Figure(data=data, layout=layout, frames=frames)


DYNAMIC = "per lead"  # the ``meta`` of the traces each frame redraws
MARKERS = 1  # in a lead's drawn arrays: the truth map's cell markers' customdata
FRAME_MS = 800  # one lead per 0.8 s while playing
CONTROLS_PX = 115  # below the maps: the play buttons and the lead slider
# The maps fill the paper's left MAPS_RIGHT; the colour bars stand right of them, inside the
# paper, and the margins are fixed (no autoexpand): a colour bar past the paper made plotly
# push the margins and draw the whole figure twice, half the browser's drawing time.
MAPS_RIGHT = 0.81
COLORBAR_X = {"temperature": 0.83, "std": 0.895, "coverage": 0.955}
MARGIN = {"l": 55, "r": 90, "t": 70, "b": CONTROLS_PX, "autoexpand": False}


def _play_buttons() -> dict:
    """Plotly's Play (on from the lead shown; from lead 1 at the last) and Pause buttons."""
    play = {"frame": {"duration": FRAME_MS, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}, "mode": "immediate"}
    pause = {"frame": {"duration": 0, "redraw": False}, "transition": {"duration": 0},
             "mode": "immediate"}
    return {"type": "buttons", "direction": "left", "showactive": False, "x": 0, "y": 0,
            "xanchor": "left", "yanchor": "top", "pad": {"t": 40, "r": 10},
            "buttons": [{"label": "▶ Play", "method": "animate", "args": [None, play]},
                        {"label": "❚❚ Pause", "method": "animate", "args": [[None], pause]}]}


def _lead_slider(n_leads: int, start: int) -> dict:
    """The lead slider: one step per frame, at ``start``; it follows the animation."""
    jump = {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
            "transition": {"duration": 0}}
    return {"active": start - 1, "x": 0.25, "len": 0.75, "y": 0, "yanchor": "top",
            "pad": {"t": 30}, "currentvalue": {"prefix": "lead ", "xanchor": "right",
                                               "font": {"size": 13}},
            "transition": {"duration": 0},
            "steps": [{"label": str(k), "method": "animate", "args": [[str(k)], jump]}
                      for k in range(1, n_leads + 1)]}


def _map_panels(names: list[str], grid: MapGrid, maps: list[np.ndarray],
                shape: tuple[int, int], water: np.ndarray,
                temperature_range: tuple[float, float],
                std_ranges: dict[str, tuple[float, float]], shared_means: dict[str, str],
                chosen: tuple[int, int] | None) -> tuple[list[dict], dict]:
    """The traces and layout (plain dicts) of the grid of map panels drawn with one lead's
    ``maps`` (``forecast_maps``'s ``lead_maps``); the traces the frames redraw have ``meta``
    ``DYNAMIC``."""
    rows = len(names)
    titles = ["truth"]
    for name in names:
        mean_title = (f"{name} mean = {shared_means[name]} mean" if name in shared_means
                      else f"{name} mean")
        titles += [mean_title, f"{name} std", f"{name} coverage"]
    skeleton, axes = _subplot_grid(rows, tuple(titles))
    layout = copy.deepcopy(skeleton)
    std_axes = _std_axes(names, std_ranges)
    land = np.ones(shape, dtype=bool)
    land[water[:, 0], water[:, 1]] = False
    land_trace = land_spec(land, grid)
    coords = grid.heatmap_coords()
    places = grid.places() if grid.geographic else None
    queue = iter(maps)
    data = []

    def domain(ref: str) -> list[float]:  # a trace's axis ('x3', 'y3') -> its paper domain
        return layout[f"{ref[0]}axis{ref[1:]}"]["domain"]

    def add_map(coloraxis, label, unit, row, col, clickable=False) -> None:
        x, y = axes[row, col]
        data.append({**land_trace, "xaxis": x, "yaxis": y})
        data.append({"type": "heatmap", "z": next(queue), **coords, "coloraxis": coloraxis,
                     "name": label, "meta": DYNAMIC, "text": places,
                     "hovertemplate": _map_hover(grid, label, unit), "xaxis": x, "yaxis": y})
        if clickable:  # one invisible SVG marker per cell: costly in the browser, so one map
            data.append({**_cell_markers(next(queue), grid, places, label, unit),
                         "xaxis": x, "yaxis": y})
        if chosen is not None:
            cx, cy = grid.cell_xy(np.array([chosen]))
            data.append({"type": "scatter", "x": cx, "y": cy, "mode": "markers",
                         "name": "chosen cell", "hoverinfo": "skip", "showlegend": False,
                         "marker": {"symbol": "square-open", "size": 9, "color": "black",
                                    "line": {"width": 2}}, "xaxis": x, "yaxis": y})

    add_map("coloraxis", "truth", "°C", 1, 1, clickable=True)
    for r, name in enumerate(names, start=1):
        if name in shared_means:  # in paper coordinates: an axis with no trace is not drawn,
            # and a note placed on it may land on the first map instead
            x, y = (domain(ref) for ref in axes[r, 2])
            layout["annotations"].append(
                {"text": f"same mean as<br>{shared_means[name]}", "showarrow": False,
                 "xref": "paper", "yref": "paper", "x": sum(x) / 2, "y": sum(y) / 2,
                 "font": {"size": 13}})
        else:
            add_map("coloraxis", f"{name} mean", "°C", r, 2)
        add_map(std_axes[name], f"{name} std", "°C", r, 3)
        add_map("coloraxis2", f"{name} coverage", "", r, 4)

    def row_centre(row: int) -> float:  # the paper y of the middle of a row of maps
        lo, hi = domain(axes[row, 2][1])
        return (lo + hi) / 2

    row_px = _row_px(grid, shape)
    bar_px = min(COLORBAR_PX, row_px - 10)  # a bar and its title clear of the next row's

    def colorbar(title: str, x: float, y: float) -> dict:
        return {"title": {"text": title}, "x": x, "y": y, "yanchor": "middle",
                "lenmode": "pixels", "len": bar_px, "thickness": 14, "nticks": 6}

    t_lo, t_hi = temperature_range
    layout["coloraxis"] = {"colorscale": TEMPERATURE_SCALE, "cmin": t_lo, "cmax": t_hi,
                           "colorbar": colorbar("°C", COLORBAR_X["temperature"], row_centre(1))}
    layout["coloraxis2"] = {"colorscale": COVERAGE_SCALE, "cmin": 0, "cmax": 1,
                            "colorbar": {**colorbar(COVERAGE_TITLE, COLORBAR_X["coverage"],
                                                   row_centre(rows)),
                                         "tickvals": [0.25, 0.75], "ticktext": ["no", "yes"]}}
    for r, name in enumerate(names, start=1):
        axis = std_axes[name]
        if axis not in layout:
            lo, hi = std_ranges[name]
            layout[axis] = {"colorscale": STD_SCALE, "cmin": lo, "cmax": hi,
                            "colorbar": colorbar("std °C", COLORBAR_X["std"], row_centre(r))}
    layout.update(height=row_px * rows + 120 + CONTROLS_PX,
                  plot_bgcolor="white", margin=MARGIN,
                  showlegend=False, hovermode="closest")
    _map_axes(layout, grid)
    return data, layout


@functools.lru_cache(maxsize=16)
def _subplot_grid(rows: int, titles: tuple[str, ...]) -> tuple[dict, dict]:
    """``make_subplots``' layout (axis domains, the panel titles) of ``rows`` rows of 4 maps,
    the truth alone in the first column, and each panel's trace axes by (row, col), e.g.
    ``("x3", "y3")``. Cached: the layout is copied before use."""
    specs = [[{} for _ in range(4)] for _ in range(rows)]
    for r in range(1, rows):
        specs[r][0] = None
    fig = make_subplots(rows=rows, cols=4, specs=specs, subplot_titles=titles,
                        horizontal_spacing=0.065, vertical_spacing=0.16 / max(rows, 1) + 0.04)
    layout = fig.layout.to_plotly_json()
    for key, axis in layout.items():  # the maps in the paper's left MAPS_RIGHT
        if key.startswith("xaxis"):
            axis["domain"] = [v * MAPS_RIGHT for v in axis["domain"]]
    for note in layout["annotations"]:  # the panel titles over them
        note["x"] *= MAPS_RIGHT
    axes = {}
    for r in range(1, rows + 1):
        for c in range(1 if r == 1 else 2, 5):
            panel = fig.get_subplot(r, c)
            axes[r, c] = (panel.xaxis.plotly_name.replace("axis", ""),
                          panel.yaxis.plotly_name.replace("axis", ""))
    return layout, axes


def _std_axes(names: list[str], std_ranges: dict[str, tuple[float, float]]) -> dict[str, str]:
    """Colour axis name per model: one per distinct std range, from 'coloraxis3' on."""
    axes, by_range = {}, {}
    for name in names:
        key = tuple(float(v) for v in std_ranges[name])
        by_range.setdefault(key, f"coloraxis{3 + len(by_range)}")
        axes[name] = by_range[key]
    return axes


def _row_px(grid: MapGrid, shape: tuple[int, int]) -> int:
    """Height in pixels of one row of maps: ``PANEL_PX`` for a square map, less for a wide
    one (down to ``MIN_PANEL_PX``), so a strip of a map does not sit in empty rows."""
    ny, nx = shape
    aspect = ny * grid.scaleratio * _step(grid.ys) / (nx * _step(grid.xs))
    return int(np.clip(PANEL_PX * aspect, MIN_PANEL_PX, PANEL_PX))


def _step(coords: np.ndarray) -> float:
    """The spacing of evenly spaced plot coordinates (1 for a single one)."""
    return float(coords[1] - coords[0]) if coords.size > 1 else 1.0


def _map_hover(grid: MapGrid, label: str, unit: str) -> str:
    """A heatmap's hover: the map, where (its ``text``, the places, on a geographic grid)
    and the value (coverage as 1 = yes / 0 = no)."""
    where = "%{text}" if grid.geographic else "y=%{y:.0f} x=%{x:.0f}"
    value = "%{z:.2f} " + unit if unit else "%{z:.0f} (1 = yes)"
    return f"{label}<br>{where}<br>{value}<extra></extra>"


def _cell_markers(custom: np.ndarray, grid: MapGrid, places: np.ndarray | None, label: str,
                  unit: str) -> dict:
    """Invisible markers on the water cells (``custom``: (n, 4) float32 ``[y, x, value,
    lead]`` per cell; ``places``: the grid's, or None): they carry the hover text and make a
    click select a cell."""
    cells = custom[:, :2].astype(int)
    x, y = grid.cell_xy(cells)
    text = None if places is None else places[cells[:, 0], cells[:, 1]]
    where = "" if text is None else "%{text}<br>"
    value = "%{customdata[2]:.2f} " + unit if unit else "%{customdata[2]:.0f} (1 = yes)"
    return {"type": "scatter", "x": x.astype(np.float32), "y": y.astype(np.float32),
            "mode": "markers", "name": CELL_TRACE, "marker": {"size": 6, "opacity": 0},
            "customdata": custom, "text": text, "showlegend": False, "meta": DYNAMIC,
            "hovertemplate": (f"{label}<br>{where}y=%{{customdata[0]:.0f}} "
                              f"x=%{{customdata[1]:.0f}}<br>{value}<extra></extra>")}


def _map_axes(layout: dict, grid: MapGrid) -> None:
    """Ticks in degrees (or cells) on every map of ``layout`` (a plain dict, updated), equal
    aspect, the grid's extent."""
    common = {"showgrid": False, "zeroline": False, "constrain": "domain", "nticks": 4,
              "tickfont": {"size": 9}}
    x_axis = {**common, "range": grid.extent("x"), **grid.axis_ticks("x")}
    y_axis = {**common, "range": grid.extent("y"), **grid.axis_ticks("y")}
    for key, axis in layout.items():
        if key.startswith("xaxis"):
            axis.update(x_axis)
        elif key.startswith("yaxis"):
            axis.update({**y_axis, "scaleanchor": "x" + key.removeprefix("yaxis"),
                         "scaleratio": grid.scaleratio})


def cell_band_figure(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]],
                     history: np.ndarray | None = None, title: str = "",
                     shared_means: dict[str, str] | None = None,
                     edges: dict[str, np.ndarray] | None = None,
                     lead_unit: str | None = None) -> go.Figure:
    """The 68% band of each model against the truth at one cell, over the leads.

    truth: (lead,) degC at the cell for leads 1..L. forecasts: model -> (mean, std), each (lead,).
    history: optional (h,) degC of the observed frames up to the init (drawn at leads 1-h..0).
    shared_means: model -> the earlier model whose mean it shares; that mean is drawn once,
    named after every model sharing it. edges: model -> (lead, 2) band edges in std
    (``forecast.band_edges``); a model not in it is drawn mean +/- std. lead_unit: the data's
    steps, e.g. 'months', in the lead axis's title (``skill.lead_title``).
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
    fig.update_layout(title=title or None, height=380, xaxis_title=lead_title(lead_unit),
                      yaxis_title="temperature (°C)", margin={"l": 10, "r": 10, "t": 40, "b": 10})
    return fig


def _transparent(colour: str, alpha: float = 0.2) -> str:
    """A hex or 'rgb(...)' colour as 'rgba(...)' with opacity ``alpha``."""
    rgb = plotly.colors.convert_colors_to_same_type(colour, "rgb")[0][0]
    return rgb.replace("rgb(", "rgba(").replace(")", f", {alpha})")
