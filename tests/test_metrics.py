"""Metrics against hand-computed values on tiny arrays, and property tests."""

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.stats import norm

from oceanlab import metrics

NAN = np.nan


def da(values, dims=("lead", "x")):
    return xr.DataArray(np.asarray(values, dtype=float), dims=dims)


@pytest.fixture
def tiny():
    """Two leads of four cells; the last cell of lead 1 is land."""
    truth = da([[0.0, 1.0, 2.0, NAN], [1.0, 1.0, 1.0, 1.0]])
    mean = da([[1.0, 1.0, 0.0, 5.0], [1.0, 2.0, 4.0, 0.0]])
    std = da([[1.0, 0.5, 1.0, 1.0], [0.5, 2.0, 1.0, 0.5]])
    return truth, mean, std


def test_rmse_and_mae_by_hand(tiny):
    truth, mean, _ = tiny
    # lead 1 errors (land left out): 1, 0, -2; lead 2: 0, 1, 3, -1
    np.testing.assert_allclose(metrics.rmse(truth, mean), [np.sqrt(5 / 3), np.sqrt(11 / 4)])
    np.testing.assert_allclose(metrics.mae(truth, mean), [1.0, 5 / 4])


def test_picp_mpiw_nmpiw_by_hand(tiny):
    truth, mean, std = tiny
    # |err| <= std: lead 1 -> 1<=1 yes, 0<=.5 yes, 2<=1 no; lead 2 -> yes, yes, no, no
    np.testing.assert_allclose(metrics.picp(truth, mean, std), [2 / 3, 2 / 4])
    np.testing.assert_allclose(metrics.picp(truth, mean, std, z=2.0), [1.0, 3 / 4])
    # MPIW uses every finite std (it needs no truth): lead 1 mean std 0.875, lead 2 1.0
    np.testing.assert_allclose(metrics.mpiw(std), [1.75, 2.0])
    np.testing.assert_allclose(metrics.mpiw(std, z=2.0), [3.5, 4.0])
    np.testing.assert_allclose(metrics.nmpiw(std, scale=10.0), [0.175, 0.2])
    with pytest.raises(ValueError, match="scale"):
        metrics.nmpiw(std, scale=0.0)


def test_cwc_by_hand():
    picp = da([0.9, 0.68, 0.6, 0.0], dims="lead")
    nmpiw = da([0.2, 0.1, 0.1, 0.05], dims="lead")
    expected = [0.2, 0.1, 0.1 * (1 + np.exp(50 * 0.08)), 0.05 * (1 + np.exp(50 * 0.68))]
    np.testing.assert_allclose(metrics.cwc(picp, nmpiw), expected)


def test_crps_by_hand():
    truth = da([[0.0, 1.0, 3.0]])
    mean = da([[0.0, 0.0, 1.0]])
    std = da([[1.0, 0.0, 2.0]])
    # closed form at u = 0 for std 1: 2 phi(0) - 1/sqrt(pi); std 0: |err| = 1;
    # u = 1, std 2: 2 * (1 (2 Phi(1) - 1) + 2 phi(1) - 1/sqrt(pi))
    cells = [2 * norm.pdf(0) - 1 / np.sqrt(np.pi), 1.0,
             2 * ((2 * norm.cdf(1) - 1) + 2 * norm.pdf(1) - 1 / np.sqrt(np.pi))]
    np.testing.assert_allclose(metrics.crps_gaussian_pointwise(truth, mean, std), [cells])
    np.testing.assert_allclose(metrics.crps_gaussian(truth, mean, std), [np.mean(cells)])


def test_crps_matches_numerical_integral():
    """CRPS = integral of (F(x) - 1{x >= y})^2 dx, checked by quadrature."""
    y, m, s = 0.7, 0.2, 0.8
    x = np.linspace(m - 12 * s, m + 12 * s, 200_001)
    integrand = (norm.cdf(x, m, s) - (x >= y)) ** 2
    numeric = np.sum(integrand) * (x[1] - x[0])
    closed = metrics.crps_gaussian(da([y], "lead"), da([m], "lead"), da([s], "lead"), dim=[])
    np.testing.assert_allclose(closed, [numeric], rtol=1e-4)


def test_dims_reduce_and_keep():
    rng = np.random.default_rng(0)
    dims = ("model", "init", "lead", "y", "x")
    truth = xr.DataArray(rng.normal(size=(2, 3, 4, 5, 5)), dims=dims)
    mean, std = truth + 0.1, xr.ones_like(truth)
    assert metrics.rmse(truth, mean).dims == ("model", "lead")
    assert metrics.rmse(truth, mean, dim=("y", "x")).dims == ("model", "init", "lead")
    assert metrics.picp(truth, mean, std, dim="init").dims == ("model", "lead", "y", "x")
    cov = metrics.coverage(truth, mean, std)
    assert set(cov.dims) == {"model", "lead", "level"}
    assert list(cov["level"].values) == list(metrics.COVERAGE_LEVELS)


