"""Streamlit-free helpers behind the app's pages: data source, test videos, models, forecasts,
per-init scores and the glider session. Pages wrap these in Streamlit caches and widgets.

Environment variables (all optional):

- ``OCEANLAB_BUNDLE``: the model bundle folder (default ``oceanlab.paths.DEFAULT_BUNDLE``).
- ``OCEANLAB_SYNTH_REGIONS`` / ``OCEANLAB_SYNTH_FRAMES``: shrink the embedded synthetic ocean
  to the first N regions / N frames (generated on the fly, not cached on disk), for tests
  and quick looks. Unset, the full default set comes from ``load_synthetic`` (cached).
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from oceanlab import atomic
from oceanlab.constants import DEFAULT_LEADS, DEFAULT_TMAX, DEFAULT_TMIN, END_FRAME, FIRST_INIT
from oceanlab.data.videos import SplitConfig, Video, VideoSet, make_splits
from oceanlab.forecast import Forecast, Forecaster, valid_inits
from oceanlab.paths import DEFAULT_BUNDLE, cache_dir
from oceanlab.registry import bundle_identity

ENV_BUNDLE = "OCEANLAB_BUNDLE"
ENV_SYNTH_REGIONS = "OCEANLAB_SYNTH_REGIONS"
ENV_SYNTH_FRAMES = "OCEANLAB_SYNTH_FRAMES"
MIN_VIDEO_FRAMES = FIRST_INIT + DEFAULT_LEADS + 1


# Data source.

@dataclass(frozen=True)
class DataSource:
    """Where the app's ocean comes from: the embedded synthetic set (``path`` None) or a
    NetCDF file cut into ``tile`` x ``tile`` regions. Hashable, so it can key caches."""

    path: str | None = None
    tile: int = 50
    label: str = ""

    @property
    def is_synthetic(self) -> bool:
        return self.path is None

    def describe(self) -> str:
        if self.is_synthetic:
            regions, frames = synthetic_size()
            size = "" if regions is None and frames is None else \
                f" (reduced: {regions or 'all'} regions, {frames or 'all'} frames)"
            return f"embedded synthetic SCB-like ocean{size}"
        return f"NetCDF file {self.label or Path(self.path).name} ({self.tile}x{self.tile} tiles)"


def _positive_env(name: str) -> int | None:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return None
    if not raw.isdigit() or int(raw) < 1:
        raise ValueError(f"{name} must be a positive whole number, got {raw!r}")
    return int(raw)


def synthetic_size() -> tuple[int | None, int | None]:
    """(regions, frames) asked for by ``OCEANLAB_SYNTH_REGIONS`` / ``_FRAMES`` (None: default)."""
    return _positive_env(ENV_SYNTH_REGIONS), _positive_env(ENV_SYNTH_FRAMES)


def load_ocean(source: DataSource) -> xr.Dataset:
    """The ocean Dataset of ``source``; ValueError with the loader's message on bad input."""
    if source.is_synthetic:
        from oceanlab.data import synthetic

        regions, frames = synthetic_size()
        if regions is None and frames is None:
            return synthetic.load_synthetic()
        return synthetic.generate(regions=regions, n_frames=frames or synthetic.N_FRAMES)
    from oceanlab.data.io import open_ocean

    path = Path(source.path)
    if not path.is_file():
        raise ValueError(f"no file at {path}")
    try:
        return open_ocean(path, tile=source.tile)
    except ValueError:
        raise
    except (OSError, KeyError, TypeError, IndexError) as err:
        raise ValueError(f"{path.name} could not be read as NetCDF: {err}") from None


def save_upload(name: str, data: bytes) -> Path:
    """Keep an uploaded file in the cache folder, named by its content hash (a stable cache key)."""
    digest = hashlib.sha256(data).hexdigest()[:16]
    folder = cache_dir() / "uploads"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{digest}-{Path(name).name}"
    if not path.exists():
        atomic.write_bytes(path, data)
    return path


# Videos.

def split_config(n_time: int) -> SplitConfig:
    """The paper's splits (200-frame videos, 150 overlap) when the series is long enough,
    else one video per time block (for short files and the reduced test ocean)."""
    default = SplitConfig()
    if n_time // default.blocks >= default.length:
        return default
    length = n_time // default.blocks
    if length < MIN_VIDEO_FRAMES:
        raise ValueError(f"{n_time} frames are too few: the app needs {default.blocks} time "
                         f"blocks of at least {MIN_VIDEO_FRAMES} frames "
                         f"({default.blocks * MIN_VIDEO_FRAMES} frames)")
    return SplitConfig(length=length, overlap=0)


