"""Shared test helper: a short monthly own-data series and the tiny 1-lead and 2-lead bundles
the CLI trains on it in seconds (the README's own-data example, and the short-lead bundles of
the app and mission tests).

The file is 54 monthly frames of two 16x16 tiles, so ``--split auto`` cuts both splits' videos
from it: 11 frames for 1 lead from init 9, 13 frames for 2 leads from init 10 (2 validation
videos; calibration takes one and member selection the other).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from flavours import surface_field

from oceanlab.cli import main

N_MONTHS = 54
NY, NX = 16, 32  # two 16x16 tiles
LEADS_DATA = {1: ["--leads", "1", "--first", "9"], 2: ["--leads", "2", "--first", "10"]}
TINY = ["--tile", "16", "--split", "auto", "--members", "2", "--filters", "4", "--epochs", "1",
        "--steps-per-epoch", "2", "--next-frame-epochs", "0", "--residual-epochs", "1",
        "--residual-steps-per-epoch", "1", "--batch", "2", "--window", "8", "--warmup", "4",
        "--crop", "0", "--calib-videos", "2", "--calib-stride", "1", "--threads", "1",
        "--quiet", "--components", "ensemble,baselines"]


def write_monthly(folder: Path, offset: float = 0.0) -> Path:
    """A monthly CF file of ``N_MONTHS`` frames on two 16x16 tiles, float32 degC (about 11 to
    19 degC, ``offset`` added: -6 keeps it below the default 17-17.5 degC band)."""
    times = (np.datetime64("2010-01", "M") + np.arange(N_MONTHS)).astype("datetime64[ns]")
    days = (times - times.astype("datetime64[Y]")) / np.timedelta64(1, "D")
    sst = (surface_field(days, NY, NX) + offset).astype(np.float32)
    ds = xr.Dataset(
        {"sst": (("time", "lat", "lon"), sst,
                 {"standard_name": "sea_surface_temperature", "units": "degC"})},
        coords={"time": ("time", times, {"standard_name": "time"}),
                "lat": ("lat", 30.0 + 0.25 * np.arange(NY), {"units": "degrees_north"}),
                "lon": ("lon", -120.0 + 0.25 * np.arange(NX), {"units": "degrees_east"})})
    path = Path(folder) / f"sst_monthly{offset:+g}.nc"
    ds.to_netcdf(path)
    return path


def train_bundle(data: Path, out: Path, leads: int, *extra: str) -> Path:
    """Train the tiny bundle of ``leads`` leads on ``data`` into ``out`` with the CLI."""
    code = main(["train", "--data", str(data), *LEADS_DATA[leads], *TINY, "--out", str(out),
                 *extra])
    assert code == 0, f"oceanlab train exited {code}"
    return out
