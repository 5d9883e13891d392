"""Real data: open a CF-NetCDF temperature file and cut it into tiles (an ocean Dataset).

``open_temperature`` reads any file xarray reads and returns ``(time, y, x)`` float32 degC with
NaN land and 2-D ``lat``/``lon`` coords (longitudes in -180..180). It finds the temperature
variable and its time / latitude / longitude / depth axes by CF attributes (cf_xarray, which
also guesses from common names), then by the names below; any of them can be named instead.
Flavours it knows: SST products (``sst``, ``analysed_sst``, ...; Kelvin converted; packing and
fill values decoded by xarray; a land mask variable applied), regridded OurOcean ROMS (``temp``,
1-D ``lat``/``lon``, a depth axis) and native ROMS (``ocean_time``, ``lat_rho``/``lon_rho``,
``mask_rho``, ``s_rho``). The surface is the vertical level whose coordinate is nearest 0
(depth 0 m, or the last ``s_rho`` level).

``to_ocean`` cuts that array into non-overlapping ``tile x tile`` regions.
"""

from __future__ import annotations

import re
from pathlib import Path

import cf_xarray  # noqa: F401  (registers the ``.cf`` accessor)
import numpy as np
import xarray as xr

TEMPERATURE_STANDARD_NAMES = (
    "sea_surface_temperature",
    "sea_water_temperature",
    "sea_surface_foundation_temperature",
    "sea_surface_subskin_temperature",
    "sea_surface_skin_temperature",
    "sea_water_potential_temperature",
)
TEMPERATURE_NAMES = ("sst", "analysed_sst", "sea_surface_temperature", "temp", "temperature",
                     "thetao", "votemper", "water_temp")
TIME_NAMES = ("time", "ocean_time", "t", "valid_time", "date")
LAT_NAMES = ("lat", "latitude", "lat_rho", "nav_lat")
LON_NAMES = ("lon", "longitude", "lon_rho", "nav_lon")
DEPTH_NAMES = ("depth", "s_rho", "z", "lev", "level", "deptht", "zlev", "st_ocean")
# Mask variables whose convention is not declared by standard_name or flag_meanings.
WATER_IS_ONE = ("mask", "mask_rho", "sea_mask", "water_mask", "lsmask", "tmask")
LAND_IS_ONE = ("lsm", "land_sea_mask", "land_mask", "landmask")

CELSIUS = {"degc", "celsius", "deg c", "degree c", "degrees c", "degree celsius",
           "degrees celsius", "deg celsius", "degreec", "degreesc", "c"}
KELVIN = {"k", "kelvin", "kelvins", "degk", "deg k", "degree k", "degrees k", "degree kelvin",
          "degrees kelvin"}
SEA_TEMPERATURE_RANGE = (-5.0, 50.0)  # degC; anything outside means wrong units or fill values
WATER_FINITE_FRACTION = 0.9  # a cell is water when finite in at least this share of frames
MIN_TILE = 16


