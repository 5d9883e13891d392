"""Forecasters. ``MODELS`` maps a model name to a loader ``(bundle) -> Forecaster``, and
``FITS`` a teammate's bundle component (``gp``, ``baselines``) to its fit
``(splits, spec, seed) -> (config, arrays)``.

Every model implements ``oceanlab.forecast.Forecaster``. Loaders and fits are looked up by
name, as OpenSTL's ``method_maps``; each model module adds its own entries with ``register``
and ``fits``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import VideoSet
from oceanlab.forecast import Forecaster
from oceanlab.registry import Bundle, BundleError, Component

Fit = Callable[[dict[str, VideoSet], DataSpec, int], Component]

MODELS: dict[str, Callable[[Bundle], Forecaster]] = {}
FITS: dict[str, Fit] = {}


def register(name: str):
    """Decorator: record ``loader(bundle) -> Forecaster`` under ``name`` in ``MODELS``."""
    def deco(loader):
        MODELS[name] = loader
        return loader
    return deco


def fits(name: str):
    """Decorator: record ``fit(splits, spec, seed) -> (config, arrays)`` under ``name`` in
    ``FITS``: bundle component ``name`` fitted in memory on a run's splits (split name ->
    videos), for the leads and first init of ``spec`` (the run's resolved data spec), with the
    run's ``seed``."""
    def deco(fit):
        FITS[name] = fit
        return fit
    return deco


def component_fits() -> dict[str, Fit]:
    """``FITS`` with every model module's entries."""
    _import_all()
    return FITS


def load_forecasters(bundle: Bundle, names: list[str] | None = None) -> dict[str, Forecaster]:
    """Build the named forecasters (default: every one the bundle can provide)."""
    _import_all()
    chosen = names if names is not None else default_order()
    unknown = [n for n in chosen if n not in MODELS]
    if unknown:
        raise ValueError(f"unknown models {unknown}; known: {sorted(MODELS)}")
    out = {}
    for name in chosen:
        try:
            out[name] = MODELS[name](bundle)
        except BundleError:  # the bundle lacks this model's component
            if names is not None:
                raise
    return out


MODULES = ("ensemble", "gp", "baselines", "calibrated")  # their models' default order


def default_order() -> list[str]:
    """Every registered model, by its module's place in ``MODULES`` (then registration), so the
    order does not depend on which module another import loaded first."""
    def place(name: str) -> int:
        module = MODELS[name].__module__.rsplit(".", 1)[-1]
        return MODULES.index(module) if module in MODULES else len(MODULES)
    return sorted(MODELS, key=place)


def _import_all() -> None:
    """Import every model module so their ``register`` calls run."""
    for module in MODULES:
        importlib.import_module(f"oceanlab.models.{module}")
