"""Reference baselines: persistence, climatology and damped anomaly persistence forecasters.

- ``persistence``: mean = the last observed frame for every lead; std per lead = the RMS of
  persistence errors on the validation split (one number per lead).
- ``climatology``: mean = a per-region, per-cell climatology fitted by least squares on the
  training sets (A and B by default, see ``fit_component``), of one of two kinds chosen by the
  time step. ``harmonic`` (sub-monthly data): a mean, annual and semi-annual harmonics of the
  time of year, and the mean diurnal cycle as one offset per hour of day (when the data has
  more than one hour; fitted jointly, centred over the hours). ``monthly`` (a median step of
  27-32 days): one mean per calendar month (12 per cell), leads stepping by calendar months.
  Std per lead = the RMS of its errors on the validation split. For a region it was not
  fitted on (or a grid of another shape), it falls back to the video's own per-cell mean of
  frames ``0..init``.
- ``damped-persistence``: per cell, the anomaly from that climatology decays as an AR(1):
  ``mean(t + k) = clim(t + k) + rho^k (x_t - clim(t))``, ``rho`` the lag-1 autocorrelation of
  the training anomalies (the least-squares AR(1) coefficient over lag pairs inside each
  video, clipped to [0, ``RHO_MAX``]); std per lead = the RMS of its validation errors. For an
  unseen region, anomalies from the video's own mean of frames ``0..init``, damped by their
  own lag-1 autocorrelation over those frames.

All are stored in one bundle component, ``"baselines"``; a bundle made before damped
persistence existed simply does not offer it.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import numpy as np

from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import Video, VideoSet
from oceanlab.forecast import Forecast, valid_inits
from oceanlab.models import fits, register
from oceanlab.registry import BundleError, Component

YEAR_DAYS = 365.2425
MONTHLY_STEP_DAYS = (27.0, 32.0)  # a median time step in this range (days) is monthly data
RHO_MAX = 0.999  # damped persistence's largest lag-1 autocorrelation (a stationary AR(1))
_DAY = np.timedelta64(1, "D")


def _check_inits(video: Video, inits: np.ndarray, leads: int) -> np.ndarray:
    inits = np.asarray(inits, dtype=np.int64)
    if inits.ndim != 1 or inits.size == 0:
        raise ValueError("inits must be a non-empty 1-D array of frame indices")
    if inits.min() < 0 or inits.max() >= video.n_frames:
        raise ValueError(f"inits must lie in 0..{video.n_frames - 1}")
    if leads < 1:
        raise ValueError(f"leads must be >= 1, got {leads}")
    return inits


def is_monthly(times: np.ndarray) -> bool:
    """Whether ``times`` (datetime64) are monthly: a median step of 27-32 days."""
    if len(times) < 2:
        return False
    step = np.median(np.diff(times)) / _DAY
    return MONTHLY_STEP_DAYS[0] <= step <= MONTHLY_STEP_DAYS[1]


def lead_times(times: np.ndarray, inits: np.ndarray, leads: int) -> np.ndarray:
    """(init, lead) times of the forecast frames of a series at ``times`` (datetime64[ns]),
    so a forecast never needs the video to contain its future frames. Monthly series step by
    calendar months (the same offset into the month, kept inside it); others by their median
    step (6 hours for a single frame)."""
    start = times[inits]
    ahead = np.arange(1, leads + 1)[None, :]
    if is_monthly(times):
        month = start.astype("datetime64[M]")[:, None]
        offset = start[:, None] - month.astype("datetime64[ns]")
        target = (month + ahead).astype("datetime64[ns]")
        last = (month + ahead + 1).astype("datetime64[ns]") - np.timedelta64(1, "h")
        return np.minimum(target + offset, last)
    step = np.median(np.diff(times)) if len(times) > 1 else np.timedelta64(6, "h")
    return start[:, None] + step * ahead


def _validation_rms(forecaster, videos: VideoSet | list[Video], leads: int,
                    first: int = FIRST_INIT) -> np.ndarray:
    """RMS error (degC) per lead of ``forecaster``'s mean over water and every valid init
    from ``first`` of ``videos``: (lead,)."""
    if len(videos) == 0:
        raise ValueError("cannot fit a baseline's spread on an empty set of videos")
    squares, counts = np.zeros(leads), np.zeros(leads)
    for video in videos:
        inits = valid_inits(video.n_frames, leads, first)
        forecast = forecaster.forecast(video, inits, leads)
        truth = video.frames[inits[:, None] + np.arange(1, leads + 1)[None, :]]
        error = forecast.mean - truth
        valid = np.isfinite(error)
        error[~valid] = 0.0
        squares += np.square(error).sum(axis=(0, 2, 3), dtype=np.float64)
        counts += valid.sum(axis=(0, 2, 3))
    return np.sqrt(squares / counts)


class PersistenceForecaster:
    """Mean = frame ``init`` for every lead; std = ``rms_per_lead`` (degC, one per lead)."""

    name = "persistence"

    def __init__(self, rms_per_lead: np.ndarray):
        self.rms_per_lead = np.asarray(rms_per_lead, dtype=np.float64)

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        inits = _check_inits(video, inits, leads)
        if leads > len(self.rms_per_lead):
            raise ValueError(f"persistence spread was fitted for {len(self.rms_per_lead)} "
                             f"leads, {leads} asked")
        mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
        std = np.where(np.isfinite(mean), self.rms_per_lead[:leads, None, None], np.nan)
        return Forecast(mean, std, inits, self.name, times=video.times, lat=video.lat,
                        lon=video.lon)


def fit_persistence(videos: VideoSet | list[Video], leads: int = DEFAULT_LEADS,
                    first: int = FIRST_INIT) -> PersistenceForecaster:
    """Persistence with its std per lead = RMS of persistence errors on ``videos`` (inits
    from ``first``)."""
    return PersistenceForecaster(_validation_rms(PersistenceForecaster(np.zeros(leads)),
                                                 videos, leads, first))


def harmonic_design(times: np.ndarray) -> np.ndarray:
    """Least-squares design of the harmonic climatology: (time, 5) =
    [1, cos, sin of the annual phase, cos, sin of the semi-annual phase]."""
    days = (times - np.datetime64("2000-01-01")) / _DAY
    phase = 2 * np.pi * days / YEAR_DAYS
    return np.column_stack([np.ones_like(phase), np.cos(phase), np.sin(phase),
                            np.cos(2 * phase), np.sin(2 * phase)])


def calendar_months(times: np.ndarray) -> np.ndarray:
    """The calendar month of each of ``times`` (datetime64): 0 (January) .. 11, int."""
    return (times.astype("datetime64[M]").astype(np.int64) % 12).astype(int)


def monthly_design(times: np.ndarray) -> np.ndarray:
    """Least-squares design of the monthly climatology: (time, 12), one column per calendar
    month (1 in the month of each time, 0 elsewhere)."""
    return (calendar_months(times)[:, None] == np.arange(12)[None, :]).astype(np.float64)


SEASONAL_DESIGNS = {"harmonic": harmonic_design, "monthly": monthly_design}


def design_terms(kind: str) -> int:
    """The number of columns of the seasonal design of ``kind`` (5 harmonic, 12 monthly)."""
    return SEASONAL_DESIGNS[kind](np.array([np.datetime64("2000-01-01", "ns")])).shape[1]


def _hours(times: np.ndarray) -> np.ndarray:
    return ((times - times.astype("datetime64[D]")) // np.timedelta64(1, "h")).astype(int)


def _lead_spread(rms_per_lead: np.ndarray | None, n_inits: int, leads: int,
                 mask: np.ndarray, name: str) -> np.ndarray:
    """(init, lead, y, x) float32: each lead's validation RMS (0 when not fitted), NaN on
    land; a ValueError when more leads are asked than were fitted."""
    if rms_per_lead is not None and leads > len(rms_per_lead):
        raise ValueError(f"{name} spread was fitted for {len(rms_per_lead)} leads, "
                         f"{leads} asked")
    spread = np.zeros(leads) if rms_per_lead is None else rms_per_lead[:leads]
    std = np.broadcast_to(spread.astype(np.float32)[None, :, None, None],
                          (n_inits, leads, *mask.shape)).copy()
    std[:, :, ~mask] = np.nan
    return std


def _running_mean(frames: np.ndarray, inits: np.ndarray) -> np.ndarray:
    """Per-cell mean of frames ``0..init`` for each init: (init, y, x) float64."""
    running = np.cumsum(np.nan_to_num(frames, nan=0.0), axis=0, dtype=np.float64)
    return running[inits] / (inits + 1)[:, None, None]


class ClimatologyForecaster:
    """Per-region, per-cell seasonal climatology plus a mean diurnal cycle by hour.

    kind: ``"harmonic"`` or ``"monthly"`` (``SEASONAL_DESIGNS``); coef: (region, design, y, x)
    degC on that design (5 harmonic terms or 12 calendar months); diurnal: (region, hour, y,
    x) degC added at the hours listed in ``hours`` (0 elsewhere); regions: names;
    rms_per_lead: (lead,). Unknown regions fall back to the video's own per-cell mean of
    frames 0..init.
    """

    name = "climatology"

    def __init__(self, regions: list[str], coef: np.ndarray, diurnal: np.ndarray,
                 hours: list[int], rms_per_lead: np.ndarray | None = None,
                 kind: str = "harmonic"):
        if kind not in SEASONAL_DESIGNS:
            raise ValueError(f"unknown climatology kind {kind!r}; use {sorted(SEASONAL_DESIGNS)}")
        terms = design_terms(kind)
        if np.ndim(coef) != 4 or np.shape(coef)[1] != terms:
            raise ValueError(f"a {kind} climatology needs coef (region, {terms}, y, x), got "
                             f"shape {np.shape(coef)}")
        self.regions = list(regions)
        self.coef = np.asarray(coef, dtype=np.float64)
        self.diurnal = np.asarray(diurnal, dtype=np.float64)
        self.hours = list(hours)
        self.rms_per_lead = None if rms_per_lead is None else np.asarray(rms_per_lead)
        self.kind = kind

    def knows(self, video: Video) -> bool:
        """Whether this climatology was fitted on the video's region and grid."""
        return video.region in self.regions and self.coef.shape[2:] == video.mask.shape

    def climatology(self, video: Video, times: np.ndarray) -> np.ndarray:
        """The fitted climatology of the video's region at ``times`` (any shape) -> (..., y, x)."""
        r = self.regions.index(video.region)
        hour_of = _hours(times.ravel())
        one_hot = (hour_of[:, None] == np.asarray(self.hours, dtype=int)[None, :])
        design = np.hstack([SEASONAL_DESIGNS[self.kind](times.ravel()),
                            one_hot.astype(np.float64)])
        weights = np.concatenate([self.coef[r], self.diurnal[r]]).reshape(design.shape[1], -1)
        return (design @ weights).reshape(*times.shape, *self.coef.shape[2:])

    def anomaly(self, video: Video) -> np.ndarray:
        """Every frame of a video of a fitted region minus its climatology: (time, y, x)
        float64 degC."""
        return video.frames.astype(np.float64) - self.climatology(video, video.times)

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        inits = _check_inits(video, inits, leads)
        if self.knows(video):
            mean = self.climatology(video, lead_times(video.times, inits, leads))
        else:  # unseen region: the video's own mean of frames 0..init, per cell
            mean = np.repeat(_running_mean(video.frames, inits)[:, None], leads, axis=1)
        std = _lead_spread(self.rms_per_lead, len(inits), leads, video.mask, self.name)
        mean = mean.astype(np.float32)
        mean[:, :, ~video.mask] = np.nan
        return Forecast(mean, std, inits, self.name, times=video.times, lat=video.lat,
                        lon=video.lon, attrs={"fallback": str(not self.knows(video))})


