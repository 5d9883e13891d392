"""The benchmark protocol (paper sec. VI-B): every forecaster, every init, leads 1..L.

For each video, every init from frame ``first_init`` (``valid_inits``) is forecast for
leads 1..L and scored on the water cells. Only sufficient statistics per (model, lead) are
kept (sums of squared and absolute error, band hits, widths, CRPS, counts), and inits are
forecast in chunks, so memory stays that of one chunk's forecast; the metrics of
``oceanlab.metrics`` are computed from the sums at the end. The statistics of each
(model, video) are cached as a small ``.npz`` (a forecast itself is about 36 MB per video
and model, too big to keep for a whole test set).

``evaluate_units`` is the same evaluation as one unit of work per video (``oceanlab.executor``:
in this process, on local worker processes or on a dask cluster), each loading its video and
forecasters from plain values (``Inputs``); the statistics are added up in video order, so the
results equal ``evaluate``'s.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab import atomic, metrics
from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import SPLITS, SplitConfig, Video, VideoSet, make_splits
from oceanlab.forecast import Forecaster, truth_cube, valid_inits
from oceanlab.registry import bundle_identity

RESULT_METRICS = ("rmse", "mae", "picp", "mpiw", "nmpiw", "cwc", "crps")
CACHE_VERSION = 1
Progress = Callable[[int, int, str], None]

_ATTRS = {
    "rmse": {"units": "degC", "long_name": "root mean squared error"},
    "mae": {"units": "degC", "long_name": "mean absolute error"},
    "picp": {"units": "1", "long_name": "fraction of truth inside mean +/- z std"},
    "mpiw": {"units": "degC", "long_name": "mean width 2 z std"},
    "nmpiw": {"units": "1", "long_name": "mean width 2 z std in normalised [0, 1] units"},
    "cwc": {"units": "1", "long_name": "coverage width criterion (eta 50, mu 0.68)"},
    "crps": {"units": "degC", "long_name": "Gaussian continuous ranked probability score"},
    "coverage": {"units": "1", "long_name": "fraction of truth inside the central normal "
                 "interval of nominal probability `level`"},
    "count": {"units": "1", "long_name": "number of scored water cells"},
    "missing": {"units": "1", "long_name": "water cells with a non-finite forecast (not scored)"},
}


def default_levels() -> tuple[float, ...]:
    """Nominal coverage levels scored: the headline ones and the reliability grid."""
    return tuple(sorted(set(metrics.COVERAGE_LEVELS) | set(metrics.RELIABILITY_LEVELS)))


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


def _identity_of(forecaster: Forecaster, identity: str | None) -> str | None:
    return getattr(forecaster, "identity", None) or identity


def _cache_file(cache_dir: Path, name: str, identity: str, video: Video, leads: int,
                first_init: int, z: float, levels: Sequence[float]) -> Path:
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


def _save_cached(file: Path, stats: dict[str, np.ndarray]) -> None:
    with atomic.atomic_path(file) as tmp:
        np.savez(tmp, **stats)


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
        key = _identity_of(forecaster, identity)
        file = None if cache is None or key is None else _cache_file(
            cache, name, key, video, leads, first_init, z, levels)
        stats = _load_cached(file)
        if stats is None:
            stats = _forecast_stats(forecaster, name, video, inits, leads, z, levels, init_chunk)
            if file is not None:
                _save_cached(file, stats)
        stats_by_model[name] = stats
        if model_done:
            model_done(m, name)
    return {"stats": stats_by_model, "n_inits": len(inits), "lo": lo, "hi": hi}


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
    for name, attrs in _ATTRS.items():
        ds[name].attrs.update(attrs)
    ds.attrs.update(z=z, scale=scale, cwc_eta=metrics.CWC_ETA, cwc_mu=metrics.CWC_MU)
    return ds


# Inputs named by plain values, and the evaluation as units of work (oceanlab.executor).

@dataclass(frozen=True)
class Inputs:
    """The videos of a split and a bundle's forecasters, named by plain values, so a unit of
    work in another process or on another machine loads them itself (once per process).

    bundle: the bundle folder; identity: ``bundle_identity`` of its manifest (a worker whose
    bundle differs refuses to run). split: "A", "B", "val" or "test"; split_config: how the
    videos are cut (the bundle's). data: a NetCDF file (an ocean file such as the synthetic
    cache, or a temperature file for ``open_ocean``), None for the synthetic ocean of
    ``data_seed``; data_stamp: (size in bytes, mtime in ns) of ``data``, so a changed file is
    read again and results stored for the old one are refused. Build it with ``resolve``.
    """

    bundle: str
    identity: str
    split: str
    split_config: SplitConfig
    data: str | None = None
    data_seed: int = 0
    data_stamp: tuple[int, int] | None = None

    @classmethod
    def resolve(cls, bundle: str | Path, split: str = "test", data: str | Path | None = None,
                data_seed: int = 0) -> Inputs:
        """Inputs of ``split`` for a bundle folder and a data file (None: synthetic)."""
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; use one of {SPLITS}")
        from oceanlab.registry import load_bundle

        bundle = str(Path(bundle).resolve())
        manifest = load_bundle(bundle).manifest
        stamp = None
        if data is not None:
            data = str(Path(data).resolve())
            if not Path(data).is_file():
                raise FileNotFoundError(f"no data file {data}")
            stat = os.stat(data)
            stamp = (stat.st_size, stat.st_mtime_ns)
        return cls(bundle, bundle_identity(manifest), split, bundle_split_config(manifest),
                   data, data_seed, stamp)

    @property
    def data_name(self) -> str:
        return f"synthetic (seed {self.data_seed})" if self.data is None else self.data

    def manifest(self) -> dict:
        return self._checked_bundle().manifest

    def videos(self) -> VideoSet:
        """The split's videos (frames are read from the ocean on demand)."""
        ocean = _ocean(self.data, self.data_seed, self.data_stamp)
        return make_splits(ocean, self.split_config)[self.split]

    def model_names(self, requested: Sequence[str] | None = None) -> list[str]:
        """``requested`` (checked), or every model the bundle provides."""
        from oceanlab.models import load_forecasters

        names = None if requested is None else list(requested)
        return list(load_forecasters(self._checked_bundle(), names))

    def forecasters(self, names: Sequence[str]) -> dict[str, Forecaster]:
        """The named forecasters, each built once per process."""
        self._checked_bundle()
        return {name: _forecaster(self.bundle, self.identity, name) for name in names}

    def _checked_bundle(self):
        """The bundle, loaded once per process (again when its weights changed)."""
        bundle = _bundle(self.bundle)
        if bundle_identity(bundle.manifest) != self.identity:
            _bundle.cache_clear()
            _forecaster.cache_clear()
            bundle = _bundle(self.bundle)
        if bundle_identity(bundle.manifest) != self.identity:
            raise ValueError(f"the bundle at {self.bundle} is not the one these inputs name "
                             "(other weights); resolve the inputs again")
        return bundle


