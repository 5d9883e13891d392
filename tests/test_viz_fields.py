"""Figure builders of the app: forecast fields (oceanlab.viz.fields) and missions
(oceanlab.viz.mission)."""

import numpy as np
import pytest

from oceanlab.viz.fields import cell_band_figure, coverage_map, forecast_animation
from oceanlab.viz.mission import band_region, comparison_bars, mission_figure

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


def test_animation_has_a_frame_per_lead_and_fixed_colour_scales():
    truth, mean, std = fields()
    fig = forecast_animation(truth, {"ensemble": (mean, std), "gp": (mean + 3, std * 4)})
    assert len(fig.frames) == 10
    assert [f.name for f in fig.frames] == [str(k) for k in range(1, 11)]
    assert [t.name for t in fig.data] == ["truth", "ensemble mean", "ensemble std",
                                          "ensemble coverage", "gp mean", "gp std",
                                          "gp coverage"]
    for frame in fig.frames:  # every frame redraws every panel
        assert len(frame.data) == len(fig.data)
    # One temperature scale over the truth and every mean at every lead; one std scale.
    temperatures = np.concatenate([truth.ravel(), mean.ravel(), (mean + 3).ravel()])
    assert fig.layout.coloraxis.cmin == pytest.approx(np.nanmin(temperatures))
    assert fig.layout.coloraxis.cmax == pytest.approx(np.nanmax(temperatures))
    assert fig.layout.coloraxis2.cmax == pytest.approx(2.0)
    assert {fig.data[i].coloraxis for i in (0, 1, 4)} == {"coloraxis"}
    # Frame k shows lead k; land stays NaN (drawn grey by the background).
    np.testing.assert_array_equal(fig.frames[6].data[0].z, truth[6])
    assert np.isnan(fig.frames[0].data[3].z[:3, :2]).all()
    assert fig.layout.plot_bgcolor is not None
    steps = fig.layout.sliders[0].steps
    assert [list(s.args[0]) for s in steps] == [[str(k)] for k in range(1, 11)]
    labels = [b.label for b in fig.layout.updatemenus[0].buttons]
    assert any("play" in b for b in labels) and any("pause" in b for b in labels)


def test_animation_refuses_mismatched_shapes():
    truth, mean, std = fields()
    with pytest.raises(ValueError, match="do not match"):
        forecast_animation(truth, {"gp": (mean[:5], std[:5])})
    with pytest.raises(ValueError, match="at least one model"):
        forecast_animation(truth, {})


def test_cell_band_draws_mean_plus_minus_std_and_the_truth():
    truth = np.linspace(15, 16, 10)
    mean, std = truth + 0.1, np.full(10, 0.3)
    fig = cell_band_figure(truth, {"gp": (mean, std)}, history=np.array([14.0, 14.5]))
    band = next(t for t in fig.data if t.name == "gp ± std")
    np.testing.assert_allclose(band.y[:10], mean + std)
    np.testing.assert_allclose(band.y[10:], (mean - std)[::-1])
    observed = next(t for t in fig.data if t.name == "observed")
    np.testing.assert_array_equal(observed.x, [-1, 0])
    np.testing.assert_array_equal(next(t for t in fig.data if t.name == "truth").y, truth)


def test_band_region_and_mission_figure():
    field = np.array([[16.0, 17.2], [17.6, np.nan]])
    region = band_region(field, 17.0, 17.5)
    np.testing.assert_array_equal(region[0], [0.0, 1.0])
    assert region[1, 0] == 0.0 and np.isnan(region[1, 1])
    path = np.array([[0, 0], [0, 1]])
    fig = mission_figure(field, np.full((2, 2), 0.5), 17.0, 17.5, path, np.array([[1, 1]]))
    names = [t.name for t in fig.data]
    assert names.count("path") == 2 and names.count("planned") == 2
    plan = next(t for t in fig.data if t.name == "planned")
    np.testing.assert_array_equal(plan.x, [1, 1])  # from the glider (0, 1) to (1, 1)
    np.testing.assert_array_equal(plan.y, [0, 1])
    assert "band probability" in names and "band region" in names
    empty = mission_figure(field, None, 17.0, 17.5, path[:1])
    assert "band probability" not in [t.name for t in empty.data]
    assert any("no forecast" in a.text for a in empty.layout.annotations)


def test_comparison_bars_are_shares_of_perfect_knowledge():
    fig = comparison_bars(["mcts", "random"], [6, 2], [8, 0])
    assert fig.data[0].y[0] == pytest.approx(0.75)
    assert np.isnan(fig.data[0].y[1])  # no perfect score: no ratio
