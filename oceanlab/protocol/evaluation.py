"""The benchmark protocol (paper sec. VI-B): every forecaster, every init, leads 1..L.

For each video, every init from frame ``first_init`` (``valid_inits``) is forecast for
leads 1..L and scored on the water cells. Only sufficient statistics per (model, lead) are
kept (``oceanlab.protocol.stats``), so memory stays that of one chunk of inits' forecast; the
statistics of all videos are added up in video order and the metrics of ``oceanlab.metrics``
computed from the sums.

``evaluate`` runs in this process on forecasters and videos given as objects;
``evaluate_units`` is the same evaluation as one unit of work per video
(``oceanlab.executor``: in this process, on local worker processes or on a dask cluster), each
loading its video and forecasters from plain values (``Inputs``), with equal results.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab import metrics, paths
from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.executor import Unit, run_units
from oceanlab.forecast import Forecaster, valid_inits
from oceanlab.protocol.inputs import Inputs
from oceanlab.protocol.results import RESULT_ATTRS, RESULT_METRICS
from oceanlab.protocol.stats import model_video_stats

Progress = Callable[[int, int, str], None]


def default_levels() -> tuple[float, ...]:
    """Nominal coverage levels scored: the headline ones and the reliability grid."""
    return tuple(sorted(set(metrics.COVERAGE_LEVELS) | set(metrics.RELIABILITY_LEVELS)))


def evaluate(forecasters: dict[str, Forecaster], videos: Sequence[Video],
             leads: int = DEFAULT_LEADS, first_init: int = FIRST_INIT, scale: float | None = None,
             cache_dir: str | Path | None = None, progress: Progress | None = None, *,
             identity: str | None = None, z: float = 1.0,
             levels: Sequence[float] | None = None, init_chunk: int = 64, split: str = "",
             data: str = "") -> xr.Dataset:
    """Score every forecaster on every init of every video.

    forecasters: name -> Forecaster. videos: a ``VideoSet`` or a list of ``Video``.
    scale: degC per normalised unit for NMPIW/CWC (the bundle normaliser's ``hi - lo``);
    default the range of the true frames. cache_dir: where per-(model, video) statistics
    are cached; a model is cached only when its identity is known (the forecaster's
    ``identity`` attribute, else ``identity``, e.g. the bundle's hash). progress:
    ``callable(done, total, message)``, called once per (video, model). z: band half-width
    in std for PICP/MPIW/CWC. levels: nominal levels of ``coverage`` (default
    ``default_levels()``). init_chunk: inits per ``forecast`` call (bounds memory: an
    ensemble's member samples of 64 inits are tens of MB). split, data: descriptions
    stored in the attrs.

    Returns a Dataset over (model, lead): rmse, mae, picp, mpiw, nmpiw, cwc, crps, count,
    missing, and coverage over (model, lead, level).
    """
    if not forecasters:
        raise ValueError("no forecasters to evaluate")
    if len(videos) == 0:
        raise ValueError("no videos to evaluate on")
    if init_chunk < 1:
        raise ValueError(f"init_chunk must be at least 1, got {init_chunk}")
    levels = default_levels() if levels is None else tuple(float(q) for q in levels)
    names = list(forecasters)
    cache = Path(cache_dir) if cache_dir is not None else None
    summaries = []
    total = len(videos) * len(names)
    if progress:
        progress(0, total, "starting")
    for v in range(len(videos)):
        def model_done(m: int, name: str, v: int = v) -> None:
            if progress:
                progress(v * len(names) + m + 1, total, f"{name}: video {v + 1}/{len(videos)}")

        summaries.append(video_summary(forecasters, videos[v], leads, first_init, cache, identity,
                                       z, levels, init_chunk, model_done))
    ds = _results_from_summaries(names, summaries, leads, levels, z, scale)
    ds.attrs.update(first_init=first_init, split=split, data=data)
    return ds


def video_summary(forecasters: dict[str, Forecaster], video: Video, leads: int, first_init: int,
                  cache: Path | None, identity: str | None, z: float, levels: Sequence[float],
                  init_chunk: int, model_done: Callable[[int, str], None] | None = None) -> dict:
    """One video's part of ``evaluate``: ``{"stats": {model: sums}, "n_inits": int, "lo": float,
    "hi": float}`` (lo/hi: the range of its scored true frames, degC; +-inf when none).
    ``model_done(m, name)`` is called after each model."""
    inits = valid_inits(video.n_frames, leads, first_init)
    scored = np.where(video.mask, video.frames[inits[0] + 1:inits[-1] + leads + 1], np.nan)
    lo, hi = math.inf, -math.inf
    if np.isfinite(scored).any():
        lo, hi = float(np.nanmin(scored)), float(np.nanmax(scored))
    stats_by_model = {}
    for m, (name, forecaster) in enumerate(forecasters.items()):
        stats_by_model[name] = model_video_stats(forecaster, name, video, leads, first_init, z,
                                                 levels, init_chunk, cache, identity)
        if model_done:
            model_done(m, name)
    return {"stats": stats_by_model, "n_inits": len(inits), "lo": lo, "hi": hi}


def evaluate_video_unit(inputs: Inputs, models: tuple[str, ...], index: int, leads: int,
                        first_init: int, z: float, levels: tuple[float, ...], init_chunk: int,
                        use_cache: bool) -> dict:
    """A unit of ``evaluate_units``: ``video_summary`` of every model on video ``index`` of
    the split. use_cache: use the statistics cache of this machine (``paths.cache_dir()``)."""
    cache = paths.cache_dir() / "evaluate" if use_cache else None
    return video_summary(inputs.forecasters(models), inputs.videos()[index], leads, first_init,
                         cache, inputs.identity, z, levels, init_chunk)


def evaluate_units(inputs: Inputs, models: Sequence[str], indices: Sequence[int] | None = None,
                   leads: int = DEFAULT_LEADS, first_init: int = FIRST_INIT,
                   scale: float | None = None, use_cache: bool = False, *, z: float = 1.0,
                   levels: Sequence[float] | None = None, init_chunk: int = 64,
                   store: str | Path | None = None, progress: Callable | None = None,
                   **run_options) -> xr.Dataset:
    """``evaluate`` of the ``models`` of ``inputs`` on the videos ``indices`` of its split
    (default all), one unit of work per video run by ``oceanlab.executor.run_units``.

    The same Dataset as ``evaluate`` on those videos, whichever executor runs the units.
    store: folder of finished units (a rerun resumes); progress: ``(done, total, key)`` per
    unit; run_options: ``executor``, ``workers``, ``scheduler``, ``retries`` of ``run_units``.
    """
    models = tuple(models)
    if not models:
        raise ValueError("no forecasters to evaluate")
    if indices is None:
        indices = range(len(inputs.videos()))
    if len(indices) == 0:
        raise ValueError("no videos to evaluate on")
    levels = default_levels() if levels is None else tuple(float(q) for q in levels)
    options = {"inputs": inputs, "models": models, "leads": leads, "first_init": first_init,
               "z": z, "levels": levels, "init_chunk": init_chunk, "use_cache": use_cache}
    units = [Unit(f"evaluate-{inputs.split}-{int(i):04d}", evaluate_video_unit,
                  {**options, "index": int(i)}) for i in indices]
    results = run_units(units, store=store, progress=progress, **run_options)
    ds = _results_from_summaries(list(models), list(results.values()), leads, levels, z, scale)
    ds.attrs.update(first_init=first_init, split=inputs.split, data=inputs.data_name)
    return ds


def _results_from_summaries(names: list[str], summaries: Sequence[dict], leads: int,
                            levels: Sequence[float], z: float, scale: float | None) -> xr.Dataset:
    """Add up ``video_summary`` results in video order and compute the metrics."""
    totals: dict[str, dict[str, np.ndarray]] = {}
    for summary in summaries:
        for name in names:
            stats = summary["stats"][name]
            acc = totals.setdefault(name, {k: np.zeros_like(a) for k, a in stats.items()})
            for k, a in stats.items():
                acc[k] += a
    if scale is None:
        lo = min(summary["lo"] for summary in summaries)
        hi = max(summary["hi"] for summary in summaries)
        scale = hi - lo if hi > lo else 1.0
    ds = _results_from_stats(names, totals, leads, levels, z, scale)
    ds.attrs.update(n_videos=len(summaries), n_inits=sum(s["n_inits"] for s in summaries))
    return ds


def _results_from_stats(names: list[str], totals: dict[str, dict[str, np.ndarray]], leads: int,
                        levels: Sequence[float], z: float, scale: float) -> xr.Dataset:
    """Metrics from the summed statistics, per (model, lead)."""
    coords = {"model": names, "lead": np.arange(1, leads + 1), "level": list(levels)}

    def stacked(key: str) -> np.ndarray:
        return np.stack([totals[n][key] for n in names])

    count = stacked("count")
    with np.errstate(invalid="ignore", divide="ignore"):
        per_cell = {k: stacked(k) / count for k in ("sse", "sae", "inside", "std_sum",
                                                     "crps_sum")}
        cover = stacked("inside_levels") / count[..., None]
    ml = ("model", "lead")
    ds = xr.Dataset(
        {
            "rmse": (ml, np.sqrt(per_cell["sse"])),
            "mae": (ml, per_cell["sae"]),
            "picp": (ml, per_cell["inside"]),
            "mpiw": (ml, 2 * z * per_cell["std_sum"]),
            "nmpiw": (ml, 2 * z * per_cell["std_sum"] / scale),
            "crps": (ml, per_cell["crps_sum"]),
            "coverage": (("model", "lead", "level"), cover),
            "count": (ml, count.astype(np.int64)),
            "missing": (ml, stacked("missing").astype(np.int64)),
        },
        coords=coords,
    )
    ds["cwc"] = metrics.cwc(ds["picp"], ds["nmpiw"])
    ds = ds[[*RESULT_METRICS, "coverage", "count", "missing"]]
    for name, attrs in RESULT_ATTRS.items():
        ds[name].attrs.update(attrs)
    ds.attrs.update(z=z, scale=scale, cwc_eta=metrics.CWC_ETA, cwc_mu=metrics.CWC_MU)
    return ds
