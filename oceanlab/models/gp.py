"""Gaussian-process baselines (paper sec. VI-A and eq. 18), exact and fast.

For each init ``t`` one GP is trained on frames ``t-9..t`` sampled at every fifth cell
(rows and columns ``2, 7, ..., 47`` of a 50x50 grid: 10x10x10 = 1000 points, fewer where a
sample falls on land). Its target is the value minus the mean of those sampled points; the
kernel is a squared-exponential ARD kernel over (time in frames, y in cells, x in cells) plus
white noise. It is queried at every water cell of frames ``t+1..t+L``.

Two data-dependent choices, made by the fit (``fit_component``) and recorded in the
component's config; a component without them is the paper's GP as above:

- ``min_samples`` (10): an axis keeps at least 10 sampled cells where it has them, the step
  being the largest up to 5 that does (``sample_step``): every fifth cell on a 50-cell axis,
  as in the paper, but every row of HadISST's 13-row 5-degree grid, where every fifth row
  leaves 3 rows 25 degrees apart and the cells between them revert to the GP's mean.
- ``target`` ``"anomaly"`` on monthly data (``baselines.is_monthly``): the GP is fitted on
  and forecasts the anomaly from a climatology of the training sets (``fit_climatology`` on
  A and B, the baselines' monthly kind), which is added back to the forecast. A 10-month
  history and 6 monthly leads span more than a year: on SST the seasonal cycle is most of
  the signal, and a stationary GP reverting to the history's mean forecasts the wrong
  season. On sub-monthly data (the paper's 6-hourly frames) the target stays ``"sst"``.

The GP itself, one per init, with its two variances and its exact solvers, is
``oceanlab.models.gp_solver``.
"""

from __future__ import annotations

import time

import numpy as np

from oceanlab.constants import DEFAULT_LEADS
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import Video, VideoSet
from oceanlab.forecast import Forecast
from oceanlab.models import fits, register
from oceanlab.models.baselines import (
    GP_KEYS,
    ClimatologyForecaster,
    climatology_entries,
    climatology_from_entries,
    fit_climatology,
    is_monthly,
    lead_times,
)
from oceanlab.models.gp_solver import (
    HISTORY,
    STEP,
    GPParams,
    History,
    centred,
    maximise_likelihood,
    predict_both,
    sample_step,
)
from oceanlab.registry import Component

MIN_SAMPLES = 10  # sampled cells an axis keeps where it has them (the paper's 10 of 50)
TARGETS = ("sst", "anomaly")  # what the GP is fitted on: the values, or their anomalies
CLIMATOLOGY_SPLITS = ("A", "B")  # the anomaly target's climatology, as the baselines'


def fit_hyperparameters(videos: VideoSet | list[Video], n_inits: int = 200,
                        seed: int = 0, min_samples: int = 0) -> GPParams:
    """Maximum-likelihood hyperparameters over ``n_inits`` random inits of ``videos``.

    Each init contributes the log marginal likelihood of its own 10-frame history (Training
    Set B in the paper's protocol), sampled as ``sample_index`` with ``min_samples``. A few
    seconds for 200 inits of 50x50 videos.
    """
    params, _ = _fit_with_score(videos, n_inits, seed, min_samples)
    return params


def _fit_with_score(videos: VideoSet | list[Video], n_inits: int,
                    seed: int, min_samples: int = 0) -> tuple[GPParams, float]:
    if len(videos) == 0:
        raise ValueError("cannot fit GP hyperparameters on an empty set of videos")
    rng = np.random.default_rng(seed)
    picks = rng.integers(len(videos), size=n_inits)
    by_pattern: dict[tuple, list] = {}  # (grid shape, present points) -> [values, yx, grid]
    for v in np.unique(picks):
        video = videos[int(v)]
        if video.n_frames < HISTORY:
            raise ValueError(f"a GP needs videos of at least {HISTORY} frames")
        inits = rng.integers(HISTORY - 1, video.n_frames, size=int((picks == v).sum()))
        history = History.gather(video.frames, inits, min_samples)
        for positions in history.groups():
            values = history.values[positions]
            key = (video.mask.shape, np.isfinite(values[0]).tobytes())
            if key in by_pattern:
                by_pattern[key][0] = np.concatenate([by_pattern[key][0], values])
            elif np.isfinite(values).any():
                by_pattern[key] = [values, history.sample_yx, history.grid]
    batches = [tuple(b) for b in by_pattern.values()]
    if not batches:
        raise ValueError("no GP training point: every sampled cell is land")
    spread = float(np.mean([np.nanmean(centred(v)[0] ** 2) for v, _, _ in batches])) or 1.0
    start = GPParams(spread, 5.0, 5.0, 5.0, 0.01 * spread)
    return maximise_likelihood(batches, start)


def is_monthly_set(videos: VideoSet | list[Video]) -> bool:
    """Whether every video of ``videos`` is monthly (``baselines.is_monthly``)."""
    return all(is_monthly(video.times) for video in videos)


def anomalies(video: Video, climatology: ClimatologyForecaster) -> Video:
    """The video with ``climatology`` (fitted on its region) subtracted from every frame."""
    return Video(climatology.anomaly(video), video.times, video.mask, video.lat, video.lon,
                 video.region, video.start)


def _climatology_of(config: dict, arrays: dict) -> ClimatologyForecaster | None:
    """The component's climatology (None for the ``"sst"`` target)."""
    target = config.get("target", "sst")
    if target not in TARGETS:
        raise ValueError(f"unknown GP target {target!r}; use {list(TARGETS)}")
    return None if target == "sst" else climatology_from_entries(config, arrays, GP_KEYS)


