"""Finding the temperature field of a CF-NetCDF dataset: the variable, its time / latitude /
longitude / depth axes, the land mask, the surface level, the times and the units.

``oceanlab.data.io`` states the rules these follow; each function here raises a ValueError
that says what is wrong and which argument (CLI option) names the thing instead.
"""

from __future__ import annotations

import re

import cf_xarray  # noqa: F401  (registers the ``.cf`` accessor that find_coord reads)
import numpy as np
import xarray as xr

from oceanlab.data.calendars import is_cftime, to_datetime64

TEMPERATURE_STANDARD_NAMES = (
    "sea_surface_temperature",
    "surface_temperature",
    "sea_water_temperature",
    "sea_water_potential_temperature",
    "sea_water_conservative_temperature",
    "sea_surface_foundation_temperature",
    "sea_surface_skin_temperature",
    "sea_surface_subskin_temperature",
)
TEMPERATURE_NAMES = ("sst", "analysed_sst", "sea_surface_temperature", "temp", "temperature",
                     "tos", "thetao", "bigthetao", "votemper", "toce", "sosstsst", "theta",
                     "pottmp", "water_temp")
ANOMALY_NAMES = ("anom", "ssta", "sst_anom", "sst_anomaly", "sea_surface_temperature_anomaly")
TIME_NAMES = ("time", "ocean_time", "t", "valid_time", "date")
LAT_NAMES = ("lat", "latitude", "lat_rho", "nav_lat")
LON_NAMES = ("lon", "longitude", "lon_rho", "nav_lon")
DEPTH_NAMES = ("depth", "s_rho", "z", "lev", "level", "deptht", "zlev", "st_ocean")
# Mask variables whose convention is not declared by standard_name or flag_meanings.
WATER_IS_ONE = ("mask", "mask_rho", "sea_mask", "water_mask", "lsmask", "tmask")
LAND_IS_ONE = ("lsm", "land_sea_mask", "land_mask", "landmask")
# Attributes that describe the stored numbers (or other variables), not the degC field.
STORAGE_ATTRS = ("units", "valid_min", "valid_max", "valid_range", "actual_range",
                 "scale_factor", "add_offset", "missing_value", "coordinates", "bounds",
                 "grid_mapping", "cell_measures")

CELSIUS = {"degc", "celsius", "deg c", "degree c", "degrees c", "degree celsius",
           "degrees celsius", "deg celsius", "degreec", "degreesc", "c"}
KELVIN = {"k", "kelvin", "kelvins", "degk", "deg k", "degree k", "degrees k", "degree kelvin",
          "degrees kelvin"}
SEA_TEMPERATURE_RANGE = (-5.0, 50.0)  # degC; anything outside means wrong units or fill values
ANOMALY_RANGE = (-20.0, 20.0)  # degC of anomaly


# ---- the variable ----------------------------------------------------------------------------


def _bounds(ds: xr.Dataset) -> set[str]:
    """Names of bounds variables: named by a ``bounds`` attribute, or ending _bnds/_bounds."""
    named = {str(v.attrs.get("bounds", v.encoding.get("bounds", ""))) for v in
             ds.variables.values()}
    suffixed = {str(n) for n in ds.variables if str(n).endswith(("_bnds", "_bounds"))}
    return (named | suffixed) - {""}


def _fields(ds: xr.Dataset) -> dict[str, xr.DataArray]:
    """Data variables of 3+ dims that could hold a field: no bounds, no coordinates."""
    bounds = _bounds(ds)
    return {str(n): v for n, v in ds.data_vars.items()
            if v.ndim >= 3 and str(n) not in bounds and n not in ds.dims}


def _anomaly_label(name: str, v: xr.DataArray) -> str | None:
    """Where the variable says it is an anomaly (e.g. "long_name '...'"), or None."""
    for key, text in (("long_name", v.attrs.get("long_name", "")),
                      ("standard_name", v.attrs.get("standard_name", "")), ("name", name)):
        if "anom" in str(text).lower():
            return f"{key} {text!r}"
    return None


def _is_temperature_standard_name(v: xr.DataArray) -> bool:
    standard = str(v.attrs.get("standard_name", ""))
    return standard.removesuffix("_anomaly") in TEMPERATURE_STANDARD_NAMES


