"""The GP baselines: exact agreement with scikit-learn, eq. 18, land, causality, bundles."""

import json

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from oceanlab.data.videos import Video
from oceanlab.forecast import Forecaster, valid_inits
from oceanlab.models import MODELS, gp, gp_solver
from oceanlab.models.gp_solver import sample_index
from oceanlab.registry import load_bundle, save_bundle

PARAMS = gp.GPParams(signal_var=0.8, length_t=3.0, length_y=4.0, length_x=6.0, noise_var=0.02)
SIZE, N_FRAMES, LEADS = 25, 24, 3


def make_video(land: bool = False, gap: bool = False, seed: int = 0) -> Video:
    """Moving waves plus noise on a SIZE x SIZE grid; optional land strip and a data gap."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE]
    t = np.arange(N_FRAMES)[:, None, None]
    frames = 15 + np.sin(0.3 * yy + 0.2 * t) + np.cos(0.25 * xx - 0.1 * t)
    frames = frames + 0.05 * rng.standard_normal(frames.shape)
    mask = np.ones((SIZE, SIZE), bool)
    if land:
        mask[:, :8] = False  # covers sample columns 2 and 7
    frames[:, ~mask] = np.nan
    if gap:
        frames[8, 12, 12] = np.nan  # a water sample cell missing in one frame only
    times = np.datetime64("2015-01-01T03") + np.arange(N_FRAMES) * np.timedelta64(6, "h")
    return Video(frames.astype(np.float32), times, mask, 32 + 0.03 * yy, 240 + 0.03 * xx)


def history_points(video: Video, init: int):
    """(t, y, x) points and values of the GP's training set, built naively."""
    points, values = [], []
    for dt in range(-9, 1):
        for r in sample_index(SIZE):
            for c in sample_index(SIZE):
                value = video.frames[init + dt, r, c]
                if np.isfinite(value):
                    points.append([dt, r, c])
                    values.append(value)
    return np.array(points, float), np.array(values, float)


def water_queries(video: Video) -> np.ndarray:
    """(lead, y, x) of every water cell for leads 1..LEADS, lead-major."""
    yy, xx = np.nonzero(video.mask)
    return np.array([[lead, y, x] for lead in range(1, LEADS + 1)
                     for y, x in zip(yy, xx, strict=True)], float)


def sklearn_reference(video: Video, init: int):
    """scikit-learn's GP under the same kernel: mean and std (incl. noise), (lead, water),
    and its log marginal likelihood."""
    points, values = history_points(video, init)
    offset = values.mean()
    kernel = (ConstantKernel(PARAMS.signal_var, "fixed")
              * RBF([PARAMS.length_t, PARAMS.length_y, PARAMS.length_x], "fixed")
              + WhiteKernel(PARAMS.noise_var, "fixed"))
    model = GaussianProcessRegressor(kernel, alpha=1e-12, optimizer=None)
    model.fit(points, values - offset)
    queries = water_queries(video)
    mean, std = model.predict(queries, return_std=True)
    return ((mean + offset).reshape(LEADS, -1), std.reshape(LEADS, -1),
            model.log_marginal_likelihood_value_)


def eq18_reference(video: Video, init: int):
    """Interpolation variance by a direct dense computation of eq. 18: (lead, water)."""
    points, values = history_points(video, init)
    z = values - values.mean()

    def kern(a, b):
        d = (a[:, None, :] - b[None, :, :]) / [PARAMS.length_t, PARAMS.length_y, PARAMS.length_x]
        return PARAMS.signal_var * np.exp(-0.5 * (d ** 2).sum(-1))

    queries = water_queries(video)
    weights = np.linalg.solve(kern(points, points) + PARAMS.noise_var * np.eye(len(points)),
                              kern(points, queries)).T  # (query, point)
    mu = weights @ z
    var = np.sum(weights * (z[None, :] - mu[:, None]) ** 2, axis=1)
    return np.clip(var, 0, None).reshape(LEADS, -1)


def _forbid(name):
    def fail(*args, **kwargs):
        raise AssertionError(f"{name} must not be used on this path")
    return fail