def test_videos(ocean: xr.Dataset) -> VideoSet:
    """The test split of ``ocean`` (see ``split_config``)."""
    return make_splits(ocean, split_config(ocean.sizes["time"]))["test"]


def video_labels(videos: VideoSet) -> list[str]:
    """One label per video: 'index: region, first day (frames)'."""
    times = videos.ocean["time"].values
    names = videos.ocean["region"].values
    return [f"{i}: {names[r]}, from {np.datetime_as_string(times[s], unit='D')}"
            for i, (r, s) in enumerate(zip(videos.region_index, videos.start, strict=True))]


def explorer_inits(video: Video, leads: int = DEFAULT_LEADS) -> np.ndarray:
    """Inits a user may pick in a video: every one with ``leads`` true frames after it."""
    return valid_inits(video.n_frames, leads, FIRST_INIT)


def init_label(video: Video, init: int) -> str:
    return f"frame {init} ({np.datetime_as_string(video.times[init], unit='h')})"


# Models.

def bundle_path() -> Path:
    """The bundle folder: ``$OCEANLAB_BUNDLE``, else the shipped default."""
    raw = os.environ.get(ENV_BUNDLE, "").strip()
    return Path(raw) if raw else DEFAULT_BUNDLE


@dataclass
class LoadedModels:
    """A bundle's manifest, its forecasters by name, and why any known model is missing."""

    manifest: dict
    forecasters: dict[str, Forecaster]
    missing: dict[str, str]


def load_models(path: str | Path) -> LoadedModels:
    """Every model the bundle provides; BundleError (a ValueError) when the bundle is missing
    or broken or provides no model at all."""
    from oceanlab.models import MODELS, load_forecasters
    from oceanlab.registry import BundleError, load_bundle

    path = Path(path)
    if not path.exists():
        raise BundleError(f"no model bundle at {path}; train one with `oceanlab train` or set "
                          f"{ENV_BUNDLE} to a bundle folder")
    bundle = load_bundle(path)
    load_forecasters(bundle, [])  # registers every model module
    forecasters, missing = {}, {}
    for name in MODELS:
        try:
            forecasters.update(load_forecasters(bundle, [name]))
        except BundleError as err:
            missing[name] = str(err)
    if not forecasters:
        raise BundleError(f"bundle {path} provides no model: "
                          + "; ".join(f"{n}: {m}" for n, m in missing.items()))
    return LoadedModels(bundle.manifest, forecasters, missing)


def bundle_facts(manifest: dict) -> dict[str, str]:
    """A few human-readable facts of a manifest: components, when and how it was trained,
    on what data, how long it took, and when and how it was recalibrated."""
    def scalars(d: dict) -> str:
        return ", ".join(f"{k}={v}" for k, v in d.items() if isinstance(v, str | int | float))

    facts = {"components": ", ".join(sorted(manifest.get("components", {})))}
    for key in ("preset", "created", "command", "device"):
        if isinstance(manifest.get(key), str | int | float):
            facts[key] = str(manifest[key])
    config = manifest.get("config")
    if isinstance(config, dict) and {"members", "filters", "epochs"} <= set(config):
        facts["ensemble"] = (f"{config['members']} members, filters {tuple(config['filters'])}, "
                             f"{config['epochs']} epochs ({config.get('objective', '?')})")
    if isinstance(manifest.get("data"), dict) and scalars(manifest["data"]):
        facts["data"] = scalars(manifest["data"])
    seconds = manifest.get("training_seconds")
    if isinstance(seconds, dict):
        seconds = sum(v for v in seconds.values() if isinstance(v, int | float))
    if isinstance(seconds, int | float) and seconds > 0:
        facts["training time"] = f"{seconds / 60:.1f} min"
    recalibrated = manifest.get("recalibrated")
    if isinstance(recalibrated, dict):
        facts["recalibrated"] = " ".join(str(recalibrated[k]) for k in ("created", "command")
                                         if isinstance(recalibrated.get(k), str))
    return facts


def stored_results(manifest: dict) -> xr.Dataset | None:
    """The bundle's recorded test results (model, lead), or None when it has none."""
    from oceanlab.protocol.results import load_results

    if not manifest.get("test_results"):
        return None
    return load_results(manifest)


