"""The glider mission the page runs live: its settings, start cell and span, a preview before
its forecast exists, the session that steps it beside perfect knowledge, and whole missions
of other planners and models for comparison."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from oceanlab.appcore.data_source import check_cell
from oceanlab.appcore.forecast_cache import VideoForecast
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN, END_FRAME, FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.forecast import Forecast

MCTS_PLANNERS = ("mcts", "mcts-scenarios")


def mission_span(video: Video, depth: int) -> tuple[int, int]:
    """(first, end) frames of a mission on ``video``: the paper's 10..180, shortened to what a
    shorter video allows (it needs ``end + depth`` frames)."""
    end = min(END_FRAME, video.n_frames - depth)
    if end <= FIRST_INIT:
        raise ValueError(f"a video of {video.n_frames} frames is too short for a mission from "
                         f"frame {FIRST_INIT} with a {depth}-step horizon")
    return FIRST_INIT, end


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
