"""The results Dataset over (model, lead) of ``oceanlab.protocol.evaluation``: its metric names
and variable attributes, and its round trip through JSON (also a bundle manifest's
``test_results``) and NetCDF files.

The per-lead metrics and the coverage levels go to ``results.json``; the verification arrays
(widths per level, PIT and rank histograms, the band event's reliability bins) to
``verification.json`` (a manifest's ``test_verification``), read back by
``load_verification``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab import atomic

RESULT_METRICS = ("rmse", "mae", "picp", "mpiw", "nmpiw", "cwc", "crps", "spread", "brier")
VERIFICATION = ("width", "pit", "ranks", "event_count", "event_forecast", "event_observed")
VERIFICATION_FILE = "verification.json"

RESULT_ATTRS = {
    "rmse": {"units": "degC", "long_name": "root mean squared error"},
    "mae": {"units": "degC", "long_name": "mean absolute error"},
    "picp": {"units": "1", "long_name": "fraction of truth inside the forecast's 68% band"},
    "mpiw": {"units": "degC", "long_name": "mean width of the forecast's 68% band"},
    "nmpiw": {"units": "1", "long_name": "mean band width in normalised [0, 1] units"},
    "cwc": {"units": "1", "long_name": "coverage width criterion (eta 50, mu 0.68)"},
    "crps": {"units": "degC", "long_name": "continuous ranked probability score of the "
             "forecast's distribution"},
    "spread": {"units": "degC", "long_name": "predicted RMS error: sqrt of the mean of "
               "std^2 E[U^2]"},
    "brier": {"units": "1", "long_name": "Brier score of P(tmin <= T <= tmax)"},
    "coverage": {"units": "1", "long_name": "fraction of truth inside the forecast's central "
                 "interval of nominal probability `level`"},
    "width": {"units": "degC", "long_name": "mean width of the central interval of nominal "
              "probability `level`"},
    "pit": {"units": "1", "long_name": "fraction of scored cells whose F(truth) falls in each "
            "bin (PIT histogram)"},
    "ranks": {"units": "1", "long_name": "fraction of scored cells where `rank` members lie "
             "below the truth (rank histogram)"},
    "event_count": {"units": "1", "long_name": "scored cells whose band probability falls in "
                    "each bin"},
    "event_forecast": {"units": "1", "long_name": "mean band probability in each bin"},
    "event_observed": {"units": "1", "long_name": "observed frequency of the band event in "
                       "each bin"},
    "count": {"units": "1", "long_name": "number of scored water cells"},
    "missing": {"units": "1", "long_name": "water cells with a non-finite forecast (not scored)"},
}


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


def verification_to_json(ds: xr.Dataset) -> dict:
    """The verification arrays as plain JSON: ``{"coords": {dim: [values]}, "models":
    {model: {name: nested lists over (lead, bin)}}}``; NaN becomes null."""
    names = [v for v in VERIFICATION if v in ds]
    dims = sorted({d for v in names for d in ds[v].dims} - {"model", "lead"})
    out = {"coords": {d: _finite_list(ds[d].values) for d in dims}, "models": {}}
    for model in ds["model"].values:
        row = ds.sel(model=model)
        out["models"][str(model)] = {v: [_finite_list(lead) for lead in row[v].values]
                                     for v in names}
    return out


def verification_from_json(data: dict) -> xr.Dataset:
    """Inverse of ``verification_to_json``."""
    models = list(data["models"])
    if not models:
        raise ValueError("the verification holds no model")
    first = data["models"][models[0]]
    coords = {"model": models, "lead": np.arange(1, len(next(iter(first.values()))) + 1),
              **{d: np.asarray(v, dtype=float) for d, v in data["coords"].items()}}
    dims_of = {"width": "level", "pit": "pit_bin", "ranks": "rank", "event_count": "event_bin",
               "event_forecast": "event_bin", "event_observed": "event_bin"}
    variables = {}
    for name in (v for v in VERIFICATION if v in first):
        values = np.array([[[np.nan if x is None else x for x in lead]
                            for lead in data["models"][m][name]] for m in models], dtype=float)
        variables[name] = (("model", "lead", dims_of[name]), values, RESULT_ATTRS[name])
    if "rank" in coords:
        coords["rank"] = coords["rank"].astype(np.int64)
    return xr.Dataset(variables, coords=coords)


def save_results(ds: xr.Dataset, out_dir: str | Path) -> Path:
    """Write ``results.nc``, ``results.json`` (see ``results_to_json``) and, when ``ds`` has
    them, the verification arrays in ``verification.json`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic.atomic_path(out / "results.nc") as tmp:
        ds.to_netcdf(tmp)
    atomic.write_text(out / "results.json", json.dumps(results_to_json(ds), indent=2))
    if any(v in ds for v in VERIFICATION):
        atomic.write_text(out / VERIFICATION_FILE, json.dumps(verification_to_json(ds)))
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
        ds[name].attrs.update(RESULT_ATTRS[name])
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


def load_verification(source: str | Path | dict) -> xr.Dataset | None:
    """The verification arrays from a folder (``results.nc``, else ``verification.json``), a
    ``verification.json`` file or a bundle manifest dict (its ``test_verification``); None
    when there are none."""
    if isinstance(source, dict):
        data = source.get("test_verification")
        return None if not data else verification_from_json(data)
    path = Path(source)
    if path.is_dir() and (path / "results.nc").is_file():
        with xr.open_dataset(path / "results.nc") as ds:
            names = [v for v in VERIFICATION if v in ds]
            return ds[names].load() if names else None
    if path.is_dir():
        path = path / VERIFICATION_FILE
    if not path.is_file():
        return None
    return verification_from_json(json.loads(path.read_text()))