def _unique_frames(videos: Iterable[Video]) -> tuple[dict, tuple[int, int]]:
    """Each region's frames, once each: {region: {frame index in its series: (frame (y, x),
    time)}}, and the grid shape; a ValueError for grids that differ or no videos."""
    by_region: dict[str, dict[int, tuple[np.ndarray, np.datetime64]]] = {}
    shape = None
    for video in videos:
        shape = shape or video.mask.shape
        if video.mask.shape != shape:
            raise ValueError("every video of a climatology fit must have the same grid")
        frames = by_region.setdefault(video.region, {})
        for i in range(video.n_frames):
            if video.start + i not in frames:
                frames[video.start + i] = (video.frames[i].copy(), video.times[i])
    if not by_region:
        raise ValueError("cannot fit a climatology on an empty set of videos")
    return by_region, shape


def fit_climatology(videos: Iterable[Video], leads: int = DEFAULT_LEADS,
                    validation: VideoSet | list[Video] | None = None,
                    first: int = FIRST_INIT, kind: str | None = None) -> ClimatologyForecaster:
    """Least-squares climatology per region and cell on ``videos`` (the training videos, any
    iterable); frames shared by overlapping videos count once. ``kind`` None: ``monthly`` when
    the training frames are monthly (``is_monthly``), else ``harmonic`` (with hour-of-day
    offsets when they have several hours). Its std per lead comes from ``validation``, inits
    from ``first`` (zero when no validation is given)."""
    by_region, shape = _unique_frames(videos)
    series = {name: [frames[k] for k in sorted(frames)] for name, frames in by_region.items()}
    if kind is None:
        monthly = all(is_monthly(np.array([t for _, t in items])) for items in series.values())
        kind = "monthly" if monthly else "harmonic"
    all_hours = sorted({int(h) for items in series.values()
                        for h in _hours(np.array([t for _, t in items]))})
    hours = all_hours if len(all_hours) > 1 and kind == "harmonic" else []
    regions = sorted(series)
    coef = np.full((len(regions), design_terms(kind), *shape), np.nan)
    diurnal = np.zeros((len(regions), len(hours), *shape))
    for r, name in enumerate(regions):
        items = series[name]
        values = np.stack([f for f, _ in items]).astype(np.float64).reshape(len(items), -1)
        times = np.array([t for _, t in items])
        coef[r], diurnal[r] = _fit_cells(values, SEASONAL_DESIGNS[kind](times), _hours(times),
                                         hours, shape)
    clim = ClimatologyForecaster(regions, coef, diurnal, hours, kind=kind)
    if validation is not None:
        clim.rms_per_lead = _validation_rms(clim, validation, leads, first)
    return clim


