"""Skill metrics of Gaussian forecasts, with the definitions of docs/design.md (Metrics).

The evaluation (``oceanlab.protocol.stats``) scores each forecast on its own distribution
(``Forecast.band``, ``interval``, ``cdf``; ``oceanlab.distribution``): for a Gaussian forecast
that is exactly what these functions give; for a calibrated one its own band, intervals and
CRPS.

xarray in, xarray out. Every reducing metric takes ``dim=``, the dims to average over
(default: every dim except ``lead`` and ``model``), and keeps the others, as xskillscore
does. Land is NaN and is left out: a cell counts only where the truth, the mean (and the
std, where used) are all finite.

- ``rmse``, ``mae``: degC.
- ``picp``: fraction of true values inside ``mean +/- z * std`` (z = 1: the paper's 68% band).
- ``mpiw``: mean width ``2 z std`` in degC; ``nmpiw``: the same divided by the normaliser's
  range ``scale`` (degC per normalised unit), i.e. in the paper's [0, 1] units.
- ``cwc``: ``NMPIW * (1 + g * exp(-eta * (PICP - mu)))``, g = 1 if PICP < mu else 0.
- ``crps_gaussian``: closed-form CRPS of N(mean, std) (Gneiting et al. 2005), degC.
- ``coverage``: PICP at nominal central levels, each with its exact normal quantile
  ``z = Phi^-1(0.5 + level / 2)``. Note that the 68% level then uses z = 0.994, not 1: the
  paper's PICP (z = 1) is the 68.27% band. ``reliability`` is coverage on a fine grid of
  levels for a reliability diagram.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence

import numpy as np
import xarray as xr
from scipy.special import ndtr, ndtri

KEEP_DIMS = ("lead", "model", "level")
COVERAGE_LEVELS = (0.5, 0.68, 0.9, 0.95)
RELIABILITY_LEVELS = tuple(np.round(np.arange(0.05, 0.951, 0.05), 2))
CWC_ETA = 50.0
CWC_MU = 0.68

Dims = Hashable | Iterable[Hashable] | None


def _reduce_dims(values: xr.DataArray, dim: Dims) -> list[Hashable]:
    if dim is None:
        return [d for d in values.dims if d not in KEEP_DIMS]
    if isinstance(dim, str) or not isinstance(dim, Iterable):
        return [dim]
    return list(dim)


def _mean(values: xr.DataArray, valid: xr.DataArray, dim: Dims) -> xr.DataArray:
    """Mean of ``values`` over ``dim`` counting only ``valid`` cells (NaN if none)."""
    return values.where(valid).mean(_reduce_dims(values, dim), skipna=True)


def _valid(*arrays: xr.DataArray) -> xr.DataArray:
    valid = arrays[0].notnull()
    for a in arrays[1:]:
        valid = valid & a.notnull()
    return valid


def normal_quantile(levels: Sequence[float]) -> np.ndarray:
    """Half-width in std of the central interval holding ``levels`` of N(0, 1)."""
    levels = np.asarray(levels, dtype=float)
    if np.any((levels <= 0) | (levels >= 1)):
        raise ValueError(f"coverage levels must lie strictly between 0 and 1, got {levels}")
    return ndtri(0.5 + levels / 2)


# Pointwise scores (NaN where the cell does not count); the reducing metrics average them.

def inside_band(truth: xr.DataArray, mean: xr.DataArray, std: xr.DataArray,
                z: float | xr.DataArray = 1.0) -> xr.DataArray:
    """1.0 where ``truth`` is in ``mean +/- z * std`` (edges included), 0.0 outside, NaN on land."""
    inside = (abs(truth - mean) <= z * std).astype(float)
    return inside.where(_valid(truth, mean, std))


def crps_gaussian_array(truth: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """CRPS of N(mean, std) at each element (numpy), degC; std = 0 gives the absolute error.

    Closed form (Gneiting et al. 2005): ``std * (u (2 Phi(u) - 1) + 2 phi(u) - 1 / sqrt(pi))``
    with ``u = (truth - mean) / std``. NaN where any input is NaN.
    """
    err = np.asarray(truth) - np.asarray(mean)
    std = np.asarray(std)
    positive = std > 0
    safe_std = np.where(positive, std, 1.0)
    u = err / safe_std
    crps = safe_std * (u * (2 * ndtr(u) - 1) + 2 * np.exp(-0.5 * u**2) / np.sqrt(2 * np.pi)
                       - 1 / np.sqrt(np.pi))
    return np.where(np.isnan(std), np.nan, np.where(positive, crps, np.abs(err)))


def crps_gaussian_pointwise(truth: xr.DataArray, mean: xr.DataArray,
                            std: xr.DataArray) -> xr.DataArray:
    """``crps_gaussian_array`` over aligned DataArrays, degC, NaN on land."""
    return xr.apply_ufunc(crps_gaussian_array, truth, mean, std)


# Reducing metrics.

def rmse(truth: xr.DataArray, mean: xr.DataArray, dim: Dims = None) -> xr.DataArray:
    """Root mean squared error, degC."""
    return np.sqrt(_mean((mean - truth) ** 2, _valid(truth, mean), dim))


def mae(truth: xr.DataArray, mean: xr.DataArray, dim: Dims = None) -> xr.DataArray:
    """Mean absolute error, degC."""
    return _mean(abs(mean - truth), _valid(truth, mean), dim)


def picp(truth: xr.DataArray, mean: xr.DataArray, std: xr.DataArray, z: float = 1.0,
         dim: Dims = None) -> xr.DataArray:
    """Prediction interval coverage probability of ``mean +/- z * std``, in [0, 1]."""
    inside = inside_band(truth, mean, std, z)
    return _mean(inside, inside.notnull(), dim)


def mpiw(std: xr.DataArray, z: float = 1.0, dim: Dims = None) -> xr.DataArray:
    """Mean prediction interval width ``2 z std``, degC."""
    return _mean(2 * z * std, std.notnull(), dim)


def nmpiw(std: xr.DataArray, scale: float, z: float = 1.0, dim: Dims = None) -> xr.DataArray:
    """MPIW in normalised units: divided by ``scale`` (the normaliser's range, degC per unit)."""
    if not scale > 0:
        raise ValueError(f"the normaliser scale must be positive, got {scale}")
    return mpiw(std, z, dim) / scale


def cwc(picp: xr.DataArray, nmpiw: xr.DataArray, eta: float = CWC_ETA,
        mu: float = CWC_MU) -> xr.DataArray:
    """Coverage width criterion (paper eqs. 19-20), elementwise; smaller is better."""
    penalty = xr.where(picp < mu, np.exp(-eta * (picp - mu)), 0.0)
    return (nmpiw * (1 + penalty)).where(picp.notnull() & nmpiw.notnull())


def crps_gaussian(truth: xr.DataArray, mean: xr.DataArray, std: xr.DataArray,
                  dim: Dims = None) -> xr.DataArray:
    """Mean continuous ranked probability score of N(mean, std), degC."""
    crps = crps_gaussian_pointwise(truth, mean, std)
    return _mean(crps, crps.notnull(), dim)


def coverage(truth: xr.DataArray, mean: xr.DataArray, std: xr.DataArray,
             levels: Sequence[float] = COVERAGE_LEVELS, dim: Dims = None) -> xr.DataArray:
    """Observed coverage of central normal intervals of nominal ``levels`` (new dim ``level``)."""
    z = xr.DataArray(normal_quantile(levels), dims="level", coords={"level": list(levels)})
    inside = inside_band(truth, mean, std, z)
    return _mean(inside, inside.notnull(), dim)


def reliability(truth: xr.DataArray, mean: xr.DataArray, std: xr.DataArray,
                levels: Sequence[float] = RELIABILITY_LEVELS, dim: Dims = None) -> xr.DataArray:
    """Observed coverage at nominal levels 0.05..0.95 (dim ``level``): a reliability diagram."""
    return coverage(truth, mean, std, levels, dim)


def lead_scores(err: np.ndarray, std: np.ndarray,
                edges: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per lead, over the cells where both are finite: ``rmse`` (degC), ``picp`` (fraction of
    truths inside the band ``mean + edges * std``) and ``mean_std`` (degC), each (lead,)
    float64, NaN where a lead has no cell. err, std: (lead, cell) arrays, forecast minus truth
    and the forecast's scale in degC; edges: (lead, 2) band edges in std
    (``forecast.band_edges``), None for mean +/- std (``|err| <= std``)."""
    ok = np.isfinite(err) & np.isfinite(std)
    count = ok.sum(1)
    if edges is None:
        inside = np.abs(err) <= std
    else:  # truth - mean = -err within [lo, hi] * std
        edges = np.asarray(edges, dtype=np.float64)
        inside = (-err >= edges[:, :1] * std) & (-err <= edges[:, 1:] * std)
    with np.errstate(invalid="ignore", divide="ignore"):
        def mean(values):
            return np.where(ok, values, 0.0).sum(1, dtype=np.float64) / count
        return {"rmse": np.sqrt(mean(np.square(err, dtype=np.float64))),
                "picp": mean(inside), "mean_std": mean(std)}
