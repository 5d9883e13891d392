"""Box indices of SST, such as Nino-3.4: the area mean over a latitude-longitude box and its
monthly climatology.

The area mean weights each water cell whose centre lies inside the box (edges included, as
``xarray``'s ``sel(lat=slice(...))``) by cos(latitude); the index is that mean minus its
climatology for the calendar month, fitted on the training years.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oceanlab.models.baselines import calendar_months


@dataclass(frozen=True)
class Box:
    """A latitude-longitude box: ``lat`` (south, north) degrees north, ``lon`` (west, east)
    degrees east in -180..180 (west < east: boxes across the dateline are not supported)."""

    name: str
    lat: tuple[float, float]
    lon: tuple[float, float]

    def bounds(self) -> str:
        """E.g. '5S-5N, 170W-120W'."""
        return (f"{_latitude(self.lat[0])}-{_latitude(self.lat[1])}, "
                f"{_longitude(self.lon[0])}-{_longitude(self.lon[1])}")

    def describe(self) -> str:
        """E.g. 'the Nino-3.4 box (5S-5N, 170W-120W)'."""
        return f"the {self.name} box ({self.bounds()})"


NINO34 = Box("Nino-3.4", (-5.0, 5.0), (-170.0, -120.0))


def _latitude(value: float) -> str:
    return f"{abs(value):g}{'S' if value < 0 else 'N' if value > 0 else ''}"


def _longitude(value: float) -> str:
    return f"{abs(value):g}{'W' if value < 0 else 'E' if value > 0 else ''}"


def wrap_longitude(lon: np.ndarray) -> np.ndarray:
    """Longitudes (degrees east, any range) in -180..180."""
    return (np.asarray(lon, dtype=np.float64) + 180.0) % 360.0 - 180.0


def _spacing(values: np.ndarray) -> float:
    """The grid's cell size in ``values`` (y, x) degrees: the larger median step along y and
    x (0 for a single cell)."""
    steps = [np.median(np.abs(np.diff(values, axis=a))) for a in (0, 1) if values.shape[a] > 1]
    return float(max(steps, default=0.0))


def box_weights(lat: np.ndarray, lon: np.ndarray, mask: np.ndarray, box: Box = NINO34,
                subject: str = "the data") -> np.ndarray:
    """Area-mean weights of ``box`` on a grid: (y, x) float64 summing to 1, cos(lat) on the
    water cells whose centres lie inside the box, 0 elsewhere. lat, lon: (y, x) degrees;
    mask: (y, x) True on water. A ValueError (naming the data ``subject``) when the grid (to
    within half a cell) does not reach every edge of the box, or has no water inside it."""
    lat = np.asarray(lat, dtype=np.float64)
    lon = wrap_longitude(lon)
    half_lat, half_lon = _spacing(lat) / 2 + 1e-6, _spacing(lon) / 2 + 1e-6
    reaches = (lat.min() <= box.lat[0] + half_lat and lat.max() >= box.lat[1] - half_lat
               and lon.min() <= box.lon[0] + half_lon and lon.max() >= box.lon[1] - half_lon)
    spans = (f"{_latitude(round(lat.min(), 2))}-{_latitude(round(lat.max(), 2))}, "
             f"{_longitude(round(lon.min(), 2))}-{_longitude(round(lon.max(), 2))}")
    if not reaches:
        raise ValueError(f"{subject} do not cover {box.describe()}: the grid spans {spans}")
    inside = ((lat >= box.lat[0]) & (lat <= box.lat[1]) & (lon >= box.lon[0])
              & (lon <= box.lon[1]) & np.asarray(mask, bool))
    if not inside.any():
        raise ValueError(f"{box.describe()} holds no water cell of the grid ({spans})")
    weights = np.where(inside, np.cos(np.deg2rad(lat)), 0.0)
    return weights / weights.sum()


def box_mean(cube: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The weighted area mean of ``cube`` (..., y, x) degC: (...) float64. Cells NaN in the cube
    are left out and the weights of the rest renormalised (NaN where every cell is)."""
    inside = weights > 0
    values = np.asarray(cube, dtype=np.float64)[..., inside]
    finite = np.isfinite(values)
    total = np.where(finite, values, 0.0) @ weights[inside]
    norm = finite @ weights[inside]
    return np.divide(total, norm, out=np.full(total.shape, np.nan), where=norm > 0)


def monthly_climatology(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The mean of ``values`` (time,) per calendar month of ``times`` (time,): (12,) from
    January; a ValueError naming the months without a finite value."""
    months = calendar_months(times)
    finite = np.isfinite(values)
    counts = np.bincount(months[finite], minlength=12)
    if (counts == 0).any():
        missing = [int(m) + 1 for m in np.flatnonzero(counts == 0)]
        raise ValueError(f"the training frames lack calendar months {missing} (1 = January), "
                         f"so the index has no climatology for them")
    return np.bincount(months[finite], weights=values[finite], minlength=12) / counts