def _fit_cells(values: np.ndarray, seasonal: np.ndarray, hour_of: np.ndarray, hours: list[int],
               shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell joint least squares of values (time, cell) on the seasonal design (time,
    terms; its first column constant for the harmonics) and one offset per hour of day; the
    hourly offsets are returned centred (their mean moved into the constant). NaN samples are
    left out cell by cell; cells without enough samples give NaN."""
    dummies = np.stack([hour_of == h for h in hours[1:]], axis=1).astype(np.float64) \
        if len(hours) > 1 else np.zeros((len(hour_of), 0))
    design = np.hstack([seasonal, dummies])
    present = np.isfinite(values)
    k = design.shape[1]
    outer = (design[:, :, None] * design[:, None, :]).reshape(len(design), k * k)
    normal = (present.T.astype(np.float64) @ outer).reshape(-1, k, k)  # (cell, k, k)
    rhs = np.where(present, values, 0.0).T @ design  # (cell, k)
    solvable = np.linalg.matrix_rank(normal) == design.shape[1]
    solution = np.full((values.shape[1], design.shape[1]), np.nan)
    solution[solvable] = np.linalg.solve(normal[solvable], rhs[solvable][..., None])[..., 0]
    n_seasonal = seasonal.shape[1]
    diurnal = np.zeros((values.shape[1], len(hours)))
    diurnal[:, 1:] = solution[:, n_seasonal:]
    coef = solution[:, :n_seasonal].copy()
    if hours:
        level = diurnal.mean(axis=1)
        diurnal -= level[:, None]
        coef[:, 0] += level
    return coef.T.reshape(-1, *shape), diurnal.T.reshape(-1, *shape)


class DampedPersistenceForecaster:
    """Damped anomaly persistence: ``clim(t + k) + rho^k (x_t - clim(t))`` per cell.

    climatology: the ``ClimatologyForecaster`` the anomalies are taken from; rho: (region, y,
    x) lag-1 autocorrelation of its training anomalies in [0, ``RHO_MAX``], regions as the
    climatology's; rms_per_lead: (lead,) degC, the std per lead (0 when not fitted). An unseen
    region uses its own mean and lag-1 autocorrelation of frames 0..init (``own_ar1``).
    """

    name = "damped-persistence"

    def __init__(self, climatology: ClimatologyForecaster, rho: np.ndarray,
                 rms_per_lead: np.ndarray | None = None):
        self.climatology = climatology
        self.rho = np.asarray(rho, dtype=np.float64)
        self.rms_per_lead = None if rms_per_lead is None else np.asarray(rms_per_lead)

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        inits = _check_inits(video, inits, leads)
        known = self.climatology.knows(video)
        if known:
            now = self.climatology.climatology(video, video.times[inits])  # (init, y, x)
            ahead = self.climatology.climatology(video, lead_times(video.times, inits, leads))
            rho = self.rho[self.climatology.regions.index(video.region)]  # (y, x)
        else:
            now, rho = own_ar1(video.frames, inits)  # (init, y, x) each
            ahead = now[:, None]
        k = np.arange(1, leads + 1, dtype=np.float64)[:, None, None]
        anomaly = video.frames[inits].astype(np.float64) - now
        mean = (ahead + rho[..., None, :, :] ** k * anomaly[:, None]).astype(np.float32)
        mean[:, :, ~video.mask] = np.nan
        std = _lead_spread(self.rms_per_lead, len(inits), leads, video.mask, self.name)
        return Forecast(mean, std, inits, self.name, times=video.times, lat=video.lat,
                        lon=video.lon, attrs={"fallback": str(not known)})


def _ar1(lagged: np.ndarray, squares: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The least-squares AR(1) coefficient ``sum a_s a_{s+1} / sum a_s^2`` from its two sums,
    clipped to [0, RHO_MAX]; 0 where the anomalies vanish (``squares`` below 1e-10 of
    ``scale``, the sum of the squared values they came from)."""
    rho = np.divide(lagged, squares, out=np.zeros_like(lagged),
                    where=squares > 1e-10 * np.maximum(scale, 1e-300))
    return np.clip(rho, 0.0, RHO_MAX)


def own_ar1(frames: np.ndarray, inits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A video's own per-cell mean of frames ``0..init`` and the lag-1 autocorrelation of the
    anomalies from it over those frames (pairs ``(s, s + 1)``, ``s < init``), per init: both
    (init, y, x) float64. frames: (time, y, x) degC."""
    x = np.nan_to_num(frames.astype(np.float64), nan=0.0)
    total = np.cumsum(x, axis=0)  # total[t] = sum_{s <= t} x_s
    squares = np.cumsum(x * x, axis=0)
    lagged = np.concatenate([np.zeros((1, *x.shape[1:])), np.cumsum(x[:-1] * x[1:], axis=0)])
    pairs = inits[:, None, None].astype(np.float64)  # the number of pairs up to each init
    mean = total[inits] / (pairs + 1)
    heads = total[inits] - x[inits]  # sum of x_s over the pairs' first frames
    tails = total[inits] - x[0]  # sum of x_{s+1} over the pairs' second frames
    cross = lagged[inits] - mean * (heads + tails) + pairs * mean ** 2
    spread = squares[inits] - x[inits] ** 2 - 2 * mean * heads + pairs * mean ** 2
    return mean, _ar1(cross, spread, squares[inits])


def fit_rho(climatology: ClimatologyForecaster, videos: Iterable[Video]) -> np.ndarray:
    """Per region and cell, the lag-1 autocorrelation of ``videos``' anomalies from
    ``climatology`` (the training videos): the least-squares AR(1) coefficient over the lag
    pairs inside each video, a pair shared by overlapping videos counted once, clipped to
    [0, RHO_MAX]: (region, y, x) float64, regions as the climatology's (0 for a region with no
    pairs)."""
    shape = climatology.coef.shape
    lagged, squares, scale = (np.zeros((shape[0], *shape[2:])) for _ in range(3))
    seen: dict[str, set[int]] = {}
    for video in videos:
        if not climatology.knows(video) or video.n_frames < 2:
            continue
        done = seen.setdefault(video.region, set())
        new = np.array([video.start + i not in done for i in range(video.n_frames - 1)])
        done.update(video.start + np.flatnonzero(new))
        anomaly = climatology.anomaly(video)
        heads, tails = anomaly[:-1][new], anomaly[1:][new]
        valid = np.isfinite(heads) & np.isfinite(tails)
        heads, tails = np.where(valid, heads, 0.0), np.where(valid, tails, 0.0)
        r = climatology.regions.index(video.region)
        lagged[r] += (heads * tails).sum(axis=0)
        squares[r] += (heads ** 2).sum(axis=0)
        scale[r] += np.where(valid, video.frames[:-1][new].astype(np.float64) ** 2,
                             0.0).sum(axis=0)
    return _ar1(lagged, squares, scale)


def fit_damped_persistence(climatology: ClimatologyForecaster, videos: Iterable[Video],
                           leads: int = DEFAULT_LEADS,
                           validation: VideoSet | list[Video] | None = None,
                           first: int = FIRST_INIT) -> DampedPersistenceForecaster:
    """Damped persistence on ``climatology``, its rho fitted on ``videos`` (the training
    videos, ``fit_rho``) and its std per lead on ``validation``, inits from ``first`` (zero
    when no validation is given)."""
    damped = DampedPersistenceForecaster(climatology, fit_rho(climatology, videos))
    if validation is not None:
        damped.rms_per_lead = _validation_rms(damped, validation, leads, first)
    return damped


# where a component's config keeps a climatology's fields: the baselines' names, and the
# GP's (its anomaly target's climatology), prefixed so they cannot clash with its own
BASELINE_KEYS = {"regions": "regions", "hours": "hours", "kind": "climatology_kind"}
GP_KEYS = {"regions": "climatology_regions", "hours": "climatology_hours",
           "kind": "climatology_kind"}


def climatology_entries(climatology: ClimatologyForecaster, keys: dict[str, str]) -> Component:
    """A climatology as (config entries named by ``keys``, arrays) of a bundle component."""
    config = {keys["regions"]: climatology.regions, keys["hours"]: climatology.hours,
              keys["kind"]: climatology.kind}
    arrays = {"climatology_coef": climatology.coef.astype(np.float32),
              "climatology_diurnal": climatology.diurnal.astype(np.float32)}
    return config, arrays


def climatology_from_entries(config: dict, arrays: dict, keys: dict[str, str],
                             rms_per_lead: np.ndarray | None = None) -> ClimatologyForecaster:
    """The climatology ``climatology_entries`` wrote; one without its diurnal array (the GP's
    before it kept one) has no hourly offsets, one without a kind is harmonic (older
    bundles)."""
    coef = np.asarray(arrays["climatology_coef"])
    hours = list(config.get(keys["hours"], []))
    diurnal = arrays.get("climatology_diurnal",
                         np.zeros((coef.shape[0], len(hours), *coef.shape[2:])))
    return ClimatologyForecaster(config[keys["regions"]], coef, diurnal, hours, rms_per_lead,
                                 config.get(keys["kind"], "harmonic"))


def fit_component(splits: dict[str, VideoSet], leads: int = DEFAULT_LEADS,
                  climatology_splits: tuple[str, ...] = ("A", "B"), first: int = FIRST_INIT
                  ) -> Component:
    """The bundle component ``"baselines"``: every spread on the validation split (inits from
    ``first``); the climatology and damped persistence's rho fitted on ``climatology_splits``.
    Returns (config, arrays).

    The default fits on both training sets, not A alone: with the default interleaved blocks,
    Training Set A sees only part of the year, and harmonics fitted on part of a year
    extrapolate badly into the rest.
    """
    def training() -> Iterable[Video]:
        return itertools.chain.from_iterable(splits[s] for s in climatology_splits)

    persistence = fit_persistence(splits["val"], leads, first)
    clim = fit_climatology(training(), leads, validation=splits["val"], first=first)
    damped = fit_damped_persistence(clim, training(), leads, validation=splits["val"],
                                    first=first)
    clim_config, arrays = climatology_entries(clim, BASELINE_KEYS)
    config = {"leads": leads, "first": first, "persistence_rms": persistence.rms_per_lead.tolist(),
              "climatology_rms": clim.rms_per_lead.tolist(), **clim_config,
              "climatology_splits": list(climatology_splits),
              "damped_persistence_rms": damped.rms_per_lead.tolist()}
    return config, {**arrays, "damped_rho": damped.rho.astype(np.float32)}


@fits("baselines")
def fit_for_run(splits: dict[str, VideoSet], spec: DataSpec, seed: int) -> Component:
    """``fit_component`` for the leads and first init of ``spec`` (nothing here is random:
    ``seed`` is unused)."""
    return fit_component(splits, spec.leads, first=spec.first)


@register("persistence")
def load_persistence(bundle) -> PersistenceForecaster:
    config, _ = bundle.component("baselines")
    return PersistenceForecaster(np.array(config["persistence_rms"]))


@register("climatology")
def load_climatology(bundle) -> ClimatologyForecaster:
    config, arrays = bundle.component("baselines")
    return climatology_from_entries(config, arrays, BASELINE_KEYS,
                                    np.array(config["climatology_rms"]))


@register("damped-persistence")
def load_damped_persistence(bundle) -> DampedPersistenceForecaster:
    """Damped persistence; ``BundleError`` for a bundle whose baselines predate it."""
    config, arrays = bundle.component("baselines")
    if "damped_rho" not in arrays:
        raise BundleError(f"bundle {bundle.path}'s baselines have no damped persistence (add "
                          f"it with `oceanlab train --only-components baselines --out "
                          f"{bundle.path}`)")
    return DampedPersistenceForecaster(load_climatology(bundle), arrays["damped_rho"],
                                       np.array(config["damped_persistence_rms"]))
