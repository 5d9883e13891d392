"""Scores the pages show: one init's forecasts, its true frames and their per-lead RMSE and
coverage, the std colour scale of a video, one init's forecasts as a Dataset, and the test
results recomputed on a few test videos (with progress inside each model's step)."""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
import xarray as xr

from oceanlab.appcore.timing import format_seconds
from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import Video, VideoSet
from oceanlab.forecast import Forecast, Forecaster, valid_inits
from oceanlab.metrics import lead_scores
from oceanlab.paths import cache_dir
from oceanlab.registry import bundle_identity


def forecast_init(forecaster: Forecaster, video: Video, init: int,
                  leads: int = DEFAULT_LEADS) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) of one init, each (lead, y, x) degC NaN land."""
    fc = forecaster.forecast(video, np.array([init]), leads)
    return fc.mean[0], fc.std[0]


def truth_after(video: Video, init: int, leads: int = DEFAULT_LEADS) -> np.ndarray:
    """True frames ``init+1..init+leads``: (lead, y, x) degC."""
    if init + leads >= video.n_frames:
        raise ValueError(f"init {init} has fewer than {leads} frames after it in this video")
    return video.frames[init + 1:init + 1 + leads]


def init_scores(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]],
                edges: dict[str, np.ndarray] | None = None) -> pd.DataFrame:
    """Per model and lead on the water cells: RMSE (degC), coverage of the 68% band, mean std.

    truth: (lead, y, x); forecasts: model -> (mean, std), each (lead, y, x); edges: model ->
    (lead, 2) band edges in std (``forecast.band_edges``; mean +/- std for a model not in it).
    Rows of model, lead (1-based), rmse, coverage, mean std; NaN where a lead has no water cell.
    """
    edges = edges or {}
    n_leads = truth.shape[0]
    rows = []
    for name, (mean, std) in forecasts.items():
        per_lead = lead_scores((mean - truth).reshape(n_leads, -1), std.reshape(n_leads, -1),
                               edges.get(name))
        rows += [{"model": name, "lead": k + 1, "rmse": float(per_lead["rmse"][k]),
                  "coverage": float(per_lead["picp"][k]),
                  "mean std": float(per_lead["mean_std"][k])} for k in range(n_leads)]
    return pd.DataFrame(rows)


def std_scale(stds: list[np.ndarray], quantile: float = 0.99) -> tuple[float, float]:
    """(0, top) degC of a std colour scale: the ``quantile`` of the finite values of ``stds``
    (any shapes), so one extreme cell does not wash out the rest; (0, 1) when none."""
    values = np.concatenate([np.asarray(s)[np.isfinite(s)].ravel() for s in stds])
    top = float(np.quantile(values, quantile)) if values.size else 1.0
    return 0.0, top if top > 0 else 1.0


def init_dataset(video: Video, init: int, truth: np.ndarray,
                 forecasts: dict[str, tuple[np.ndarray, np.ndarray]]) -> xr.Dataset:
    """One init's forecasts (``Forecast.to_xarray`` of each model, stacked over ``model``,
    ``mean`` and ``std`` in degC) with the true frames (``truth``, (lead, y, x) degC) beside
    them."""
    parts = [Forecast(mean[None], std[None], np.array([init]), name, times=video.times,
                      lat=video.lat, lon=video.lon).to_xarray().drop_attrs(deep=False)
             for name, (mean, std) in forecasts.items()]
    ds = xr.concat(parts, dim="model").assign_coords(model=list(forecasts))
    ds["truth"] = (("lead", "y", "x"), truth,
                   {"units": "degC", "long_name": "true frames init+1..init+L"})
    ds.attrs.update(region=video.region, init=int(init),
                    init_time=str(np.datetime_as_string(video.times[init], unit="h")))
    return ds


def normalised_scale(forecasters: dict[str, Forecaster]) -> float | None:
    """degC per normalised unit (for NMPIW/CWC) from the first model with a normaliser."""
    for forecaster in forecasters.values():
        normaliser = getattr(forecaster, "normaliser", None)
        if normaliser is not None:
            return float(normaliser.scale)
    return None


class _ReportingForecaster:
    """A forecaster that calls ``on_inits(name, n)`` after each forecast of ``n`` inits; every
    other attribute (identity, normaliser) is the wrapped forecaster's."""

    def __init__(self, inner: Forecaster, on_inits):
        self.inner, self.on_inits, self.name = inner, on_inits, inner.name

    def __getattr__(self, attr: str):
        return getattr(self.inner, attr)

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        fc = self.inner.forecast(video, inits, leads)
        self.on_inits(self.name, len(inits))
        return fc


