"""Model-calendar dates as the datetime64[ns] times the rest of oceanlab works in.

xarray decodes CF times in the standard calendar to datetime64 and those in model calendars
(``noleap``/``365_day``, ``all_leap``/``366_day``, ``360_day``, ``julian``) to cftime dates.
``to_datetime64`` maps cftime dates onto standard dates by the first of three rules that keeps
every frame, in order:

1. ``date``: the same year, month, day and time of day. Exact for noleap and julian files and
   for any file whose dates all exist in the standard calendar (e.g. monthly 360_day means on
   the 16th); the standard leap days a noleap file lacks are one-day gaps.
2. ``day of year``: the same year and time of day, on the standard day at the same position
   in the year: 0-based day ``d`` of a year of ``n`` days becomes day
   ``floor((d + 1/2) * n_standard / n)``. For files holding dates the standard calendar lacks
   (30 February, or 29 February of a common year). Seasons stay on the standard year (within
   a day or two); a 360_day year leaves 5 or 6 one-day gaps, so daily data keeps its 24 h
   median step but is no longer regular.
3. ``elapsed``: the first frame by rule 1 or 2, then the file's own time since the first
   frame, where rule 2 would put two frames on one day (daily all_leap data over a whole
   common year). Steps stay exact; the season drifts by the difference in year length
   (0.75 day a year for all_leap).

Downstream code (clock features, climatology harmonics, the frame step) only needs increasing
datetime64[ns] times with the right season and time of day, which every rule gives.
"""

from __future__ import annotations

import calendar as standard_calendar
from datetime import datetime, timedelta

import cftime
import numpy as np

NS_YEARS = (1678, 2261)  # whole years that datetime64[ns] holds
_DAY = np.timedelta64(1, "D")
_MICROSECOND = timedelta(microseconds=1)


def is_cftime(values: np.ndarray) -> bool:
    """Whether ``values`` is a non-empty object array of cftime dates."""
    return (values.dtype == object and values.size > 0
            and all(isinstance(v, cftime.datetime) for v in values.ravel()))


def to_datetime64(dates: np.ndarray) -> tuple[np.ndarray, dict]:
    """(time,) cftime dates -> (time,) datetime64[ns] and attrs naming the file's calendar and
    the rule used (``source_calendar``, ``calendar_conversion``). ValueError for dates that
    datetime64[ns] cannot hold or that mix calendars."""
    dates = np.asarray(dates, dtype=object).ravel()
    calendars = {d.calendar for d in dates}
    if len(calendars) != 1:
        raise ValueError(f"dates in several calendars {sorted(calendars)}")
    calendar = calendars.pop()
    years = [d.year for d in dates]
    if min(years) < NS_YEARS[0] or max(years) > NS_YEARS[1]:
        raise ValueError(f"dates from year {min(years)} to {max(years)}; oceanlab holds times "
                         f"as datetime64[ns], years {NS_YEARS[0]} to {NS_YEARS[1]}")
    elapsed = np.array([(d - dates[0]) // _MICROSECOND for d in dates], dtype=np.int64)
    by_date = _by_date(dates)
    if by_date is not None and _keeps_order(by_date, elapsed):
        times, rule = by_date, "date"
    else:
        by_day = _by_day_of_year(dates)
        if _keeps_order(by_day, elapsed):
            times, rule = by_day, "day of year"
        else:
            first = by_day[0] if by_date is None else by_date[0]
            times, rule = first + elapsed.astype("timedelta64[us]"), "elapsed"
    return times.astype("datetime64[ns]"), {"source_calendar": calendar,
                                            "calendar_conversion": rule}


def _by_date(dates: np.ndarray) -> np.ndarray | None:
    """Rule 1; None when a date does not exist in the standard calendar."""
    out = np.empty(len(dates), "datetime64[us]")
    for i, d in enumerate(dates):
        try:
            out[i] = np.datetime64(datetime(d.year, d.month, d.day, d.hour, d.minute,
                                            d.second, d.microsecond), "us")
        except ValueError:
            return None
    return out


def _by_day_of_year(dates: np.ndarray) -> np.ndarray:
    """Rule 2: the standard day at the same position in the year, same time of day."""
    out = np.empty(len(dates), "datetime64[us]")
    for i, d in enumerate(dates):
        start = cftime.datetime(d.year, 1, 1, calendar=d.calendar)
        length = (cftime.datetime(d.year + 1, 1, 1, calendar=d.calendar) - start).days
        standard = 366 if standard_calendar.isleap(d.year) else 365
        day = int(np.floor((d.dayofyr - 0.5) * standard / length))
        clock = timedelta(hours=d.hour, minutes=d.minute, seconds=d.second,
                          microseconds=d.microsecond)
        out[i] = np.datetime64(f"{d.year:04d}-01-01", "us") + day * _DAY + np.timedelta64(clock)
    return out


def _keeps_order(times: np.ndarray, elapsed: np.ndarray) -> bool:
    """Whether every step keeps its direction (forward, none, backward) from the file."""
    return bool(np.array_equal(np.sign(np.diff(times).astype(np.int64)), np.sign(np.diff(elapsed))))