def open_temperature(path, var: str | None = None, time: str | None = None,
                     lat: str | None = None, lon: str | None = None, depth: str | None = None,
                     min_frames: int = 20, units: str | None = None,
                     mask: str | bool | None = None) -> xr.DataArray:
    """Read the surface temperature of a NetCDF file: (time, y, x) float32 degC, NaN land.

    var/time/lat/lon/depth name the variable and coordinates when guessing is not wanted;
    units overrides the variable's ``units`` attribute; mask names the land mask variable
    (None: find one, False: apply none). Raises FileNotFoundError for a missing file and a
    ValueError that says what is wrong for anything that cannot be used.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder, not a NetCDF file")
    try:
        ds = xr.open_dataset(path)
    except Exception as err:  # xarray raises many kinds for files it cannot read
        raise ValueError(f"xarray could not read {path} as NetCDF ({_first_sentence(err)})"
                         ) from None
    with ds:
        try:
            da = select_temperature(ds, var=var, time=time, lat=lat, lon=lon, depth=depth,
                                    min_frames=min_frames, units=units, mask=mask)
        except (OSError, RuntimeError) as err:  # e.g. a truncated file fails when data is read
            raise ValueError(f"xarray could not read the data in {path} "
                             f"({_first_sentence(err)})") from None
    da.attrs["source"] = str(path)
    return da


def select_temperature(ds: xr.Dataset, var: str | None = None, time: str | None = None,
                       lat: str | None = None, lon: str | None = None, depth: str | None = None,
                       min_frames: int = 20, units: str | None = None,
                       mask: str | bool | None = None) -> xr.DataArray:
    """``open_temperature`` for a Dataset already open (e.g. a subset of a large file).

    Longitudes keep the file's order (a grid across the dateline stays contiguous); 1-D
    latitudes stored north to south are flipped so that y grows northwards.
    """
    guessed = ds.cf.guess_coord_axis()
    var = var or _find_variable(guessed)
    if var not in ds.variables:
        raise ValueError(f"no variable {var!r}; the file has {sorted(map(str, ds.data_vars))}")
    field = ds[var]
    time = time or _find_coord(guessed, field, "time", "T", TIME_NAMES, ndim=(1,))
    if time is None:
        raise ValueError(f"no time axis in {var!r} (dims {field.dims}); "
                         "name it with time=... (CLI --time)")
    lat = lat or _find_coord(guessed, field, "latitude", "Y", LAT_NAMES, ndim=(1, 2))
    lon = lon or _find_coord(guessed, field, "longitude", "X", LON_NAMES, ndim=(1, 2))
    if lat is None or lon is None:
        raise ValueError(f"no latitude/longitude for {var!r} (dims {field.dims}); "
                         "name them with lat=... lon=... (CLI --lat --lon)")
    time_dim = _only_dim(ds, time, field)
    y_dim, x_dim = _horizontal_dims(ds, lat, lon, field)
    times = _check_times(ds[time].values, time, min_frames)

    if mask is not False:
        water = _water_mask(ds, mask or _find_mask(ds, field), field)
        if water is not None:
            field = field.where(water)
    field = _surface(ds, guessed, field, depth, keep=(time_dim, y_dim, x_dim))
    field = field.transpose(time_dim, y_dim, x_dim)

    celsius = _to_celsius(field.values.astype(np.float32, copy=False),
                          units or field.attrs.get("units"), var)
    lat2d, lon2d = _lat_lon_2d(ds[lat].values, ds[lon].values, ds[lat].ndim)
    if ds[lat].ndim == 1 and len(lat2d) > 1 and (np.diff(lat2d[:, 0]) < 0).all():
        celsius = np.ascontiguousarray(celsius[:, ::-1])  # north-up file: y grows northwards
        lat2d, lon2d = lat2d[::-1], lon2d[::-1]
    return xr.DataArray(
        celsius,
        dims=("time", "y", "x"),
        coords={
            "time": times,
            "lat": (("y", "x"), lat2d, {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": (("y", "x"), lon2d, {"units": "degrees_east", "standard_name": "longitude"}),
        },
        name="sst",
        attrs={"units": "degC", "standard_name": "sea_surface_temperature",
               "long_name": "sea surface temperature", "source_variable": var},
    )


def to_ocean(da: xr.DataArray, tile: int = 50, min_water: float = 0.2,
             name: str = "file") -> xr.Dataset:
    """Cut a (time, y, x) degC DataArray into non-overlapping ``tile x tile`` regions.

    A cell is water when finite in at least 90% of frames; the remaining gaps on water are
    filled by linear interpolation in time (nearest frame at the ends). Tiles with less than
    ``min_water`` water are dropped. Returns an ocean Dataset with regions ``{name}-r{i}-c{j}``.
    """
    if da.dims != ("time", "y", "x") or "lat" not in da.coords or "lon" not in da.coords:
        raise ValueError(f"to_ocean needs a (time, y, x) DataArray with lat/lon coords, "
                         f"got dims {da.dims}")
    if tile < MIN_TILE:
        raise ValueError(f"tile must be at least {MIN_TILE} cells, got {tile}")
    n_time, ny, nx = da.shape
    if tile > ny or tile > nx:
        raise ValueError(f"tile {tile}x{tile} is larger than the grid ({ny}x{nx} cells); "
                         f"use a tile of at most {min(ny, nx)}")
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
        raise ValueError(
            f"all tiles are land/NaN: no {tile}x{tile} tile of the {ny}x{nx} grid has at least "
            f"{min_water:.0%} water (cells finite in {WATER_FINITE_FRACTION:.0%} of frames)")
    return xr.Dataset(
        {
            "sst": (("region", "time", "y", "x"), np.stack([filled[:, y, x] for y, x in tiles]),
                    {"units": "degC", "standard_name": "sea_surface_temperature"}),
            "mask": (("region", "y", "x"), np.stack([water[y, x] for y, x in tiles])),
        },
        coords={
            "region": names,
            "time": da["time"].values,
            "lat": (("region", "y", "x"), np.stack([lat[y, x] for y, x in tiles]),
                    {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": (("region", "y", "x"), np.stack([lon[y, x] for y, x in tiles]),
                    {"units": "degrees_east", "standard_name": "longitude"}),
        },
        attrs={"source": str(da.attrs.get("source", name)), "tile": tile},
    )


def open_ocean(path, tile: int = 50, min_water: float = 0.2, **kwargs) -> xr.Dataset:
    """``to_ocean(open_temperature(path, **kwargs))``, regions named after the file."""
    da = open_temperature(path, **kwargs)
    return to_ocean(da, tile=tile, min_water=min_water, name=Path(path).stem)


def _first_sentence(err: Exception) -> str:
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return text.split(". ")[0]


def _find_variable(ds: xr.Dataset) -> str:
    """The temperature variable: by CF standard_name, else by common name; never a guess."""
    fields = {str(n): v for n, v in ds.data_vars.items() if v.ndim >= 3}
    by_standard = [n for n, v in fields.items()
                   if v.attrs.get("standard_name") in TEMPERATURE_STANDARD_NAMES]
    by_name = [n for n in fields if n.lower() in TEMPERATURE_NAMES]
    for found in (by_standard, by_name):
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise ValueError(f"several temperature variables {found}; name one with var=... "
                             "(CLI --var)")
    raise ValueError(f"no temperature variable found (no CF standard_name "
                     f"sea_surface_temperature/sea_water_temperature, no variable named "
                     f"{'/'.join(TEMPERATURE_NAMES[:5])}); the file has {sorted(fields)} "
                     "(variables with 3+ dims); name one with var=... (CLI --var)")


def _find_coord(ds: xr.Dataset, field: xr.DataArray, key: str, axis: str,
                names: tuple[str, ...], ndim: tuple[int, ...]) -> str | None:
    """A coordinate of ``field`` found by CF key/axis, then by name; None when there is none."""
    def fits(name):
        v = ds[name]
        return v.ndim in ndim and set(v.dims) <= set(field.dims)

    for candidates in (ds.cf.coordinates.get(key, []) + ds.cf.axes.get(axis, []),
                       [n for n in ds.variables if str(n).lower() in names]):
        found = list(dict.fromkeys(n for n in candidates if fits(n)))
        if len(found) > 1:
            found = [n for n in found if n in field.coords] or found
        if len(found) > 1 and len({ds[n].dims for n in found}) == 1:
            found = [n for n in found if (n,) == ds[n].dims] or found[:1]  # one axis, many labels
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            param = {"time": "time", "latitude": "lat", "longitude": "lon"}.get(key, "depth")
            raise ValueError(f"several {key} coordinates {found}; name one with {param}=... "
                             f"(CLI --{param})")
    if key == "time":
        dated = [n for n, v in ds.coords.items() if v.dtype.kind == "M" and fits(n)]
        return dated[0] if len(dated) == 1 else None
    return None


def _only_dim(ds: xr.Dataset, time: str, field: xr.DataArray) -> str:
    if time not in ds.variables:
        raise ValueError(f"no time coordinate {time!r} in the file")
    dims = ds[time].dims
    if len(dims) != 1 or dims[0] not in field.dims:
        raise ValueError(f"time coordinate {time!r} (dims {dims}) is not an axis of the field "
                         f"(dims {field.dims})")
    return dims[0]


def _horizontal_dims(ds: xr.Dataset, lat: str, lon: str, field: xr.DataArray) -> tuple[str, str]:
    """(y_dim, x_dim) of the field: from 1-D lat and lon, or from the dims of 2-D lat."""
    for name in (lat, lon):
        if name not in ds.variables:
            raise ValueError(f"no coordinate {name!r} in the file")
    la, lo = ds[lat], ds[lon]
    if la.ndim != lo.ndim or la.ndim not in (1, 2):
        raise ValueError(f"lat {lat!r} {la.dims} and lon {lon!r} {lo.dims} must both be 1-D or 2-D")
    dims = (la.dims[0], lo.dims[0]) if la.ndim == 1 else la.dims
    if la.ndim == 2 and lo.dims != la.dims:
        raise ValueError(f"lat {lat!r} {la.dims} and lon {lon!r} {lo.dims} differ in dims")
    if dims[0] == dims[1] or not set(dims) <= set(field.dims):
        raise ValueError(f"lat/lon dims {dims} are not two axes of the field (dims {field.dims})")
    return dims


def _check_times(values: np.ndarray, name: str, min_frames: int) -> np.ndarray:
    """datetime64[ns] times, increasing, unique, at least ``min_frames`` of them.

    Model calendars (noleap, 360_day) map onto standard dates; impossible ones are refused.
    """
    if values.dtype == object:
        try:
            values = xr.CFTimeIndex(values).to_datetimeindex(unsafe=True, time_unit="ns").values
        except (TypeError, ValueError) as err:
            raise ValueError(f"time axis {name!r} could not be read as dates ({err})") from None
    if values.dtype.kind != "M":
        raise ValueError(f"time axis {name!r} holds {values.dtype} values, not dates: give it "
                         "CF units such as 'hours since 2014-01-01'")
    times = values.astype("datetime64[ns]")
    if np.isnat(times).any():
        raise ValueError(f"time axis {name!r} has missing (NaT) times")
    if len(times) < min_frames:
        raise ValueError(f"only {len(times)} frames on time axis {name!r}; need at least "
                         f"{min_frames}")
    unique, counts = np.unique(times, return_counts=True)
    if (counts > 1).any():
        repeated = [str(t)[:19] for t in unique[counts > 1][:3]]
        raise ValueError(f"duplicate times on {name!r}: {', '.join(repeated)} "
                         f"({int((counts > 1).sum())} repeated)")
    backwards = np.flatnonzero(np.diff(times) < np.timedelta64(0, "ns"))
    if backwards.size:
        k = int(backwards[0])
        raise ValueError(f"times on {name!r} are not increasing: frame {k + 1} "
                         f"({str(times[k + 1])[:19]}) comes after {str(times[k])[:19]} "
                         f"({backwards.size} step(s) backwards)")
    return times


def _find_mask(ds: xr.Dataset, field: xr.DataArray) -> str | None:
    """A land/sea mask variable on the field's grid, by standard_name or name."""
    names = WATER_IS_ONE + LAND_IS_ONE
    for n, v in ds.variables.items():
        fits = 0 < v.ndim <= field.ndim and set(v.dims) <= set(field.dims) and n != field.name
        if fits and (str(n).lower() in names or v.attrs.get("standard_name") in
                     ("land_binary_mask", "sea_binary_mask")):
            return str(n)
    return None


