"""Baselines for monthly SST: the calendar-month climatology, damped anomaly persistence (against
a hand-computed AR(1)), their bundle component and their calibrated selves."""

import numpy as np
import pytest

from oceanlab.data.videos import Video
from oceanlab.forecast import valid_inits
from oceanlab.models import MODELS, baselines, load_forecasters
from oceanlab.registry import BundleError, load_bundle, save_bundle

NY, NX = 2, 3


def month_times(n: int, start: str = "2010-01", day: int = 15) -> np.ndarray:
    """``n`` monthly times on ``day`` of each month (the last day where a month is shorter)
    from ``start``, datetime64[ns]."""
    months = np.datetime64(start, "M") + np.arange(n)
    last = (months + 1).astype("datetime64[D]") - np.timedelta64(1, "D")
    days = np.minimum(months.astype("datetime64[D]") + (day - 1), last)
    return days.astype("datetime64[ns]") + np.timedelta64(12, "h")


def monthly_video(frames: np.ndarray, times: np.ndarray, start: int = 0,
                  region: str = "R") -> Video:
    mask = np.ones(frames.shape[1:], bool)
    mask[0, 0] = False
    frames = np.where(mask, frames, np.nan).astype(np.float32)
    grid = np.zeros(mask.shape)
    return Video(frames, times, mask, grid, grid, region, start)


def monthly_climatology(values: np.ndarray) -> baselines.ClimatologyForecaster:
    """A monthly climatology of region "R" with ``values`` (12,) degC in every cell."""
    coef = np.broadcast_to(np.asarray(values, float)[None, :, None, None], (1, 12, NY, NX))
    return baselines.ClimatologyForecaster(["R"], coef, np.zeros((1, 0, NY, NX)), [],
                                           kind="monthly")


SEASON = 20 + 2 * np.cos(2 * np.pi * (np.arange(12) - 7) / 12)  # degC per calendar month


def test_monthly_climatology_is_each_calendar_months_mean_and_leads_step_by_months():
    rng = np.random.default_rng(0)
    times = month_times(36)
    frames = SEASON[np.arange(36) % 12][:, None, None] + rng.normal(size=(36, NY, NX))
    clim = baselines.fit_climatology([monthly_video(frames, times)])
    assert clim.kind == "monthly" and clim.hours == []  # mid-month hours 0/12 are no cycle
    by_month = frames.reshape(3, 12, NY, NX).mean(axis=0)  # hand average of each month
    # a later video stamped on the last day of each month: one lead is one calendar month
    later = monthly_video(frames[:14], month_times(14, "2014-05", day=31))
    forecast = clim.forecast(later, np.array([0, 3]), 12)
    for i, init in enumerate((0, 3)):
        months = (4 + init + np.arange(1, 13)) % 12  # May is month 4
        np.testing.assert_allclose(forecast.mean[i][:, later.mask], by_month[months][:, later.mask],
                                   rtol=1e-6)
    assert np.isnan(forecast.mean[:, :, ~later.mask]).all()


def test_six_hourly_data_keeps_the_harmonic_climatology():
    times = np.datetime64("2014-03-01T03", "ns") + np.arange(400) * np.timedelta64(6, "h")
    frames = np.full((400, NY, NX), 15.0) + np.sin(np.arange(400))[:, None, None]
    clim = baselines.fit_climatology([monthly_video(frames, times)])
    assert clim.kind == "harmonic" and clim.coef.shape[1] == 5 and clim.hours == [3, 9, 15, 21]


def test_damped_persistence_matches_a_hand_computed_ar1():
    clim = monthly_climatology(SEASON)
    times = month_times(14)
    anomalies = np.array([2.0, 1.0, 1.0, -1.0])  # frames 0..3
    first = monthly_video(SEASON[:4, None, None] + anomalies[:, None, None]
                          * np.ones((4, NY, NX)), times[:4])
    again = monthly_video(first.frames[1:], times[1:4], start=1)  # overlaps: pairs count once
    second = monthly_video(SEASON[10:12, None, None] + np.full((2, NY, NX), 3.0), times[10:12],
                           start=10)  # not adjacent to the first: no pair across them
    rho = baselines.fit_rho(clim, [first, again, second])
    # pairs (2, 1), (1, 1), (1, -1) and (3, 3): (2 + 1 - 1 + 9) / (4 + 1 + 1 + 9)
    np.testing.assert_allclose(rho[0][first.mask], 11 / 15, rtol=1e-6)
    damped = baselines.DampedPersistenceForecaster(clim, rho)
    forecast = damped.forecast(first, np.array([3]), 5)  # anomaly -1 in April
    for k in range(1, 6):
        expected = SEASON[(3 + k) % 12] - (11 / 15) ** k
        np.testing.assert_allclose(forecast.mean[0, k - 1][first.mask], expected, rtol=1e-6)
    assert forecast.model == "damped-persistence"
    assert np.isnan(forecast.mean[0][:, ~first.mask]).all()


