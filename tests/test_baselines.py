"""Persistence and climatology baselines: means, validation spreads, protocol, bundles."""

import json

import numpy as np
import pytest

from oceanlab.data.videos import Video
from oceanlab.forecast import Forecaster, valid_inits
from oceanlab.models import MODELS, baselines
from oceanlab.registry import load_bundle, save_bundle

SIZE, LEADS = 6, 4
STEP = np.timedelta64(6, "h")
START = np.datetime64("2014-03-01T03")


def land_mask() -> np.ndarray:
    mask = np.ones((SIZE, SIZE), bool)
    mask[0, :3] = False
    return mask


def harmonic_field(times: np.ndarray) -> np.ndarray:
    """A pure seasonal + diurnal signal, different in every cell: (time, y, x) degC."""
    yy, xx = np.mgrid[0:SIZE, 0:SIZE]
    phase = 2 * np.pi * ((times - np.datetime64("2000-01-01")) / np.timedelta64(1, "D")) \
        / baselines.YEAR_DAYS
    hour = (times - times.astype("datetime64[D]")) // np.timedelta64(1, "h")
    diurnal = np.select([hour == 3, hour == 9, hour == 15, hour == 21], [0.0, -0.1, -0.2, 0.3])
    p, d = phase[:, None, None], diurnal[:, None, None]
    return (15 + 0.1 * yy + (2 + 0.05 * xx) * np.cos(p - 0.3) + 0.5 * np.sin(2 * p)
            + (1 + 0.1 * yy) * d)


def make_video(start: int, n_frames: int = 40, region: str = "R", noise: float = 0.0,
               seed: int = 0) -> Video:
    """Frames start..start+n_frames of the harmonic ocean (6-hourly), land NaN."""
    times = START + (start + np.arange(n_frames)) * STEP
    frames = harmonic_field(times)
    frames = frames + noise * np.random.default_rng(seed).standard_normal(frames.shape)
    mask = land_mask()
    frames[:, ~mask] = np.nan
    grid = np.zeros((SIZE, SIZE))
    return Video(frames.astype(np.float32), times, mask, grid, grid, region, start)


def training_videos(region: str = "R", noise: float = 0.0) -> list[Video]:
    """Overlapping videos spread over a year (frames shared by two videos count once)."""
    return [make_video(s, 60, region, noise, seed=s) for s in range(0, 1460, 100)] + \
        [make_video(30, 60, region, noise)]


def test_persistence_repeats_the_last_observed_frame():
    video = make_video(0, noise=0.1)
    forecaster = baselines.PersistenceForecaster(np.arange(1, LEADS + 1) * 0.1)
    assert isinstance(forecaster, Forecaster)
    inits = np.array([3, 10, 20])
    forecast = forecaster.forecast(video, inits, LEADS)
    assert forecast.mean.shape == (3, LEADS, SIZE, SIZE) and forecast.model == "persistence"
    for k in range(LEADS):
        np.testing.assert_array_equal(forecast.mean[:, k], video.frames[inits])
        np.testing.assert_allclose(forecast.std[:, k][:, video.mask], 0.1 * (k + 1), rtol=1e-6)
    assert np.isnan(forecast.std[:, :, ~video.mask]).all()


def test_persistence_spread_is_the_validation_rms():
    videos = [make_video(s, noise=0.2, seed=s) for s in (0, 500, 900)]
    fitted = baselines.fit_persistence(videos, LEADS)
    for k in range(1, LEADS + 1):
        errors = [video.frames[t + k] - video.frames[t] for video in videos
                  for t in valid_inits(video.n_frames, LEADS)]
        errors = np.stack(errors)
        expected = np.sqrt(np.mean(errors[np.isfinite(errors)].astype(np.float64) ** 2))
        assert fitted.rms_per_lead[k - 1] == pytest.approx(expected, rel=1e-6)
    assert (np.diff(fitted.rms_per_lead) != 0).any()


def test_climatology_reproduces_a_pure_harmonic_signal():
    clim = baselines.fit_climatology(training_videos())
    assert clim.hours == [3, 9, 15, 21]
    future = make_video(3000, 30)  # two years later, never seen
    inits = np.array([5, 12])
    forecast = clim.forecast(future, inits, LEADS)
    for i, init in enumerate(inits):
        expected = future.frames[init + 1:init + 1 + LEADS]
        np.testing.assert_allclose(forecast.mean[i][:, future.mask], expected[:, future.mask],
                                   atol=1e-4)
    assert np.isnan(forecast.mean[:, :, ~future.mask]).all()


def test_climatology_spread_is_the_validation_rms_and_forecasts_past_the_video_end():
    validation = [make_video(s, noise=0.3, seed=s + 1) for s in (200, 700)]
    clim = baselines.fit_climatology(training_videos(), LEADS, validation=validation)
    errors = np.concatenate([(v.frames - harmonic_field(v.times))[:, v.mask].ravel()
                             for v in validation])
    # the climatology is exact, so its errors are the noise (lead by lead, over valid inits)
    assert clim.rms_per_lead == pytest.approx(np.full(LEADS, np.sqrt(np.mean(errors ** 2))),
                                              rel=0.05)
    video = validation[0]
    forecast = clim.forecast(video, np.array([video.n_frames - 1]), LEADS)  # beyond its frames
    beyond = harmonic_field(video.times[-1] + STEP * np.arange(1, LEADS + 1))
    np.testing.assert_allclose(forecast.mean[0][:, video.mask], beyond[:, video.mask],
                               atol=1e-4)


def test_climatology_falls_back_to_the_videos_own_mean_for_an_unseen_region():
    clim = baselines.fit_climatology(training_videos("R"))
    video = make_video(100, region="elsewhere", noise=0.1)
    forecast = clim.forecast(video, np.array([9, 20]), LEADS)
    assert forecast.attrs["fallback"] == "True"
    for i, init in enumerate((9, 20)):
        own_mean = video.frames[:init + 1].astype(np.float64).mean(axis=0)
        for k in range(LEADS):
            np.testing.assert_allclose(forecast.mean[i, k][video.mask], own_mean[video.mask],
                                       rtol=1e-6)
    assert np.isnan(forecast.mean[:, :, ~video.mask]).all()


def test_fit_component_round_trips_through_a_bundle(tmp_path):
    training = training_videos(noise=0.05)
    splits = {"A": training[::2], "B": training[1::2],
              "val": [make_video(s, noise=0.05, seed=s) for s in (300, 800)]}
    config, arrays = baselines.fit_component(splits, LEADS)
    json.dumps(config)
    save_bundle(tmp_path / "b", {"name": "test"}, {"baselines": (config, arrays)})
    bundle = load_bundle(tmp_path / "b")
    video = make_video(1200, noise=0.05)
    inits = valid_inits(video.n_frames, LEADS)
    for name in ("persistence", "climatology"):
        forecaster = MODELS[name](bundle)
        assert forecaster.name == name and isinstance(forecaster, Forecaster)
        forecast = forecaster.forecast(video, inits, LEADS)
        assert forecast.mean.shape == (len(inits), LEADS, SIZE, SIZE)
        assert np.isfinite(forecast.std[:, :, video.mask]).all()
        assert np.isnan(forecast.mean[:, :, ~video.mask]).all()
    np.testing.assert_allclose(config["persistence_rms"],
                               baselines.fit_persistence(splits["val"], LEADS).rms_per_lead)


def test_asking_for_more_leads_than_fitted_is_refused():
    forecaster = baselines.PersistenceForecaster(np.ones(2))
    with pytest.raises(ValueError, match="leads"):
        forecaster.forecast(make_video(0), np.array([5]), 3)
