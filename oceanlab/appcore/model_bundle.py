"""The model bundles the app offers: their folders, a summary of each for the picker, the
loaded forecasters of one, a few facts of its manifest and its stored test results.

Offered are the default bundle, the shipped ones (``assets/bundle-*``) and those of
``OCEANLAB_BUNDLES``. Environment variables (both optional): ``OCEANLAB_BUNDLE`` names the
default bundle folder (default ``oceanlab.paths.DEFAULT_BUNDLE``, the shipped
``bundle-cpu``); ``OCEANLAB_BUNDLES`` a folder whose bundle folders (each with a
``manifest.json``) are offered beside them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from oceanlab import paths
from oceanlab.forecast import Forecaster

ENV_BUNDLE = "OCEANLAB_BUNDLE"
ENV_BUNDLES = "OCEANLAB_BUNDLES"


def bundle_path() -> Path:
    """The default bundle folder: ``$OCEANLAB_BUNDLE``, else the shipped one."""
    raw = os.environ.get(ENV_BUNDLE, "").strip()
    return Path(raw) if raw else paths.DEFAULT_BUNDLE


def bundle_folders() -> list[Path]:
    """The bundles a user may pick: the default first, then the shipped ones
    (``paths.shipped_bundles``) and every folder holding a ``manifest.json`` in
    ``$OCEANLAB_BUNDLES`` (each by name), each once."""
    folders = [bundle_path(), *paths.shipped_bundles()]
    raw = os.environ.get(ENV_BUNDLES, "").strip()
    if raw and Path(raw).is_dir():
        folders += sorted(p for p in Path(raw).iterdir() if (p / "manifest.json").is_file())
    seen, unique = set(), []
    for folder in folders:
        if folder.resolve() not in seen:
            seen.add(folder.resolve())
            unique.append(folder)
    return unique


def bundle_summary(path: str | Path) -> dict:
    """One row of the bundle picker, from the manifest alone: the bundle's folder name, its
    data and grid, ensemble members, training date, leads and stored test figures of its
    ensemble (or first model): RMSE at the first and last lead (degC) and PICP averaged over
    leads; or ``problem`` when the bundle cannot be read."""
    from oceanlab.data.spec import DataSpec
    from oceanlab.registry import BundleError, read_manifest

    path = Path(path)
    row = {"bundle": path.name, "data": "", "grid": "", "members": None, "trained": "",
           "leads": None, "test model": "", "rmse first lead": None, "rmse last lead": None,
           "picp": None, "problem": ""}
    try:
        manifest = read_manifest(path)
        spec = DataSpec.from_manifest(manifest)
    except (BundleError, ValueError, TypeError, OSError) as err:
        return row | {"problem": str(err).replace(str(path), path.name)}
    row |= {"data": spec.describe(), "grid": grid_text(manifest), "leads": spec.leads,
            "members": _members(manifest),
            "trained": str(manifest.get("created", ""))[:16].replace("T", " ")}
    try:
        results = stored_results(manifest)
    except (ValueError, KeyError, TypeError):
        return row | {"problem": "its stored test results cannot be read"}
    if results is not None:
        models = [str(m) for m in results["model"].values]
        model = "ensemble" if "ensemble" in models else models[0]
        rmse = results["rmse"].sel(model=model).values
        row |= {"test model": model, "rmse first lead": round(float(rmse[0]), 3),
                "rmse last lead": round(float(rmse[-1]), 3)}
        if "picp" in results:
            row["picp"] = round(float(results["picp"].sel(model=model).mean()), 3)
    return row


def grid_text(manifest: dict) -> str:
    """'13x57 cells, 1 region' from the manifest's data shape ('' when it does not say)."""
    shape = manifest.get("data", {}).get("shape", {})
    if not {"y", "x", "region"} <= set(shape):
        return ""
    regions = shape["region"]
    return f"{shape['y']}x{shape['x']} cells, {regions} region{'' if regions == 1 else 's'}"


def _members(manifest: dict) -> int | None:
    """The ensemble's members (as its component's network was built), None without one."""
    ensemble = manifest.get("components", {}).get("ensemble")
    if not isinstance(ensemble, dict):
        return None
    members = ensemble.get("config", {}).get("members_net", {}).get("members")
    return int(members) if isinstance(members, int) else None


def bundle_label(summary: dict) -> str:
    """A bundle picker's option text: the folder name, its data and members."""
    members = f", {summary['members']} members" if summary.get("members") else ""
    what = summary["problem"] or f"{summary['data']}{members}"
    return f"{summary['bundle']} ({what})"


@dataclass
class LoadedModels:
    """A bundle's manifest, its forecasters by name, and why any known model is missing."""

    manifest: dict
    forecasters: dict[str, Forecaster]
    missing: dict[str, str]


