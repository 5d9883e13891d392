"""The bundle of a training run: the manifest of a trained ensemble, and the components and
calibration refitted into an existing bundle on the data its manifest names."""

from __future__ import annotations

import dataclasses
import datetime as dt
import importlib
import sys
import time
from dataclasses import asdict
from pathlib import Path

import torch

from oceanlab.constants import FIRST_INIT
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import Normaliser, VideoSet
from oceanlab.forecast import Forecaster
from oceanlab.models import load_forecasters
from oceanlab.models.calibrated import CALIBRATED_BASELINES
from oceanlab.models.calibrated import COMPONENT as CALIBRATION
from oceanlab.models.ensemble import from_component
from oceanlab.registry import Bundle, BundleError, load_bundle, save_bundle
from oceanlab.training.calibration import (
    baseline_errors,
    calibrated_component,
    calibration_component,
    calibration_videos,
    evaluation_inits,
)
from oceanlab.training.config import TrainConfig
from oceanlab.training.runtime import Precision


def utc_now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def training_manifest(*, command: str | None, config: TrainConfig, spec: DataSpec, ocean,
                      splits: dict, normaliser: Normaliser, seconds: dict, epochs: dict,
                      validation: dict,
                      selection: dict | None, check: dict, device: torch.device,
                      precision: Precision) -> dict:
    """The manifest of a trained ensemble's bundle: how it was made (command, config, the
    resolved data spec, splits, seconds and epochs per stage, device), its validation metrics,
    member selection and check."""
    source = ({"source": "synthetic", "seed": spec.seed} if spec.is_synthetic else
              {"source": "file", "path": str(Path(spec.path).resolve())})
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
        "validation": {"ensemble": validation},
        "selection": selection,
        "check": check,
        "torch": torch.__version__,
        "device": str(device),
        "precision": precision.name,
    }


def fit_components(splits: dict, names, seed: int, spec: DataSpec, seconds: dict) -> dict:
    """The teammates' components ("gp", "baselines") that are importable, by name, for the
    leads and first init of ``spec``; records the seconds each took in ``seconds``."""
    built = {}
    for name in names:
        if name == "ensemble":
            continue
        if name not in ("gp", "baselines"):
            raise ValueError(f"unknown component {name!r}; use ensemble, gp, baselines")
        module = importlib.import_module(f"oceanlab.models.{name}")
        started = time.perf_counter()
        built[name] = (module.fit_component(splits, seed) if name == "gp"
                       else module.fit_component(splits, spec.leads, first=spec.first))
        seconds[name] = round(time.perf_counter() - started, 1)
    return built


def add_components(out: Path, ocean, names, command: str | None = None) -> Path:
    """Fit components into an existing bundle, on ``ocean`` (None: the data its manifest
    names) cut by the bundle's split, for the bundle's leads."""
    bundle = load_bundle(out)
    manifest = {k: v for k, v in bundle.manifest.items()
                if k not in ("format", "version", "components")}
    try:
        spec = DataSpec.from_manifest(manifest)
        seed = int(manifest["config"]["seed"])
    except (KeyError, TypeError, ValueError) as err:
        raise BundleError(f"{out}: the manifest lacks its data spec or config ({err})") from None
    ocean = spec.open(progress=True) if ocean is None else ocean
    splits = spec.splits(ocean)
    seconds = dict(manifest.get("training_seconds", {}))
    existing = {name: bundle.component(name) for name in bundle.arrays}
    existing.update(fit_components(splits, names, seed, spec, seconds))
    manifest["training_seconds"] = seconds
    if command:
        manifest.setdefault("component_commands", []).append(command)
    return save_bundle(out, manifest, existing)


def add_each_component(out: Path, ocean, names) -> None:
    """``add_components`` one name at a time: one that fails is reported on stderr with the
    command that adds it later, and the bundle keeps the others."""
    for name in names:
        try:
            add_components(out, ocean, [name])
        except Exception as err:  # noqa: BLE001 - report and keep the ensemble bundle
            print(f"oceanlab train: component {name!r} failed ({type(err).__name__}: {err}); "
                  f"add it later with `oceanlab train --only-components {name} --out {out}`",
                  file=sys.stderr)


def baseline_forecasters(bundle: Bundle) -> dict[str, Forecaster]:
    """The bases of ``CALIBRATED_BASELINES`` that the bundle provides, by name."""
    out = {}
    for base in CALIBRATED_BASELINES.values():
        try:
            out.update(load_forecasters(bundle, [base]))
        except BundleError:  # the bundle lacks this baseline's component
            pass
    return out


def selection_of(manifest: dict) -> list[int]:
    """The validation videos a bundle's members were selected on (empty: no selection)."""
    return list((manifest.get("selection") or {}).get("videos", []))


def fit_calibration(bundle: Bundle, splits: dict[str, VideoSet], config: TrainConfig,
                    first: int = FIRST_INIT) -> tuple[tuple[dict, dict], dict] | None:
    """The ``calibration`` component of the baselines the bundle has (fitted on the ensemble's
    calibration videos, none of its member-selection videos, and inits from ``first``) and its
    summary for the manifest's ``validation``; None when the bundle has none of them."""
    bases = baseline_forecasters(bundle)
    if not bases:
        return None
    val = splits["val"]
    videos = calibration_videos(len(val), config.calib_videos, selection_of(bundle.manifest))
    inits = evaluation_inits(val.length, config.leads, config.calib_stride, first)
    errors = baseline_errors(bases, val, videos, inits, config.leads, len(splits["test"]))
    summary = {name: {"band_level": e.band_level, "band_margin": e.band_margin,
                      "samples": e.samples, "clusters": e.clusters}
               for name, e in errors.items()}
    return calibration_component(errors, videos, inits), summary


def add_calibration(out: Path, ocean) -> Path:
    """Fit the baselines' ``calibration`` component into the bundle at ``out`` (after they
    were added), on ``ocean`` cut by the bundle's data spec; nothing when it has none."""
    bundle = load_bundle(out)
    manifest = {k: v for k, v in bundle.manifest.items()
                if k not in ("format", "version", "components")}
    config = TrainConfig.from_dict(manifest["config"])
    spec = DataSpec.from_manifest(manifest)
    fitted = fit_calibration(bundle, spec.splits(ocean), config, spec.first)
    if fitted is None:
        return out
    manifest.setdefault("validation", {})["calibration"] = fitted[1]
    existing = {name: bundle.component(name) for name in bundle.arrays}
    existing[CALIBRATION] = fitted[0]
    return save_bundle(out, manifest, existing)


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
    forecaster = from_component(*bundle.component("ensemble"))
    started = time.perf_counter()
    component, validation, check = calibrated_component(
        forecaster.members, forecaster.residual, forecaster.normaliser, splits["val"], config,
        len(splits["test"]), spec.first, selection_of(manifest))
    calibration = fit_calibration(bundle, splits, config, spec.first)
    manifest["validation"] = {"ensemble": validation}
    if calibration is not None:
        manifest["validation"]["calibration"] = calibration[1]
    manifest["check"] = check
    for stale in ("test", "test_results", "test_results_info", "test_verification"):
        manifest.pop(stale, None)  # test figures of the old calibration no longer hold
    manifest["recalibrated"] = {
        "created": utc_now(),
        "command": command or "oceanlab.training.recalibrate (python)",
        "overrides": changed,
        "seconds": round(time.perf_counter() - started, 1)}
    existing = {name: bundle.component(name) for name in bundle.arrays}
    existing["ensemble"] = component
    if calibration is not None:
        existing[CALIBRATION] = calibration[0]
    return save_bundle(out, manifest, existing)