def _water_mask(ds: xr.Dataset, name: str | None, field: xr.DataArray) -> xr.DataArray | None:
    """True on water, from a mask variable: flag_meanings, standard_name, or name convention."""
    if name is None:
        return None
    if name not in ds.variables:
        raise ValueError(f"no mask variable {name!r} in the file")
    m = ds[name]
    if not set(m.dims) <= set(field.dims):
        raise ValueError(f"mask {name!r} has dims {m.dims}, not a subset of the field's "
                         f"{field.dims}")
    values = m.values.astype(np.float64)
    valid = np.isfinite(values)
    ints = np.where(valid, values, 0).astype(np.int64)
    meanings = m.attrs.get("flag_meanings", "").split()
    if meanings:
        is_water = [("water" in w or "sea" in w or "ocean" in w) and "ice" not in w
                    and "land" not in w for w in meanings]
        if "flag_masks" in m.attrs:
            bits = np.atleast_1d(m.attrs["flag_masks"]).astype(np.int64)
            water_bits = int(np.bitwise_or.reduce(bits[is_water])) if any(is_water) else 0
            land_bits = int(np.bitwise_or.reduce(bits[["land" in w for w in meanings]], initial=0))
            water = ((ints & water_bits) != 0) & ((ints & land_bits) == 0)
        else:
            flags = np.atleast_1d(m.attrs.get("flag_values", np.arange(len(meanings))))
            water = np.isin(ints, flags[is_water].astype(np.int64))
    elif m.attrs.get("standard_name") == "land_binary_mask" or name.lower() in LAND_IS_ONE:
        water = values < 0.5
    else:
        water = values >= 0.5
    return xr.DataArray(water & valid, dims=m.dims)


