"""Figure builders of the app: forecast fields (oceanlab.viz.fields) and missions
(oceanlab.viz.mission)."""

import numpy as np
import pytest

from oceanlab.data.labels import latitude_text, longitude_text, place_text, time_step
from oceanlab.viz.fields import cell_band_figure, coverage_map, forecast_maps, map_grid
from oceanlab.viz.mission import MISSION_COLORS, band_region, comparison_bars, mission_figure
from oceanlab.viz.skill import shared_groups

rng = np.random.default_rng(0)


def fields(leads=10, ny=12, nx=9):
    truth = (15 + rng.standard_normal((leads, ny, nx))).astype(np.float32)
    truth[:, :3, :2] = np.nan  # land
    mean = truth + rng.normal(0, 0.5, truth.shape).astype(np.float32)
    std = np.full_like(truth, 0.5)
    std[np.isnan(truth)] = np.nan
    return truth, mean, std


def test_coverage_map_marks_inside_outside_and_land():
    truth = np.array([1.0, 1.0, 1.0, np.nan])
    cover = coverage_map(truth, np.array([1.2, 2.0, 0.0, 1.0]), np.array([0.5, 0.5, 1.0, 1.0]))
    np.testing.assert_array_equal(cover[:3], [1.0, 0.0, 1.0])
    assert np.isnan(cover[3])
    # A calibrated band's edges in std: [mean - 0.2 std, mean + 2 std].
    shifted = coverage_map(truth, np.array([1.2, 0.5, 0.0, 1.0]),
                           np.array([0.5, 0.5, 1.0, 1.0]), edges=(-0.2, 2.0))
    np.testing.assert_array_equal(shifted[:3], [0.0, 1.0, 1.0])


def grid_lat_lon(ny=12, nx=9):
    lat = np.repeat(np.linspace(31.0, 31.33, ny)[:, None], nx, axis=1)
    lon = np.repeat(np.linspace(-118.0, -117.76, nx)[None, :], ny, axis=0)
    return lat, lon


def test_places_read_with_their_hemispheres():
    assert latitude_text(-3.891) == "3.89°S" and latitude_text(32.5) == "32.50°N"
    assert longitude_text(-117.18) == "117.18°W" and longitude_text(20) == "20.00°E"
    assert (latitude_text(0), longitude_text(0)) == ("0.00°N", "0.00°E")
    assert (latitude_text(-0.001), longitude_text(-0.001)) == ("0.00°N", "0.00°E")
    # On a 0..360 grid, degrees past 180°E are west.
    assert longitude_text(200) == "160.00°W" and longitude_text(180) == "180.00°E"
    assert longitude_text(359.999) == "0.00°E" and longitude_text(-190) == "170.00°E"
    assert latitude_text(-12.5, 1) == "12.5°S" and longitude_text(245, 0) == "115°W"
    assert place_text(-3.89, -117.18) == "3.89°S 117.18°W"


def test_times_read_to_the_precision_of_their_step():
    """A monthly frame by its month (HadISST stamps mid-month at noon), a daily one by its
    day, a 6-hourly one by its hour."""
    months = np.arange("2014-01", "2015-01", dtype="datetime64[M]").astype("datetime64[ns]")
    mid_month = months + np.timedelta64(15 * 24 + 12, "h")  # 2014-01-16T12, ...
    assert time_step(mid_month).date(mid_month[6]) == "2014-07"
    days = np.datetime64("2000-01-01", "ns") + np.arange(5).astype("timedelta64[D]")
    assert time_step(days).date(days[2]) == "2000-01-03"
    six_hours = np.datetime64("2000-01-01", "ns") + np.arange(0, 48, 6).astype("timedelta64[h]")
    assert time_step(six_hours).date(six_hours[3]) == "2000-01-01T18"