def test_coverage_uses_exact_quantiles():
    # one error of 0.995 std: inside z = 1 (PICP) but outside the 68% level's z = 0.9945
    truth, mean, std = da([[0.995]]), da([[0.0]]), da([[1.0]])
    assert metrics.picp(truth, mean, std).item() == 1.0
    assert metrics.coverage(truth, mean, std, levels=[0.68]).item() == 0.0
    np.testing.assert_allclose(metrics.normal_quantile([0.68]), [0.99446], atol=1e-5)
    with pytest.raises(ValueError, match="between 0 and 1"):
        metrics.coverage(truth, mean, std, levels=[1.0])


def test_calibrated_gaussian_is_reliable():
    rng = np.random.default_rng(1)
    std = xr.DataArray(rng.uniform(0.2, 2.0, size=(2, 200_000)), dims=("lead", "x"))
    truth = xr.DataArray(rng.normal(size=std.shape), dims=std.dims) * std
    observed = metrics.reliability(truth, xr.zeros_like(truth), std)
    assert len(observed["level"]) == 19
    np.testing.assert_allclose(observed, np.broadcast_to(observed["level"], observed.shape),
                               atol=0.01)
    np.testing.assert_allclose(metrics.picp(truth, xr.zeros_like(truth), std), 0.6827,
                               atol=0.01)


def test_all_land_gives_nan():
    truth = da([[NAN, NAN]])
    assert np.isnan(metrics.rmse(truth, truth + 1)).all()
    assert np.isnan(metrics.picp(truth, truth, xr.ones_like(truth))).all()


# Property tests.

finite = st.floats(-30, 30, allow_nan=False, width=32)
positive = st.floats(0, 10, allow_nan=False, width=32)
SHAPE = (2, 6)


def fields(elements):
    return arrays(np.float64, SHAPE, elements=elements).map(lambda a: da(a))


@settings(max_examples=60, deadline=None)
@given(fields(finite), fields(finite), fields(positive), st.floats(0.1, 3))
def test_picp_is_a_fraction(truth, mean, std, z):
    p = metrics.picp(truth, mean, std, z)
    assert ((p >= 0) & (p <= 1)).all()


@settings(max_examples=60, deadline=None)
@given(fields(finite), fields(finite), fields(positive), st.floats(1.0, 4.0))
def test_wider_bands_never_lower_picp(truth, mean, std, factor):
    narrow = metrics.picp(truth, mean, std)
    assert (metrics.picp(truth, mean, std * factor) >= narrow).all()
    assert (metrics.picp(truth, mean, std, z=factor) >= narrow).all()


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, 5, elements=st.floats(0, 1)),
       arrays(np.float64, 5, elements=st.floats(0, 2)))
def test_cwc_equals_nmpiw_when_covered(picp, nmpiw):
    picp, nmpiw = da(picp, "lead"), da(nmpiw, "lead")
    result = metrics.cwc(picp, nmpiw)
    covered = picp >= metrics.CWC_MU
    np.testing.assert_array_equal(result.where(covered), nmpiw.where(covered))
    assert np.all(result.values[~covered.values] >= nmpiw.values[~covered.values])


@settings(max_examples=60, deadline=None)
@given(fields(finite))
def test_perfect_point_forecast_has_zero_crps(truth):
    zero = xr.zeros_like(truth)
    assert (metrics.crps_gaussian(truth, truth, zero) == 0).all()
    tiny = metrics.crps_gaussian(truth, truth, zero + 1e-9)
    np.testing.assert_allclose(tiny, 0, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(fields(finite), fields(finite))
def test_rmse_at_least_mae(truth, mean):
    assert (metrics.rmse(truth, mean) >= metrics.mae(truth, mean) - 1e-9).all()


@settings(max_examples=60, deadline=None)
@given(fields(finite), fields(finite), fields(positive))
def test_crps_bounds(truth, mean, std):
    """0 <= CRPS = E|X - y| - E|X - X'| / 2 <= |err| + std (sqrt(2 / pi) - 1 / sqrt(pi))."""
    crps = metrics.crps_gaussian_pointwise(truth, mean, std)
    assert (crps >= -1e-9).all()
    bound = abs(truth - mean) + std * (np.sqrt(2 / np.pi) - 1 / np.sqrt(np.pi))
    assert (crps <= bound + 1e-6).all()


def test_lead_scores_skip_non_finite_cells_and_keep_empty_leads_nan():
    err = np.array([[1.0, -3.0, np.nan], [np.nan, np.nan, np.nan]])
    std = np.array([[2.0, 2.0, 1.0], [1.0, 1.0, 1.0]])
    scores = metrics.lead_scores(err, std)
    np.testing.assert_allclose(scores["rmse"][0], np.sqrt(5.0))
    np.testing.assert_allclose(scores["picp"][0], 0.5)
    np.testing.assert_allclose(scores["mean_std"][0], 2.0)
    assert all(np.isnan(scores[key][1]) for key in scores)
