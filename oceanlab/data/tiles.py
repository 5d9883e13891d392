"""Cutting a (time, y, x) temperature field into tiles: the ocean Dataset of a file.

A tile is written as text (``DataSpec.tile``, CLI ``--tile``): ``auto`` (``choose_tile``: the
whole grid when it is small, else the paper's 50x50 cells where the grid holds them),
``whole`` (the whole grid as one region; ``0`` says the same), ``N`` (N x N cells) or ``NxM``
(N cells north-south by M east-west). ``parse_tile`` gives the canonical form ("auto",
"whole" or "NxM"); ``tile_shape`` the (y, x) cells it gives on a grid.
"""

from __future__ import annotations

import re

import numpy as np
import xarray as xr

WATER_FINITE_FRACTION = 0.9  # a cell is water when finite in at least this share of frames
MIN_TILE = 4  # the fewest cells on a side of a region (a 3x3 convolution and a glider's moves)
PAPER_TILE = 50  # the paper's tiles: 50x50 cells
WHOLE_GRID_CELLS = 64 * 64  # ``auto`` keeps a grid of at most this many cells whole
AUTO, WHOLE = "auto", "whole"


def parse_tile(value) -> str:
    """The canonical tile text of ``value``: "auto", "whole" or "NxM" (cells y by x).

    Accepts those texts (``N`` for N x N, ``0`` for whole, any case and spaces around ``x``),
    an int (0: whole) or a pair of ints (a manifest's list). ValueError on anything else."""
    if isinstance(value, (list, tuple)) and len(value) == 2:
        value = f"{value[0]}x{value[1]}"
    elif isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        value = str(int(value))
    text = str(value).strip().lower()
    if text in (AUTO, WHOLE):
        return text
    if text == "0":
        return WHOLE
    found = re.fullmatch(r"(\d+)(?:\s*x\s*(\d+))?", text)
    if found is None:
        raise ValueError(f"tile {value!r}: use auto, whole, N (N x N cells) or NxM (N cells "
                         "north-south by M east-west, e.g. 13x19)")
    ny = int(found.group(1))
    nx = int(found.group(2) or ny)
    if min(ny, nx) < MIN_TILE:
        raise ValueError(f"tile {ny}x{nx}: a tile is at least {MIN_TILE} cells on a side; use "
                         f"--tile whole for the whole grid as one region")
    return f"{ny}x{nx}"


def choose_tile(ny: int, nx: int) -> tuple[int, int]:
    """The tile ``auto`` cuts a grid of ``ny`` x ``nx`` cells into, as (y, x) cells: the whole
    grid when it has at most ``WHOLE_GRID_CELLS`` cells, else tiles of the paper's 50 cells
    on each side the grid holds them (the grid's full side where it is shorter)."""
    if ny * nx <= WHOLE_GRID_CELLS:
        return ny, nx
    return min(ny, PAPER_TILE), min(nx, PAPER_TILE)


def tile_shape(tile, ny: int, nx: int) -> tuple[int, int]:
    """(y, x) cells of ``tile`` (any form ``parse_tile`` reads) on a grid of ``ny`` x ``nx``
    cells; ValueError when the grid is too small for a region or the tile larger than it."""
    tile = parse_tile(tile)
    if min(ny, nx) < MIN_TILE:
        raise ValueError(f"the grid of {ny}x{nx} cells is too small: a region needs at least "
                         f"{MIN_TILE} cells on a side")
    if tile == AUTO:
        return choose_tile(ny, nx)
    if tile == WHOLE:
        return ny, nx
    ty, tx = (int(n) for n in tile.split("x"))
    if ty > ny or tx > nx:
        raise ValueError(f"tile {ty}x{tx} is larger than the grid ({ny}x{nx} cells); use a "
                         f"tile of at most {ny}x{nx} cells, or --tile whole (the whole grid "
                         "as one region) or --tile auto")
    return ty, tx


def describe_tiles(tile, shape: tuple[int, int], grid: tuple[int, int], regions: int) -> str:
    """In words: how ``tile`` (as asked) cut a grid of ``grid`` cells into ``regions``
    regions of ``shape`` cells, e.g. "the whole grid (13x57 cells) as one region (--tile
    auto)"."""
    asked = parse_tile(tile)
    if shape == grid:
        cut = f"the whole grid ({grid[0]}x{grid[1]} cells) as one region"
    else:
        cut = (f"tiles of {shape[0]}x{shape[1]} cells from the {grid[0]}x{grid[1]} grid: "
               f"{regions} region{'s' * (regions != 1)} kept")
    return f"{cut} (--tile {asked})"


def to_ocean(da: xr.DataArray, tile="auto", min_water: float = 0.2,
             name: str = "file") -> xr.Dataset:
    """Cut a (time, y, x) degC DataArray into non-overlapping tiles of ``tile`` (see
    ``parse_tile``; default ``auto``).

    A cell is water when finite in at least 90% of frames; the remaining gaps on water are
    filled by linear interpolation in time (nearest frame at the ends). Tiles with less than
    ``min_water`` water are dropped. Returns an ocean Dataset with regions ``{name}-r{i}-c{j}``
    (``{name}-r0-c0`` for the whole grid); ``sst`` keeps the DataArray's attrs and ``time``
    its coordinate's; the attrs ``tile`` (the "NxM" cut), ``tile_asked`` and ``grid`` ("NxM"
    of the whole field) say how it was cut.
    """
    if da.dims != ("time", "y", "x") or "lat" not in da.coords or "lon" not in da.coords:
        raise ValueError(f"to_ocean needs a (time, y, x) DataArray with lat/lon coords, "
                         f"got dims {da.dims}")
    n_time, ny, nx = da.shape
    ty, tx = tile_shape(tile, ny, nx)
    values = np.asarray(da.values, dtype=np.float32)
    water = np.isfinite(values).mean(axis=0) >= WATER_FINITE_FRACTION
    filled = _fill_gaps(values, water, da["time"].values)
    lat, lon = da["lat"].values, da["lon"].values

    cells = {(i, j): (slice(i * ty, (i + 1) * ty), slice(j * tx, (j + 1) * tx))
             for i in range(ny // ty) for j in range(nx // tx)}
    shares = {key: float(water[c].mean()) for key, c in cells.items()}
    kept = [key for key, share in shares.items() if share > 0 and share >= min_water]
    if not kept:
        best = max(shares.values())
        raise ValueError(
            f"all tiles are land/NaN: no {ty}x{tx} tile of the {ny}x{nx} grid has at least "
            f"{min_water:.0%} water (cells finite in {WATER_FINITE_FRACTION:.0%} of frames); "
            f"the wettest has {best:.0%}" + (f", so min_water={np.floor(best * 100) / 100:g} "
                                             "(CLI --min-water) would keep it" if best > 0 else ""))
    names = [f"{name}-r{i}-c{j}" for i, j in kept]
    tiles = [cells[key] for key in kept]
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
        attrs={"source": str(da.attrs.get("source_file", name)), "tile": f"{ty}x{tx}",
               "tile_asked": parse_tile(tile), "grid": f"{ny}x{nx}"},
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
