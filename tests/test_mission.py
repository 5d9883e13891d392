"""Receding-horizon missions and the mission benchmark on tiny hand-made videos."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from oceanlab.cli.mission import format_table
from oceanlab.data.videos import Video
from oceanlab.forecast import Forecast
from oceanlab.planning import Mission, make_planner, perfect_forecast, run_mission
from oceanlab.planning.reward import in_band
from oceanlab.protocol.missions import (
    WHOLE_MISSION,
    pooled_sem,
    run_benchmark,
    save_benchmark,
    summary_dataset,
)

SIZE = 16
INITS = np.arange(10, 180)


def make_video(seed: int = 0, n_frames: int = 190, base: float = 16.6) -> Video:
    """Smooth moving waves around the 17-17.5 band, a small island, light noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)[:, None, None]
    y = np.arange(SIZE)[None, :, None]
    x = np.arange(SIZE)[None, None, :]
    field = base + 1.0 * np.sin(0.45 * x + 0.06 * t + seed) * np.cos(0.35 * y - 0.04 * t)
    field = field + 0.03 * rng.standard_normal(field.shape)
    mask = np.ones((SIZE, SIZE), dtype=bool)
    mask[2:4, 9:12] = False
    frames = np.where(mask, field, np.nan).astype(np.float32)
    times = np.datetime64("2014-03-01T03") + np.arange(n_frames) * np.timedelta64(6, "h")
    lat, lon = np.meshgrid(33 + 0.03 * np.arange(SIZE), 240 + 0.03 * np.arange(SIZE),
                           indexing="ij")
    return Video(frames, times, mask, lat, lon, region=f"r{seed}", start=0)


def persistence(video: Video, inits=INITS, leads: int = 10, members: int = 3) -> Forecast:
    """Last frame for every lead, std growing with lead; members = lagged frames."""
    mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
    std = np.where(np.isfinite(mean), 0.15 * np.sqrt(np.arange(1, leads + 1))[:, None, None],
                   np.nan)
    lagged = np.stack([video.frames[inits - j] for j in range(members)], axis=1)
    samples = np.repeat(lagged[:, :, None], leads, axis=2)
    return Forecast(mean, std, inits, "persistence", samples=samples)


@pytest.fixture(scope="module")
def video():
    return make_video()


@pytest.fixture(scope="module")
def forecast(video):
    return persistence(video)


def test_mission_steps_record_a_legal_scored_path(video, forecast):
    mission = Mission(video, forecast, make_planner("mcts", simulations=200), seed=3)
    first = mission.step()
    assert first.frame == 11 and first.step == 0 and not first.done
    assert first.band_probability.shape == (10, SIZE, SIZE)
    while not mission.done:
        last = mission.step()
    assert last.done and last.frame == 180
    with pytest.raises(RuntimeError, match="done"):
        mission.step()
    rec = mission.record
    assert rec.positions.shape == (171, 2) and rec.plans.shape == (170, 11, 2)
    assert rec.frames.tolist() == list(range(11, 181))
    assert (np.abs(np.diff(rec.positions, axis=0)).sum(axis=1) == 1).all()
    assert video.mask[rec.positions[:, 0], rec.positions[:, 1]].all()
    assert (rec.plans[:, 0] == rec.positions[:-1]).all()
    assert (rec.plans[:, 1] == rec.positions[1:]).all()
    start = rec.positions[0]
    assert (5 <= start).all() and (start < SIZE - 5).all()
    seen, expected = {tuple(start)}, []
    for k, cell in enumerate(map(tuple, rec.positions[1:])):
        hit = cell not in seen and in_band(video.frames[rec.frames[k]][cell])
        expected.append(int(hit))
        seen.add(cell)
    assert rec.scores.tolist() == expected
    assert (rec.running_score == np.cumsum(expected)).all()
    assert rec.total_score == sum(expected) > 0
    json.dumps(rec.to_dict())


def test_missions_are_reproducible_for_a_seed(video, forecast):
    for name in ("mcts", "mcts-scenarios", "random"):
        a = run_mission(video, forecast, make_planner(name, simulations=100), seed=11, end=60)
        b = run_mission(video, forecast, make_planner(name, simulations=100), seed=11, end=60)
        assert (a.positions == b.positions).all() and (a.scores == b.scores).all()
        assert (a.plans == b.plans).all()
    c = run_mission(video, forecast, make_planner("random"), seed=12, end=60)
    assert not np.array_equal(a.positions, c.positions)