@pytest.mark.parametrize("case", ["full", "land", "gap"])
def test_agrees_with_sklearn_and_eq18(case, monkeypatch):
    video = make_video(land=case == "land", gap=case == "gap")
    # full grid and a static land mask take the Kronecker path; a one-frame gap the dense one
    monkeypatch.setattr(gp_solver, "_kron_predict" if case == "gap" else "_dense_predict",
                        _forbid(case))
    init = 12
    mean, std_gp, std_iv = gp.predict_both(PARAMS, video, np.array([init]), LEADS)
    water = video.mask
    ref_mean, ref_std, ref_log_lik = sklearn_reference(video, init)
    np.testing.assert_allclose(mean[0][:, water], ref_mean, atol=1e-6)
    np.testing.assert_allclose(std_gp[0][:, water], ref_std, atol=1e-6)
    np.testing.assert_allclose(std_iv[0][:, water] ** 2, eq18_reference(video, init), atol=1e-6)
    log_lik = gp_solver.log_marginal_likelihood(PARAMS, video, np.array([init]))
    assert log_lik == pytest.approx(ref_log_lik, abs=1e-6)


def test_batched_inits_match_single_inits():
    video = make_video(land=True, gap=True)  # the gap puts inits into two groups
    inits = np.arange(9, N_FRAMES)
    batched = gp.predict_both(PARAMS, video, inits, LEADS)
    for pos in (0, 3, len(inits) - 1):
        single = gp.predict_both(PARAMS, video, inits[pos:pos + 1], LEADS)
        for b, s in zip(batched, single, strict=True):
            np.testing.assert_allclose(b[pos], s[0], atol=1e-10, equal_nan=True)


def test_forecasts_nan_exactly_on_land_and_follow_protocol():
    video = make_video(land=True)
    forecaster = gp.GPForecaster(PARAMS)
    assert isinstance(forecaster, Forecaster) and forecaster.name == "gp"
    f_gp, f_iv = forecaster.forecast_both(video, np.arange(9, 14), LEADS)
    assert f_gp.model == "gp" and f_iv.model == "gp-iv"
    assert f_gp.mean.shape == (5, LEADS, SIZE, SIZE)
    for f in (f_gp, f_iv):
        for array in (f.mean, f.std):
            assert np.isfinite(array[:, :, video.mask]).all()
            assert np.isnan(array[:, :, ~video.mask]).all()
    np.testing.assert_array_equal(f_gp.mean, f_iv.mean)
    assert (f_gp.std[:, :, video.mask] > 0).all()
    iv = gp.GPForecaster(PARAMS, variance="iv").forecast(video, np.arange(9, 14), LEADS)
    np.testing.assert_array_equal(iv.std, f_iv.std)


def test_uses_only_frames_up_to_init():
    video = make_video()
    init = 12
    before = gp.predict_both(PARAMS, video, np.array([init]), LEADS)
    for frame, should_change in ((init + 1, False), (N_FRAMES - 1, False), (init, True),
                                 (init - 9, True)):
        frames = video.frames.copy()
        frames[frame] += 1.0
        changed = Video(frames, video.times, video.mask, video.lat, video.lon)
        after = gp.predict_both(PARAMS, changed, np.array([init]), LEADS)
        assert (not np.array_equal(before[0], after[0])) == should_change, frame


def test_bad_inits_are_refused():
    video = make_video()
    with pytest.raises(ValueError, match="inits"):
        gp.GPForecaster(PARAMS).forecast(video, np.array([8]))
    with pytest.raises(ValueError, match="variance"):
        gp.GPForecaster(PARAMS, variance="nope")