@functools.lru_cache(maxsize=2)
def _ocean(data: str | None, data_seed: int, data_stamp: tuple[int, int] | None) -> xr.Dataset:
    """The ocean Dataset of a NetCDF file (an ocean file, else a temperature file), or the
    synthetic ocean of ``data_seed`` (a progress bar while it is first generated).
    ``data_stamp`` only keys the cache."""
    if data is None:
        from oceanlab.data.synthetic import load_synthetic
        return load_synthetic(data_seed, progress=True)
    from oceanlab.data.io import open_ocean

    try:
        ds = xr.open_dataset(data)
    except (OSError, ValueError):  # not for xarray's engines: open_ocean says why
        return open_ocean(data)
    with ds:
        if "mask" in ds and "sst" in ds and ds["sst"].dims == ("region", "time", "y", "x"):
            return ds.load()
    return open_ocean(data)


@functools.lru_cache(maxsize=2)
def _bundle(path: str):
    from oceanlab.registry import load_bundle
    return load_bundle(path)


@functools.lru_cache(maxsize=16)
def _forecaster(bundle: str, identity: str, name: str) -> Forecaster:
    from oceanlab.models import load_forecasters
    return load_forecasters(_bundle(bundle), [name])[name]


def bundle_split_config(manifest: dict) -> SplitConfig:
    """The split the bundle was trained with (``manifest["split"]["config"]``), else the default."""
    config = manifest.get("split", {}).get("config")
    if not config:
        return SplitConfig()
    return SplitConfig(**{**config, "pattern": tuple(config["pattern"])})


