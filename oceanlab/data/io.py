"""Real data: open a CF-NetCDF temperature file and cut it into tiles (an ocean Dataset).

``open_temperature`` reads any file xarray reads and returns ``(time, y, x)`` float32 degC with
NaN land and 2-D ``lat``/``lon`` coords (longitudes in -180..180). It finds the temperature
variable and its time / latitude / longitude / depth axes by CF attributes (cf_xarray, which
also guesses from common names), then by the names below; any of them can be named instead.

- The variable: a CF ``standard_name`` of sea or surface temperature, else a common name
  (``sst``, ``analysed_sst``, ``tos``, ``thetao``, ``votemper``, ``temp``, ...), else the one
  float field of 3+ dims with a time axis. Bounds variables (named by a ``bounds`` attribute,
  or ending ``_bnds``/``_bounds``) and coordinates are never candidates.
- Anomalies: a variable whose name, long_name or standard_name says anomaly is refused as a
  temperature unless ``anomaly=True``, which reads it as an anomaly field (K or degC
  differences, no Kelvin offset) and marks the result with ``attrs["anomaly"] = 1``.
- Times: CF time units in any calendar; model calendars (noleap, 360_day, all_leap, julian)
  become datetime64[ns] by the rules of ``oceanlab.data.calendars``, the calendar and the rule
  kept in the time coordinate's attrs. A time axis without CF units is refused with the names
  of the coordinates on the field's axes that have them (e.g. NEMO's ``time_centered``).
- Units: degC (``C``, ``Celsius``, ...) or Kelvin (converted), from the variable's ``units``,
  else from a global ``units`` attribute (a hint the values must confirm: they must look like
  sea temperatures in it); packing and fill values decoded by xarray; a land mask
  variable applied. The surface is the vertical level whose coordinate is nearest 0 (depth
  0 m, or the last ``s_rho`` level of native ROMS).
- Attributes: the file's variable attributes are kept, except those describing the stored
  numbers or other variables (valid_min, scale_factor, bounds, names starting ``_``, ...);
  ``units`` becomes degC (the units read from, in ``source_units``) and an absolute
  temperature's ``standard_name`` sea_surface_temperature (the file's in
  ``source_standard_name``).

Flavours it knows: SST products and analyses (packed Kelvin, 0..360 longitudes), OISST-style
anomalies, NEMO output (``time_counter``/``time_centered``, ``nav_lat``/``nav_lon``,
``deptht``), climate-model calendars, regridded OurOcean ROMS (``temp``, 1-D ``lat``/``lon``,
a depth axis) and native ROMS (``ocean_time``, ``lat_rho``/``lon_rho``, ``mask_rho``,
``s_rho``).

``to_ocean`` (from ``oceanlab.data.tiles``) cuts that array into non-overlapping tiles (``auto``:
the whole grid when it is small, ``whole``, ``N`` or ``NxM`` cells); ``write_ocean`` stores the
result, and ``open_ocean`` reads such an ocean file back as it is; ``file_times`` reads only
the times. The finding itself is in ``oceanlab.data.cf``.
"""

from __future__ import annotations

from pathlib import Path

import cf_xarray  # noqa: F401  (registers the ``.cf`` accessor)
import numpy as np
import xarray as xr

from oceanlab import atomic
from oceanlab.data.cf import (
    LAT_NAMES,
    LON_NAMES,
    TIME_NAMES,
    check_variable,
    field_attrs,
    find_coord,
    find_mask,
    find_variable,
    horizontal_dims,
    lat_lon_2d,
    read_times,
    surface,
    time_axis_dim,
    to_celsius,
    units_of,
    water_mask,
)
from oceanlab.data.tiles import to_ocean