def gp_prior_video(params: gp.GPParams, seed: int, n_frames: int = 20) -> Video:
    """A draw from the GP prior on a 25x25 grid (Kronecker Cholesky), plus noise."""
    rng = np.random.default_rng(seed)

    def chol(n, length):
        c = np.arange(n, dtype=float)
        k = np.exp(-0.5 * ((c[:, None] - c[None, :]) / length) ** 2)
        return np.linalg.cholesky(k + 1e-8 * np.eye(n))

    lt, ly, lx = chol(n_frames, params.length_t), chol(SIZE, params.length_y), \
        chol(SIZE, params.length_x)
    eps = rng.standard_normal((n_frames, SIZE, SIZE))
    field = np.sqrt(params.signal_var) * np.einsum("ta,yb,xc,abc->tyx", lt, ly, lx, eps,
                                                   optimize=True)
    field += np.sqrt(params.noise_var) * rng.standard_normal(field.shape)
    times = np.datetime64("2015-01-01") + np.arange(n_frames) * np.timedelta64(6, "h")
    grid = np.zeros((SIZE, SIZE))
    return Video((15 + field).astype(np.float32), times, np.ones((SIZE, SIZE), bool),
                 grid, grid)


def test_maximum_likelihood_recovers_length_scales():
    truth = gp.GPParams(signal_var=1.0, length_t=4.0, length_y=4.0, length_x=7.0,
                        noise_var=0.01)
    videos = [gp_prior_video(truth, seed) for seed in range(8)]
    fitted = gp.fit_hyperparameters(videos, n_inits=40, seed=1)
    for name in ("length_t", "length_y", "length_x"):
        assert getattr(fitted, name) == pytest.approx(getattr(truth, name), rel=0.3), name
    assert fitted.noise_var == pytest.approx(truth.noise_var, rel=0.5)


def test_refit_per_init_changes_parameters_and_stays_finite():
    video = make_video(land=True)
    fixed = gp.GPForecaster(gp.GPParams()).forecast(video, np.array([12, 13]), LEADS)
    refit = gp.GPForecaster(gp.GPParams(), refit=True).forecast(video, np.array([12, 13]), LEADS)
    assert np.isfinite(refit.mean[:, :, video.mask]).all()
    assert not np.allclose(fixed.std[:, :, video.mask], refit.std[:, :, video.mask])


def test_fit_component_round_trips_through_a_bundle(tmp_path):
    videos = [make_video(seed=s) for s in range(3)]
    config, arrays = gp.fit_component({"B": videos}, n_inits=20)
    json.dumps(config)
    params = gp.GPParams.from_dict(config)
    assert params.length_t > 0 and params.noise_var > 0
    save_bundle(tmp_path / "b", {"name": "test"}, {"gp": (config, arrays)})
    bundle = load_bundle(tmp_path / "b")
    loaded = {name: MODELS[name](bundle) for name in ("gp", "gp-iv")}
    assert loaded["gp"].name == "gp" and loaded["gp-iv"].name == "gp-iv"
    assert loaded["gp"].params == params
    assert config["target"] == "sst" and loaded["gp"].climatology is None  # 6-hourly frames
    assert loaded["gp"].min_samples == config["min_samples"] == gp.MIN_SAMPLES
    direct = gp.GPForecaster(params, variance="iv", min_samples=gp.MIN_SAMPLES).forecast(
        videos[0], np.array([15]), LEADS)
    via_bundle = loaded["gp-iv"].forecast(videos[0], np.array([15]), LEADS)
    np.testing.assert_array_equal(direct.std, via_bundle.std)


def test_sampling_keeps_ten_cells_an_axis_and_every_fifth_on_fifty():
    # the paper's every fifth cell: fixed (min_samples 0), and kept on a 50-cell axis
    assert gp.sample_step(50) == gp.sample_step(50, gp.MIN_SAMPLES) == 5
    np.testing.assert_array_equal(sample_index(50, gp.MIN_SAMPLES), np.arange(2, 50, 5))
    np.testing.assert_array_equal(sample_index(13), [2, 7, 12])  # 3 of HadISST's 13 rows
    np.testing.assert_array_equal(sample_index(13, gp.MIN_SAMPLES), np.arange(13))
    np.testing.assert_array_equal(sample_index(57, gp.MIN_SAMPLES), np.arange(2, 57, 5))
    assert gp.sample_step(25, gp.MIN_SAMPLES) == 2 and gp.sample_step(200, gp.MIN_SAMPLES) == 5
    for n in range(4, 120):
        assert len(sample_index(n, gp.MIN_SAMPLES)) >= min(n, gp.MIN_SAMPLES)


