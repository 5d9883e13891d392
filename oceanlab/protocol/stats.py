"""Sufficient statistics of one model on one video: sums of pointwise scores per lead over
every init and water cell, forecast in chunks of inits and cached as a small ``.npz``.

Only these sums are kept (a forecast itself is about 36 MB per video and model, too big to keep
for a whole test set); the metrics of ``oceanlab.metrics`` are computed from them at the end
(``oceanlab.protocol.evaluation``).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from oceanlab import atomic, metrics
from oceanlab.data.videos import Video
from oceanlab.forecast import Forecaster, truth_cube, valid_inits

CACHE_VERSION = 1


def video_stats(truth: np.ndarray, mean: np.ndarray, std: np.ndarray, z: float,
                levels: Sequence[float]) -> dict[str, np.ndarray]:
    """Sums over (init, y, x) of one video's pointwise scores, per lead (and level).

    All inputs ``(init, lead, y, x)`` degC. A cell is scored where truth, mean and std are
    finite; these are the sums behind the definitions in ``oceanlab.metrics``.
    """
    over = (0, 2, 3)
    scored = np.isfinite(truth) & np.isfinite(mean) & np.isfinite(std)
    abs_err = np.where(scored, np.abs(mean - truth), np.float32(0))
    std_scored = np.where(scored, std, np.float32(0))

    def total(values: np.ndarray) -> np.ndarray:
        return values.sum(axis=over, dtype=np.float64)

    crps = metrics.crps_gaussian_array(truth, mean, std)
    return {
        "count": total(scored),
        "missing": total(np.isfinite(truth) & ~scored),
        "sse": total(abs_err.astype(np.float64) ** 2),
        "sae": total(abs_err),
        "inside": total(scored & (abs_err <= z * std_scored)),
        "std_sum": total(std_scored),
        "crps_sum": total(np.where(scored, crps, 0.0)),
        "inside_levels": _inside_counts(abs_err, std_scored, scored,
                                        metrics.normal_quantile(levels)),
    }


def _inside_counts(abs_err: np.ndarray, std: np.ndarray, scored: np.ndarray,
                   z: np.ndarray) -> np.ndarray:
    """Per (lead, level): number of scored cells with ``abs_err <= z * std``, in one pass.

    Each cell's ratio ``abs_err / std`` is binned against the sorted z's; a cell is inside
    at every z at or above its ratio (0 / 0 counts as inside, x / 0 as outside).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(std > 0, abs_err / std, np.where(abs_err > 0, np.inf, 0.0))
    ratio = np.where(scored, ratio, np.inf)
    order = np.argsort(z)
    n_z, n_lead = len(z), abs_err.shape[1]
    first_inside = np.searchsorted(z[order], ratio, side="left")  # n_z: inside at no z
    lead = np.arange(n_lead).reshape(1, n_lead, 1, 1)
    hist = np.bincount((lead * (n_z + 1) + first_inside).ravel(),
                       minlength=n_lead * (n_z + 1)).reshape(n_lead, n_z + 1)
    counts = np.cumsum(hist, axis=1)[:, :n_z]
    out = np.empty_like(counts, dtype=np.float64)
    out[:, order] = counts
    return out


def model_video_stats(forecaster: Forecaster, name: str, video: Video, leads: int,
                      first_init: int, z: float, levels: Sequence[float], init_chunk: int,
                      cache: Path | None = None, identity: str | None = None
                      ) -> dict[str, np.ndarray]:
    """``video_stats`` of model ``name`` on ``video`` summed over every init from
    ``first_init`` (``valid_inits``), forecasting ``init_chunk`` inits per call (bounds memory).

    cache: folder of cached statistics, used only when the model's identity is known (the
    forecaster's ``identity`` attribute, else ``identity``, e.g. the bundle's hash).
    """
    key = getattr(forecaster, "identity", None) or identity
    file = None if cache is None or key is None else _cache_file(
        cache, name, key, video, leads, first_init, z, levels)
    stats = _load_cached(file)
    if stats is None:
        inits = valid_inits(video.n_frames, leads, first_init)
        stats = _forecast_stats(forecaster, name, video, inits, leads, z, levels, init_chunk)
        if file is not None:
            with atomic.atomic_path(file) as tmp:
                np.savez(tmp, **stats)
    return stats


def _cache_file(cache_dir: Path, name: str, identity: str, video: Video, leads: int,
                first_init: int, z: float, levels: Sequence[float]) -> Path:
    """The cache file of one (model, video, protocol settings): a hash of all of them."""
    key = {
        "version": CACHE_VERSION, "model": name, "identity": identity,
        "region": video.region, "start": int(video.start), "n_frames": video.n_frames,
        "frames": hashlib.sha1(np.ascontiguousarray(video.frames).tobytes()).hexdigest(),
        "leads": leads, "first_init": first_init, "z": z, "levels": [float(q) for q in levels],
    }
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    safe_name = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
    return cache_dir / f"{safe_name}-{digest}.npz"


def _load_cached(file: Path | None) -> dict[str, np.ndarray] | None:
    if file is None or not file.is_file():
        return None
    try:
        with np.load(file, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except (OSError, ValueError):  # a truncated or foreign file: recompute
        return None


def _forecast_stats(forecaster: Forecaster, name: str, video: Video, inits: np.ndarray,
                    leads: int, z: float, levels: Sequence[float],
                    init_chunk: int) -> dict[str, np.ndarray]:
    """Statistics of one (model, video), forecasting ``init_chunk`` inits per call."""
    total: dict[str, np.ndarray] = {}
    for begin in range(0, len(inits), init_chunk):
        chunk = inits[begin:begin + init_chunk]
        truth = truth_cube(video, chunk, leads)
        fc = forecaster.forecast(video, chunk, leads)
        if fc.mean.shape != truth.shape:
            raise ValueError(f"model {name!r} returned a forecast of shape {fc.mean.shape}; "
                             f"expected (init, lead, y, x) = {truth.shape}")
        if not np.array_equal(fc.inits, chunk):
            raise ValueError(f"model {name!r} returned inits other than those asked for")
        for key, value in video_stats(truth, fc.mean, fc.std, z, levels).items():
            total[key] = total[key] + value if key in total else value
    return total
