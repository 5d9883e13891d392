"""The data in words for figures and pages: places with their hemispheres ('3.89°S',
'117.18°W'), the time step ('monthly', '6-hourly steps') and times to its precision
('2015-07' for a monthly frame)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def latitude_text(lat: float, digits: int = 2) -> str:
    """'3.89°S', '32.51°N' (0 as '0.00°N')."""
    value = round(float(lat), digits)
    return f"{abs(value):.{digits}f}°{'S' if value < 0 else 'N'}"


def longitude_text(lon: float, digits: int = 2) -> str:
    """'117.18°W', '20.00°E' (0 as '0.00°E'); degrees past 180°E, as on a 0..360 grid, are
    west (200 as '160.00°W')."""
    value = float(lon) % 360.0
    value = round(value - 360.0 if value > 180.0 else value, digits)
    return f"{abs(value):.{digits}f}°{'W' if value < 0 else 'E'}"


def place_text(lat: float, lon: float) -> str:
    """'3.89°S 117.18°W'."""
    return f"{latitude_text(lat)} {longitude_text(lon)}"


@dataclass(frozen=True)
class TimeStep:
    """The data's time step in words. hours: the median step; every: 'monthly', 'daily',
    '6-hourly'...; unit / units: one step and several ('month' / 'months',
    '6-hourly step' / '6-hourly steps')."""

    hours: float
    every: str
    unit: str
    units: str

    def leads(self, n: int) -> str:
        """'1 lead (monthly)', '10 leads (6-hourly)'."""
        return f"{n} lead{'' if n == 1 else 's'} ({self.every})"

    def date(self, time) -> str:
        """A frame's time (datetime64) to the precision of the step: '2015-07' for monthly
        frames (whatever day of the month they are stamped), '2015-07-16' for daily or
        longer steps, '2015-07-16T12' for shorter ones."""
        whole_days = self.hours >= 24 and self.hours % 24 == 0
        unit = "M" if self.unit == "month" else "D" if whole_days else "h"
        return str(np.datetime_as_string(np.datetime64(time, "ns"), unit=unit))


def time_step(times: np.ndarray) -> TimeStep:
    """The step of ``times`` (datetime64, at least two) in words; monthly for steps of 28 to
    31 days, daily for 1 day, weekly for 7, else 'N-hourly' / 'N-daily'."""
    hours = float(np.median(np.diff(times) / np.timedelta64(1, "h"))) if len(times) > 1 else 0.0
    if 28 * 24 <= hours <= 31 * 24:
        return TimeStep(hours, "monthly", "month", "months")
    for name, size, every in (("day", 24, "daily"), ("week", 168, "weekly"),
                              ("hour", 1, "hourly")):
        if hours == size:
            return TimeStep(hours, every, name, f"{name}s")
    if hours >= 24 and hours % 24 == 0:
        days = int(hours // 24)
        return TimeStep(hours, f"{days}-daily", f"{days}-daily step", f"{days}-daily steps")
    return TimeStep(hours, f"{hours:g}-hourly", f"{hours:g}-hourly step",
                    f"{hours:g}-hourly steps")


GLIDER_SPEED_M_S = 0.25  # a typical ocean glider's speed through the water
EARTH_RADIUS_KM = 6371.0


def cell_km(lat: np.ndarray, lon: np.ndarray) -> float | None:
    """The median distance (km, great circle) between neighbouring cell centres of a grid
    with 2-D ``lat``/``lon`` (y, x) degrees, along rows and columns; None for a grid of one
    cell or without finite coordinates."""
    lat, lon = np.radians(np.asarray(lat, float)), np.radians(np.asarray(lon, float))
    steps = []
    for axis in (0, 1):
        n = lat.shape[axis]
        if n < 2:
            continue
        lat0, lat1 = np.take(lat, range(n - 1), axis), np.take(lat, range(1, n), axis)
        lon0, lon1 = np.take(lon, range(n - 1), axis), np.take(lon, range(1, n), axis)
        h = (np.sin((lat1 - lat0) / 2) ** 2
             + np.cos(lat0) * np.cos(lat1) * np.sin((lon1 - lon0) / 2) ** 2)
        steps.append((2 * EARTH_RADIUS_KM * np.arcsin(np.sqrt(np.clip(h, 0, 1)))).ravel())
    values = np.concatenate(steps) if steps else np.array([])
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else None


def glider_pace(lat: np.ndarray, lon: np.ndarray, step: TimeStep) -> str | None:
    """How fast the grid makes the glider, which moves one cell per time step: 'The glider
    moves one cell per step: about 556 km per month here (0.21 m/s; an ocean glider makes
    about 0.25 m/s).'; None when the distance or the step is unknown."""
    km = cell_km(lat, lon)
    if km is None or step.hours <= 0:
        return None
    speed = km * 1000 / (step.hours * 3600)
    distance = f"{km:,.0f}" if km >= 10 else f"{km:.2g}"
    return (f"The glider moves one cell per step: about {distance} km per {step.unit} here "
            f"({speed:.2g} m/s; an ocean glider makes about {GLIDER_SPEED_M_S:g} m/s).")