MONTHLY_SHAPE = (13, 20)  # a 5-degree grid from 30S to 30N, 20 cells east-west


def monthly_ocean(years: int = 16, seed: int = 0) -> dict[str, list[Video]]:
    """HadISST-like monthly SST on a 13x20 grid: a meridional gradient (28 degC at the
    equator, 20 at 30 degrees), a seasonal cycle of opposite phase in the two hemispheres
    (amplitude 0.1 degC per degree of latitude), smooth AR(1) anomalies (0.85 a month) and
    0.1 degC noise; a land corner. Videos of 30 months a year apart: A, B and test blocks."""
    rng = np.random.default_rng(seed)
    ny, nx = MONTHLY_SHAPE
    n = 12 * years
    lat = np.repeat(np.linspace(-30, 30, ny)[:, None], nx, axis=1)
    lon = np.repeat((160.0 + 5.0 * np.arange(nx))[None, :], ny, axis=0)
    month = (np.arange(n) % 12)[:, None, None]
    seasonal = 0.1 * lat[None] * np.cos(2 * np.pi * (month - 2) / 12)
    shocks = 2.0 * gaussian_filter(rng.standard_normal((n, ny, nx)), sigma=(0, 1.5, 4.0),
                                   mode="nearest")
    anomaly = np.zeros((n, ny, nx))
    for t in range(1, n):
        anomaly[t] = 0.85 * anomaly[t - 1] + shocks[t]
    frames = 28.0 - 8.0 * (lat / 30) ** 2 + seasonal + anomaly \
        + 0.1 * rng.standard_normal((n, ny, nx))
    mask = np.ones((ny, nx), bool)
    mask[:4, :3] = False
    frames[:, ~mask] = np.nan
    times = (np.datetime64("2000-01", "M") + np.arange(n)).astype("datetime64[ns]") \
        + np.timedelta64(15 * 24 + 12, "h")

    def video(start: int) -> Video:
        return Video(frames[start:start + 30].astype(np.float32), times[start:start + 30],
                     mask, lat, lon, "ocean", start)

    return {"A": [video(s) for s in range(0, 84, 12)], "B": [video(s) for s in (96, 108)],
            "test": [video(s) for s in (144, 156)]}


def rmse_per_lead(forecaster, videos: list[Video], leads: int = 6) -> np.ndarray:
    """RMSE (degC) per lead over water and the inits from 12 of ``videos``."""
    squares, counts = np.zeros(leads), np.zeros(leads)
    for video in videos:
        inits = valid_inits(video.n_frames, leads, 12)
        truth = video.frames[inits[:, None] + np.arange(1, leads + 1)[None, :]]
        error = forecaster.forecast(video, inits, leads).mean - truth
        squares += np.nansum(error ** 2, axis=(0, 2, 3))
        counts += np.isfinite(error).sum(axis=(0, 2, 3))
    return np.sqrt(squares / counts)


class _Persistence:
    def forecast(self, video, inits, leads):
        class F:
            mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
        return F


def test_monthly_gp_forecasts_anomalies_and_beats_persistence(tmp_path):
    """On monthly SST with a seasonal cycle, the fitted GP forecasts the anomaly from the
    training climatology and every row of a 13-row grid: its lead-1 RMSE is well under
    persistence's (the paper's GP on SST at every fifth cell is 2.7 times persistence's)."""
    splits = monthly_ocean()
    config, arrays = gp.fit_component(splits, n_inits=60)
    save_bundle(tmp_path / "b", {"name": "test"}, {"gp": (config, arrays)})
    forecaster = MODELS["gp"](load_bundle(tmp_path / "b"))
    persistence = rmse_per_lead(_Persistence(), splits["test"])
    rmse = rmse_per_lead(forecaster, splits["test"])
    assert rmse[0] < 0.8 * persistence[0], (rmse, persistence)
    assert (rmse < persistence).all(), (rmse, persistence)
    assert config["target"] == "anomaly" and config["climatology_kind"] == "monthly"
    assert config["sample_steps"] == [1, 2] and config["climatology_splits"] == ["A", "B"]
    # the paper's GP on the SST itself at every fifth cell (3 of the 13 rows): far worse
    paper = gp.GPForecaster.from_component(*gp.fit_component(splits, n_inits=60, target="sst",
                                                             min_samples=0))
    assert rmse_per_lead(paper, splits["test"])[0] > 2 * persistence[0]
    forecast = forecaster.forecast(splits["test"][0], np.arange(12, 24), 6)
    mask = splits["test"][0].mask
    assert forecast.attrs["target"] == "anomaly" and forecast.attrs["fallback"] == "False"
    assert np.isfinite(forecast.mean[:, :, mask]).all()
    assert np.isfinite(forecast.std[:, :, mask]).all()
    assert np.isnan(forecast.mean[:, :, ~mask]).all()