def _anomaly_refusal(name: str, label: str) -> ValueError:
    return ValueError(f"{name!r} is a temperature anomaly ({label}), not an absolute "
                      "temperature; pass anomaly=True (CLI --anomaly) to read it as an anomaly "
                      "field")


def find_variable(ds: xr.Dataset, anomaly: bool) -> str:
    """The temperature (or anomaly) variable: by CF standard_name, else by common name, else
    the one float field with a time axis; never a guess among several."""
    fields = _fields(ds)
    labels = {n: _anomaly_label(n, v) for n, v in fields.items()}
    by_standard = [n for n, v in fields.items() if _is_temperature_standard_name(v)]
    by_name = [n for n in fields if n.lower() in TEMPERATURE_NAMES + ANOMALY_NAMES]
    kind = "temperature anomaly" if anomaly else "temperature"
    for found in (by_standard, by_name):
        wanted = [n for n in found if bool(labels[n]) == anomaly]
        if len(wanted) == 1:
            return wanted[0]
        if len(wanted) > 1:
            raise ValueError(f"several {kind} variables {wanted}; name one with var=... "
                             "(CLI --var)")
    named = list(dict.fromkeys(by_standard + by_name))
    if not named:
        time_dims = _time_dims(ds)
        timed = [n for n, v in fields.items() if v.dtype.kind == "f" and set(v.dims) & time_dims]
        if len(timed) == 1 and bool(labels[timed[0]]) == anomaly:
            return timed[0]
        named = timed if len(timed) == 1 else []
    if not anomaly and named:  # every candidate says it is an anomaly
        raise _anomaly_refusal(named[0], labels[named[0]])
    if anomaly:
        raise ValueError(f"no temperature anomaly variable found: none of {sorted(fields)} "
                         "says anomaly in its name, long_name or standard_name; name the "
                         "anomaly variable with var=... (CLI --var)")
    raise ValueError(f"no temperature variable found (no CF standard_name such as "
                     f"sea_surface_temperature or sea_water_potential_temperature, no variable "
                     f"named {'/'.join(TEMPERATURE_NAMES[:7])}/..., not a single float field "
                     f"with a time axis); the fields (3+ dims) are {sorted(fields)}; name one "
                     "with var=... (CLI --var)")


def check_variable(ds: xr.Dataset, var: str, anomaly: bool) -> str:
    """A variable the caller named: a field of the file, and an anomaly only if said so."""
    fields = _fields(ds)
    if var not in fields:
        if var not in ds.variables:
            what = f"no variable {var!r} in the file"
        elif var in _bounds(ds):
            what = f"{var!r} is a bounds variable, not a field"
        elif var in ds.coords:
            what = f"{var!r} is a coordinate, not a field"
        else:
            what = f"{var!r} has {ds[var].ndim} dims, too few for a (time, y, x) field"
        raise ValueError(f"{what}; the fields (3+ dims) are {sorted(fields)}; name one with "
                         "var=... (CLI --var)")
    label = _anomaly_label(var, fields[var])
    if label and not anomaly:
        raise _anomaly_refusal(var, label)
    return var


def field_attrs(attrs: dict, var: str, units: str | None, anomaly: bool) -> dict:
    """The file's attrs of the variable for the degC field (see the module docstring)."""
    out = {k: v for k, v in attrs.items() if k not in STORAGE_ATTRS and not k.startswith("_")}
    out |= {"units": "degC", "source_variable": var, "source_units": str(units)}
    if anomaly:
        out["anomaly"] = 1
        out.setdefault("long_name", "sea surface temperature anomaly")
    else:
        standard = out.get("standard_name", "sea_surface_temperature")
        if standard != "sea_surface_temperature":
            out["source_standard_name"] = standard
        out["standard_name"] = "sea_surface_temperature"
        out.setdefault("long_name", "sea surface temperature")
    return out


# ---- coordinates and times -------------------------------------------------------------------


def _is_dated(v: xr.Variable | xr.DataArray) -> bool:
    """Whether a variable holds decoded dates (CF time units): datetime64 or cftime."""
    if v.dtype.kind == "M":
        return True
    return v.dtype == object and is_cftime(v.isel({d: slice(0, 1) for d in v.dims}).values)