# Forecasts of one init.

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


def init_scores(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]]
                ) -> pd.DataFrame:
    """Per model and lead on the water cells: RMSE (degC), coverage of mean +/- std, mean std.

    truth: (lead, y, x); forecasts: model -> (mean, std), each (lead, y, x).
    """
    rows = []
    water = np.isfinite(truth)
    for name, (mean, std) in forecasts.items():
        for k in range(truth.shape[0]):
            ok = water[k] & np.isfinite(mean[k]) & np.isfinite(std[k])
            err = mean[k][ok] - truth[k][ok]
            rows.append({"model": name, "lead": k + 1,
                         "rmse": float(np.sqrt(np.mean(err ** 2))) if err.size else np.nan,
                         "coverage": float(np.mean(np.abs(err) <= std[k][ok]))
                         if err.size else np.nan,
                         "mean std": float(np.mean(std[k][ok])) if err.size else np.nan})
    return pd.DataFrame(rows)


def default_cell(video: Video) -> tuple[int, int]:
    """The water cell nearest the grid's centre, as (y, x)."""
    ys, xs = np.nonzero(video.mask)
    if ys.size == 0:
        raise ValueError("this video has no water cell")
    ny, nx = video.mask.shape
    i = int(np.argmin((ys - (ny - 1) / 2) ** 2 + (xs - (nx - 1) / 2) ** 2))
    return int(ys[i]), int(xs[i])


def check_cell(video: Video, y: int, x: int) -> tuple[int, int]:
    """(y, x) as ints inside the grid; ValueError when off the grid."""
    ny, nx = video.mask.shape
    if not (0 <= y < ny and 0 <= x < nx):
        raise ValueError(f"cell ({y}, {x}) is off the {ny}x{nx} grid")
    return int(y), int(x)


# Recomputed test results.

def normalised_scale(forecasters: dict[str, Forecaster]) -> float | None:
    """degC per normalised unit (for NMPIW/CWC) from the first model with a normaliser."""
    for forecaster in forecasters.values():
        normaliser = getattr(forecaster, "normaliser", None)
        if normaliser is not None:
            return float(normaliser.scale)
    return None


def recompute_results(forecasters: dict[str, Forecaster], videos: VideoSet, n_videos: int,
                      manifest: dict, progress=None) -> xr.Dataset:
    """``evaluate`` on the first ``n_videos`` test videos (per-video statistics cached in the
    cache folder); progress: ``callable(done, total, message)``."""
    from oceanlab.protocol.evaluation import evaluate

    if not 1 <= n_videos <= len(videos):
        raise ValueError(f"choose 1..{len(videos)} test videos, got {n_videos}")
    return evaluate(forecasters, [videos[i] for i in range(n_videos)], first_init=FIRST_INIT,
                    scale=normalised_scale(forecasters), cache_dir=cache_dir() / "app-results",
                    identity=bundle_identity(manifest), progress=progress, split="test")


# Glider missions.

MCTS_PLANNERS = ("mcts", "mcts-scenarios")


def mission_span(video: Video, depth: int) -> tuple[int, int]:
    """(first, end) frames of a mission on ``video``: the paper's 10..180, shortened to what a
    shorter video allows (it needs ``end + depth`` frames)."""

    end = min(END_FRAME, video.n_frames - depth)
    if end <= FIRST_INIT:
        raise ValueError(f"a video of {video.n_frames} frames is too short for a mission from "
                         f"frame {FIRST_INIT} with a {depth}-step horizon")
    return FIRST_INIT, end