def test_perfect_knowledge_is_the_truth_with_zero_spread(video):
    truth = perfect_forecast(video, INITS, 10)
    assert truth.mean.shape == (170, 10, SIZE, SIZE) and (truth.std == 0).all()
    assert np.array_equal(truth.mean[5, 2], video.frames[INITS[5] + 3], equal_nan=True)
    rec = run_mission(video, truth, make_planner("exhaustive"), seed=1, end=40)
    assert (rec.expected_rewards == rec.scores).all()  # indicator rewards, known exactly


def test_bad_mission_input_is_refused(video, forecast):
    planner = make_planner("greedy")
    land = tuple(int(v) for v in np.argwhere(~video.mask)[0])
    with pytest.raises(ValueError, match="on land"):
        Mission(video, forecast, planner, start=land)
    with pytest.raises(ValueError, match="off the"):
        Mission(video, forecast, planner, start=(SIZE, 3))
    with pytest.raises(ValueError, match="Tmin"):
        Mission(video, forecast, planner, tmin=18.0, tmax=17.0)
    short = make_video(n_frames=189)
    with pytest.raises(ValueError, match="at least 190 frames"):
        Mission(short, persistence(short), planner)
    few_leads = persistence(video, leads=8)
    with pytest.raises(ValueError, match="horizon 10 is longer"):
        Mission(video, few_leads, planner)
    with pytest.raises(ValueError, match="lacks inits"):
        Mission(video, persistence(video, inits=np.arange(20, 180)), planner)
    no_members = Forecast(forecast.mean, forecast.std, forecast.inits, "plain")
    with pytest.raises(ValueError, match="samples"):
        Mission(video, no_members, make_planner("mcts-scenarios"))
    with pytest.raises(ValueError, match="unknown planner"):
        make_planner("astar")


def test_benchmark_pairs_runs_and_reports_ratios(tmp_path):
    videos = [make_video(0), make_video(1), make_video(2, base=12.0)]  # the last: no band
    forecasts = {"persistence": [persistence(v) for v in videos],
                 "noisy": [persistence(v) for v in videos]}
    for fc in forecasts["noisy"]:
        fc.mean += np.random.default_rng(0).normal(0, 0.3, fc.mean.shape).astype(np.float32)
    ticks = []
    ds = run_benchmark(videos, forecasts, planners=["greedy", "lawnmower"], runs=2, seed=4,
                       end=50, progress=lambda done, total: ticks.append((done, total)))
    assert ds["score"].dims == ("model", "planner", "video", "run")
    assert ds["score"].shape == (2, 2, 3, 2)
    assert ticks[-1][0] == ticks[-1][1] == len(ticks)
    assert (ds["perfect"].sel(video=2) == 0).all()
    assert (ds["n_zero_perfect"] == 2).all()
    assert np.isnan(ds["ratio"].sel(video=2)).all()
    lawn = ds["score"].sel(planner="lawnmower")
    assert (lawn.sel(model="noisy") == lawn.sel(model="persistence")).all()
    assert (ds["perfect"].sel(planner="lawnmower") == ds["perfect_exhaustive"]).all()
    # the whole mission planned on the truth never scores below either perfect knowledge
    assert (ds["perfect_whole"] >= ds["perfect"]).all()
    assert (ds["perfect_whole"] >= ds["perfect_exhaustive"]).all()
    assert (ds["perfect_whole"].sel(video=[0, 1]) > ds["perfect_exhaustive"].sel(video=[0, 1])
            ).any()
    assert ds.attrs["whole_width"] == WHOLE_MISSION.width
    greedy = ds.sel(model="persistence", planner="greedy")
    ratio = greedy["score"] / greedy["perfect"]
    assert np.allclose(greedy["ratio"].sel(video=[0, 1]), ratio.sel(video=[0, 1]))
    per_video = ratio.sel(video=[0, 1]).mean("run")
    assert float(greedy["ratio_mean"]) == pytest.approx(float(per_video.mean()))
    assert float(greedy["ratio_max5"]) == pytest.approx(float(ratio.sel(video=[0, 1])
                                                              .max("run").mean()))
    pooled = greedy["score"].sum() / greedy["perfect"].sum()
    assert float(greedy["pooled_ratio"]) == pytest.approx(float(pooled))
    whole = greedy["score"].sum() / greedy["perfect_whole"].sum()
    assert float(greedy["pooled_ratio_whole"]) == pytest.approx(float(whole))
    assert float(greedy["ratio_whole_max5"]) == pytest.approx(float(
        (greedy["score"] / greedy["perfect_whole"]).sel(video=[0, 1]).max("run").mean()))
    table = format_table(ds).splitlines()
    assert "vs whole" in table[0]
    row = next(line for line in table if line.startswith("persistence") and "greedy" in line)
    assert f"{float(greedy['pooled_ratio_whole']):.3f}" in row.split()
    nc_path, json_path = save_benchmark(ds, tmp_path)
    with xr.open_dataset(nc_path) as back:
        assert (back["score"].values == ds["score"].values).all()
    summary = json.loads(json_path.read_text())
    assert summary["summary"]["persistence"]["greedy"]["n_zero_perfect"] == 2
    back = summary_dataset(summary)  # the stored summary reads back as the Dataset's
    assert back.attrs["videos"] == 3 and back.attrs["runs"] == 2
    for name in ("ratio_mean", "ratio_max5", "pooled_ratio", "n_zero_perfect", "perfect_mean",
                 "pooled_ratio_whole", "ratio_whole_max5"):
        xr.testing.assert_allclose(back[name], ds[name].astype(float), check_dim_order=True)


