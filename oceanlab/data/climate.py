"""The climate split: contiguous blocks of whole calendar years, tested on the last years.

For climate data (monthly fields over decades) the paper's split, blocks of a few months
shifted per region, would test on seasons scattered through the record and train on the
years around them. The climate split instead cuts the series at year boundaries into four
contiguous blocks in time order, Training Set A, Training Set B, validation and test, the same
in every region:

- test: the last ``MIN_TEST_YEARS`` (5) years or more: back far enough that the latest strong
  El Nino the record holds (``STRONG_EL_NINO_ONSETS``) falls in its inits, when that leaves
  the other blocks the years they need;
- validation and B: a fifth of the remaining years each (at least the years two videos
  need); A: the rest, from the first frame (a partial first year included);
- videos: ``first + leads + one year`` frames, one year apart, so consecutive videos' inits
  cover consecutive years; they never cross a block edge, so no window straddles two splits.

On monthly data the forecast window defaults to ``CLIMATE_LEADS`` (6) months ahead from init
``CLIMATE_FIRST`` (12: a year of history), chosen by ``monthly_window``.
"""

from __future__ import annotations

import math

import numpy as np

from oceanlab.data.videos import MIN_SPLIT_VIDEOS, SplitConfig, split_sizes

CLIMATE = "climate"  # DataSpec.split / --split value asking for this rule
MONTHLY_DAYS = (27.0, 32.0)  # a median time step in this range (days) is monthly
CLIMATE_LEADS = 6  # months ahead, by default, on monthly data
CLIMATE_FIRST = 12  # the first init on monthly data: a year of history
MIN_TEST_YEARS = 5
# Onset years of the El Ninos whose Oceanic Nino Index (NOAA CPC, 3-month Nino-3.4 anomaly)
# reached 1.5 C, "strong": each peaks in the northern winter after its onset year.
STRONG_EL_NINO_ONSETS = (1957, 1965, 1972, 1982, 1987, 1991, 1997, 2015, 2023)
EVENT_PEAK = ("-10-01", "-02-01")  # its peak season: October of the onset year to February
DAYS_PER_YEAR = 365.2425


def step_days(times: np.ndarray) -> float:
    """The median time step of (time,) datetime64 times, in days."""
    steps = np.diff(times.astype("datetime64[ns]")) / np.timedelta64(1, "D")
    return float(np.median(steps)) if steps.size else float("nan")


def is_monthly(times: np.ndarray) -> bool:
    """Whether the median step of (time,) datetime64 times is a month (27 to 32 days)."""
    return MONTHLY_DAYS[0] <= step_days(times) <= MONTHLY_DAYS[1]


def monthly_window(times: np.ndarray) -> tuple[int, int] | None:
    """(leads, first) for data of these times when left unsaid: (6, 12) on monthly data,
    None (the defaults) otherwise."""
    return (CLIMATE_LEADS, CLIMATE_FIRST) if is_monthly(times) else None


def climate_split(times: np.ndarray, n_regions: int, first: int, leads: int
                  ) -> tuple[SplitConfig, str]:
    """The climate split of a series of (time,) datetime64 ``times`` in ``n_regions``
    regions for forecasts of ``leads`` frames from init ``first``, and one sentence saying
    what it chose and why. ValueError (one line, with how many years would fit) when the
    series is too short."""
    times = times.astype("datetime64[ns]")
    per_year = max(1, round(DAYS_PER_YEAR / step_days(times)))
    length = first + leads + per_year
    years = times.astype("datetime64[Y]").astype(int) + 1970
    calendar_years = list(np.unique(years))
    starts = {int(y): int(np.argmax(years == y)) for y in calendar_years}
    need = math.ceil((length + (MIN_SPLIT_VIDEOS - 1) * per_year) / per_year)  # years per block
    fewest = max(MIN_TEST_YEARS, need)
    if len(calendar_years) < 3 * need + fewest:
        raise ValueError(
            f"the climate split needs at least {3 * need + fewest} calendar years ({need} for "
            f"each of A, B and val, {fewest} to test) for videos of {length} frames (init "
            f"{first}, {leads} leads, a year of inits); the data span {len(calendar_years)}")
    test_years, event = fewest, None
    for onset in reversed(STRONG_EL_NINO_ONSETS):
        years_back = _years_to_hold(onset, times, starts, first)
        if years_back is None:
            continue
        if len(calendar_years) - max(fewest, years_back) >= 3 * need:
            test_years, event = max(fewest, years_back), onset
        break
    rest = len(calendar_years) - test_years
    val_years = max(need, rest // 5)
    a_years = rest - 2 * val_years
    firsts = [calendar_years[a_years], calendar_years[a_years + val_years],
              calendar_years[rest]]
    edges = (0, *(starts[int(y)] for y in firsts), len(times))
    config = SplitConfig(length=length, overlap=length - per_year, blocks=4,
                         pattern=("A", "B", "val", "test"), rotate=False, edges=edges)
    sizes = split_sizes(len(times), n_regions, config)
    if min(sizes.values()) < 1:
        empty = [name for name, n in sizes.items() if n == 0]
        raise ValueError(f"the climate split leaves {', '.join(empty)} no video of {length} "
                         "frames (gaps in the years?); use --split auto or LENGTH:OVERLAP")
    if event is not None:
        why = (f"from the year its inits need before the strong {event}/"
               f"{(event + 1) % 100:02d} El Nino")
    elif any(_years_to_hold(o, times, starts, first) is not None for o in STRONG_EL_NINO_ONSETS):
        why = "too few years to reach back to a strong El Nino"
    else:
        why = "the record holds no strong El Nino"
    return config, (f"the climate split (contiguous calendar years, the last {test_years} "
                    f"tested: {why})")


def _years_to_hold(onset: int, times: np.ndarray, starts: dict[int, int], first: int
                   ) -> int | None:
    """How many last calendar years the test block needs for its first init (``first``
    frames in) to come before the peak of the El Nino of ``onset``; None when the record
    does not hold its whole peak season, or no year start lets an init precede it."""
    peak_from = np.datetime64(f"{onset}{EVENT_PEAK[0]}", "ns")
    peak_to = np.datetime64(f"{onset + 1}{EVENT_PEAK[1]}", "ns")
    if times[0] > peak_from or times[-1] < peak_to:
        return None
    fitting = [y for y, s in starts.items() if s + first < len(times)
               and times[s + first] <= peak_from]
    if not fitting:
        return None
    latest = max(fitting)
    return sum(1 for y in starts if y >= latest)
