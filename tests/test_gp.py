"""The GP baselines: exact agreement with scikit-learn, eq. 18, land, causality, bundles."""

import json

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from oceanlab.data.videos import Video
from oceanlab.forecast import Forecaster
from oceanlab.models import MODELS, gp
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
        for r in gp.sample_index(SIZE):
            for c in gp.sample_index(SIZE):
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
    monkeypatch.setattr(gp, "_kron_predict" if case == "gap" else "_dense_predict",
                        _forbid(case))
    init = 12
    mean, std_gp, std_iv = gp.predict_both(PARAMS, video, np.array([init]), LEADS)
    water = video.mask
    ref_mean, ref_std, ref_log_lik = sklearn_reference(video, init)
    np.testing.assert_allclose(mean[0][:, water], ref_mean, atol=1e-6)
    np.testing.assert_allclose(std_gp[0][:, water], ref_std, atol=1e-6)
    np.testing.assert_allclose(std_iv[0][:, water] ** 2, eq18_reference(video, init), atol=1e-6)
    log_lik = gp.log_marginal_likelihood(PARAMS, video, np.array([init]))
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
    direct = gp.GPForecaster(params, variance="iv").forecast(videos[0], np.array([15]), LEADS)
    via_bundle = loaded["gp-iv"].forecast(videos[0], np.array([15]), LEADS)
    np.testing.assert_array_equal(direct.std, via_bundle.std)