def test_anomaly_gp_round_trips_uses_only_the_past_and_falls_back_on_unknown_regions(
        tmp_path):
    splits = monthly_ocean(years=12)
    config, arrays = gp.fit_component(splits, n_inits=20)
    save_bundle(tmp_path / "b", {"name": "test"}, {"gp": (config, arrays)})
    loaded = MODELS["gp-iv"](load_bundle(tmp_path / "b"))
    direct = gp.GPForecaster.from_component(config, arrays, variance="iv")
    video, init = splits["B"][0], 15
    before = direct.forecast(video, np.array([init]), 6)
    via_bundle = loaded.forecast(video, np.array([init]), 6)
    np.testing.assert_array_equal(before.mean, via_bundle.mean)
    np.testing.assert_array_equal(before.std, via_bundle.std)
    for frame, should_change in ((init + 1, False), (video.n_frames - 1, False), (init, True)):
        frames = video.frames.copy()
        frames[frame] += 1.0
        changed = Video(frames, video.times, video.mask, video.lat, video.lon, video.region,
                        video.start)
        after = direct.forecast(changed, np.array([init]), 6)
        same = np.array_equal(before.mean, after.mean, equal_nan=True)
        assert (not same) == should_change, frame
    unknown = Video(video.frames, video.times, video.mask, video.lat, video.lon, "elsewhere")
    fallback = direct.forecast(unknown, np.array([init]), 6)
    assert fallback.attrs["fallback"] == "True" and fallback.attrs["target"] == "sst"
    paper = gp.predict_both(direct.params, unknown, np.array([init]), 6,
                            min_samples=gp.MIN_SAMPLES)
    np.testing.assert_allclose(fallback.mean, paper[0], rtol=1e-6)


def test_a_component_from_before_the_choices_is_the_papers_gp():
    config = {**PARAMS.to_dict(), "history": 10, "step": 5, "n_inits": 200, "seed": 0}
    forecaster = gp.GPForecaster.from_component(config, {})
    assert forecaster.min_samples == 0 and forecaster.climatology is None
    video = make_video(land=True)
    np.testing.assert_array_equal(
        forecaster.forecast(video, np.arange(9, 14), LEADS).mean,
        gp.GPForecaster(PARAMS).forecast(video, np.arange(9, 14), LEADS).mean)
    with pytest.raises(ValueError, match="target"):
        gp.GPForecaster.from_component({**config, "target": "nope"}, {})


def test_six_hourly_fit_on_fifty_cells_is_the_papers_gp():
    """Sub-monthly data keeps the paper's GP: SST itself, every fifth cell of 50."""
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:50, 0:50]
    t = np.arange(20)[:, None, None]
    times = np.datetime64("2015-01-01T03") + np.arange(20) * np.timedelta64(6, "h")
    videos = [Video((15 + np.sin(0.2 * yy + 0.1 * t + s) + np.cos(0.15 * xx - 0.2 * t)
                     + 0.05 * rng.standard_normal((20, 50, 50))).astype(np.float32),
                    times, np.ones((50, 50), bool), yy * 0.03, xx * 0.03) for s in range(2)]
    config, arrays = gp.fit_component({"B": videos}, n_inits=10)
    assert config["target"] == "sst" and arrays == {} and config["sample_steps"] == [5, 5]
    assert gp.GPParams.from_dict(config) == gp.fit_hyperparameters(videos, n_inits=10)
