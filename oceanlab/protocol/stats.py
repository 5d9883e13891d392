"""Sufficient statistics of models on one video: sums of pointwise scores per lead over every
init and water cell, forecast in chunks of inits and cached as a small ``.npz`` per model.

Only these sums are kept (a forecast itself is about 36 MB per video and model, too big to keep
for a whole test set); the metrics of ``oceanlab.metrics`` are computed from them at the end
(``oceanlab.protocol.evaluation``). Every score uses the forecast's own distribution
(``Forecast.distribution``): its band, its central intervals, its CRPS and its cdf.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from oceanlab import atomic, metrics
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN
from oceanlab.data.videos import Video
from oceanlab.distribution import central_probabilities
from oceanlab.forecast import Forecast, Forecaster, truth_cube, valid_inits

CACHE_VERSION = 2
PIT_BINS = 20  # equal bins of the probability integral transform F(truth)
EVENT_BINS = 10  # equal bins of the forecast probability of the band event


def standardised_errors(err: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``err / std`` (float32); where std = 0, 0 for no error and +-inf otherwise."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(std > 0, err / std, np.where(err == 0, np.float32(0),
                                                     np.copysign(np.float32(np.inf), err)))


def video_stats(truth: np.ndarray, forecast: Forecast, levels: Sequence[float],
                tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX) -> dict[str, np.ndarray]:
    """Sums over (init, y, x) of one forecast's pointwise scores, per lead (and level, bin).

    truth: ``(init, lead, y, x)`` degC like the forecast's mean. A cell is scored where truth,
    mean and std are finite; these are the sums behind the definitions in
    ``oceanlab.metrics``. The band event is ``tmin <= T <= tmax`` (the glider's band).
    """
    mean, std, dist = forecast.mean, forecast.std, forecast.distribution
    over = (0, 2, 3)
    n_lead = mean.shape[1]
    scored = np.isfinite(truth) & np.isfinite(mean) & np.isfinite(std)
    err = np.where(scored, truth - mean, np.float32(0))
    abs_err = np.abs(err)
    std_scored = np.where(scored, std, np.float32(0))
    u = np.where(scored, standardised_errors(err, std_scored), np.float32(0))

    def total(values: np.ndarray) -> np.ndarray:
        return values.sum(axis=over, dtype=np.float64)

    band = forecast.band_quantiles()  # (lead, 2) in std
    edges = band[None, :, None, None, :]
    inside = scored & (err >= edges[..., 0] * std_scored) & (err <= edges[..., 1] * std_scored)
    std_sum = total(std_scored)
    quantiles = np.array([[dist.quantile(central_probabilities(q), k) for q in levels]
                          for k in range(n_lead)])  # (lead, level, 2)
    pit = np.stack([dist.cdf(u[:, k], k) for k in range(n_lead)], axis=1)
    prob = forecast.band_probability(tmin, tmax)
    observed = scored & (truth >= tmin) & (truth <= tmax)
    stats = {
        "count": total(scored),
        "missing": total(np.isfinite(truth) & ~scored),
        "sse": total(abs_err.astype(np.float64) ** 2),
        "sae": total(abs_err),
        "inside": total(inside),
        "std_sum": std_sum,
        "band_width_sum": (band[:, 1] - band[:, 0]) * std_sum,
        "var_sum": total(std_scored.astype(np.float64) ** 2)
        * np.array([dist.second_moment(k) for k in range(n_lead)]),
        "crps_sum": total(np.where(scored, _crps(forecast, truth, u, abs_err), 0.0)),
        "inside_levels": _inside_counts(u, scored, levels, quantiles),
        "width_levels": (quantiles[..., 1] - quantiles[..., 0]) * std_sum[:, None],
        "pit_counts": _binned(pit, scored, PIT_BINS),
        "brier_sum": total(np.where(scored, (prob - observed) ** 2, 0.0)),
        "event_counts": _binned(prob, scored, EVENT_BINS),
        "event_prob_sums": _binned(prob, scored, EVENT_BINS, prob),
        "event_obs_sums": _binned(prob, scored, EVENT_BINS, observed),
    }
    if forecast.samples is not None:
        stats["rank_counts"] = _rank_counts(truth, forecast.samples, scored)
    return stats


def _crps(forecast: Forecast, truth: np.ndarray, u: np.ndarray, abs_err: np.ndarray
          ) -> np.ndarray:
    """Pointwise CRPS (degC) of the forecast's distribution; the absolute error where std = 0."""
    if forecast.errors is None:
        return metrics.crps_gaussian_array(truth, forecast.mean, forecast.std)
    std = forecast.std
    crps = np.stack([forecast.errors.crps(u[:, k], k) for k in range(forecast.leads)], axis=1)
    with np.errstate(invalid="ignore"):  # std 0 gives 0 * inf where abs_err is taken instead
        return np.where(std > 0, std * crps, abs_err)


def _inside_counts(u: np.ndarray, scored: np.ndarray, levels: Sequence[float],
                   quantiles: np.ndarray) -> np.ndarray:
    """Per (lead, level): number of scored cells whose standardised error ``u`` lies in the
    central interval ``quantiles[lead, level]`` (low, high) of each of ``levels``, in one pass.

    The central intervals of increasing levels are nested, so each cell is binned at the
    first level whose interval holds it (inside at that one and every higher one)."""
    n_lead, n_level = quantiles.shape[:2]
    order = np.argsort(levels)
    counts = np.zeros((n_lead, n_level + 1))
    for k in range(n_lead):
        lo, hi = quantiles[k, order, 0], quantiles[k, order, 1]
        uk = u[:, k]
        first = np.maximum(np.searchsorted(hi, uk, side="left"),
                           np.searchsorted(-lo, -uk, side="left"))
        first = np.where(scored[:, k], first, n_level)  # n_level: inside no interval
        counts[k] = np.bincount(first.ravel(), minlength=n_level + 1)
    out = np.empty((n_lead, n_level))
    out[:, order] = np.cumsum(counts, axis=1)[:, :n_level]
    return out


def _binned(values: np.ndarray, scored: np.ndarray, bins: int,
            weights: np.ndarray | None = None) -> np.ndarray:
    """Per (lead, bin): the count (or the sum of ``weights``) of scored cells with ``values``
    in [0, 1] in each of ``bins`` equal bins (1 falls in the last)."""
    n_lead = values.shape[1]
    index = np.clip(np.nan_to_num(values * bins, nan=0.0).astype(np.int64), 0, bins - 1)
    index = index + bins * np.arange(n_lead).reshape(1, n_lead, 1, 1)
    w = scored.astype(np.float64) if weights is None else np.where(scored, weights, 0.0)
    return np.bincount(index.ravel(), weights=w.ravel(),
                       minlength=n_lead * bins).reshape(n_lead, bins)


def _rank_counts(truth: np.ndarray, samples: np.ndarray, scored: np.ndarray) -> np.ndarray:
    """Per (lead, rank): scored cells where the truth has ``rank`` members below it (0..B); a
    cell with a missing member is left out."""
    n_member, n_lead = samples.shape[1], samples.shape[2]
    ok = scored & np.isfinite(samples).all(axis=1)
    rank = (samples < truth[:, None]).sum(axis=1)
    index = rank + (n_member + 1) * np.arange(n_lead).reshape(1, n_lead, 1, 1)
    return np.bincount(index[ok], minlength=n_lead * (n_member + 1)).reshape(
        n_lead, n_member + 1).astype(np.float64)


def cache_file(cache: Path | None, forecaster: Forecaster, name: str, video: Video, leads: int,
               first_init: int, levels: Sequence[float], tmin: float, tmax: float,
               identity: str | None = None, init_stride: int = 1) -> Path | None:
    """The cache file of model ``name`` on ``video``, or None when it is not cached: no cache
    folder, or no known identity (the forecaster's ``identity`` attribute, else ``identity``,
    e.g. the bundle's hash)."""
    key = getattr(forecaster, "identity", None) or identity
    if cache is None or key is None:
        return None
    return _cache_file(cache, name, key, video, leads, first_init, levels, tmin, tmax,
                       init_stride)


def load_cached(file: Path | None) -> dict[str, np.ndarray] | None:
    """Cached statistics, or None when there are none (or the file is truncated or foreign)."""
    if file is None or not file.is_file():
        return None
    try:
        with np.load(file, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except (OSError, ValueError):
        return None


def save_cached(file: Path | None, stats: dict[str, np.ndarray]) -> None:
    if file is not None:
        with atomic.atomic_path(file) as tmp:
            np.savez(tmp, **stats)


def scored_inits(video: Video, leads: int, first_init: int, init_stride: int = 1) -> np.ndarray:
    """The inits a video is scored on: every ``init_stride``-th valid init from
    ``first_init`` (``valid_inits``)."""
    if init_stride < 1:
        raise ValueError(f"init_stride must be at least 1, got {init_stride}")
    return valid_inits(video.n_frames, leads, first_init)[::init_stride]


def models_video_stats(forecasters: dict[str, Forecaster], video: Video, leads: int,
                       first_init: int, levels: Sequence[float], init_chunk: int,
                       tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX,
                       init_stride: int = 1) -> dict[str, dict[str, np.ndarray]]:
    """``video_stats`` of each model on ``video`` summed over its ``scored_inits``,
    forecasting ``init_chunk`` inits per call (bounds memory). The models take turns on each
    chunk, so forecasters sharing work (an ensemble and its raw bands) reuse it."""
    inits = scored_inits(video, leads, first_init, init_stride)
    totals: dict[str, dict[str, np.ndarray]] = {name: {} for name in forecasters}
    for begin in range(0, len(inits), init_chunk):
        chunk = inits[begin:begin + init_chunk]
        truth = truth_cube(video, chunk, leads)
        for name, forecaster in forecasters.items():
            fc = forecaster.forecast(video, chunk, leads)
            if fc.mean.shape != truth.shape:
                raise ValueError(f"model {name!r} returned a forecast of shape "
                                 f"{fc.mean.shape}; expected (init, lead, y, x) = {truth.shape}")
            if not np.array_equal(fc.inits, chunk):
                raise ValueError(f"model {name!r} returned inits other than those asked for")
            total = totals[name]
            for key, value in video_stats(truth, fc, levels, tmin, tmax).items():
                total[key] = total[key] + value if key in total else value
    return totals


def _cache_file(cache_dir: Path, name: str, identity: str, video: Video, leads: int,
                first_init: int, levels: Sequence[float], tmin: float, tmax: float,
                init_stride: int = 1) -> Path:
    """The cache file of one (model, video, protocol settings): a hash of all of them."""
    key = {
        "version": CACHE_VERSION, "model": name, "identity": identity,
        "region": video.region, "start": int(video.start), "n_frames": video.n_frames,
        "frames": hashlib.sha1(np.ascontiguousarray(video.frames).tobytes()).hexdigest(),
        "leads": leads, "first_init": first_init, "levels": [float(q) for q in levels],
        "band": [float(tmin), float(tmax)],
        **({"init_stride": init_stride} if init_stride != 1 else {}),
    }
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    safe_name = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
    return cache_dir / f"{safe_name}-{digest}.npz"