def test_pooled_ratio_sem_is_the_ratio_estimators():
    """With the same perfect total on every video it is the SEM of the per-video ratios; else
    videos weigh by their perfect score; one video gives NaN."""
    rng = np.random.default_rng(0)
    score = rng.integers(0, 60, (2, 6, 3)).astype(float)  # (model, video, run)
    perfect = np.full((2, 6, 3), 20.0)
    pooled = score.sum((-2, -1)) / perfect.sum((-2, -1))
    per_video = score.sum(-1) / perfect.sum(-1)
    expected = per_video.std(-1, ddof=1) / np.sqrt(6)
    np.testing.assert_allclose(pooled_sem(score, perfect, pooled), expected)
    two = np.array([[20.0], [30.0]]), np.array([[20.0], [60.0]])  # (video, run): R = 50 / 80
    # residuals 20 - 0.625 * 20 = 7.5 and -7.5: sqrt(112.5 / 2) / mean perfect 40
    assert pooled_sem(*two, np.array(0.625)) == pytest.approx(7.5 / 40)
    assert np.isnan(pooled_sem(score[:, :1], perfect[:, :1], pooled)).all()


def test_perfect_knowledge_heads_for_a_band_out_of_reach():
    """With the band 30 cells away, indicator rewards are all 0; the guide still steers."""
    size, n_frames = 40, 190
    x = np.arange(size)[None, None, :]
    field = np.broadcast_to(15.0 + 2.2 * x / (size - 1), (n_frames, size, size))  # band at x>=31
    mask = np.ones((size, size), dtype=bool)
    times = np.datetime64("2014-03-01T03") + np.arange(n_frames) * np.timedelta64(6, "h")
    lat, lon = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    video = Video(field.astype(np.float32), times, mask, lat, lon)
    truth = perfect_forecast(video, INITS, 10)
    start = (20, 5)
    guided = run_mission(video, truth, make_planner("exhaustive"), start=start, seed=1)
    assert guided.total_score > 50
    unguided = Forecast(truth.mean, truth.std, truth.inits, "perfect", samples=truth.samples)
    wander = run_mission(video, unguided, make_planner("exhaustive"), start=start, seed=1)
    assert wander.total_score < guided.total_score


def test_the_planner_reward_comes_from_the_forecast_cdf(video, forecast):
    """U is P(tmin <= T <= tmax) under the forecast's own distribution; u_from="normal" keeps
    the Gaussian U whatever the forecast carries."""
    import dataclasses

    from oceanlab.distribution import fit_quantile_map
    from oceanlab.planning.reward import band_probability

    rng = np.random.default_rng(0)
    skewed = fit_quantile_map(rng.gamma(1.5, 1.0, (10, 4000)) - 1.5, np.repeat(np.arange(4),
                                                                                 1000))
    calibrated = dataclasses.replace(forecast, errors=skewed)
    planner = make_planner("greedy")
    own = Mission(video, calibrated, planner, seed=1)
    normal = Mission(video, calibrated, planner, seed=1, u_from="normal")
    i = int(np.flatnonzero(forecast.inits == own.now)[0])
    expected_own = calibrated.band_probability(own.tmin, own.tmax)[i]
    expected_normal = band_probability(forecast.mean[i], forecast.std[i], own.tmin, own.tmax)
    np.testing.assert_allclose(own.rewards()[0], expected_own)
    np.testing.assert_allclose(normal.rewards()[0], expected_normal)
    assert not np.allclose(expected_own, expected_normal, atol=1e-3)
    gaussian = Mission(video, forecast, planner, seed=1)  # no map: the two U agree
    np.testing.assert_array_equal(gaussian.rewards()[0], expected_normal)
    with pytest.raises(ValueError, match="u_from"):
        Mission(video, forecast, planner, u_from="student")