def test_map_grid_is_geographic_on_a_regular_grid_else_cells():
    lat, lon = grid_lat_lon()
    grid = map_grid(lat.shape, lat, lon)
    assert grid.geographic
    np.testing.assert_allclose(grid.xs, lon[0]) and np.testing.assert_allclose(grid.ys, lat[:, 0])
    assert grid.scaleratio == pytest.approx(1 / np.cos(np.deg2rad(lat.mean())), rel=1e-3)
    assert grid.cell_name(3, 2) == (f"{lat[3, 0]:.2f}°N {-lon[0, 2]:.2f}°W (y=3, x=2)")
    assert grid.places()[3, 2] == place_text(lat[3, 0], lon[0, 2])
    # Over the date line (HadISST's 20E..300E as -180..180 longitudes): still geographic,
    # the longitudes read on eastward, the ticks past 180°E west.
    lons = np.arange(20.0, 305.0, 5.0)
    lats = np.repeat(np.arange(-30.0, 31.0, 5.0)[:, None], lons.size, axis=1)
    wrapped = np.repeat(np.where(lons > 180, lons - 360, lons)[None, :], lats.shape[0], axis=0)
    pacific = map_grid(lats.shape, lats, wrapped)
    assert pacific.geographic and pacific.x_title == "longitude"
    np.testing.assert_allclose(pacific.xs, lons)
    assert pacific.axis_ticks("x")["ticktext"] == ["100°E", "160°W", "60°W"]
    assert pacific.axis_ticks("y")["ticktext"] == ["20°S", "0°N", "20°N"]
    assert pacific.cell_name(6, 33) == "0.00°N 175.00°W (y=6, x=33)"
    assert pacific.places()[6, 33] == place_text(0.0, -175.0)
    curvilinear = map_grid(lat.shape, lat + lon / 100, lon)
    assert not curvilinear.geographic and curvilinear.x_title == "x (column)"
    np.testing.assert_array_equal(curvilinear.xs, np.arange(9))


def test_maps_of_every_lead_with_fixed_scales_clickable_cells_and_shared_means():
    truth, mean, std = fields()
    lat, lon = grid_lat_lon()
    grid = map_grid(truth.shape[1:], lat, lon)
    fig = forecast_maps(truth, {"ensemble": (mean, std), "gp": (mean + 3, std * 4),
                                "gp-iv": (mean + 3, std * 2)}, grid, (10.0, 20.0),
                        {"ensemble": (0.0, 1.0), "gp": (0.0, 3.0), "gp-iv": (0.0, 3.0)},
                        shared_means={"gp-iv": "gp"}, chosen=(5, 5), start=2)
    heatmaps = [t.name for t in fig.data if t.type == "heatmap" and t.name != "land"]
    assert sum(t.name == "land" for t in fig.data) == len(heatmaps)  # land grey on every map
    assert heatmaps == ["truth", "ensemble mean", "ensemble std", "ensemble coverage",
                        "gp mean", "gp std", "gp coverage", "gp-iv std", "gp-iv coverage"]
    assert any(a.text == "gp-iv mean = gp mean" for a in fig.layout.annotations)
    # The colour scales are the ones given (fixed by the caller), one std bar per range.
    assert (fig.layout.coloraxis.cmin, fig.layout.coloraxis.cmax) == (10.0, 20.0)
    std_axes = {t.coloraxis for t in fig.data if t.type == "heatmap" and "std" in (t.name or "")}
    assert len(std_axes) == 2
    assert fig.layout.coloraxis2.colorbar.title.text.startswith("truth inside")
    assert list(fig.layout.coloraxis2.colorbar.ticktext) == ["no", "yes"]
    # Every map has ticks in degrees and a hover; the truth map has invisible, clickable cell
    # markers (one SVG node each: on every map they cost seconds in the browser).
    assert list(fig.layout.xaxis.ticktext) == ["118.0°W", "117.9°W", "117.8°W"]
    assert fig.layout.xaxis.tickvals == pytest.approx([-118.0, -117.9, -117.8])
    assert all(t.endswith("°N") for t in fig.layout.yaxis.ticktext)
    maps = [t for t in fig.data if t.type == "heatmap" and t.name != "land"]
    assert all("%{text}" in t.hovertemplate and "°E" not in t.hovertemplate for t in maps)
    assert all(np.array_equal(t.text, grid.places()) for t in maps)  # '31.00°N 117.76°W'
    markers = [t for t in fig.data if t.name == "cells"]
    assert "%{text}" in markers[0].hovertemplate
    assert len(markers) == 1 and markers[0].xaxis == "x"
    water = int(np.isfinite(truth[0]).sum())
    custom = np.asarray(markers[0].customdata)
    assert custom.shape == (water, 4) and markers[0].marker.opacity == 0
    y, x = int(custom[0, 0]), int(custom[0, 1])
    assert custom[0, 2] == pytest.approx(truth[1, y, x]) and custom[0, 3] == 2  # opens at 2
    assert markers[0].text[0] == place_text(lat[y, 0], lon[0, x])
    assert markers[0].x[0] == pytest.approx(lon[0, x])
    assert markers[0].y[0] == pytest.approx(lat[y, 0])
    assert sum(t.name == "chosen cell" for t in fig.data) == len(heatmaps)
    # One frame per lead redraws every map and the markers' values; the rest stays.
    assert [f.name for f in fig.frames] == [str(k) for k in range(1, 11)]
    names = [fig.data[i].name for i in fig.frames[0].traces]
    assert names == ["truth", "cells"] + heatmaps[1:]
    for k, frame in enumerate(fig.frames):
        np.testing.assert_array_equal(frame.data[0].z, truth[k])
        assert np.asarray(frame.data[1].customdata)[0, 3] == k + 1
        gp_std = np.asarray(frame.data[names.index("gp std")].z)
        np.testing.assert_array_equal(gp_std, std[k] * 4)
    np.testing.assert_array_equal(fig.data[fig.frames[0].traces[0]].z, truth[1])
    assert fig.layout.sliders[0].active == 1 and len(fig.layout.sliders[0].steps) == 10
    assert [b.label for b in fig.layout.updatemenus[0].buttons] == ["▶ Play", "❚❚ Pause"]