def load_models(path: str | Path) -> LoadedModels:
    """Every model the bundle provides; BundleError (a ValueError) when the bundle is missing
    or broken or provides no model at all."""
    from oceanlab.models import MODELS, load_forecasters
    from oceanlab.registry import BundleError, load_bundle

    path = Path(path)
    if not path.exists():
        raise BundleError(f"no model bundle at {path}; train one with `oceanlab train` or set "
                          f"{ENV_BUNDLE} to a bundle folder")
    bundle = load_bundle(path)
    load_forecasters(bundle, [])  # registers every model module
    forecasters, missing = {}, {}
    for name in MODELS:
        try:
            forecasters.update(load_forecasters(bundle, [name]))
        except BundleError as err:
            missing[name] = str(err)
    if not forecasters:
        raise BundleError(f"bundle {path} provides no model: "
                          + "; ".join(f"{n}: {m}" for n, m in missing.items()))
    return LoadedModels(bundle.manifest, forecasters, missing)


NORMALISER_MARGIN = 0.1  # share of its range the data may pass the normaliser's ends by


def normalised_models(forecasters: dict[str, Forecaster]) -> list[str]:
    """The models that read their inputs through the bundle's normaliser (the ensemble)."""
    return [name for name, f in forecasters.items() if getattr(f, "normaliser", None)
            is not None]


def normaliser_misfit(ocean: xr.Dataset, normaliser: dict | None) -> str | None:
    """Why the normalised models cannot forecast ``ocean``: its water temperatures (1st to
    99th percentile, degC) pass the range the normaliser was fitted on (``{"lo", "hi"}``
    degC) by more than ``NORMALISER_MARGIN`` of that range, where those networks never saw
    an input; None when they fit (or there is no normaliser)."""
    if normaliser is None:
        return None
    lo, hi = float(normaliser["lo"]), float(normaliser["hi"])
    low, high = (float(v) for v in np.nanpercentile(ocean["sst"].values, [1, 99]))
    margin = NORMALISER_MARGIN * (hi - lo)
    if low >= lo - margin and high <= hi + margin:
        return None
    return (f"these data ({low:.2f}..{high:.2f} °C, 1st to 99th percentile) lie outside the "
            f"range its normaliser was fitted on ({lo:.2f}..{hi:.2f} °C)")


def bundle_facts(manifest: dict) -> dict[str, str]:
    """A few human-readable facts of a manifest: components, when and how it was trained,
    on what data, how long it took, and when and how it was recalibrated."""
    def scalars(d: dict) -> str:
        return ", ".join(f"{k}={v}" for k, v in d.items() if isinstance(v, str | int | float))

    facts = {"components": ", ".join(sorted(manifest.get("components", {})))}
    for key in ("preset", "created", "command", "device"):
        if isinstance(manifest.get(key), str | int | float):
            facts[key] = str(manifest[key])
    config = manifest.get("config")
    if isinstance(config, dict) and {"members", "filters", "epochs"} <= set(config):
        facts["ensemble"] = (f"{config['members']} members, filters {tuple(config['filters'])}, "
                             f"{config['epochs']} epochs ({config.get('objective', '?')})")
    if isinstance(manifest.get("data"), dict) and scalars(manifest["data"]):
        facts["data"] = scalars(manifest["data"])
    seconds = manifest.get("training_seconds")
    if isinstance(seconds, dict):
        seconds = sum(v for v in seconds.values() if isinstance(v, int | float))
    if isinstance(seconds, int | float) and seconds > 0:
        facts["training time"] = f"{seconds / 60:.1f} min"
    recalibrated = manifest.get("recalibrated")
    if isinstance(recalibrated, dict):
        facts["recalibrated"] = " ".join(str(recalibrated[k]) for k in ("created", "command")
                                         if isinstance(recalibrated.get(k), str))
    return facts


def stored_results(manifest: dict) -> xr.Dataset | None:
    """The bundle's recorded test results (model, lead), with its verification arrays (PIT
    and rank histograms, band-event reliability) merged in when it has them; None when it
    has no test results."""
    from oceanlab.protocol.results import load_results, load_verification

    if not manifest.get("test_results"):
        return None
    results = load_results(manifest)
    verification = load_verification(manifest)
    return results if verification is None else results.merge(verification)


def results_csv(results: xr.Dataset) -> bytes:
    """Test results as CSV: one row per (model, lead), one column per metric (coverage
    levels left out), UTF-8."""
    metrics = [name for name, v in results.data_vars.items() if v.dims == ("model", "lead")]
    table = results[metrics].to_dataframe().reset_index()
    return table.to_csv(index=False).encode()


def table_csv(table: pd.DataFrame) -> bytes:
    """A table shown on a page as CSV (its index kept), UTF-8."""
    return table.to_csv().encode()
