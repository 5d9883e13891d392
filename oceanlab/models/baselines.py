"""Reference baselines: persistence and climatology forecasters.

- ``persistence``: mean = the last observed frame for every lead; std per lead = the RMS of
  persistence errors on the validation split (one number per lead).
- ``climatology``: mean = a per-region, per-cell climatology fitted by least squares on the
  training sets (A and B by default, see ``fit_component``): a mean, annual and semi-annual
  harmonics of the time of year, and the mean diurnal cycle as one offset per hour of day
  (when the data has more than one hour; fitted jointly, centred over the hours); std per
  lead = the RMS of its errors on the validation split. For a region it was not fitted on
  (or a grid of another shape), it falls back to the video's own per-cell mean of frames
  ``0..init``.

Both are stored in one bundle component, ``"baselines"``.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import numpy as np

from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import Video, VideoSet
from oceanlab.forecast import Forecast, valid_inits
from oceanlab.models import register

YEAR_DAYS = 365.2425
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


def _lead_times(video: Video, inits: np.ndarray, leads: int) -> np.ndarray:
    """(init, lead) times of the forecast frames, extrapolated by the video's time step
    (so a forecast never needs the video to contain its future frames)."""
    step = np.median(np.diff(video.times)) if video.n_frames > 1 else np.timedelta64(6, "h")
    return video.times[inits][:, None] + step * np.arange(1, leads + 1)[None, :]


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
    """Least-squares design of the seasonal climatology: (time, 5) =
    [1, cos, sin of the annual phase, cos, sin of the semi-annual phase]."""
    days = (times - np.datetime64("2000-01-01")) / _DAY
    phase = 2 * np.pi * days / YEAR_DAYS
    return np.column_stack([np.ones_like(phase), np.cos(phase), np.sin(phase),
                            np.cos(2 * phase), np.sin(2 * phase)])


def _hours(times: np.ndarray) -> np.ndarray:
    return ((times - times.astype("datetime64[D]")) // np.timedelta64(1, "h")).astype(int)


class ClimatologyForecaster:
    """Per-region, per-cell seasonal harmonics plus a mean diurnal cycle by hour.

    coef: (region, 5, y, x) degC on ``harmonic_design``; diurnal: (region, hour, y, x) degC
    added at the hours listed in ``hours`` (0 elsewhere); regions: names; rms_per_lead: (lead,).
    Unknown regions fall back to the video's own per-cell mean of frames 0..init.
    """

    name = "climatology"

    def __init__(self, regions: list[str], coef: np.ndarray, diurnal: np.ndarray,
                 hours: list[int], rms_per_lead: np.ndarray | None = None):
        self.regions = list(regions)
        self.coef = np.asarray(coef, dtype=np.float64)
        self.diurnal = np.asarray(diurnal, dtype=np.float64)
        self.hours = list(hours)
        self.rms_per_lead = None if rms_per_lead is None else np.asarray(rms_per_lead)

    def knows(self, video: Video) -> bool:
        """Whether this climatology was fitted on the video's region and grid."""
        return video.region in self.regions and self.coef.shape[2:] == video.mask.shape

    def climatology(self, video: Video, times: np.ndarray) -> np.ndarray:
        """The fitted climatology of the video's region at ``times`` (any shape) -> (..., y, x)."""
        r = self.regions.index(video.region)
        hour_of = _hours(times.ravel())
        one_hot = (hour_of[:, None] == np.asarray(self.hours, dtype=int)[None, :])
        design = np.hstack([harmonic_design(times.ravel()), one_hot.astype(np.float64)])
        weights = np.concatenate([self.coef[r], self.diurnal[r]]).reshape(design.shape[1], -1)
        return (design @ weights).reshape(*times.shape, *self.coef.shape[2:])

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        inits = _check_inits(video, inits, leads)
        if self.knows(video):
            mean = self.climatology(video, _lead_times(video, inits, leads)).astype(np.float32)
        else:  # unseen region: the video's own mean of frames 0..init, per cell
            running = np.cumsum(np.nan_to_num(video.frames, nan=0.0), axis=0, dtype=np.float64)
            own_mean = (running[inits] / (inits + 1)[:, None, None]).astype(np.float32)
            mean = np.repeat(own_mean[:, None], leads, axis=1)
        if self.rms_per_lead is not None and leads > len(self.rms_per_lead):
            raise ValueError(f"climatology spread was fitted for {len(self.rms_per_lead)} "
                             f"leads, {leads} asked")
        spread = np.zeros(leads) if self.rms_per_lead is None else self.rms_per_lead[:leads]
        std = np.repeat(spread.astype(np.float32), video.mask.size).reshape(leads,
                                                                             *video.mask.shape)
        std = np.repeat(std[None], len(inits), axis=0)
        mean[:, :, ~video.mask] = np.nan
        std[:, :, ~video.mask] = np.nan
        return Forecast(mean, std, inits, self.name, times=video.times, lat=video.lat,
                        lon=video.lon, attrs={"fallback": str(not self.knows(video))})


