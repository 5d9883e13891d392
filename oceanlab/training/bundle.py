"""The bundle of a training run: the manifest of a trained ensemble, and the components and
calibration refitted into an existing bundle (read once, written once) on the data its
manifest names."""

from __future__ import annotations

import dataclasses
import datetime as dt
import time
from dataclasses import asdict
from pathlib import Path

import torch

from oceanlab.data.sources import portable
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import Normaliser
from oceanlab.models.calibrated import COMPONENT as CALIBRATION
from oceanlab.models.ensemble import COMPONENT as ENSEMBLE
from oceanlab.models.ensemble import from_component
from oceanlab.registry import Bundle, BundleError, load_bundle, save_bundle
from oceanlab.training.calibration import calibrated_component
from oceanlab.training.components import fit_calibration, fit_components
from oceanlab.training.config import TrainConfig
from oceanlab.training.runtime import Precision

# The manifest's test figures (``oceanlab evaluate --store``), stale once a component changes.
STALE_TEST_FIGURES = ("test", "test_results", "test_results_info", "test_verification",
                      "test_slice", "plume", "missions")


def utc_now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def training_manifest(*, command: str | None, config: TrainConfig, spec: DataSpec, ocean,
                      splits: dict, normaliser: Normaliser, seconds: dict, epochs: dict,
                      validation: dict, calibration: dict | None,
                      selection: dict | None, check: dict, device: torch.device,
                      precision: Precision) -> dict:
    """The manifest of a trained ensemble's bundle: how it was made (command, config, the
    resolved data spec, splits, seconds per stage (components' too) and epochs, device), its
    validation metrics (the ensemble's, and the calibrated baselines' ``calibration`` summary
    when there is one), member selection and check."""
    source = ({"source": "synthetic", "seed": spec.seed} if spec.is_synthetic else
              {"source": "file", "path": portable(spec.path)})
    return {
        "created": utc_now(),
        "command": command or "oceanlab.training.train_ensemble (python)",
        "config": config.to_dict(),
        "data_spec": spec.to_dict(),
        "data": {**source, "description": spec.describe(),
                 "shape": {k: int(v) for k, v in ocean["sst"].sizes.items()}},
        "split": {"config": asdict(spec.split), "videos": {k: len(v) for k, v in
                                                           splits.items()}},
        "normaliser": normaliser.to_dict(),
        "training_seconds": {k: round(v, 1) for k, v in seconds.items()},
        "training_epochs": epochs,
        "validation": {"ensemble": validation,
                       **({} if calibration is None else {"calibration": calibration})},
        "selection": selection,
        "check": check,
        "torch": torch.__version__,
        "device": str(device),
        "precision": precision.name,
    }


def add_components(out: Path, ocean, names, command: str | None = None) -> Path:
    """Fit components into an existing bundle, on ``ocean`` (None: the data its manifest
    names) cut by the bundle's split, for the bundle's leads; then refit the baselines'
    ``calibration`` component, which depends on them (as ``oceanlab train`` fits it), and drop
    the manifest's test figures, which no longer hold."""
    bundle = load_bundle(out)
    manifest = {k: v for k, v in bundle.manifest.items()
                if k not in ("format", "version", "components")}
    try:
        spec = DataSpec.from_manifest(manifest)
        config = TrainConfig.from_dict(manifest["config"])
    except (KeyError, TypeError, ValueError) as err:
        raise BundleError(f"{out}: the manifest lacks its data spec or config ({err})") from None
    ocean = spec.open(progress=True) if ocean is None else ocean
    splits = spec.splits(ocean)
    seconds = dict(manifest.get("training_seconds", {}))
    existing = {name: bundle.component(name) for name in bundle.arrays}
    existing.update(fit_components(splits, names, spec, config.seed, seconds))
    existing.pop(CALIBRATION, None)
    started = time.perf_counter()
    calibration = fit_calibration(Bundle.held(out, existing), splits, config, spec.first,
                                  selection_of(manifest))
    manifest.setdefault("validation", {}).pop("calibration", None)
    if calibration is not None:
        existing[CALIBRATION] = calibration[0]
        manifest["validation"]["calibration"] = calibration[1]
        seconds["calibration_baselines"] = round(time.perf_counter() - started, 1)
    for stale in STALE_TEST_FIGURES:
        manifest.pop(stale, None)
    manifest["training_seconds"] = seconds
    if command:
        manifest.setdefault("component_commands", []).append(command)
    return save_bundle(out, manifest, existing)


def selection_of(manifest: dict) -> list[int]:
    """The validation videos a bundle's members were selected on (empty: no selection)."""
    return list((manifest.get("selection") or {}).get("videos", []))


def recalibrate(out: Path, ocean, command: str | None = None, calib_videos: int | None = None,
                calib_stride: int | None = None) -> Path:
    """Refit an existing bundle's calibration (the ensemble's std factors and the
    ``calibration`` component of the ensemble and the baselines), validation metrics and check
    slice with this version's forecaster (the weights stay as trained), on ``ocean`` (None: the
    data its manifest names), on calibration videos apart from its member-selection videos;
    the manifest records it under ``recalibrated``.
    ``calib_videos`` and ``calib_stride`` (None: the bundle's) replace those fields of the
    bundle's config and are written to it."""
    changed = {k: v for k, v in (("calib_videos", calib_videos), ("calib_stride", calib_stride))
               if v is not None}
    bundle = load_bundle(out)
    manifest = {k: v for k, v in bundle.manifest.items()
                if k not in ("format", "version", "components")}
    config = dataclasses.replace(TrainConfig.from_dict(manifest["config"]), **changed)
    manifest["config"] = config.to_dict()
    spec = DataSpec.from_manifest(manifest)
    ocean = spec.open(progress=True) if ocean is None else ocean
    splits = spec.splits(ocean)
    forecaster = from_component(*bundle.component(ENSEMBLE))
    started = time.perf_counter()
    component, validation, check = calibrated_component(
        forecaster.members, forecaster.residual, forecaster.normaliser, splits["val"], config,
        len(splits["test"]), spec.first, selection_of(manifest))
    calibration = fit_calibration(bundle, splits, config, spec.first, selection_of(manifest))
    manifest["validation"] = {"ensemble": validation}
    if calibration is not None:
        manifest["validation"]["calibration"] = calibration[1]
    manifest["check"] = check
    for stale in STALE_TEST_FIGURES:  # test figures of the old calibration no longer hold
        manifest.pop(stale, None)
    manifest["recalibrated"] = {
        "created": utc_now(),
        "command": command or "oceanlab.training.recalibrate (python)",
        "overrides": changed,
        "seconds": round(time.perf_counter() - started, 1)}
    existing = {name: bundle.component(name) for name in bundle.arrays}
    existing[ENSEMBLE] = component
    if calibration is not None:
        existing[CALIBRATION] = calibration[0]
    return save_bundle(out, manifest, existing)
