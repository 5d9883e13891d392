"""The model bundle the app uses: its folder, its loaded forecasters, a few facts of its
manifest and its stored test results.

``OCEANLAB_BUNDLE`` (optional) names the bundle folder (default
``oceanlab.paths.DEFAULT_BUNDLE``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import xarray as xr

from oceanlab.forecast import Forecaster
from oceanlab.paths import DEFAULT_BUNDLE

ENV_BUNDLE = "OCEANLAB_BUNDLE"


def bundle_path() -> Path:
    """The bundle folder: ``$OCEANLAB_BUNDLE``, else the shipped default."""
    raw = os.environ.get(ENV_BUNDLE, "").strip()
    return Path(raw) if raw else DEFAULT_BUNDLE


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
    """The bundle's recorded test results (model, lead), or None when it has none."""
    from oceanlab.protocol.results import load_results

    if not manifest.get("test_results"):
        return None
    return load_results(manifest)