def test_map_ticks_name_the_hemispheres_on_any_grid():
    """South of the equator and west of 180°E on a 0..360 grid: S and W, never a sign."""
    lat = np.repeat(np.linspace(-10.0, 2.0, 13)[:, None], 21, axis=1)
    lon = np.repeat(np.linspace(170.0, 210.0, 21)[None, :], 13, axis=0)
    grid = map_grid(lat.shape, lat, lon)
    assert grid.axis_ticks("y")["ticktext"] == ["10°S", "5°S", "0°N"]
    x = grid.axis_ticks("x")
    assert x["ticktext"] == ["180°E", "160°W"] and x["tickvals"] == pytest.approx([180, 200])
    assert grid.cell_name(0, 20) == "10.00°S 150.00°W (y=0, x=20)"
    fig = mission_figure(np.full(lat.shape, 17.0), np.full(lat.shape, 0.5), 16.0, 18.0,
                         np.array([[0, 0]]), grid=grid)
    assert list(fig.layout.xaxis2.ticktext) == x["ticktext"]
    assert list(fig.layout.yaxis.ticktext) == ["10°S", "5°S", "0°N"]
    # the °C bar stands between the maps: past the left one, clear of the right one's
    # latitudes (the same as the left's, not written again)
    [truth] = [t for t in fig.data if t.name == "truth"]
    assert fig.layout.xaxis.domain[1] < truth.colorbar.x < fig.layout.xaxis2.domain[0]
    assert fig.layout.yaxis2.showticklabels is False
    for trace in (t for t in fig.data if t.name in ("truth", "band probability")):
        assert trace.hovertemplate.startswith("%{text}<br>")
        assert trace.text[0][20] == "10.00°S 150.00°W"
    cells = map_grid(lat.shape)  # no places: plotly's own ticks on the indices
    assert cells.axis_ticks("x") == {} and cells.cell_name(0, 20) == "y=0, x=20"


