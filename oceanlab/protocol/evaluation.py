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
from oceanlab.constants import DEFAULT_LEADS, DEFAULT_TMAX, DEFAULT_TMIN, FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.executor import Unit, run_units
from oceanlab.forecast import Forecaster
from oceanlab.protocol.inputs import Inputs
from oceanlab.protocol.results import RESULT_ATTRS, RESULT_METRICS, VERIFICATION
from oceanlab.protocol.stats import (
    EVENT_BINS,
    PIT_BINS,
    cache_file,
    load_cached,
    models_video_stats,
    save_cached,
    scored_inits,
)

Progress = Callable[[int, int, str], None]


def default_levels() -> tuple[float, ...]:
    """Nominal coverage levels scored: the headline ones and the reliability grid."""
    return tuple(sorted(set(metrics.COVERAGE_LEVELS) | set(metrics.RELIABILITY_LEVELS)))


def evaluate(forecasters: dict[str, Forecaster], videos: Sequence[Video],
             leads: int = DEFAULT_LEADS, first_init: int = FIRST_INIT, scale: float | None = None,
             cache_dir: str | Path | None = None, progress: Progress | None = None, *,
             identity: str | None = None, levels: Sequence[float] | None = None,
             init_chunk: int = 64, tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX,
             split: str = "", data: str = "", init_stride: int = 1) -> xr.Dataset:
    """Score every forecaster on every init of every video.

    forecasters: name -> Forecaster. videos: a ``VideoSet`` or a list of ``Video``.
    scale: degC per normalised unit for NMPIW/CWC (the bundle normaliser's ``hi - lo``);
    default the range of the true frames. cache_dir: where per-(model, video) statistics
    are cached; a model is cached only when its identity is known (the forecaster's
    ``identity`` attribute, else ``identity``, e.g. the bundle's hash). progress:
    ``callable(done, total, message)``, called once per (video, model). levels: nominal
    levels of ``coverage`` (default ``default_levels()``). init_chunk: inits per ``forecast``
    call (bounds memory: an ensemble's member samples of 64 inits are tens of MB). tmin,
    tmax: the band event ``tmin <= T <= tmax`` of the Brier score (degC). split, data:
    descriptions stored in the attrs. init_stride: score every n-th init only (quick looks and
    pilots; 1, every init, is the protocol). PICP, MPIW and CWC score each forecast's own band
    (``Forecast.band``), coverage its own central intervals, CRPS its own distribution.

    Returns a Dataset over (model, lead): rmse, mae, picp, mpiw, nmpiw, cwc, crps, spread,
    brier, count, missing; coverage and width over (model, lead, level); and the
    verification histograms (``VERIFICATION``): pit, ranks, event_count, event_forecast,
    event_observed.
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
                                       levels, init_chunk, model_done, tmin, tmax, init_stride))
    ds = _results_from_summaries(names, summaries, leads, levels, scale)
    ds.attrs.update(first_init=first_init, split=split, data=data, tmin=tmin, tmax=tmax)
    return ds


def video_summary(forecasters: dict[str, Forecaster], video: Video, leads: int, first_init: int,
                  cache: Path | None, identity: str | None, levels: Sequence[float],
                  init_chunk: int, model_done: Callable[[int, str], None] | None = None,
                  tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX,
                  init_stride: int = 1) -> dict:
    """One video's part of ``evaluate``: ``{"stats": {model: sums}, "n_inits": int, "lo": float,
    "hi": float}`` (lo/hi: the range of its scored true frames, degC; +-inf when none).
    Models with cached statistics are read back; the others are forecast together, chunk by
    chunk. ``model_done(m, name)`` is called for each model once its sums are there."""
    inits = scored_inits(video, leads, first_init, init_stride)
    scored = np.where(video.mask, video.frames[inits[0] + 1:inits[-1] + leads + 1], np.nan)
    lo, hi = math.inf, -math.inf
    if np.isfinite(scored).any():
        lo, hi = float(np.nanmin(scored)), float(np.nanmax(scored))
    files = {name: cache_file(cache, forecaster, name, video, leads, first_init, levels, tmin,
                              tmax, identity, init_stride)
             for name, forecaster in forecasters.items()}
    found = {name: load_cached(file) for name, file in files.items()}
    todo = {name: f for name, f in forecasters.items() if found[name] is None}
    computed = models_video_stats(todo, video, leads, first_init, levels, init_chunk, tmin,
                                  tmax, init_stride) if todo else {}
    stats_by_model = {}
    for m, name in enumerate(forecasters):
        if name in computed:
            save_cached(files[name], computed[name])
        stats_by_model[name] = computed[name] if name in computed else found[name]
        if model_done:
            model_done(m, name)
    return {"stats": stats_by_model, "n_inits": len(inits), "lo": lo, "hi": hi}


def evaluate_video_unit(inputs: Inputs, models: tuple[str, ...], index: int, leads: int,
                        first_init: int, levels: tuple[float, ...], init_chunk: int,
                        use_cache: bool, tmin: float = DEFAULT_TMIN,
                        tmax: float = DEFAULT_TMAX) -> dict:
    """A unit of ``evaluate_units``: ``video_summary`` of every model on video ``index`` of
    the split. use_cache: use the statistics cache of this machine (``paths.cache_dir()``)."""
    cache = paths.cache_dir() / "evaluate" if use_cache else None
    return video_summary(inputs.forecasters(models), inputs.videos()[index], leads, first_init,
                         cache, inputs.identity, levels, init_chunk, tmin=tmin, tmax=tmax)


def evaluate_units(inputs: Inputs, models: Sequence[str], indices: Sequence[int] | None = None,
                   leads: int = DEFAULT_LEADS, first_init: int = FIRST_INIT,
                   scale: float | None = None, use_cache: bool = False, *,
                   levels: Sequence[float] | None = None, init_chunk: int = 64,
                   tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX,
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
               "levels": levels, "init_chunk": init_chunk, "use_cache": use_cache,
               "tmin": tmin, "tmax": tmax}
    units = [Unit(f"evaluate-{inputs.split}-{int(i):04d}", evaluate_video_unit,
                  {**options, "index": int(i)}) for i in indices]
    results = run_units(units, store=store, progress=progress, **run_options)
    ds = _results_from_summaries(list(models), list(results.values()), leads, levels, scale)
    ds.attrs.update(first_init=first_init, split=inputs.split, data=inputs.data_name, tmin=tmin,
                    tmax=tmax)
    return ds


def _results_from_summaries(names: list[str], summaries: Sequence[dict], leads: int,
                            levels: Sequence[float], scale: float | None) -> xr.Dataset:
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
    ds = _results_from_stats(names, totals, leads, levels, scale)
    ds.attrs.update(n_videos=len(summaries), n_inits=sum(s["n_inits"] for s in summaries))
    return ds


def _results_from_stats(names: list[str], totals: dict[str, dict[str, np.ndarray]], leads: int,
                        levels: Sequence[float], scale: float) -> xr.Dataset:
    """Metrics from the summed statistics, per (model, lead)."""
    members = max((totals[n]["rank_counts"].shape[1] - 1 for n in names
                   if "rank_counts" in totals[n]), default=0)
    coords = {"model": names, "lead": np.arange(1, leads + 1), "level": list(levels),
              "pit_bin": (np.arange(PIT_BINS) + 0.5) / PIT_BINS,
              "event_bin": (np.arange(EVENT_BINS) + 0.5) / EVENT_BINS,
              "rank": np.arange(members + 1)}

    def stacked(key: str) -> np.ndarray:
        return np.stack([totals[n][key] for n in names])

    def ranks(name: str) -> np.ndarray:
        counts = np.full((leads, members + 1), np.nan)
        if "rank_counts" in totals[name]:
            given = totals[name]["rank_counts"]
            counts[:, :given.shape[1]] = given
        return counts

    count = stacked("count")
    with np.errstate(invalid="ignore", divide="ignore"):
        per_cell = {k: stacked(k) / count for k in ("sse", "sae", "inside", "band_width_sum",
                                                     "crps_sum", "var_sum", "brier_sum")}
        per_level = {k: stacked(k) / count[..., None] for k in ("inside_levels", "width_levels",
                                                                 "pit_counts")}
        rank = np.stack([ranks(n) for n in names])
        rank = rank / rank.sum(-1, keepdims=True)
        event_count = stacked("event_counts")
        event_forecast = stacked("event_prob_sums") / event_count
        event_observed = stacked("event_obs_sums") / event_count
    ml = ("model", "lead")
    ds = xr.Dataset(
        {
            "rmse": (ml, np.sqrt(per_cell["sse"])),
            "mae": (ml, per_cell["sae"]),
            "picp": (ml, per_cell["inside"]),
            "mpiw": (ml, per_cell["band_width_sum"]),
            "nmpiw": (ml, per_cell["band_width_sum"] / scale),
            "crps": (ml, per_cell["crps_sum"]),
            "spread": (ml, np.sqrt(per_cell["var_sum"])),
            "brier": (ml, per_cell["brier_sum"]),
            "coverage": (("model", "lead", "level"), per_level["inside_levels"]),
            "width": (("model", "lead", "level"), per_level["width_levels"]),
            "pit": (("model", "lead", "pit_bin"), per_level["pit_counts"]),
            "ranks": (("model", "lead", "rank"), rank),
            "event_count": (("model", "lead", "event_bin"), event_count.astype(np.int64)),
            "event_forecast": (("model", "lead", "event_bin"), event_forecast),
            "event_observed": (("model", "lead", "event_bin"), event_observed),
            "count": (ml, count.astype(np.int64)),
            "missing": (ml, stacked("missing").astype(np.int64)),
        },
        coords=coords,
    )
    if members == 0:  # no model has members: no rank histogram
        ds = ds.drop_dims("rank")
    ds["cwc"] = metrics.cwc(ds["picp"], ds["nmpiw"])
    ds = ds[[*RESULT_METRICS, "coverage", *(v for v in VERIFICATION if v in ds), "count",
             "missing"]]
    for name in ds.data_vars:
        ds[name].attrs.update(RESULT_ATTRS[name])
    ds.attrs.update(scale=scale, cwc_eta=metrics.CWC_ETA, cwc_mu=metrics.CWC_MU)
    return ds