def fit_component(splits: dict[str, VideoSet], seed: int = 0, n_inits: int = 200,
                  target: str | None = None, min_samples: int = MIN_SAMPLES) -> Component:
    """The bundle component ``"gp"``: hyperparameters fitted on Training Set B.

    ``target`` None: ``"anomaly"`` when Training Set B is monthly (``is_monthly_set``), else
    ``"sst"``. For ``"anomaly"`` the climatology (``fit_climatology``, the kind its time step
    calls for) is fitted on Training Sets A and B (those ``splits`` has) and the GP on B's
    anomalies from it. ``min_samples``: the sampling of ``sample_index`` (0: every fifth cell
    whatever the grid). Returns (config, arrays): config holds the GPParams fields plus the
    target, sampling (``sample_steps``: the rows' and columns' steps on B's grid) and fit
    metadata; arrays the climatology of the anomaly target (none for ``"sst"``).
    """
    started = time.perf_counter()
    training = splits["B"]
    if target is None:
        target = "anomaly" if is_monthly_set(training) else "sst"
    if target not in TARGETS:
        raise ValueError(f"unknown GP target {target!r}; use {list(TARGETS)}")
    extra, arrays = {}, {}
    if target == "anomaly":
        fitted = fit_climatology(v for name in CLIMATOLOGY_SPLITS if name in splits
                                 for v in splits[name])
        extra, arrays = climatology_entries(fitted, GP_KEYS)
        extra["climatology_splits"] = [name for name in CLIMATOLOGY_SPLITS if name in splits]
        climatology = _climatology_of({"target": target, **extra}, arrays)  # as loaded
        training = [anomalies(video, climatology) for video in training]
    params, log_lik = _fit_with_score(training, n_inits, seed, min_samples)
    steps = [sample_step(n, min_samples) for n in training[0].mask.shape]
    config = {**params.to_dict(), "target": target, "history": HISTORY, "step": STEP,
              "min_samples": min_samples, "sample_steps": steps, "n_inits": n_inits,
              "seed": seed,
              "log_likelihood_per_point": log_lik, **extra,
              "fit_seconds": round(time.perf_counter() - started, 3)}
    return config, arrays


@fits("gp")
def fit_for_run(splits: dict[str, VideoSet], spec: DataSpec, seed: int) -> Component:
    """``fit_component`` with the run's seed (the GP forecasts any leads from any init)."""
    return fit_component(splits, seed)


class GPForecaster:
    """A GP baseline forecaster; ``variance`` "gp" (predictive) or "iv" (interpolation).

    With ``refit=True`` the hyperparameters are refitted by maximum likelihood on each init's
    own history (the paper's per-frame refitting), starting from ``params``. ``min_samples``:
    the sampling (``sample_index``; 0, the paper's every fifth cell). ``climatology``: None to
    forecast the SST itself (the paper), else the GP runs on the anomalies from it and the
    climatology of the forecast frames is added back; a video of a region it was not fitted
    on (or of another grid) falls back to the GP on its SST (``attrs["fallback"]``).
    """

    def __init__(self, params: GPParams, variance: str = "gp", refit: bool = False,
                 min_samples: int = 0, climatology: ClimatologyForecaster | None = None):
        if variance not in ("gp", "iv"):
            raise ValueError(f"variance must be 'gp' or 'iv', got {variance!r}")
        self.params = params
        self.variance = variance
        self.refit = refit
        self.min_samples = int(min_samples)
        self.climatology = climatology
        self.name = "gp" if variance == "gp" else "gp-iv"

    @classmethod
    def from_component(cls, config: dict, arrays: dict, variance: str = "gp") -> GPForecaster:
        """The forecaster of a ``"gp"`` component; one without ``target`` / ``min_samples``
        (made before they existed) is the paper's GP on SST at every fifth cell."""
        return cls(GPParams.from_dict(config), variance=variance,
                   min_samples=int(config.get("min_samples", 0)),
                   climatology=_climatology_of(config, arrays))

    @property
    def target(self) -> str:
        return "sst" if self.climatology is None else "anomaly"

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        both = self.forecast_both(video, inits, leads)
        return both[0] if self.variance == "gp" else both[1]

    def forecast_both(self, video: Video, inits: np.ndarray,
                      leads: int = DEFAULT_LEADS) -> tuple[Forecast, Forecast]:
        """One GP solve, two forecasts: ("gp", "gp-iv"), same mean, the two variances."""
        inits = np.asarray(inits, dtype=np.int64)
        known = self.climatology is not None and self.climatology.knows(video)
        source = anomalies(video, self.climatology) if known else video
        mean, std_gp, std_iv = predict_both(self.params, source, inits, leads, self.refit,
                                            self.min_samples)
        if known:
            mean = mean + self.climatology.climatology(video,
                                                       lead_times(video.times, inits, leads))
        common = dict(times=video.times, lat=video.lat, lon=video.lon)
        attrs = {"target": "anomaly" if known else "sst"}
        if self.climatology is not None:
            attrs["fallback"] = str(not known)
        return (Forecast(mean, std_gp, inits, "gp", **common,
                         attrs={"variance": "gp predictive (latent + noise)", **attrs}),
                Forecast(mean, std_iv, inits, "gp-iv", **common,
                         attrs={"variance": "interpolation variance (eq. 18)", **attrs}))


@register("gp")
def load_gp(bundle) -> GPForecaster:
    return GPForecaster.from_component(*bundle.component("gp"), variance="gp")


@register("gp-iv")
def load_gp_iv(bundle) -> GPForecaster:
    return GPForecaster.from_component(*bundle.component("gp"), variance="iv")