def fit_climatology(videos: Iterable[Video], leads: int = DEFAULT_LEADS,
                    validation: VideoSet | list[Video] | None = None,
                    first: int = FIRST_INIT) -> ClimatologyForecaster:
    """Least-squares climatology per region and cell on ``videos`` (the training videos, any
    iterable); frames shared by overlapping videos count once. Its std per lead comes from
    ``validation``, inits from ``first`` (zero when no validation is given)."""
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
    all_hours = sorted({int(h) for region in by_region.values()
                        for h in _hours(np.array([t for _, t in region.values()]))})
    hours = all_hours if len(all_hours) > 1 else []
    regions = sorted(by_region)
    coef = np.full((len(regions), 5, *shape), np.nan)
    diurnal = np.zeros((len(regions), len(hours), *shape))
    for r, name in enumerate(regions):
        items = [by_region[name][k] for k in sorted(by_region[name])]
        values = np.stack([f for f, _ in items]).astype(np.float64).reshape(len(items), -1)
        times = np.array([t for _, t in items])
        coef[r], diurnal[r] = _fit_cells(values, times, hours, shape)
    clim = ClimatologyForecaster(regions, coef, diurnal, hours)
    if validation is not None:
        clim.rms_per_lead = _validation_rms(clim, validation, leads, first)
    return clim


def _fit_cells(values: np.ndarray, times: np.ndarray, hours: list[int],
               shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell joint least squares of values (time, cell) on the harmonics and one offset per
    hour of day; the hourly offsets are returned centred (their mean moved into the constant).
    NaN samples are left out cell by cell; cells without enough samples give NaN."""
    harmonics = harmonic_design(times)
    hour_of = _hours(times)
    dummies = np.stack([hour_of == h for h in hours[1:]], axis=1).astype(np.float64) \
        if len(hours) > 1 else np.zeros((len(times), 0))
    design = np.hstack([harmonics, dummies])
    present = np.isfinite(values)
    k = design.shape[1]
    outer = (design[:, :, None] * design[:, None, :]).reshape(len(design), k * k)
    normal = (present.T.astype(np.float64) @ outer).reshape(-1, k, k)  # (cell, k, k)
    rhs = np.where(present, values, 0.0).T @ design  # (cell, k)
    solvable = np.linalg.matrix_rank(normal) == design.shape[1]
    solution = np.full((values.shape[1], design.shape[1]), np.nan)
    solution[solvable] = np.linalg.solve(normal[solvable], rhs[solvable][..., None])[..., 0]
    n_harmonic = harmonics.shape[1]
    diurnal = np.zeros((values.shape[1], len(hours)))
    diurnal[:, 1:] = solution[:, n_harmonic:]
    coef = solution[:, :n_harmonic].copy()
    if hours:
        level = diurnal.mean(axis=1)
        diurnal -= level[:, None]
        coef[:, 0] += level
    return coef.T.reshape(-1, *shape), diurnal.T.reshape(-1, *shape)


def fit_component(splits: dict[str, VideoSet], leads: int = DEFAULT_LEADS,
                  climatology_splits: tuple[str, ...] = ("A", "B"), first: int = FIRST_INIT
                  ) -> tuple[dict, dict[str, np.ndarray]]:
    """The bundle component ``"baselines"``: both spreads on the validation split (inits from
    ``first``); the climatology fitted on ``climatology_splits``. Returns (config, arrays).

    The default fits the climatology on both training sets, not A alone: with the default
    interleaved blocks, Training Set A sees only part of the year, and harmonics fitted on
    part of a year extrapolate badly into the rest.
    """
    persistence = fit_persistence(splits["val"], leads, first)
    clim = fit_climatology(itertools.chain.from_iterable(splits[s] for s in climatology_splits),
                           leads, validation=splits["val"], first=first)
    config = {"leads": leads, "first": first, "persistence_rms": persistence.rms_per_lead.tolist(),
              "climatology_rms": clim.rms_per_lead.tolist(), "regions": clim.regions,
              "hours": clim.hours, "climatology_splits": list(climatology_splits)}
    arrays = {"climatology_coef": clim.coef.astype(np.float32),
              "climatology_diurnal": clim.diurnal.astype(np.float32)}
    return config, arrays


@register("persistence")
def load_persistence(bundle) -> PersistenceForecaster:
    config, _ = bundle.component("baselines")
    return PersistenceForecaster(np.array(config["persistence_rms"]))


@register("climatology")
def load_climatology(bundle) -> ClimatologyForecaster:
    config, arrays = bundle.component("baselines")
    return ClimatologyForecaster(config["regions"], arrays["climatology_coef"],
                                 arrays["climatology_diurnal"], config["hours"],
                                 np.array(config["climatology_rms"]))