class VideoForecast:
    """Forecasts of every init of a video (``FIRST_INIT..n_frames - 1 - leads``, ``leads``
    leads) that fill in chunk by chunk: on demand (``ensure``, as a mission reaches them) or
    in the background (``BackgroundFiller``), so one forecaster call of a few inits is all a
    page waits for. ``forecast`` is the Forecast (its arrays are filled in place; inits not
    computed yet are NaN). Member samples are kept only with ``keep_samples`` (large; the
    first chunk is then computed at once, to size them). With ``cache_file``, a complete
    forecast is saved there (mean and std, .npz) and loaded from there next time.
    Thread-safe: one chunk is computed at a time.
    """

    def __init__(self, forecaster: Forecaster, video: Video, leads: int = DEFAULT_LEADS,
                 keep_samples: bool = False, chunk: int = 24, cache_file: Path | None = None):
        self.forecaster, self.video, self.leads, self.chunk = forecaster, video, leads, chunk
        self.inits = valid_inits(video.n_frames, leads, FIRST_INIT)
        self.keep_samples, self.cache_file = keep_samples, cache_file
        self.computed = np.zeros(-(-self.inits.size // chunk), dtype=bool)
        self._lock = threading.Lock()
        shape = (self.inits.size, leads, *video.mask.shape)
        mean, std = np.full(shape, np.nan, np.float32), np.full(shape, np.nan, np.float32)
        samples, first_chunk = None, None
        if cache_file is not None and cache_file.is_file() and not keep_samples:
            with np.load(cache_file) as stored:
                mean[:], std[:] = stored["mean"], stored["std"]
            self.computed[:] = True
        elif keep_samples:
            first_chunk = self._predict(0)
            if first_chunk.samples is not None:
                members = first_chunk.samples.shape[1]
                samples = np.full((shape[0], members, *shape[1:]), np.nan, np.float32)
        self.forecast = Forecast(mean, std, self.inits, forecaster.name, samples=samples,
                                 times=video.times, lat=video.lat, lon=video.lon)
        if first_chunk is not None:
            self._store(0, first_chunk)

    @property
    def n_computed(self) -> int:
        """Inits computed so far."""
        return int(sum(min(self.chunk, self.inits.size - k * self.chunk)
                       for k in np.flatnonzero(self.computed)))

    @property
    def complete(self) -> bool:
        return bool(self.computed.all())

    def _chunk_of(self, init: int) -> int:
        k = (int(init) - int(self.inits[0])) // self.chunk
        if not 0 <= k < self.computed.size:
            raise ValueError(f"init {init} is outside {self.inits[0]}..{self.inits[-1]}")
        return k

    def at(self, init: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(mean, std), each (lead, y, x), of ``init`` if computed already, else None."""
        if not self.computed[self._chunk_of(init)]:
            return None
        i = int(init) - int(self.inits[0])
        return self.forecast.mean[i], self.forecast.std[i]

    def ensure(self, init: int) -> bool:
        """Compute the chunk holding ``init`` if it is not yet; True when it computed."""
        return self.ensure_chunk(self._chunk_of(init))

    def ensure_chunk(self, k: int) -> bool:
        with self._lock:
            if self.computed[k]:
                return False
            self._store(k, self._predict(k))
            return True

    def next_chunk(self) -> int | None:
        """The first chunk not computed yet (None when complete)."""
        left = np.flatnonzero(~self.computed)
        return int(left[0]) if left.size else None

    def ensure_all(self, progress=None) -> Forecast:
        """Compute every chunk left (progress: ``callable(done, total, message)``)."""
        while (k := self.next_chunk()) is not None:
            self.ensure_chunk(k)
            if progress:
                progress(self.n_computed, self.inits.size,
                         f"{self.forecaster.name}: {self.n_computed}/{self.inits.size} inits")
        return self.forecast

    def _predict(self, k: int) -> Forecast:
        part = self.inits[k * self.chunk:(k + 1) * self.chunk]
        return self.forecaster.forecast(self.video, part, self.leads)

    def _store(self, k: int, fc: Forecast) -> None:
        part = slice(k * self.chunk, (k + 1) * self.chunk)
        self.forecast.mean[part], self.forecast.std[part] = fc.mean, fc.std
        if self.forecast.samples is not None:
            self.forecast.samples[part] = fc.samples
        last = int((~self.computed).sum()) == 1 and not self.computed[k]
        if last and self.cache_file is not None and not self.cache_file.is_file():
            with atomic.atomic_path(self.cache_file) as tmp:
                np.savez(tmp, mean=self.forecast.mean, std=self.forecast.std)
        self.computed[k] = True  # after the cache file: complete means cached


class BackgroundFiller:
    """One daemon thread that completes VideoForecasts a chunk at a time, the most recently
    requested first (so the video a user looks at now comes next). ``hold`` makes it wait
    after its current chunk (a live mission needs the CPU, and the interpreter lock, more);
    ``request`` or ``release`` let it go on. At interpreter exit it stops after its current
    chunk (a thread killed inside torch would abort the process)."""

    def __init__(self):
        self._queue: list[VideoForecast] = []
        self._wake = threading.Condition()
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._held = False
        self.errors: list[str] = []
        atexit.register(self.stop)

    def request(self, forecast: VideoForecast) -> None:
        """Put ``forecast`` first in line (nothing when it is complete)."""
        if forecast.complete:
            return
        with self._wake:
            if self._stopping:
                return
            self._held = False
            if forecast in self._queue:
                self._queue.remove(forecast)
            self._queue.insert(0, forecast)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="oceanlab-filler",
                                                daemon=True)
                self._thread.start()
            self._wake.notify()

    def pending(self) -> int:
        with self._wake:
            return len(self._queue)

    def hold(self) -> None:
        """Wait after the current chunk until ``release`` or ``request``."""
        with self._wake:
            self._held = True

    def release(self) -> None:
        with self._wake:
            self._held = False
            self._wake.notify()

    def stop(self) -> None:
        """Finish the current chunk, then end the thread."""
        with self._wake:
            self._stopping = True
            self._wake.notify()
        if self._thread is not None:
            self._thread.join()

    def _run(self) -> None:
        while True:
            with self._wake:
                while (not self._queue or self._held) and not self._stopping:
                    self._wake.wait()
                if self._stopping:
                    return
                forecast = self._queue[0]
            k = forecast.next_chunk()
            if k is not None:
                try:
                    forecast.ensure_chunk(k)
                except Exception as err:  # a failing model must not kill the thread
                    self.errors.append(f"{forecast.forecaster.name}: {err}")
                    k = None
            if k is None or forecast.complete:
                with self._wake:
                    if forecast in self._queue:
                        self._queue.remove(forecast)


def forecast_cache_file(manifest: dict, model: str, video: Video, leads: int) -> Path:
    """Where the complete VideoForecast of (bundle, model, video, leads) is kept."""
    key = {"bundle": bundle_identity(manifest), "model": model, "region": video.region,
           "start": int(video.start), "n_frames": video.n_frames, "first": FIRST_INIT,
           "leads": leads,
           "frames": hashlib.sha1(np.ascontiguousarray(video.frames).tobytes()).hexdigest()}
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    return cache_dir() / "app-forecasts" / f"{model}-{digest}.npz"


@dataclass(frozen=True)
class GliderConfig:
    """What a glider mission is asked to do. start: (y, x) or None (random water cell)."""

    video: int
    model: str
    planner: str = "mcts"
    tmin: float = DEFAULT_TMIN
    tmax: float = DEFAULT_TMAX
    simulations: int = 2000
    start: tuple[int, int] | None = None
    seed: int = 0


def make_mission_planner(config: GliderConfig):
    from oceanlab.planning import make_planner

    sims = config.simulations if config.planner in MCTS_PLANNERS else None
    return make_planner(config.planner, sims)


def _perfect_planner(planner, config: GliderConfig):
    """Perfect knowledge plans with the same planner, or the exhaustive one for planners that
    ignore the forecast (as in ``run_benchmark``)."""
    from oceanlab.planning import ExhaustivePlanner

    if planner.uses_forecast:
        return make_mission_planner(config)
    return ExhaustivePlanner(depth=planner.depth)


def mission_start(config: GliderConfig, video: Video) -> tuple[int, int]:
    """The start cell: the chosen one (ValueError on land), or a random water cell at least
    5 cells from every edge drawn from the seed (apart from the mission's own random
    numbers, so a replay from the same start and seed is the same mission)."""
    from oceanlab.planning.world import random_water_start

    if config.start is None:
        return random_water_start(video.mask, np.random.default_rng(config.seed))
    y, x = check_cell(video, *config.start)
    if not video.mask[y, x]:
        raise ValueError(f"the start cell (y={y}, x={x}) is land; pick a water cell")
    return y, x


def preview_view(config: GliderConfig, video: Video) -> dict:
    """What the page draws before the mission's forecast exists (same keys as
    ``GliderSession.view``; no band probability, no plan, no score yet)."""
    depth = make_mission_planner(config).depth
    first, end = mission_span(video, depth)
    start = mission_start(config, video)
    return {"field": video.frames[first], "band_probability": None,
            "path": np.array([start], dtype=np.int64), "planned": np.empty((0, 2), np.int64),
            "running": np.zeros(0, np.int64), "perfect": np.zeros(0, np.int64),
            "frame": first, "step": 0, "total_steps": end - first, "score": 0,
            "perfect_score": 0}


class GliderSession:
    """A live mission and, in lockstep, the same mission with perfect knowledge of the future.

    ``step()`` advances both by one frame; ``view()`` gives what the page draws.
    """

    def __init__(self, config: GliderConfig, video: Video,
                 forecast: Forecast | VideoForecast):
        from oceanlab.planning import Mission, perfect_forecast
        from oceanlab.planning.reward import check_band

        check_band(config.tmin, config.tmax)
        self.config = config
        self.video = video
        self.source = forecast if isinstance(forecast, VideoForecast) else None
        if self.source is not None:
            forecast = self.source.forecast
        planner = make_mission_planner(config)
        first, end = mission_span(video, planner.depth)
        options = {"tmin": config.tmin, "tmax": config.tmax, "first": first, "end": end,
                   "seed": config.seed}
        if self.source is not None:
            self.source.ensure(first)  # the first plan (and view) needs it
        self.mission = Mission(video, forecast, planner, mission_start(config, video),
                               **options)
        truth = perfect_forecast(video, np.arange(first, end), planner.depth)
        self.perfect = Mission(video, truth, _perfect_planner(planner, config),
                               self.mission.start, **options)
        self.running = False
        self.last = None  # the latest StepResult

    @property
    def done(self) -> bool:
        return self.mission.done

    @property
    def steps(self) -> int:
        return self.mission.now - self.mission.first

    @property
    def total_steps(self) -> int:
        return self.mission.end - self.mission.first

    @property
    def score(self) -> int:
        return self.mission.running_score

    @property
    def perfect_score(self) -> int:
        return self.perfect.running_score

    def step(self) -> None:
        """One step of the mission and of perfect knowledge (nothing once done); computes the
        next chunk of the forecast first when the mission has reached it."""
        if self.done:
            self.running = False
            return
        if self.source is not None:
            self.source.ensure(self.mission.now)
        self.last = self.mission.step()
        self.perfect.step()
        if self.done:
            self.running = False

    def view(self) -> dict:
        """field (y, x) true degC at the current frame; band_probability (y, x) of the latest
        forecast's lead 1; path (n, 2) cells so far; planned (m, 2) the rest of the latest
        plan; running / perfect (steps,) running scores; frame, step, total_steps, score,
        perfect_score."""
        if self.last is not None:
            prob = self.last.band_probability[0]
            planned = self.last.plan.path[2:]
        else:
            prob = self.mission.rewards()[0][0]
            planned = np.empty((0, 2), dtype=np.int64)
        record, perfect = self.mission.record, self.perfect.record
        return {"field": self.video.frames[self.mission.now], "band_probability": prob,
                "path": record.positions, "planned": planned,
                "running": record.running_score, "perfect": perfect.running_score,
                "frame": self.mission.now, "step": self.steps,
                "total_steps": self.total_steps, "score": self.score,
                "perfect_score": self.perfect_score}


def compare_missions(video: Video, forecasts: dict[str, Forecast], planners: list[str],
                     config: GliderConfig, start: tuple[int, int], progress=None
                     ) -> pd.DataFrame:
    """Whole missions on ``video`` from ``start`` for each (model, planner), with the live
    mission's band, span and seed. Returns rows of model, planner, score, perfect."""
    from oceanlab.planning import perfect_forecast, run_mission

    rows = []
    total = len(forecasts) * len(planners)
    for name in planners:
        planner_config = GliderConfig(config.video, config.model, name, config.tmin,
                                      config.tmax, config.simulations, start, config.seed)
        planner = make_mission_planner(planner_config)
        first, end = mission_span(video, planner.depth)
        options = {"tmin": config.tmin, "tmax": config.tmax, "first": first, "end": end,
                   "seed": config.seed}
        truth = perfect_forecast(video, np.arange(first, end), planner.depth)
        perfect = run_mission(video, truth, _perfect_planner(planner, planner_config), start,
                              **options).total_score
        models = list(forecasts) if planner.uses_forecast else list(forecasts)[:1]
        for model in models:
            record = run_mission(video, forecasts[model], make_mission_planner(planner_config),
                                 start, **options)
            label = model if planner.uses_forecast else "(no forecast)"
            rows.append({"model": label, "planner": name, "score": record.total_score,
                         "perfect": perfect})
            if progress:
                progress(len(rows), total, f"{name} on {label}")
    return pd.DataFrame(rows)
