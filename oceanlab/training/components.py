"""The teammates' components (``oceanlab.models.FITS``: ``gp``, ``baselines``) and the
baselines' ``calibration`` component, fitted in memory on a run's splits."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path

from oceanlab.constants import FIRST_INIT
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import VideoSet
from oceanlab.forecast import Forecaster
from oceanlab.models import component_fits, load_forecasters
from oceanlab.models.calibrated import CALIBRATED_BASELINES
from oceanlab.models.ensemble import COMPONENT as ENSEMBLE
from oceanlab.registry import Bundle, BundleError, Component
from oceanlab.training.calibration import (
    baseline_errors,
    calibration_component,
    calibration_videos,
    evaluation_inits,
)
from oceanlab.training.config import TrainConfig


def fit_components(splits: dict[str, VideoSet], names: Sequence[str], spec: DataSpec,
                   seed: int, seconds: dict) -> dict[str, Component]:
    """The components ``names`` (``ensemble`` skipped: training makes it), each fitted by its
    ``FITS`` entry on ``splits`` for ``spec`` with ``seed``; the seconds each took (to 0.1 s)
    go into ``seconds``. An unknown name is a ValueError."""
    fits = component_fits()
    built = {}
    for name in names:
        if name == ENSEMBLE:
            continue
        if name not in fits:
            known = ", ".join([ENSEMBLE, *sorted(fits)])
            raise ValueError(f"unknown component {name!r}; use {known}")
        started = time.perf_counter()
        built[name] = fits[name](splits, spec, seed)
        seconds[name] = round(time.perf_counter() - started, 1)
    return built


def fit_each_component(splits: dict[str, VideoSet], names: Sequence[str], spec: DataSpec,
                       seed: int, seconds: dict, out: Path) -> dict[str, Component]:
    """``fit_components`` one name at a time: one that fails is reported on stderr with the
    command that adds it to the bundle at ``out`` later, and skipped."""
    built = {}
    for name in names:
        try:
            built.update(fit_components(splits, [name], spec, seed, seconds))
        except Exception as err:  # noqa: BLE001 - report and keep the others
            print(f"oceanlab train: component {name!r} failed ({type(err).__name__}: {err}); "
                  f"add it later with `oceanlab train --only-components {name} --out {out}`",
                  file=sys.stderr)
    return built


def baseline_forecasters(bundle: Bundle) -> dict[str, Forecaster]:
    """The bases of ``CALIBRATED_BASELINES`` that the bundle (on disk or ``Bundle.held``)
    provides, by name."""
    out = {}
    for base in CALIBRATED_BASELINES.values():
        try:
            out.update(load_forecasters(bundle, [base]))
        except BundleError:  # the bundle lacks this baseline's component
            pass
    return out


def fit_calibration(bundle: Bundle, splits: dict[str, VideoSet], config: TrainConfig,
                    first: int = FIRST_INIT, selection: Sequence[int] = ()
                    ) -> tuple[Component, dict] | None:
    """The ``calibration`` component of the baselines the bundle has (fitted on the ensemble's
    calibration videos, none of the member ``selection`` videos, and inits from ``first``) and
    its summary for the manifest's ``validation``; None when the bundle has none of them."""
    bases = baseline_forecasters(bundle)
    if not bases:
        return None
    val = splits["val"]
    videos = calibration_videos(len(val), config.calib_videos, selection)
    inits = evaluation_inits(val.length, config.leads, config.calib_stride, first)
    errors = baseline_errors(bases, val, videos, inits, config.leads, len(splits["test"]))
    summary = {name: {"band_level": e.band_level, "band_margin": e.band_margin,
                      "samples": e.samples, "clusters": e.clusters}
               for name, e in errors.items()}
    return calibration_component(errors, videos, inits), summary


def try_calibration(bundle: Bundle, splits: dict[str, VideoSet], config: TrainConfig,
                    first: int, selection: Sequence[int]) -> tuple[Component, dict] | None:
    """``fit_calibration``; a failure is reported on stderr with the command that refits it
    into the bundle at ``bundle.path`` later, and gives None."""
    try:
        return fit_calibration(bundle, splits, config, first, selection)
    except Exception as err:  # noqa: BLE001 - report and keep the bundle
        print(f"oceanlab train: calibrating the baselines failed ({type(err).__name__}: {err});"
              f" refit it later with `oceanlab train --recalibrate --out {bundle.path}`",
              file=sys.stderr)
        return None