class RecomputeProgress:
    """Progress of ``recompute_results``. ``evaluate`` forecasts the models of one video
    together, chunk by chunk (each model's chunk in turn), then the next video; a model with
    cached statistics is not forecast at all. The time left comes from each model's own
    seconds per init so far (a model not timed yet: the average of those timed).

    report: ``callable(fraction, message)``."""

    def __init__(self, names: list[str], inits_per_video: list[int], report):
        self.names, self.inits, self.report = names, inits_per_video, report
        self.video = 0  # videos finished
        self.done = dict.fromkeys(names, 0)  # inits forecast in the current video, per model
        self.seconds = dict.fromkeys(names, 0.0)
        self.counted = dict.fromkeys(names, 0)
        self.last = time.perf_counter()

    @property
    def total(self) -> int:
        """Forecasts in all: inits of every video times models."""
        return sum(self.inits) * len(self.names)

    def steps_done(self, done: int) -> None:
        """``evaluate``'s progress: ``done`` (video, model) steps finished."""
        video = done // len(self.names)
        if video != self.video:
            self.video, self.done = video, dict.fromkeys(self.names, 0)
        self.last = time.perf_counter()
        self._say()

    def inits_done(self, name: str, n: int) -> None:
        """A chunk of ``n`` inits of model ``name`` forecast."""
        now = time.perf_counter()
        self.seconds[name] += now - self.last
        self.counted[name] += n
        self.done[name] += n
        self.last = now
        self._say()

    def seconds_left(self) -> float | None:
        """Seconds the forecasts left should take, None before any was timed."""
        rates = {m: self.seconds[m] / self.counted[m] for m in self.names if self.counted[m]}
        if not rates:
            return None
        if self.video >= len(self.inits):
            return 0.0
        average = float(np.mean(list(rates.values())))
        later = sum(self.inits[self.video + 1:])
        return sum(max(self.inits[self.video] - self.done[m], 0) * rates.get(m, average)
                   + later * rates.get(m, average) for m in self.names)

    def _say(self) -> None:
        if self.video >= len(self.inits):
            self.report(1.0, "done")
            return
        in_video = self.inits[self.video] * len(self.names)
        done = min(sum(self.done.values()), in_video)
        before = sum(self.inits[:self.video]) * len(self.names)
        left = self.seconds_left()
        when = "estimating the time left" if left is None else \
            f"about {format_seconds(left)} left in all"
        self.report(min((before + done) / max(self.total, 1), 1.0),
                    f"video {self.video + 1}/{len(self.inits)}: {done}/{in_video} forecasts "
                    f"({len(self.names)} models x {self.inits[self.video]} inits; {when})")


RECOMPUTE_CHUNK = 32  # inits per forecaster call: progress about every 32 inits


def recompute_results(forecasters: dict[str, Forecaster], videos: VideoSet, n_videos: int,
                      manifest: dict, leads: int = DEFAULT_LEADS, first: int = FIRST_INIT,
                      report=None) -> xr.Dataset:
    """``evaluate`` on the first ``n_videos`` test videos for ``leads`` frames ahead from
    init ``first`` on (the data's forecast window; per-video statistics cached in the cache
    folder). report: ``callable(fraction, message)``, called after every chunk of inits of
    every model (``RecomputeProgress``)."""
    from oceanlab.protocol.evaluation import evaluate

    if not 1 <= n_videos <= len(videos):
        raise ValueError(f"choose 1..{len(videos)} test videos, got {n_videos}")
    chosen = [videos[i] for i in range(n_videos)]
    names = list(forecasters)
    tracker = RecomputeProgress(names, [valid_inits(v.n_frames, leads, first).size
                                        for v in chosen], report or (lambda *_: None))
    wrapped = {n: _ReportingForecaster(f, tracker.inits_done) for n, f in forecasters.items()}
    return evaluate(wrapped, chosen, leads=leads, first_init=first,
                    scale=normalised_scale(forecasters), cache_dir=cache_dir() / "app-results",
                    identity=bundle_identity(manifest),
                    progress=lambda done, total, message: tracker.steps_done(done),
                    split="test", init_chunk=RECOMPUTE_CHUNK)