def test_damped_persistence_clips_an_anticorrelated_series_to_climatology():
    clim = monthly_climatology(SEASON)
    flip = SEASON[:6, None, None] + np.array([1.0, -1, 1, -1, 1, -1])[:, None, None] \
        * np.ones((6, NY, NX))
    video = monthly_video(flip, month_times(6))
    rho = baselines.fit_rho(clim, [video])
    assert (rho[0][video.mask] == 0).all()
    forecast = baselines.DampedPersistenceForecaster(clim, rho).forecast(video, np.array([4]), 2)
    np.testing.assert_allclose(forecast.mean[0][:, video.mask],
                               SEASON[[5, 6]][:, None] * np.ones((2, video.mask.sum())), rtol=1e-6)


def test_damped_persistence_on_an_unseen_region_uses_its_own_ar1():
    rng = np.random.default_rng(1)
    frames = 15 + np.cumsum(rng.normal(size=(30, NY, NX)), axis=0) * 0.3
    video = monthly_video(frames, month_times(30), region="elsewhere")
    damped = baselines.DampedPersistenceForecaster(monthly_climatology(SEASON),
                                                   np.zeros((1, NY, NX)))
    inits = np.array([3, 17, 25])
    forecast = damped.forecast(video, inits, 3)
    assert forecast.attrs["fallback"] == "True"
    for i, t in enumerate(inits):
        past = video.frames[:t + 1].astype(np.float64)
        anomaly = past - past.mean(axis=0)
        rho = np.clip((anomaly[:-1] * anomaly[1:]).sum(0) / (anomaly[:-1] ** 2).sum(0), 0,
                      baselines.RHO_MAX)
        for k in range(1, 4):
            expected = past.mean(0) + rho ** k * anomaly[-1]
            np.testing.assert_allclose(forecast.mean[i, k - 1][video.mask],
                                       expected[video.mask], rtol=1e-5)


def ar1_videos(rho: float, n_videos: int, length: int, seed: int) -> list[Video]:
    """Monthly videos of a seasonal cycle plus AR(1) anomalies (coefficient ``rho``, 0.5 degC
    innovations), cut from one series at starts ``length`` apart."""
    rng = np.random.default_rng(seed)
    n = n_videos * length
    anomaly = np.zeros((n, NY, NX))
    for t in range(1, n):
        anomaly[t] = rho * anomaly[t - 1] + 0.5 * rng.normal(size=(NY, NX))
    frames = SEASON[np.arange(n) % 12][:, None, None] + anomaly
    times = month_times(n)
    return [monthly_video(frames[s:s + length], times[s:s + length], start=s)
            for s in range(0, n, length)]


def test_damped_persistence_recovers_rho_and_beats_persistence_and_climatology():
    leads = 4
    train, val = ar1_videos(0.7, 20, 30, seed=2), ar1_videos(0.7, 6, 30, seed=3)
    clim = baselines.fit_climatology(train, leads, validation=val, first=2)
    damped = baselines.fit_damped_persistence(clim, train, leads, validation=val, first=2)
    persistence = baselines.fit_persistence(val, leads, first=2)
    assert damped.rho[0][val[0].mask] == pytest.approx(0.7, abs=0.06)
    assert (damped.rms_per_lead < persistence.rms_per_lead).all()
    assert (damped.rms_per_lead < clim.rms_per_lead).all()
    forecast = damped.forecast(val[0], valid_inits(30, leads, 2), leads)
    np.testing.assert_allclose(forecast.std[:, :, val[0].mask],
                               np.broadcast_to(damped.rms_per_lead[None, :, None],
                                               forecast.std[:, :, val[0].mask].shape), rtol=1e-6)


def test_the_baselines_component_stores_damped_persistence_and_old_bundles_still_load(tmp_path):
    videos = ar1_videos(0.6, 12, 24, seed=4)
    splits = {"A": videos[:5], "B": videos[5:8], "val": videos[8:]}
    config, arrays = baselines.fit_component(splits, leads=3, first=2)
    assert config["climatology_kind"] == "monthly"
    save_bundle(tmp_path / "new", {"name": "test"}, {"baselines": (config, arrays)})
    bundle = load_bundle(tmp_path / "new")
    models = load_forecasters(bundle)
    assert {"persistence", "climatology", "damped-persistence"} <= set(models)
    video = videos[-1]
    fitted = baselines.fit_damped_persistence(
        baselines.fit_climatology(videos[:8], 3, kind="monthly"), videos[:8])
    inits = valid_inits(video.n_frames, 3, 2)
    np.testing.assert_allclose(models["damped-persistence"].forecast(video, inits, 3).mean,
                               fitted.forecast(video, inits, 3).mean, rtol=1e-5)
    old = {k: v for k, v in config.items() if k not in ("climatology_kind",
                                                          "damped_persistence_rms")}
    harmonic = baselines.fit_climatology(videos[:8], kind="harmonic")  # as bundles held
    old_arrays = {"climatology_coef": harmonic.coef, "climatology_diurnal": harmonic.diurnal}
    save_bundle(tmp_path / "old", {"name": "test"}, {"baselines": (old, old_arrays)})
    old_bundle = load_bundle(tmp_path / "old")
    offered = load_forecasters(old_bundle)
    assert "damped-persistence" not in offered and "persistence" in offered
    assert offered["climatology"].kind == "harmonic"
    np.testing.assert_allclose(offered["climatology"].forecast(video, inits, 3).mean,
                               harmonic.forecast(video, inits, 3).mean, rtol=1e-5)
    with pytest.raises(BundleError, match="no damped persistence"):
        MODELS["damped-persistence"](old_bundle)
