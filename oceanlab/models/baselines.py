"""Reference baselines: persistence and climatology forecasters.

- ``persistence``: mean = the last observed frame for every lead; std per lead = the RMS of
  persistence errors on the validation split (one number per lead).
- ``climatology``: mean = a per-region, per-cell climatology fitted on Training Set A by least
  squares: a mean, annual and semi-annual harmonics of the time of year, plus the mean diurnal
  cycle as one offset per hour of day (when the data has more than one hour; fitted jointly
  with the harmonics, centred over the hours); std per lead = the RMS of its
  errors on the validation split. For a region it was not fitted on (or a grid of another
  shape), it falls back to the video's own per-cell mean of frames ``0..init``.

Both are stored in one bundle component, ``"baselines"``.
"""

from __future__ import annotations

import numpy as np

from oceanlab.data.videos import VideoSet
from oceanlab.forecast import DEFAULT_LEADS, Forecast, Video, valid_inits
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


def _rms_per_lead(errors_by_lead: list[list[np.ndarray]]) -> np.ndarray:
    """RMS over water of the errors collected for each lead: (lead,) degC."""
    out = []
    for errors in errors_by_lead:
        flat = np.concatenate([e[np.isfinite(e)] for e in errors])
        out.append(np.sqrt(np.mean(flat.astype(np.float64) ** 2)))
    return np.array(out)


def _validation_rms(forecaster, videos: VideoSet | list[Video], leads: int) -> np.ndarray:
    """RMS error per lead of ``forecaster`` mean over every valid init of ``videos``."""
    if len(videos) == 0:
        raise ValueError("cannot fit a baseline's spread on an empty set of videos")
    errors = [[] for _ in range(leads)]
    for video in videos:
        inits = valid_inits(video.n_frames, leads)
        forecast = forecaster.forecast(video, inits, leads)
        for k in range(1, leads + 1):
            errors[k - 1].append(forecast.mean[:, k - 1] - video.frames[inits + k])
    return _rms_per_lead(errors)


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


def fit_persistence(videos: VideoSet | list[Video], leads: int = DEFAULT_LEADS
                    ) -> PersistenceForecaster:
    """Persistence with its std per lead = RMS of persistence errors on ``videos``."""
    return PersistenceForecaster(_validation_rms(PersistenceForecaster(np.zeros(leads)),
                                                 videos, leads))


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
        design = harmonic_design(times.ravel())
        field = np.einsum("tk,kyx->tyx", design, self.coef[r])
        if self.hours:
            hour_of = _hours(times.ravel())
            slot = np.searchsorted(self.hours, hour_of).clip(0, len(self.hours) - 1)
            known = np.asarray(self.hours)[slot] == hour_of
            field[known] += self.diurnal[r][slot[known]]
        return field.reshape(*times.shape, *field.shape[1:])

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        inits = _check_inits(video, inits, leads)
        if self.knows(video):
            mean = self.climatology(video, _lead_times(video, inits, leads))
        else:  # unseen region: the video's own mean of frames 0..init, per cell
            running = np.cumsum(np.nan_to_num(video.frames, nan=0.0), axis=0, dtype=np.float64)
            own_mean = running[inits] / (inits + 1)[:, None, None]
            mean = np.repeat(own_mean[:, None], leads, axis=1)
        mean = np.where(video.mask, mean, np.nan)
        if self.rms_per_lead is None:
            std = np.zeros_like(mean)
        elif leads > len(self.rms_per_lead):
            raise ValueError(f"climatology spread was fitted for {len(self.rms_per_lead)} "
                             f"leads, {leads} asked")
        else:
            std = np.broadcast_to(self.rms_per_lead[:leads, None, None], mean.shape)
        std = np.where(video.mask, std, np.nan)
        return Forecast(mean, std, inits, self.name, times=video.times, lat=video.lat,
                        lon=video.lon, attrs={"fallback": str(not self.knows(video))})


def fit_climatology(videos: VideoSet | list[Video], leads: int = DEFAULT_LEADS,
                    validation: VideoSet | list[Video] | None = None) -> ClimatologyForecaster:
    """Least-squares climatology per region and cell on ``videos`` (Training Set A); frames
    shared by overlapping videos count once. Its std per lead comes from ``validation``
    (zero when none is given)."""
    if len(videos) == 0:
        raise ValueError("cannot fit a climatology on an empty set of videos")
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
        clim.rms_per_lead = _validation_rms(clim, validation, leads)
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
    normal = np.einsum("tc,ti,tj->cij", present.astype(np.float64), design, design)
    rhs = np.einsum("tc,ti->ci", np.where(present, values, 0.0), design)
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


def fit_component(splits: dict[str, VideoSet], leads: int = DEFAULT_LEADS
                  ) -> tuple[dict, dict[str, np.ndarray]]:
    """The bundle component ``"baselines"``: climatology fitted on split A, both spreads on
    the validation split. Returns (config, arrays)."""
    persistence = fit_persistence(splits["val"], leads)
    clim = fit_climatology(splits["A"], leads, validation=splits["val"])
    config = {"leads": leads, "persistence_rms": persistence.rms_per_lead.tolist(),
              "climatology_rms": clim.rms_per_lead.tolist(), "regions": clim.regions,
              "hours": clim.hours}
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
