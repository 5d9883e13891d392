"""Calibrated baselines: a baseline's mean and std with the bundle's calibrated distribution of
its standardised errors (``oceanlab.distribution.QuantileMap``), as a model of its own.

``gp-cal``, ``gp-iv-cal``, ``persistence-cal``, ``climatology-cal`` and
``damped-persistence-cal`` get the treatment the calibrated ensemble gets (whose map lives in the
ensemble component), so a comparison can tell calibration from forecast skill.
The bundle component ``calibration`` holds their quantile maps in its config (``{"videos",
"inits", "models": {name: {"base": base model, **QuantileMap.to_config()}}}``, no arrays),
fitted on the ensemble's calibration cells of the validation split by
``oceanlab.training.calibration``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from oceanlab.constants import DEFAULT_LEADS
from oceanlab.data.videos import Video
from oceanlab.distribution import QuantileMap
from oceanlab.forecast import Forecast, Forecaster
from oceanlab.models import load_forecasters, register
from oceanlab.registry import Bundle, BundleError

COMPONENT = "calibration"
CALIBRATED_BASELINES = {"gp-cal": "gp", "gp-iv-cal": "gp-iv", "persistence-cal": "persistence",
                        "climatology-cal": "climatology",
                        "damped-persistence-cal": "damped-persistence"}


def bundle_errors(bundle: Bundle, name: str) -> QuantileMap | None:
    """The calibrated distribution of model ``name`` in the bundle, None when it has none."""
    if COMPONENT not in bundle.arrays:
        return None
    entry = bundle.component(COMPONENT)[0].get("models", {}).get(name)
    if entry is None:
        return None
    try:
        return QuantileMap.from_config(entry)
    except (KeyError, ValueError) as err:
        raise BundleError(f"calibration component: bad distribution of {name!r}: {err}") from None


class CalibratedForecaster:
    """``base``'s forecasts, renamed ``name``, carrying the distribution ``errors``."""

    def __init__(self, base: Forecaster, errors: QuantileMap, name: str):
        self.base, self.errors, self.name = base, errors, name

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        fc = self.base.forecast(video, inits, leads)
        return dataclasses.replace(fc, model=self.name, errors=self.errors,
                                   attrs={**fc.attrs, "calibrated": 1})


def load_calibrated_baseline(bundle: Bundle, name: str) -> CalibratedForecaster:
    """``name`` (a key of ``CALIBRATED_BASELINES``); ``BundleError`` when the bundle lacks its
    base model or its calibration."""
    errors = bundle_errors(bundle, name)
    if errors is None:
        raise BundleError(f"bundle {bundle.path} has no calibration of {name!r} (refit it with "
                          f"`oceanlab train --recalibrate --out {bundle.path}`)")
    base = CALIBRATED_BASELINES[name]
    return CalibratedForecaster(load_forecasters(bundle, [base])[base], errors, name)


@register("gp-cal")
def load_gp_cal(bundle: Bundle) -> CalibratedForecaster:
    """The GP's mean and std with its calibrated distribution."""
    return load_calibrated_baseline(bundle, "gp-cal")


@register("gp-iv-cal")
def load_gp_iv_cal(bundle: Bundle) -> CalibratedForecaster:
    """The GP's mean and interpolation variance with its calibrated distribution."""
    return load_calibrated_baseline(bundle, "gp-iv-cal")


@register("persistence-cal")
def load_persistence_cal(bundle: Bundle) -> CalibratedForecaster:
    """Persistence with its calibrated distribution."""
    return load_calibrated_baseline(bundle, "persistence-cal")


@register("climatology-cal")
def load_climatology_cal(bundle: Bundle) -> CalibratedForecaster:
    """The climatology with its calibrated distribution."""
    return load_calibrated_baseline(bundle, "climatology-cal")


@register("damped-persistence-cal")
def load_damped_persistence_cal(bundle: Bundle) -> CalibratedForecaster:
    """Damped anomaly persistence with its calibrated distribution."""
    return load_calibrated_baseline(bundle, "damped-persistence-cal")