def _surface(ds: xr.Dataset, guessed: xr.Dataset, field: xr.DataArray, depth: str | None,
             keep: tuple[str, str, str]) -> xr.DataArray:
    """Select the level nearest 0 on the vertical axis; squeeze other length-1 axes."""
    extra = [d for d in field.dims if d not in keep]
    if depth is None:
        found = _find_coord(guessed, field, "vertical", "Z", DEPTH_NAMES, ndim=(1,))
        vertical = [ds[found].dims[0]] if found else [d for d in extra if d.lower() in DEPTH_NAMES]
        depth = vertical[0] if vertical and vertical[0] in extra else None
    elif depth in ds.variables and ds[depth].ndim == 1:
        depth = ds[depth].dims[0]
    if depth is not None:
        if depth not in extra:
            raise ValueError(f"depth axis {depth!r} is not an axis of the field (dims "
                             f"{field.dims})")
        levels = ds[depth].values if depth in ds.variables else None
        if levels is not None and np.issubdtype(levels.dtype, np.number):
            level = int(np.nanargmin(np.abs(levels)))
        else:
            level = field.sizes[depth] - 1 if depth.lower().startswith("s_") else 0
        field = field.isel({depth: level})
    for d in [d for d in field.dims if d not in keep]:
        if field.sizes[d] != 1:
            raise ValueError(f"the field has an extra axis {d!r} of size {field.sizes[d]}; "
                             "name the vertical axis with depth=... or select one level first")
        field = field.isel({d: 0})
    return field


