"""A small sample file to try the own-data path on: a monthly CF analysis of 54 months on an
18x20 grid (one 16x16 tile with an island, a coast to the east), as CMIP ``ts``-style products
come: Kelvin packed in int16 with a fill value on land, latitudes north to south, 0..360
longitudes crossing the dateline, mid-month times with bounds. ``oceanlab data sample`` writes
it; the tests write the same file (tests/flavours.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

NY, NX = 18, 20
DAY = np.timedelta64(1, "D")


def water_mask(ny: int = NY, nx: int = NX) -> np.ndarray:
    """(y, x) True on water: land is a 3x3 island inside the tile and the 3 easternmost columns."""
    water = np.ones((ny, nx), bool)
    water[5:8, 3:6] = False
    water[:, -3:] = False
    return water


def surface_field(days: np.ndarray, ny: int = NY, nx: int = NX, seed: int = 0) -> np.ndarray:
    """(time, y, x) degC at ``days`` (days since Jan 1): a seasonal cycle peaking late August,
    a north-south gradient, a wave drifting east and 0.05 degC noise; NaN on land."""
    rng = np.random.default_rng(seed)
    t = np.asarray(days, dtype=np.float64)[:, None, None]
    y, x = np.mgrid[0:ny, 0:nx]
    noise = 0.05 * rng.normal(size=(len(t), ny, nx))
    field = (16.0 - 0.15 * y + 2.5 * np.cos(2 * np.pi * (t - 235.0) / 365.25)
             + 0.6 * np.sin(0.5 * x + 0.3 * y - 0.2 * t) + noise)
    return np.where(water_mask(ny, nx), field, np.nan)


def days_of_year(times: np.ndarray) -> np.ndarray:
    """Days since Jan 1 of each datetime64 time."""
    return (times - times.astype("datetime64[Y]")) / DAY


def write_monthly_sample(path: str | Path, n_time: int = 54) -> tuple[Path, np.ndarray, np.ndarray]:
    """Write the sample to ``path``; returns the path, the (time, y, x) degC written (y
    growing northwards, NaN on land) and the mid-month times."""
    starts = np.datetime64("2010-01", "M") + np.arange(n_time + 1)
    edges = starts.astype("datetime64[ns]")
    times = edges[:-1] + (edges[1:] - edges[:-1]) // 2
    celsius = surface_field(days_of_year(times))
    lat = -10.0 + 0.5 * np.arange(NY)
    lon = 175.25 + 0.5 * np.arange(NX)
    kelvin = (celsius + 273.15)[:, ::-1]  # stored north to south
    ds = xr.Dataset(
        {"ts": (("time", "lat", "lon"), kelvin,
                {"standard_name": "surface_temperature", "long_name": "Surface Temperature",
                 "units": "K", "cell_methods": "area: mean where sea time: mean",
                 "comment": "skin temperature over the ocean"}),
         "time_bnds": (("time", "bnds"), np.stack([edges[:-1], edges[1:]], axis=1)),
         "lat_bnds": (("lat", "bnds"), np.stack([lat - 0.25, lat + 0.25], axis=1)[::-1]),
         "lon_bnds": (("lon", "bnds"), np.stack([lon - 0.25, lon + 0.25], axis=1))},
        coords={"time": ("time", times, {"bounds": "time_bnds", "standard_name": "time",
                                         "axis": "T"}),
                "lat": ("lat", lat[::-1], {"units": "degrees_north", "standard_name": "latitude",
                                           "bounds": "lat_bnds", "axis": "Y"}),
                "lon": ("lon", lon, {"units": "degrees_east", "standard_name": "longitude",
                                     "bounds": "lon_bnds", "axis": "X"})},
        attrs={"Conventions": "CF-1.7", "title": "oceanlab sample: monthly surface temperature "
                                                 "analysis (made up)"},
    )
    time_units = {"units": "days since 1850-01-01", "calendar": "standard", "dtype": "float64"}
    path = Path(path)
    ds.to_netcdf(path, engine="h5netcdf", encoding={
        "ts": {"dtype": "int16", "scale_factor": 0.01, "add_offset": 273.15,
               "_FillValue": np.int16(-32767)},
        "time": time_units, "time_bnds": time_units})
    return path, celsius, times