def open_temperature(path, var: str | None = None, time: str | None = None,
                     lat: str | None = None, lon: str | None = None, depth: str | None = None,
                     min_frames: int = 20, units: str | None = None,
                     mask: str | bool | None = None, anomaly: bool = False) -> xr.DataArray:
    """Read the surface temperature of a NetCDF file: (time, y, x) float32 degC, NaN land.

    var/time/lat/lon/depth name the variable and coordinates when guessing is not wanted;
    units overrides the variable's ``units`` attribute; mask names the land mask variable
    (None: find one, False: apply none); anomaly: the variable is a temperature anomaly.
    Raises FileNotFoundError for a missing file and a ValueError that says what is wrong for
    anything that cannot be used.
    """
    with _open_dataset(path) as ds:
        da = _read(ds, path, var=var, time=time, lat=lat, lon=lon, depth=depth,
                   min_frames=min_frames, units=units, mask=mask, anomaly=anomaly)
    da.attrs["source_file"] = str(path)
    return da


def select_temperature(ds: xr.Dataset, var: str | None = None, time: str | None = None,
                       lat: str | None = None, lon: str | None = None, depth: str | None = None,
                       min_frames: int = 20, units: str | None = None,
                       mask: str | bool | None = None, anomaly: bool = False) -> xr.DataArray:
    """``open_temperature`` for a Dataset already open (e.g. a subset of a large file).

    Longitudes keep the file's order (a grid across the dateline stays contiguous); 1-D
    latitudes stored north to south are flipped so that y grows northwards.
    """
    if is_ocean(ds):
        raise ValueError("this is an ocean file, already cut into tiles (sst on region, time, "
                         "y, x): read it with open_ocean, which returns it as it is")
    guessed = ds.cf.guess_coord_axis()
    var = check_variable(ds, var, anomaly) if var else find_variable(ds, anomaly)
    field = ds[var]
    time = time or find_coord(guessed, field, "time", "T", TIME_NAMES, ndim=(1,))
    if time is None:
        raise ValueError(f"no time axis found for {var!r} (dims {field.dims}): no coordinate "
                         "with CF time units or a time name; name it with time=... (CLI --time)")
    lat = lat or find_coord(guessed, field, "latitude", "Y", LAT_NAMES, ndim=(1, 2))
    lon = lon or find_coord(guessed, field, "longitude", "X", LON_NAMES, ndim=(1, 2))
    if lat is None or lon is None:
        raise ValueError(f"no latitude/longitude for {var!r} (dims {field.dims}); "
                         "name them with lat=... lon=... (CLI --lat --lon)")
    time_dim = time_axis_dim(ds, time, field)
    y_dim, x_dim = horizontal_dims(ds, lat, lon, field)
    times, time_attrs = read_times(ds, time, field, min_frames)

    if mask is not False:
        water = water_mask(ds, mask or find_mask(ds, field), field)
        if water is not None:
            field = field.where(water)
    field = surface(ds, guessed, field, depth, keep=(time_dim, y_dim, x_dim))
    field = field.transpose(time_dim, y_dim, x_dim)

    file_units, where = units_of(ds, field, units)
    celsius = to_celsius(field.values.astype(np.float32, copy=False), file_units, var, anomaly,
                         where)
    lat2d, lon2d = lat_lon_2d(ds[lat].values, ds[lon].values, ds[lat].ndim)
    if ds[lat].ndim == 1 and len(lat2d) > 1 and (np.diff(lat2d[:, 0]) < 0).all():
        celsius = np.ascontiguousarray(celsius[:, ::-1])  # north-up file: y grows northwards
        lat2d, lon2d = lat2d[::-1], lon2d[::-1]
    return xr.DataArray(
        celsius,
        dims=("time", "y", "x"),
        coords={
            "time": ("time", times, time_attrs),
            "lat": (("y", "x"), lat2d, {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": (("y", "x"), lon2d, {"units": "degrees_east", "standard_name": "longitude"}),
        },
        name="sst",
        attrs=field_attrs(field.attrs, var, file_units, anomaly),
    )


def open_ocean(path, tile="auto", min_water: float = 0.2, var: str | None = None,
               time: str | None = None, lat: str | None = None, lon: str | None = None,
               depth: str | None = None, min_frames: int = 20, units: str | None = None,
               mask: str | bool | None = None, anomaly: bool = False) -> xr.Dataset:
    """The ocean Dataset of a NetCDF file.

    An ocean file (``write_ocean``'s output, the synthetic cache) comes back as stored: the
    other arguments describe how to read a temperature file and do not apply (anomaly=True
    on an ocean file of absolute temperatures is refused). Any other file is
    ``to_ocean(open_temperature(path, ...), tile, min_water)``, regions named after the file
    (tile: ``auto``, ``whole``, ``N`` or ``NxM``, see ``oceanlab.data.tiles``).
    """
    with _open_dataset(path) as ds:
        if is_ocean(ds):
            if anomaly and not is_anomaly(ds):
                raise ValueError(f"{path} is an ocean file of absolute temperatures (tiled "
                                 "without --anomaly); read it without anomaly=True (CLI "
                                 "--anomaly)")
            return _loaded(ds, path)
        da = _read(ds, path, var=var, time=time, lat=lat, lon=lon, depth=depth,
                   min_frames=min_frames, units=units, mask=mask, anomaly=anomaly)
    da.attrs["source_file"] = str(path)
    return to_ocean(da, tile=tile, min_water=min_water, name=Path(path).stem)


def file_times(path, var: str | None = None, time: str | None = None,
               anomaly: bool = False) -> np.ndarray:
    """The (time,) datetime64[ns] times of a temperature or ocean file, reading no field data
    (the variable and its time axis found as ``open_temperature`` finds them)."""
    with _open_dataset(path) as ds:
        if is_ocean(ds):
            return ds["time"].values.astype("datetime64[ns]")
        guessed = ds.cf.guess_coord_axis()
        var = check_variable(ds, var, anomaly) if var else find_variable(ds, anomaly)
        time = time or find_coord(guessed, ds[var], "time", "T", TIME_NAMES, ndim=(1,))
        if time is None:
            raise ValueError(f"no time axis found for {var!r}; name it with time=... "
                             "(CLI --time)")
        return read_times(ds, time, ds[var], min_frames=1)[0]


def write_ocean(ocean: xr.Dataset, path) -> Path:
    """Store an ocean Dataset as NetCDF (atomically; ``sst`` compressed without loss)."""
    if not is_ocean(ocean):
        raise ValueError("write_ocean needs an ocean Dataset (sst on region, time, y, x; mask "
                         "and lat/lon on region, y, x)")
    with atomic.atomic_path(path) as tmp:
        ocean.to_netcdf(tmp, engine="h5netcdf", encoding={"sst": {"zlib": True, "complevel": 4}})
    return Path(path)


def is_ocean(ds: xr.Dataset) -> bool:
    """Whether ``ds`` is in the ocean format: sst (region, time, y, x), mask and lat/lon
    (region, y, x)."""
    return ("sst" in ds and ds["sst"].dims == ("region", "time", "y", "x")
            and all(n in ds.variables and ds[n].dims == ("region", "y", "x")
                    for n in ("mask", "lat", "lon")))


def is_anomaly(ocean: xr.Dataset) -> bool:
    """Whether the ocean Dataset holds temperature anomalies rather than temperatures."""
    return bool(ocean["sst"].attrs.get("anomaly", 0))


def _open_dataset(path) -> xr.Dataset:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder, not a NetCDF file")
    try:
        return xr.open_dataset(path)
    except Exception as err:  # xarray raises many kinds for files it cannot read
        raise ValueError(f"xarray could not read {path} as NetCDF ({_first_sentence(err)})"
                         ) from None


def _read(ds: xr.Dataset, path, **options) -> xr.DataArray:
    """``select_temperature`` on an open file; read errors become one-line ValueErrors."""
    try:
        return select_temperature(ds, **options)
    except (OSError, RuntimeError) as err:  # e.g. a truncated file fails when data is read
        raise ValueError(f"xarray could not read the data in {path} "
                         f"({_first_sentence(err)})") from None


def _loaded(ds: xr.Dataset, path) -> xr.Dataset:
    try:
        return ds.load()
    except (OSError, RuntimeError) as err:
        raise ValueError(f"xarray could not read the data in {path} "
                         f"({_first_sentence(err)})") from None


def _first_sentence(err: Exception) -> str:
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return text.split(". ")[0]
