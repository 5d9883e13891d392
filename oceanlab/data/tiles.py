"""Cutting a (time, y, x) temperature field into tiles: the ocean Dataset of a file."""

from __future__ import annotations

import numpy as np
import xarray as xr

WATER_FINITE_FRACTION = 0.9  # a cell is water when finite in at least this share of frames
MIN_TILE = 16


def to_ocean(da: xr.DataArray, tile: int = 50, min_water: float = 0.2,
             name: str = "file") -> xr.Dataset:
    """Cut a (time, y, x) degC DataArray into non-overlapping ``tile x tile`` regions.

    A cell is water when finite in at least 90% of frames; the remaining gaps on water are
    filled by linear interpolation in time (nearest frame at the ends). Tiles with less than
    ``min_water`` water are dropped. Returns an ocean Dataset with regions ``{name}-r{i}-c{j}``;
    ``sst`` keeps the DataArray's attrs and ``time`` its coordinate's.
    """
    if da.dims != ("time", "y", "x") or "lat" not in da.coords or "lon" not in da.coords:
        raise ValueError(f"to_ocean needs a (time, y, x) DataArray with lat/lon coords, "
                         f"got dims {da.dims}")
    if tile < MIN_TILE:
        raise ValueError(f"tile must be at least {MIN_TILE} cells, got {tile}")
    n_time, ny, nx = da.shape
    if tile > ny or tile > nx:
        fits = (f"use a tile of {MIN_TILE} to {min(ny, nx)} cells" if min(ny, nx) >= MIN_TILE
                else f"tiles are at least {MIN_TILE} cells, so this grid is too small to tile")
        raise ValueError(f"tile {tile}x{tile} is larger than the grid ({ny}x{nx} cells); {fits}")
    values = np.asarray(da.values, dtype=np.float32)
    water = np.isfinite(values).mean(axis=0) >= WATER_FINITE_FRACTION
    filled = _fill_gaps(values, water, da["time"].values)
    lat, lon = da["lat"].values, da["lon"].values

    names, tiles = [], []
    for i in range(ny // tile):
        for j in range(nx // tile):
            cells = (slice(i * tile, (i + 1) * tile), slice(j * tile, (j + 1) * tile))
            share = water[cells].mean()
            if share > 0 and share >= min_water:
                names.append(f"{name}-r{i}-c{j}")
                tiles.append(cells)
    if not tiles:
        best = max(water[i * tile:(i + 1) * tile, j * tile:(j + 1) * tile].mean()
                   for i in range(ny // tile) for j in range(nx // tile))
        raise ValueError(
            f"all tiles are land/NaN: no {tile}x{tile} tile of the {ny}x{nx} grid has at least "
            f"{min_water:.0%} water (cells finite in {WATER_FINITE_FRACTION:.0%} of frames); "
            f"the wettest has {best:.0%}" + (f", so min_water={np.floor(best * 100) / 100:g} "
                                             "(CLI --min-water) would keep it" if best > 0 else ""))
    base = {} if da.attrs.get("anomaly") else {"standard_name": "sea_surface_temperature"}
    sst_attrs = base | {k: v for k, v in da.attrs.items() if k != "source_file"}
    return xr.Dataset(
        {
            "sst": (("region", "time", "y", "x"), np.stack([filled[:, y, x] for y, x in tiles]),
                    sst_attrs | {"units": "degC"}),
            "mask": (("region", "y", "x"), np.stack([water[y, x] for y, x in tiles])),
        },
        coords={
            "region": names,
            "time": ("time", da["time"].values, dict(da["time"].attrs)),
            "lat": (("region", "y", "x"), np.stack([lat[y, x] for y, x in tiles]),
                    {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": (("region", "y", "x"), np.stack([lon[y, x] for y, x in tiles]),
                    {"units": "degrees_east", "standard_name": "longitude"}),
        },
        attrs={"source": str(da.attrs.get("source_file", name)), "tile": tile},
    )


def _fill_gaps(values: np.ndarray, water: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Fill NaN on water cells by linear interpolation in time (nearest at the ends); land NaN."""
    out = np.where(water, values, np.float32(np.nan))
    t = (times - times[0]).astype("timedelta64[s]").astype(np.float64)
    gappy = water & np.isnan(out).any(axis=0)
    for y, x in np.argwhere(gappy):
        series = out[:, y, x]
        good = np.isfinite(series)
        out[:, y, x] = np.interp(t, t[good], series[good])
    return out