def _time_dims(ds: xr.Dataset) -> set[str]:
    """Dimensions that are time axes: of a 1-D dated variable, or named like time."""
    bounds = _bounds(ds)
    dated = {v.dims[0] for n, v in ds.variables.items()
             if v.ndim == 1 and n not in bounds and _is_dated(v)}
    named = {str(d) for d in ds.dims if str(d).lower() in TIME_NAMES
             or str(d).lower().startswith("time")}
    return dated | named


def find_coord(ds: xr.Dataset, field: xr.DataArray, key: str, axis: str,
                names: tuple[str, ...], ndim: tuple[int, ...]) -> str | None:
    """A coordinate of ``field`` found by CF key/axis, then by name; None when there is none."""
    bounds = _bounds(ds)

    def fits(name):
        v = ds[name]
        return name not in bounds and v.ndim in ndim and set(v.dims) <= set(field.dims)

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
        dated = [n for n, v in ds.coords.items() if fits(n) and _is_dated(v)]
        return dated[0] if len(dated) == 1 else None
    return None


def time_axis_dim(ds: xr.Dataset, time: str, field: xr.DataArray) -> str:
    """The field's dimension that the time coordinate ``time`` runs along."""
    if time not in ds.variables:
        raise ValueError(f"no time coordinate {time!r} in the file; those with CF time units "
                         f"are {_dated_coords(ds, field)}")
    dims = ds[time].dims
    if len(dims) != 1 or dims[0] not in field.dims:
        raise ValueError(f"time coordinate {time!r} (dims {dims}) is not an axis of the field "
                         f"(dims {field.dims}); those that are: {_dated_coords(ds, field)}")
    return dims[0]


def _dated_coords(ds: xr.Dataset, field: xr.DataArray) -> list[str]:
    """1-D variables with CF time units along an axis of the field (bounds left out)."""
    bounds = _bounds(ds)
    return sorted(str(n) for n, v in ds.variables.items()
                  if v.ndim == 1 and v.dims[0] in field.dims and n not in bounds
                  and _is_dated(v))


def read_times(ds: xr.Dataset, name: str, field: xr.DataArray,
                min_frames: int) -> tuple[np.ndarray, dict]:
    """datetime64[ns] times, increasing, unique, at least ``min_frames`` of them, and attrs
    for the time coordinate (the calendar of a model-calendar file and how it was mapped)."""
    values, attrs = ds[name].values, {}
    if is_cftime(values):
        try:
            values, attrs = to_datetime64(values)
        except ValueError as err:
            raise ValueError(f"time axis {name!r}: {err}") from None
        attrs["source_calendar"] = ds[name].encoding.get("calendar", attrs["source_calendar"])
    if values.dtype.kind != "M":
        others = [n for n in _dated_coords(ds, field) if n != name]
        hint = (f"{' and '.join(others)} on the field's axes "
                f"{'has' if len(others) == 1 else 'have'} CF time units: pass time="
                f"{others[0]!r} (CLI --time {others[0]})" if others else
                "give it CF units such as 'hours since 2014-01-01'")
        raise ValueError(f"time axis {name!r} holds {values.dtype} values, not dates (no CF "
                         f"time units); {hint}")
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
    return times, attrs


def horizontal_dims(ds: xr.Dataset, lat: str, lon: str, field: xr.DataArray) -> tuple[str, str]:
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


# ---- mask, level, units ----------------------------------------------------------------------


def mask_variables(ds: xr.Dataset, field: xr.DataArray) -> list[str]:
    """The land/sea mask variables on the field's grid, by standard_name or name, in file
    order."""
    names = WATER_IS_ONE + LAND_IS_ONE
    return [str(n) for n, v in ds.variables.items()
            if 0 < v.ndim <= field.ndim and set(v.dims) <= set(field.dims) and n != field.name
            and (str(n).lower() in names
                 or v.attrs.get("standard_name") in ("land_binary_mask", "sea_binary_mask"))]


def find_mask(ds: xr.Dataset, field: xr.DataArray) -> str | None:
    """The first of ``mask_variables``, or None when the file has none."""
    masks = mask_variables(ds, field)
    return masks[0] if masks else None


