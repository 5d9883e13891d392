"""The glider mission the page runs live: its settings (checked against the video), start cell
and span, a preview before its forecast exists, the session that steps it beside perfect
knowledge, its record as a Dataset, and whole missions of other planners and models for
comparison.

Perfect knowledge is one yardstick for every planner: the exact (exhaustive) planner on the
true future frames, from the same start, band and seed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
import xarray as xr

from oceanlab.appcore.data_source import check_cell
from oceanlab.appcore.forecast_cache import VideoForecast
from oceanlab.appcore.timing import left_text
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN, END_FRAME, FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.forecast import Forecast
from oceanlab.planning.reward import default_band as reward_default_band
from oceanlab.planning.world import DEFAULT_DEPTH

MCTS_PLANNERS = ("mcts", "mcts-scenarios")
SIMULATIONS_RANGE = (10, 50_000)
SEED_RANGE = (0, 10_000)


def mission_span(video: Video, depth: int, first: int = FIRST_INIT) -> tuple[int, int]:
    """(first, end) frames of a mission on ``video``: the paper's 10..180 (from the data's
    ``first`` init), shortened to what a shorter video allows (it needs ``end + depth``
    frames)."""
    end = min(END_FRAME, video.n_frames - depth)
    if end <= first:
        raise ValueError(f"a video of {video.n_frames} frames is too short for a mission from "
                         f"frame {first} with a {depth}-step horizon")
    return first, end


SHORT_MISSION_STEPS = DEFAULT_DEPTH  # fewer steps than one plan's horizon: say why


def short_mission_note(video: Video, depth: int, first: int = FIRST_INIT) -> str | None:
    """Why a mission on ``video`` has fewer than ``SHORT_MISSION_STEPS`` steps (the video is
    too short) and what would give a longer one; None for a longer mission (or none)."""
    try:
        first, end = mission_span(video, depth, first)
    except ValueError:  # no mission at all: ``input_errors`` says so
        return None
    steps = end - first
    if steps >= SHORT_MISSION_STEPS:
        return None
    return (f"This mission has only {steps} step{'' if steps == 1 else 's'}: a video holds "
            f"{video.n_frames} frames, and the glider flies from frame {first} (the first init) "
            f"to frame {end}, the last with {depth} true frames after it for its {depth}-step "
            "plan. Longer videos (a longer Split on Home, or a file with more frames) or fewer "
            "Leads give a longer mission.")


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
    depth: int = DEFAULT_DEPTH  # planning horizon, at most the forecast's leads
    first: int = FIRST_INIT  # the mission's first frame (the data's first init)


def make_mission_planner(config: GliderConfig):
    from oceanlab.planning import make_planner

    sims = config.simulations if config.planner in MCTS_PLANNERS else None
    return make_planner(config.planner, sims, depth=config.depth)


def perfect_planner(depth: int):
    """The yardstick: the exact planner, planning ``depth`` steps on the true future."""
    from oceanlab.planning import ExhaustivePlanner

    return ExhaustivePlanner(depth=depth)


def mission_frames(video: Video, depth: int, first: int = FIRST_INIT) -> np.ndarray:
    """The true frames a mission on ``video`` can land in: (frames, y, x) degC."""
    first, end = mission_span(video, depth, first)
    return video.frames[first + 1:end + 1]


def default_band(video: Video, depth: int, first: int = FIRST_INIT) -> tuple[float, float, bool]:
    """The band a mission on ``video`` starts with: (tmin, tmax, from_data), as
    ``oceanlab mission`` chooses it (``reward.default_band`` of the mission's true frames)."""
    try:
        frames = mission_frames(video, depth, first)
    except ValueError:  # too short for a mission: ``input_errors`` says so
        return DEFAULT_TMIN, DEFAULT_TMAX, False
    return reward_default_band(frames)


def input_errors(video: Video, *, tmin: float, tmax: float, start: tuple[int, int] | None,
                 simulations: int | float | None, seed: int | float, depth: int,
                 first: int = FIRST_INIT) -> list[str]:
    """Why these mission inputs cannot be used on ``video`` (empty when they can): a start
    off the grid or on land, an MCTS budget (None: no MCTS planner) or seed out of range, an
    empty band (Tmin >= Tmax) or one the video's true temperatures never reach during the
    mission. Each message names the valid range."""
    errors = []
    ny, nx = video.mask.shape
    if start is not None:
        y, x = start
        if not (float(y).is_integer() and 0 <= y < ny):
            errors.append(f"start y = {y:g} is off the grid: choose a row in 0..{ny - 1}.")
        if not (float(x).is_integer() and 0 <= x < nx):
            errors.append(f"start x = {x:g} is off the grid: choose a column in 0..{nx - 1}.")
        if not errors and not video.mask[int(y), int(x)]:
            errors.append(f"the start cell (y={int(y)}, x={int(x)}) is land: pick a water cell "
                          "(grey on the map is land).")
    lo, hi = SIMULATIONS_RANGE
    if simulations is not None and not (float(simulations).is_integer()
                                        and lo <= simulations <= hi):
        errors.append(f"MCTS budget = {simulations:g} simulations is out of range: choose "
                      f"{lo}..{hi}.")
    lo, hi = SEED_RANGE
    if not (float(seed).is_integer() and lo <= seed <= hi):
        errors.append(f"seed = {seed:g} is out of range: choose a whole number in {lo}..{hi}.")
    if not (np.isfinite(tmin) and np.isfinite(tmax)):
        errors.append("Tmin and Tmax must be numbers.")
        return errors
    try:
        frames = mission_frames(video, depth, first)
    except ValueError as err:  # the video is too short for a mission
        return [*errors, f"{err}."]
    t_lo, t_hi = float(np.nanmin(frames)), float(np.nanmax(frames))
    reach = (f"this video's true temperatures during the mission run from {t_lo:.2f} to "
             f"{t_hi:.2f} °C")
    if tmin >= tmax:
        errors.append(f"Tmin ({tmin:g} °C) must be below Tmax ({tmax:g} °C); {reach}.")
    elif tmax < t_lo or tmin > t_hi:
        errors.append(f"the band {tmin:g}–{tmax:g} °C is never reached: {reach}. Choose a band "
                      "that overlaps it.")
    return errors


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
    first, end = mission_span(video, depth, config.first)
    start = mission_start(config, video)
    return {"field": video.frames[first], "band_probability": None,
            "path": np.array([start], dtype=np.int64), "planned": np.empty((0, 2), np.int64),
            "perfect_path": np.array([start], dtype=np.int64),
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
        first, end = mission_span(video, planner.depth, config.first)
        options = {"tmin": config.tmin, "tmax": config.tmax, "first": first, "end": end,
                   "seed": config.seed}
        if self.source is not None:
            self.source.ensure(first)  # the first plan (and view) needs it
        self.mission = Mission(video, forecast, planner, mission_start(config, video),
                               **options)
        truth = perfect_forecast(video, np.arange(first, end), planner.depth)
        self.perfect = Mission(video, truth, perfect_planner(planner.depth),
                               self.mission.start, **options)
        self.running = False
        self.last = None  # the latest StepResult
        self.step_seconds = 0.0  # how long the latest step took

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
        began = time.perf_counter()
        if self.source is not None:
            self.source.ensure(self.mission.now)
        self.last = self.mission.step()
        self.perfect.step()
        self.step_seconds = time.perf_counter() - began
        if self.done:
            self.running = False

    def view(self) -> dict:
        """field (y, x) true degC at the current frame; band_probability (y, x) of the latest
        forecast's lead 1; path (n, 2) cells so far; planned (m, 2) the rest of the latest
        plan; perfect_path (n, 2) perfect knowledge's cells so far; running / perfect (steps,)
        running scores; frame, step, total_steps, score, perfect_score."""
        if self.last is not None:
            prob = self.last.band_probability[0]
            planned = self.last.plan.path[2:]
        else:
            prob = self.mission.rewards()[0][0]
            planned = np.empty((0, 2), dtype=np.int64)
        record, perfect = self.mission.record, self.perfect.record
        return {"field": self.video.frames[self.mission.now], "band_probability": prob,
                "path": record.positions, "planned": planned,
                "perfect_path": perfect.positions, "running": record.running_score,
                "perfect": perfect.running_score,
                "frame": self.mission.now, "step": self.steps,
                "total_steps": self.total_steps, "score": self.score,
                "perfect_score": self.perfect_score}

    def record_dataset(self) -> xr.Dataset:
        """The mission so far as a Dataset over step: frame, the glider's and perfect
        knowledge's cells (y, x, lat, lon), each step's plan (step, plan_step, y/x), scores
        and running scores; the settings in the attrs."""
        record, perfect = self.mission.record, self.perfect.record
        steps = np.arange(1, len(record.frames) + 1)
        lat, lon = self.video.lat, self.video.lon

        def cells(positions: np.ndarray, who: str) -> dict:
            y, x = positions[1:, 0], positions[1:, 1]
            return {f"{who}_y": ("step", y), f"{who}_x": ("step", x),
                    f"{who}_lat": ("step", lat[y, x], {"units": "degrees_north"}),
                    f"{who}_lon": ("step", lon[y, x], {"units": "degrees_east"})}

        data = {
            "frame": ("step", record.frames),
            "frame_time": ("step", self.video.times[record.frames]),
            **cells(record.positions, "glider"),
            "plan_y": (("step", "plan_step"), record.plans[:, :, 0]),
            "plan_x": (("step", "plan_step"), record.plans[:, :, 1]),
            "score": ("step", record.scores, {"long_name": "1 when the landing cell is new "
                                                          "and its true temperature in band"}),
            "running_score": ("step", record.running_score),
            **cells(perfect.positions, "perfect"),
            "perfect_running_score": ("step", perfect.running_score),
        }
        config = self.config
        attrs = {"planner": config.planner, "model": config.model, "region": self.video.region,
                 "tmin_degC": config.tmin, "tmax_degC": config.tmax, "seed": config.seed,
                 "simulations": config.simulations, "start_y": int(self.mission.start[0]),
                 "start_x": int(self.mission.start[1]),
                 "perfect_knowledge": "exact planner on the true future frames"}
        return xr.Dataset(data, coords={"step": steps,
                                        "plan_step": np.arange(record.plans.shape[1])},
                          attrs=attrs)


def compare_missions(video: Video, forecasts: dict[str, Forecast], planners: list[str],
                     config: GliderConfig, start: tuple[int, int], progress=None
                     ) -> pd.DataFrame:
    """Whole missions on ``video`` from ``start`` for each (model, planner), with the live
    mission's band, span and seed, each scored against one yardstick: the exact planner on
    the truth (first of the rows, planner 'exhaustive', model 'perfect knowledge').

    progress: ``callable(done, total, message)`` after every step of every mission (total:
    all steps), the message naming the mission and the time left. Returns rows of model,
    planner, score, share (of the yardstick's score)."""
    from oceanlab.planning import Mission, perfect_forecast

    runs = [(None, None)]  # the yardstick first
    for name in planners:
        uses_forecast = make_mission_planner(replace(config, planner=name)).uses_forecast
        runs += [(name, model) for model in (forecasts if uses_forecast else [None])]
    depth = config.depth
    first, end = mission_span(video, depth, config.first)
    options = {"tmin": config.tmin, "tmax": config.tmax, "first": first, "end": end,
               "seed": config.seed}
    total, done, began = len(runs) * (end - first), 0, time.perf_counter()
    rows = []
    for name, model in runs:
        if name is None:
            mission = Mission(video, perfect_forecast(video, np.arange(first, end), depth),
                              perfect_planner(depth), start, **options)
            label = ("exhaustive", "perfect knowledge")
        else:
            planner = make_mission_planner(replace(config, planner=name))
            forecast = forecasts[model] if model else next(iter(forecasts.values()))
            mission = Mission(video, forecast, planner, start, **options)
            label = (name, model or "(no forecast)")
        while not mission.done:
            mission.step()
            done += 1
            if progress:
                progress(done, total, f"{label[0]} on {label[1]}: step "
                         f"{mission.now - first}/{end - first}, "
                         + left_text(time.perf_counter() - began, done, total))
        rows.append({"model": label[1], "planner": label[0], "score": mission.running_score})
    table = pd.DataFrame(rows)
    yardstick = table["score"].iloc[0]
    table["share"] = table["score"] / yardstick if yardstick > 0 else np.nan
    return table


def stored_benchmark(manifest: dict | None) -> xr.Dataset | None:
    """The bundle's glider benchmark recorded by ``oceanlab mission --store`` (manifest
    ``missions``): summaries over (model, planner) with its settings as attrs; None when the
    bundle has none."""
    from oceanlab.protocol.missions import summary_dataset

    recorded = (manifest or {}).get("missions")
    return summary_dataset(recorded) if recorded else None


def benchmark_table(summary: xr.Dataset) -> pd.DataFrame:
    """One row per (model, planner) of a stored benchmark, forecast-blind planners once:
    score / perfect knowledge pooled (total score / total perfect) with its SEM, pooled against
    the exhaustive planner on the truth (one yardstick for all planners), as the mean over
    videos with its SEM, and the mean of each video's best run (the paper's figure)."""
    from oceanlab.planning import forecast_blind

    blind = forecast_blind(summary["planner"].values)
    rows = []
    for planner in (str(p) for p in summary["planner"].values):
        models = summary["model"].values[:1] if planner in blind else summary["model"].values
        for model in models:
            cell = summary.sel(model=model, planner=planner)
            rows.append({"model": "(no forecast)" if planner in blind else str(model),
                         "planner": planner, "pooled": float(cell["pooled_ratio"]),
                         "pooled SEM": float(cell.get("pooled_ratio_sem", np.nan)),
                         "pooled vs exhaustive": float(cell["pooled_ratio_exh"]),
                         "mean": float(cell["ratio_mean"]), "mean SEM": float(cell["ratio_sem"]),
                         "best run": float(cell["ratio_max5"])})
    return pd.DataFrame(rows)