def test_the_shared_mean_note_sits_in_its_own_panel():
    """The note stands where the shared mean's map would be, in paper coordinates: placed on
    that panel's axes, which hold no trace, it could land on the truth map."""
    truth, mean, std = fields(leads=2, ny=6, nx=40)  # a wide strip, as a short upload gives
    fig = forecast_maps(truth, {"gp": (mean, std), "gp-iv": (mean, std * 2)},
                        map_grid(truth.shape[1:]), (10.0, 20.0),
                        {"gp": (0.0, 1.0), "gp-iv": (0.0, 2.0)}, shared_means={"gp-iv": "gp"})
    note = next(a for a in fig.layout.annotations if a.text.startswith("same mean as"))
    assert (note.xref, note.yref) == ("paper", "paper")
    title = next(a for a in fig.layout.annotations if a.text == "gp-iv mean = gp mean")
    assert note.x == pytest.approx(title.x)  # under the panel's own title
    row = next(t for t in fig.data if t.name == "gp-iv std")  # a map of the same row
    y_domain = fig.layout["yaxis" + row.yaxis.removeprefix("y")].domain
    assert y_domain[0] < note.y < y_domain[1]
    left_map = next(t for t in fig.data if t.name == "gp mean")  # the column above it
    x_domain = fig.layout["xaxis" + left_map.xaxis.removeprefix("x")].domain
    assert x_domain[0] < note.x < x_domain[1]
    assert fig.layout.height < 2 * 250 + 300  # rows of a wide map are not square-high
    bars = [fig.layout[key].colorbar for key in ("coloraxis3", "coloraxis4")]  # one per row
    plot_px = fig.layout.height - fig.layout.margin.t - fig.layout.margin.b
    gap_px = abs(bars[0].y - bars[1].y) * plot_px
    assert all(gap_px > bar.len + 20 for bar in bars)  # each bar and its title in its own row


def test_maps_refuse_mismatched_shapes():
    truth, mean, std = fields()
    grid = map_grid(truth.shape[1:])
    with pytest.raises(ValueError, match="do not match"):
        forecast_maps(truth, {"gp": (mean[:5], std[:5])}, grid, (0, 1), {"gp": (0, 1)})
    with pytest.raises(ValueError, match="at least one model"):
        forecast_maps(truth, {}, grid, (0, 1), {})
    with pytest.raises(ValueError, match="lead, y, x"):
        forecast_maps(truth[0], {"gp": (mean[0], std[0])}, grid, (0, 1), {"gp": (0, 1)})
    with pytest.raises(ValueError, match="start lead 11"):
        forecast_maps(truth, {"gp": (mean, std)}, grid, (0, 1), {"gp": (0, 1)}, start=11)


def test_shared_groups_find_equal_means():
    a = np.array([1.0, np.nan, 2.0])
    assert shared_groups({"ensemble": a, "gp": a + 1, "ensemble-raw": a.copy(),
                          "gp-iv": a + 1}) == {"ensemble-raw": "ensemble", "gp-iv": "gp"}


def test_cell_band_draws_mean_plus_minus_std_and_the_truth():
    truth = np.linspace(15, 16, 10)
    mean, std = truth + 0.1, np.full(10, 0.3)
    fig = cell_band_figure(truth, {"gp": (mean, std)}, history=np.array([14.0, 14.5]))
    band = next(t for t in fig.data if t.name == "gp 68% band")
    np.testing.assert_allclose(band.y[:10], mean + std)
    np.testing.assert_allclose(band.y[10:], (mean - std)[::-1])
    calibrated = cell_band_figure(truth, {"gp": (mean, std)},
                                  edges={"gp": np.tile([-0.5, 2.0], (10, 1))})
    band = next(t for t in calibrated.data if t.name == "gp 68% band")
    np.testing.assert_allclose(band.y[:10], mean + 2 * std)
    np.testing.assert_allclose(band.y[10:], (mean - 0.5 * std)[::-1])
    observed = next(t for t in fig.data if t.name == "observed")
    np.testing.assert_array_equal(observed.x, [-1, 0])
    np.testing.assert_array_equal(next(t for t in fig.data if t.name == "truth").y, truth)
    # Models sharing a mean: one mean line named after both, a band for each.
    both = cell_band_figure(truth, {"gp": (mean, std), "gp-iv": (mean, 2 * std)},
                            shared_means={"gp-iv": "gp"})
    names = [t.name for t in both.data]
    assert names.count("gp = gp-iv (shared mean) mean") == 1
    assert {"gp 68% band", "gp-iv 68% band"} <= set(names) and "gp-iv mean" not in names


