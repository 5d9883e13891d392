"""The ENSO plume page's logic: whether the data cover the Nino-3.4 box, the plume of one
model at a time (so the page caches each and shows progress between them), the plumes of
several models merged into one Dataset and the init picker's months.

The plume itself is ``oceanlab.protocol.plume.nino34_plume``: the index forecast from every
test init, its band calibrated per lead on the validation videos, and RMSE, anomaly
correlation and coverage per lead, with ``index-persistence`` as the yardstick.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import xarray as xr

from oceanlab.data.spec import DataSpec
from oceanlab.forecast import Forecaster
from oceanlab.protocol.plume import (
    INDEX_PERSISTENCE,
    PLUME_MODELS,
    covering_ocean_region,
    nino34_plume,
    strongest_init,
)


def box_problem(ocean: xr.Dataset, spec: DataSpec, own: bool) -> str | None:
    """Why ``ocean`` (read as ``spec`` says; ``own``: the bundle's own data) cannot give the
    Nino-3.4 plume, in one line naming data that would, or None when a region covers the
    box. Reads the grid only."""
    whose = "The bundle's data" if own else "The chosen data"
    subject = f"{whose}, {spec.describe()},"
    try:
        covering_ocean_region(ocean, subject=subject)
    except ValueError as err:
        return str(err)
    return None


def default_models(available: Sequence[str]) -> list[str]:
    """The models the page starts with: those of ``PLUME_MODELS`` the bundle provides."""
    return [m for m in PLUME_MODELS if m in available]


def model_plume(forecasters: Mapping[str, Forecaster], ocean: xr.Dataset,
                spec: DataSpec) -> xr.Dataset:
    """The plume of ``index-persistence`` and ``forecasters`` (the page passes one at a
    time, or none) on the test split of ``ocean`` cut as ``spec`` says (split, leads, first
    init)."""
    return nino34_plume(forecasters, spec.splits(ocean), spec.leads, spec.first)


def merge_plumes(parts: Sequence[xr.Dataset]) -> xr.Dataset:
    """One plume Dataset of several ``model_plume``s (each holding ``index-persistence`` and
    one model, all of the same data): ``index-persistence`` once, then each part's model in
    order; members padded with NaN to the most members."""
    if not parts:
        raise ValueError("no plume to merge")
    pieces = [parts[0]] + [p.sel(model=[m for m in p["model"].values
                                        if m != INDEX_PERSISTENCE]) for p in parts[1:]]
    return xr.concat(pieces, dim="model", data_vars="minimal", coords="minimal",
                     compat="equals", join="outer", combine_attrs="override")


def init_months(ds: xr.Dataset) -> list[str]:
    """The plume's inits as months, e.g. '2016-01', in init order (the picker's options)."""
    return [str(m) for m in ds["init"].values.astype("datetime64[M]")]


def default_month(ds: xr.Dataset) -> str:
    """The picker's first choice: the init month with the largest observed anomaly."""
    return init_months(ds)[strongest_init(ds)]
