"""Calibrated predictive distributions: the quantile map's fit, cdf, quantiles, CRPS and band,
and the Forecast methods built on them."""

import json

import numpy as np
import pytest
from scipy.special import ndtr, ndtri

from oceanlab.distribution import (
    BAND_TARGET,
    COVERAGE_68,
    KNOTS,
    NORMAL,
    QuantileMap,
    band_margin,
    conformal_quantiles,
    fit_quantile_map,
)
from oceanlab.forecast import Forecast
from oceanlab.metrics import crps_gaussian_array
from oceanlab.planning.reward import band_probability


def sample_crps(samples: np.ndarray, y: np.ndarray) -> np.ndarray:
    """E|X - y| - E|X - X'| / 2 from a sample of X (the sorted-sample identity for the second
    term)."""
    x = np.sort(samples)
    n = x.size
    spread = 2 * np.sum(x * (2 * np.arange(1, n + 1) - n - 1)) / n**2
    return np.array([np.mean(np.abs(x - v)) for v in y]) - spread / 2


@pytest.fixture(scope="module")
def skewed_map():
    """A map fitted on a skewed, heavy-tailed sample at two leads, 10 videos."""
    rng = np.random.default_rng(0)
    n = 20000
    u = np.stack([rng.standard_t(4, n), rng.gamma(2.0, 1.0, n) - 2.0])
    return fit_quantile_map(u, np.repeat(np.arange(10), n // 10))


def test_conformal_quantiles_cover_their_level_on_small_samples():
    rng = np.random.default_rng(1)
    for n in (9, 19, 50):
        u = rng.normal(size=n)
        for level in (0.5, 0.68, 0.9):
            lo, hi = conformal_quantiles(u, [(1 - level) / 2, (1 + level) / 2])
            assert np.mean((u >= lo) & (u <= hi)) >= level
    u = np.arange(10.0)
    assert conformal_quantiles(u, [0.0, 1.0]).tolist() == [0.0, 9.0]


def test_a_map_of_normal_errors_is_the_normal():
    rng = np.random.default_rng(2)
    u = rng.normal(size=(1, 400_000))
    qm = fit_quantile_map(u, np.repeat(np.arange(40), 10_000))
    grid = np.linspace(-2.5, 2.5, 11)
    np.testing.assert_allclose(qm.cdf(grid, 0), ndtr(grid), atol=3e-3)
    q = np.array([0.05, 0.16, 0.5, 0.84, 0.95])
    np.testing.assert_allclose(qm.quantile(q, 0), ndtri(q), atol=0.02)
    np.testing.assert_allclose(qm.crps(grid, 0), NORMAL.crps(grid, 0), atol=3e-3)
    assert qm.second_moment(0) == pytest.approx(1.0, abs=0.01)
    assert qm.band_level == pytest.approx(BAND_TARGET + qm.band_margin)
    assert 0 < qm.band_margin < 0.02 and qm.samples == 400_000 and qm.clusters == 40


def test_quantiles_and_cdf_invert_each_other(skewed_map):
    q = np.linspace(0.01, 0.99, 25)
    for lead in (0, 1, 5):  # leads past the fitted ones reuse the last
        x = skewed_map.quantile(q, lead)
        np.testing.assert_allclose(skewed_map.cdf(x, lead), q, atol=1e-9)
    assert skewed_map.cdf(np.array([-1e9, 1e9]), 0).tolist() == [0.0, 1.0]
    with pytest.raises(ValueError, match="lie in"):
        skewed_map.quantile(1.5, 0)


def test_crps_by_quadrature_matches_a_sample_estimate(skewed_map):
    rng = np.random.default_rng(3)
    y = np.array([-6.0, -1.3, 0.0, 0.4, 2.2, 9.0])
    for lead in (0, 1):
        draws = skewed_map.quantile(rng.uniform(size=400_000), lead)
        np.testing.assert_allclose(skewed_map.crps(y, lead), sample_crps(draws, y), rtol=0.01,
                                   atol=2e-3)


def test_crps_beyond_the_support_grows_like_the_absolute_error(skewed_map):
    lo, hi = skewed_map.row(0)[[0, -1]]
    below = skewed_map.crps(np.array([lo - 1, lo - 3]), 0)
    above = skewed_map.crps(np.array([hi + 1, hi + 3]), 0)
    np.testing.assert_allclose(np.diff(below), [2.0])
    np.testing.assert_allclose(np.diff(above), [2.0])


def test_band_margin_from_the_spread_of_videos():
    inside = np.array([1, 1, 0, 1, 0, 0, 1, 1], dtype=bool)
    videos = np.array([0, 0, 1, 1, 2, 2, 3, 3])
    per_video = np.array([1.0, 0.5, 0.0, 1.0])
    sd = per_video.std(ddof=1)
    assert band_margin(inside, videos) == pytest.approx(1.6448536 * sd / 2, rel=1e-6)
    assert band_margin(inside, videos, unseen=4) == pytest.approx(
        1.6448536 * sd * np.sqrt(0.5), rel=1e-6)
    assert band_margin(inside, np.zeros(8)) == 0.0  # one video: no spread to size it


def test_a_map_checks_its_arrays():
    with pytest.raises(ValueError, match="increase from 0 to 1"):
        QuantileMap(np.array([0.1, 1.0]), np.array([[0.0, 1.0]]), 0.7)
    with pytest.raises(ValueError, match="increasing"):
        QuantileMap(np.array([0.0, 1.0]), np.array([[1.0, 1.0]]), 0.7)
    qm = QuantileMap(KNOTS, np.tile(ndtri(np.clip(KNOTS, 1e-4, 1 - 1e-4)), (2, 1)), 0.7)
    back = QuantileMap.from_config(json.loads(json.dumps(qm.to_config())))
    np.testing.assert_array_equal(back.values, qm.values)
    assert back.band_level == 0.7


def gaussian_forecast(errors=None) -> Forecast:
    rng = np.random.default_rng(4)
    mean = rng.normal(17.0, 1.0, (3, 2, 4, 5)).astype(np.float32)
    std = rng.uniform(0.1, 0.8, mean.shape).astype(np.float32)
    std[0, 0, 0, 0] = 0.0  # a point mass
    mean[:, :, 3, 4] = np.nan  # land
    std[:, :, 3, 4] = np.nan
    return Forecast(mean, std, np.arange(3), "test", errors=errors)


def test_a_gaussian_forecast_answers_from_the_normal():
    fc = gaussian_forecast()
    assert fc.distribution is NORMAL and fc.distribution.band_level == COVERAGE_68
    lo, hi = fc.band()
    np.testing.assert_allclose(lo, fc.mean - fc.std)
    np.testing.assert_allclose(hi, fc.mean + fc.std)
    ilo, ihi = fc.interval(0.9)
    np.testing.assert_allclose(ihi - fc.mean, 1.6448536 * fc.std, rtol=1e-6)
    np.testing.assert_allclose(ilo - fc.mean, -1.6448536 * fc.std, rtol=1e-6)
    x = 17.2
    cdf = fc.cdf(x)
    ok = fc.std > 0
    np.testing.assert_allclose(cdf[ok], ndtr((x - fc.mean[ok].astype(float)) / fc.std[ok]),
                               rtol=1e-9)
    assert cdf[0, 0, 0, 0] == float(x >= fc.mean[0, 0, 0, 0])
    assert np.isnan(cdf[:, :, 3, 4]).all()
    np.testing.assert_array_equal(fc.band_probability(17.0, 17.5),
                                  band_probability(fc.mean, fc.std, 17.0, 17.5))


def test_a_calibrated_forecast_answers_from_its_map(skewed_map):
    fc = gaussian_forecast(skewed_map)
    q = fc.quantile(0.3)
    ok = (fc.std > 0) & np.isfinite(fc.std)
    np.testing.assert_allclose(fc.cdf(q)[ok], 0.3, atol=1e-6)
    lo, hi = fc.band()
    for k in range(fc.leads):
        edges = skewed_map.quantile([(1 - skewed_map.band_level) / 2,
                                     (1 + skewed_map.band_level) / 2], k)
        np.testing.assert_allclose(lo[:, k], fc.mean[:, k] + edges[0] * fc.std[:, k], rtol=1e-6)
        np.testing.assert_allclose(hi[:, k], fc.mean[:, k] + edges[1] * fc.std[:, k], rtol=1e-6)
    prob = fc.band_probability(16.8, 17.4)
    expected = fc.cdf(17.4) - fc.cdf(16.8)
    np.testing.assert_allclose(prob[ok], expected[ok], atol=1e-6)
    assert prob[0, 0, 0, 0] == float(16.8 <= fc.mean[0, 0, 0, 0] <= 17.4)
    assert (prob[:, :, 3, 4] == 0).all()
    one = fc.at(2)
    assert one.errors is skewed_map and one.mean.shape == (1, 2, 4, 5)
    ds = fc.to_xarray()
    assert ds.attrs["distribution"] == "empirical"
    assert ds["error_quantile"].shape == (2, KNOTS.size)


def test_gaussian_crps_of_the_normal_matches_the_closed_form():
    u = np.linspace(-3, 3, 7)
    np.testing.assert_allclose(NORMAL.crps(u, 0), crps_gaussian_array(u, 0.0, 1.0))