def test_the_cell_band_counts_leads_in_the_datas_steps():
    truth = np.linspace(15, 16, 4)
    forecasts = {"gp": (truth, np.full(4, 0.3))}
    monthly = cell_band_figure(truth, forecasts, lead_unit="months")
    assert monthly.layout.xaxis.title.text == "lead (months)"
    assert cell_band_figure(truth, forecasts).layout.xaxis.title.text == "lead (steps ahead)"


def test_band_region_and_mission_figure():
    field = np.array([[16.0, 17.2], [17.6, np.nan]])
    region = band_region(field, 17.0, 17.5)
    np.testing.assert_array_equal(region[0], [0.0, 1.0])
    assert region[1, 0] == 0.0 and np.isnan(region[1, 1])
    path = np.array([[0, 0], [0, 1]])
    fig = mission_figure(field, np.full((2, 2), 0.5), 17.0, 17.5, path, np.array([[1, 1]]),
                         perfect_path=np.array([[0, 0], [1, 0]]))
    names = [t.name for t in fig.data]
    assert names.count("path") == 2 and names.count("planned") == 2
    assert names.count("start") == 2 and names.count("perfect knowledge") == 2
    plan = next(t for t in fig.data if t.name == "planned")
    np.testing.assert_array_equal(plan.x, [1, 1])  # from the glider (0, 1) to (1, 1)
    np.testing.assert_array_equal(plan.y, [0, 1])
    assert "band probability" in names and "band region" in names
    # Path, plan, band outline, perfect knowledge and start each have their own colour.
    colours = {next(t for t in fig.data if t.name == n).line.color
               for n in ("path", "planned", "band region", "perfect knowledge")}
    assert len(colours) == 4 and len(set(MISSION_COLORS.values())) == len(MISSION_COLORS)
    probability = next(t for t in fig.data if t.name == "band probability")
    assert np.isnan(probability.z[1, 1])  # land grey in the probability panel too
    empty = mission_figure(field, None, 17.0, 17.5, path[:1])
    assert "band probability" not in [t.name for t in empty.data]
    assert any("no forecast" in a.text for a in empty.layout.annotations)


def test_comparison_bars_are_shares_of_one_yardstick():
    fig = comparison_bars(["mcts", "random"], [6, 2], 8)
    np.testing.assert_allclose(fig.data[0].y, [0.75, 0.25])
    assert "exact planner" in fig.layout.annotations[0].text
    assert np.isnan(comparison_bars(["mcts"], [3], 0).data[0].y[0])  # no yardstick: no ratio


def test_the_maps_draw_once_in_the_browser():
    """The colour bars stand inside the paper, right of the maps, and the margins are fixed:
    a colour bar past the paper makes plotly push the margins and draw the figure twice."""
    truth, mean, std = fields()
    fig = forecast_maps(truth, {"ensemble": (mean, std), "gp": (mean + 1, std)},
                        map_grid(truth.shape[1:]), (10.0, 20.0),
                        {"ensemble": (0.0, 1.0), "gp": (0.0, 2.0)})
    assert fig.layout.margin.autoexpand is False
    bars = [fig.layout[key].colorbar for key in fig.layout if key.startswith("coloraxis")]
    assert len(bars) == 4  # temperature, coverage and two std ranges
    map_right = max(fig.layout[key].domain[1] for key in fig.layout if key.startswith("xaxis"))
    assert all(map_right < bar.x < 1 for bar in bars)


def test_a_mission_map_draws_once_in_the_browser():
    """A live mission redraws its map every step: its colour bars stand inside the paper,
    each right of its own map, and the margins are fixed (nothing pushes them, which made
    plotly draw each step twice)."""
    field = np.linspace(15.0, 19.0, 12 * 16).reshape(12, 16)
    fig = mission_figure(field, np.full(field.shape, 0.5), 16.0, 18.0,
                         np.array([[3, 3], [3, 4]]), planned=np.array([[4, 4]]))
    assert fig.layout.margin.autoexpand is False
    bars = [t.colorbar.x for t in fig.data if t.type == "heatmap" and t.name != "land"]
    assert len(bars) == 2
    for x, axis in zip(bars, ("xaxis", "xaxis2"), strict=True):
        assert fig.layout[axis].domain[1] < x < 1