def spread_indices(n_videos: int, n: int | None) -> list[int]:
    """Indices of ``n`` videos spread evenly over ``n_videos`` (all when ``n`` is None or too
    big)."""
    if n is not None and n < 1:
        raise ValueError(f"--videos must be at least 1, got {n}")
    if n is None or n >= n_videos:
        return list(range(n_videos))
    return [int(i) for i in np.unique(np.linspace(0, n_videos - 1, n).round().astype(int))]


def evaluate_video_unit(inputs: Inputs, models: tuple[str, ...], index: int, leads: int,
                        first_init: int, z: float, levels: tuple[float, ...], init_chunk: int,
                        use_cache: bool) -> dict:
    """A unit of ``evaluate_units``: ``video_summary`` of every model on video ``index`` of
    the split. use_cache: use the statistics cache of this machine (``cache_dir()``)."""
    from oceanlab.paths import cache_dir

    cache = cache_dir() / "evaluate" if use_cache else None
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
    from oceanlab.executor import Unit, run_units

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


# Saving and loading.

def _finite_list(values: np.ndarray) -> list:
    return [float(x) if np.isfinite(x) else None for x in np.asarray(values, dtype=float)]


def results_to_json(ds: xr.Dataset) -> dict:
    """Plain JSON ``{model: {metric: [per lead], "coverage": {level: [per lead]}}}``.

    NaN becomes null.
    """
    out = {}
    for model in ds["model"].values:
        row = ds.sel(model=model)
        entry = {m: _finite_list(row[m].values) for m in RESULT_METRICS if m in row}
        if "coverage" in row:
            entry["coverage"] = {f"{float(q):g}": _finite_list(row["coverage"].sel(level=q).values)
                                 for q in row["level"].values}
        out[str(model)] = entry
    return out


def results_info(ds: xr.Dataset) -> dict:
    """The attrs of a results Dataset as JSON-able scalars."""
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in ds.attrs.items()}


def save_results(ds: xr.Dataset, out_dir: str | Path) -> Path:
    """Write ``results.nc`` and ``results.json`` (see ``results_to_json``) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic.atomic_path(out / "results.nc") as tmp:
        ds.to_netcdf(tmp)
    atomic.write_text(out / "results.json", json.dumps(results_to_json(ds), indent=2))
    return out


def results_from_json(results: dict, info: dict | None = None) -> xr.Dataset:
    """Inverse of ``results_to_json`` (``info``: the attrs, as from ``results_info``)."""
    if not results:
        raise ValueError("the results hold no model")
    names = list(results)
    leads = max(len(v) for entry in results.values() for k, v in entry.items()
                if k != "coverage")
    coords = {"model": names, "lead": np.arange(1, leads + 1)}

    def as_array(values) -> np.ndarray:
        arr = np.full(leads, np.nan)
        arr[:len(values)] = [np.nan if x is None else x for x in values]
        return arr

    data = {}
    for metric in RESULT_METRICS:
        if all(metric in results[n] for n in names):
            data[metric] = (("model", "lead"), np.stack([as_array(results[n][metric])
                                                        for n in names]))
    if all("coverage" in results[n] for n in names):
        level_keys = list(results[names[0]]["coverage"])
        coords["level"] = [float(q) for q in level_keys]
        data["coverage"] = (("model", "lead", "level"), np.stack([
            np.stack([as_array(results[n]["coverage"][q]) for q in level_keys], axis=-1)
            for n in names]))
    ds = xr.Dataset(data, coords=coords, attrs=dict(info or {}))
    for name in ds.data_vars:
        ds[name].attrs.update(_ATTRS[name])
    return ds


def load_results(source: str | Path | dict) -> xr.Dataset:
    """Results from a folder (``results.nc``, else ``results.json``), a ``results.nc`` file, or a
    bundle manifest dict (its ``test_results`` and ``test_results_info``) / a results JSON dict."""
    if isinstance(source, dict):
        if "test_results" in source:
            return results_from_json(source["test_results"], source.get("test_results_info"))
        return results_from_json(source)
    path = Path(source)
    if path.is_dir():
        if (path / "results.nc").is_file():
            path = path / "results.nc"
        elif (path / "results.json").is_file():
            return results_from_json(json.loads((path / "results.json").read_text()))
        else:
            raise FileNotFoundError(f"{path} holds no results.nc or results.json")
    if not path.is_file():
        raise FileNotFoundError(f"no results at {path}")
    if path.suffix == ".json":
        return results_from_json(json.loads(path.read_text()))
    with xr.open_dataset(path) as ds:
        return ds.load()