def water_mask(ds: xr.Dataset, name: str | None, field: xr.DataArray) -> xr.DataArray | None:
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


def surface(ds: xr.Dataset, guessed: xr.Dataset, field: xr.DataArray, depth: str | None,
             keep: tuple[str, str, str]) -> xr.DataArray:
    """Select the level nearest 0 on the vertical axis; squeeze other length-1 axes."""
    extra = [d for d in field.dims if d not in keep]
    if depth is None:
        found = find_coord(guessed, field, "vertical", "Z", DEPTH_NAMES, ndim=(1,))
        vertical = [ds[found].dims[0]] if found else [d for d in extra if d.lower() in DEPTH_NAMES]
        depth = vertical[0] if vertical and vertical[0] in extra else None
    elif depth in ds.variables and ds[depth].ndim == 1:
        depth = ds[depth].dims[0]
    if depth is not None:
        if depth not in extra:
            raise ValueError(f"depth axis {depth!r} is not an axis of the field; its other "
                             f"axes are {extra} (dims {field.dims})")
        levels = ds[depth].values if depth in ds.variables else None
        if levels is not None and np.issubdtype(levels.dtype, np.number):
            level = int(np.nanargmin(np.abs(levels)))
        else:
            level = field.sizes[depth] - 1 if depth.lower().startswith("s_") else 0
        field = field.isel({depth: level})
    for d in [d for d in field.dims if d not in keep]:
        if field.sizes[d] != 1:
            raise ValueError(f"the field has an extra axis {d!r} of size {field.sizes[d]}; "
                             f"name the vertical axis with depth={d!r} (CLI --depth {d}) or "
                             "select one level first")
        field = field.isel({d: 0})
    return field


def _unit_key(units: str) -> str:
    """Units text compared by its spelling only: 'Deg_C' -> 'deg c', '°C' -> 'degc'."""
    return re.sub(r"[\s_\-]+", " ", units.strip().lower().replace("°", "deg")).strip()


def units_of(ds: xr.Dataset, field: xr.DataArray, given: str | None) -> tuple[str | None, str]:
    """The temperature units to read ``field`` in and where they come from: ``given`` (the
    caller's), else the variable's ``units``, else a global ``units`` attribute that names a
    temperature unit (a hint: ``to_celsius`` then checks the values look like sea
    temperatures in it). (None, ...) when there are none."""
    if given:
        return given, "units=..."
    if field.attrs.get("units"):
        return str(field.attrs["units"]), f"the units attribute of {field.name!r}"
    hint = str(ds.attrs.get("units", ""))
    if hint and _unit_key(hint) in CELSIUS | KELVIN:
        return hint, "the file's global units attribute (the variable has none)"
    return None, "nowhere"


def to_celsius(values: np.ndarray, units: str | None, var: str, anomaly: bool,
               where: str = "the variable's units attribute") -> np.ndarray:
    """Values in degC from degC or Kelvin (an anomaly in K is the same in degC); checks that
    they look like sea temperatures (or anomalies). ``where``: where ``units`` were found,
    for messages."""
    if not units:
        raise ValueError(f"{var!r} has no units attribute (nor does the file, globally); set "
                         "it in the file (units='degC' or 'K') or pass units=... (CLI --units)")
    key = _unit_key(units)
    if key in CELSIUS or (anomaly and key in KELVIN):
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
    low, high = ANOMALY_RANGE if anomaly else SEA_TEMPERATURE_RANGE
    if lo < low or hi > high:
        what = "temperature anomalies" if anomaly else "sea temperatures"
        raise ValueError(f"{var!r} ranges {lo:.2f}..{hi:.2f} degC with units {units!r} (from "
                         f"{where}), not {what} ({low:g}..{high:g} degC); check the units "
                         "(units=...) and the fill value")
    return celsius


def lat_lon_2d(lat: np.ndarray, lon: np.ndarray, ndim: int) -> tuple[np.ndarray, np.ndarray]:
    """(y, x) lat and lon, longitudes wrapped into -180..180."""
    lat, lon = lat.astype(np.float64), (lon.astype(np.float64) + 180.0) % 360.0 - 180.0
    if ndim == 1:
        lon, lat = np.meshgrid(lon, lat)
    return lat, lon