def _to_celsius(values: np.ndarray, units: str | None, var: str) -> np.ndarray:
    """Values in degC from degC or Kelvin; checks they look like sea temperatures."""
    if not units:
        raise ValueError(f"{var!r} has no units attribute; set it in the file (units='degC' or "
                         "'K') or pass units=... (CLI --units)")
    key = re.sub(r"[\s_\-]+", " ", units.strip().lower().replace("°", "deg")).strip()
    if key in CELSIUS:
        celsius = values
    elif key in KELVIN:
        celsius = values - np.float32(273.15)
    else:
        raise ValueError(f"unknown temperature units {units!r} on {var!r}; expected degC or K "
                         "(pass units=... / CLI --units to override)")
    water = celsius[np.isfinite(celsius)]
    if water.size == 0:
        raise ValueError(f"{var!r} is all NaN (fill values or land everywhere, after the mask)")
    lo, hi = float(water.min()), float(water.max())
    if lo < SEA_TEMPERATURE_RANGE[0] or hi > SEA_TEMPERATURE_RANGE[1]:
        raise ValueError(f"{var!r} ranges {lo:.2f}..{hi:.2f} degC with units {units!r}, not sea "
                         "temperatures; check the units (units=...) and the fill value")
    return celsius


def _lat_lon_2d(lat: np.ndarray, lon: np.ndarray, ndim: int) -> tuple[np.ndarray, np.ndarray]:
    """(y, x) lat and lon, longitudes wrapped into -180..180."""
    lat, lon = lat.astype(np.float64), (lon.astype(np.float64) + 180.0) % 360.0 - 180.0
    if ndim == 1:
        lon, lat = np.meshgrid(lon, lat)
    return lat, lon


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
