"""Receding-horizon glider missions on a video and a Forecast of it (the mission engine).

A mission starts at a water cell (random: at least 5 cells from every edge) at frame
``first`` (10). Each step, at frame ``now``, the planner plans ``depth`` (10) steps on the
forecast with init ``now`` (the true frames ``0..now`` observed), the glider makes the plan's
first move, one frame passes, and the step scores 1 when the cell is new to the mission and
its TRUE temperature at frame ``now + 1`` is in ``[tmin, tmax]`` (eq. 1). The start cell counts
as visited and is not scored. The mission ends on landing in frame ``end`` (180), after
``end - first`` steps. The forecast must hold every init ``first..end - 1`` with ``depth``
leads, so the video needs at least ``end + depth`` frames (190 by default), also for perfect
knowledge, which plans on the true frames ``now + 1..now + depth`` (std 0: indicator rewards).

The planner's reward for a forecast cell is ``U = P(tmin <= T <= tmax)`` from the forecast's
own cdf (``Forecast.band_probability``: its calibrated distribution where it has one), or, with
``u_from="normal"``, under N(mean, std) whatever the forecast's distribution (the paper's U).

Perfect knowledge alone is a weak yardstick: with no band cell within reach its 0/1 rewards
are all 0 and it wanders, while a forecast's spread still points toward the band. So the
perfect forecast carries a tie-breaking guide (``attrs["guide_weight"]``, 1e-3): the band
probability of the truth blurred by ``GUIDE_STD`` (0.5 C), added to the planner's reward.
Ten steps of it are worth at most 0.01, less than one in-band cell, so it steers only where the
true rewards tie (e.g. all zero).

The mission benchmark that runs these missions for every model is
``oceanlab.protocol.missions``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN, END_FRAME, FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.forecast import Forecast
from oceanlab.planning.baselines import GreedyPlanner, LawnmowerPlanner, RandomPlanner
from oceanlab.planning.exhaustive import ExhaustivePlanner
from oceanlab.planning.mcts import MCTSPlanner
from oceanlab.planning.reward import band_probability, check_band, in_band, scenario_rewards
from oceanlab.planning.world import (
    START_MARGIN,
    Plan,
    Planner,
    available_moves,
    check_start,
    random_water_start,
)

PERFECT_GUIDE_WEIGHT = 1e-3
GUIDE_STD = 0.5  # degC
PLANNERS = ("mcts", "mcts-scenarios", "exhaustive", "greedy", "lawnmower", "random")
U_FROM = ("forecast", "normal")  # the band probability from the forecast's cdf, or N(mean, std)


def make_planner(name: str, simulations: int | None = None, **options) -> Planner:
    """A planner by name (``PLANNERS``); ``simulations`` applies to the MCTS planners."""
    if name in ("mcts", "mcts-scenarios"):
        kind = "scenarios" if name == "mcts-scenarios" else "marginal"
        if simulations is not None:
            options["simulations"] = simulations
        return MCTSPlanner(reward_kind=kind, name=name, **options)
    makers = {"exhaustive": ExhaustivePlanner, "greedy": GreedyPlanner,
              "lawnmower": LawnmowerPlanner, "random": RandomPlanner}
    if name not in makers:
        raise ValueError(f"unknown planner {name!r}; choose from {PLANNERS}")
    return makers[name](**options)


def forecast_blind(names) -> tuple[str, ...]:
    """The planners among ``names`` (``PLANNERS``) that ignore the forecast, in order."""
    return tuple(str(name) for name in names if not make_planner(str(name)).uses_forecast)


def perfect_forecast(video: Video, inits: np.ndarray, leads: int) -> Forecast:
    """Perfect knowledge as a Forecast: mean = the true future frames, std = 0, and the truth
    as the single member of ``samples`` (so scenario planners see it too)."""
    inits = np.asarray(inits, dtype=np.int64)
    if inits.size and inits.max() + leads >= video.n_frames:
        raise ValueError(
            f"perfect knowledge up to init {inits.max()} with {leads} leads needs "
            f"{inits.max() + leads + 1} frames; the video has {video.n_frames}"
        )
    index = inits[:, None] + np.arange(1, leads + 1)[None, :]
    mean = video.frames[index]  # (init, lead, y, x)
    return Forecast(mean=mean, std=np.zeros_like(mean), inits=inits, model="perfect",
                    samples=mean[:, None], times=video.times, lat=video.lat, lon=video.lon,
                    attrs={"guide_weight": PERFECT_GUIDE_WEIGHT})


@dataclass
class StepResult:
    """One mission step. ``band_probability`` (lead, y, x) is the planner's per-cell expected
    reward for this step (mean over scenarios for a scenario planner)."""

    step: int
    frame: int
    position: np.ndarray
    plan: Plan
    band_probability: np.ndarray
    expected_reward: float
    score: int
    running_score: int
    done: bool


@dataclass
class MissionRecord:
    """A mission step by step (``steps`` moves so far).

    positions: (steps + 1, 2) cells, positions[0] the start; frames: (steps,) the frame each
    step lands in; plans: (steps, depth + 1, 2) the planned path at each step;
    expected_returns: (steps,) each plan's discounted expected return; expected_rewards:
    (steps,) the planner's expected reward of the landing cell; scores: (steps,) 0/1 (eq. 1);
    running_score: (steps,) cumulative score.
    """

    planner: str
    model: str
    region: str
    start: tuple[int, int]
    tmin: float
    tmax: float
    first: int
    end: int
    seed: int
    positions: np.ndarray
    frames: np.ndarray
    plans: np.ndarray
    expected_returns: np.ndarray
    expected_rewards: np.ndarray
    scores: np.ndarray
    running_score: np.ndarray

    @property
    def total_score(self) -> int:
        return int(self.scores.sum())

    def to_dict(self) -> dict:
        """JSON-ready dict (arrays as nested lists)."""
        out = asdict(self)
        return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in out.items()}


@dataclass
class Mission:
    """A stepwise mission: call ``step()`` until ``done``; ``record`` holds the steps so far.

    forecast: a Forecast of ``video`` holding every init ``first..end - 1`` with at least the
    planner's depth of leads (``perfect_forecast`` for perfect knowledge). start: (y, x), or
    None for a random water cell at least 5 cells from every edge. seed: drives the start, the
    planner and scenario draws. draws: noise draws per member for scenario rewards. u_from:
    "forecast" (the forecast's own cdf) or "normal" (N(mean, std)) for the band probability.
    """

    video: Video
    forecast: Forecast
    planner: Planner
    start: tuple[int, int] | None = None
    tmin: float = DEFAULT_TMIN
    tmax: float = DEFAULT_TMAX
    first: int = FIRST_INIT
    end: int = END_FRAME
    seed: int = 0
    draws: int = 1
    u_from: str = "forecast"
    _steps: list = field(default_factory=list, init=False, repr=False)

    def __post_init__(self):
        self.tmin, self.tmax = check_band(self.tmin, self.tmax)
        if self.u_from not in U_FROM:
            raise ValueError(f"u_from must be one of {U_FROM}, got {self.u_from!r}")
        depth = self.planner.depth
        if not 0 <= self.first < self.end:
            raise ValueError(f"need 0 <= first < end, got first={self.first}, end={self.end}")
        if self.video.n_frames < self.end + depth:
            raise ValueError(
                f"a mission from frame {self.first} to {self.end} with a {depth}-step horizon "
                f"needs a video of at least {self.end + depth} frames; this one has "
                f"{self.video.n_frames}"
            )
        if self.forecast.leads < depth:
            raise ValueError(
                f"planning horizon {depth} is longer than the forecast's "
                f"{self.forecast.leads} leads"
            )
        if self.forecast.mean.shape[2:] != self.video.mask.shape:
            raise ValueError(
                f"forecast grid {self.forecast.mean.shape[2:]} does not match the video's "
                f"{self.video.mask.shape}"
            )
        position = {int(t): i for i, t in enumerate(self.forecast.inits)}
        missing = [t for t in range(self.first, self.end) if t not in position]
        if missing:
            raise ValueError(
                f"the forecast lacks inits {missing[0]}..{missing[-1]} ({len(missing)} of "
                f"{self.first}..{self.end - 1})"
            )
        if self.planner.reward_kind == "scenarios" and self.forecast.samples is None:
            raise ValueError(f"planner {self.planner.name!r} needs a forecast with samples "
                             f"(members); {self.forecast.model!r} has none")
        self._init_index = position
        self.rng = np.random.default_rng(self.seed)
        self.water = np.asarray(self.video.mask, dtype=bool)
        if self.start is None:
            self.start = random_water_start(self.water, self.rng, START_MARGIN)
        self.start = check_start(self.water, self.start)
        self.visited = np.zeros_like(self.water)
        self.visited[self.start] = True
        self.position = self.start
        self.now = self.first
        self.planner.reset()

    @property
    def done(self) -> bool:
        return self.now >= self.end

    @property
    def running_score(self) -> int:
        return self._steps[-1].running_score if self._steps else 0

    def rewards(self) -> tuple[np.ndarray, np.ndarray]:
        """(band probability (lead, y, x), planner reward) for the current frame's forecast."""
        i = self._init_index[self.now]
        depth = self.planner.depth
        mean, std = self.forecast.mean[i, :depth], self.forecast.std[i, :depth]
        if self.u_from == "normal":
            prob = band_probability(mean, std, self.tmin, self.tmax)
        else:
            prob = self.forecast.at(self.now).band_probability(self.tmin, self.tmax)[0, :depth]
        weight = self.forecast.attrs.get("guide_weight", 0.0)
        guide = 0.0 if not weight else weight * band_probability(
            mean, np.maximum(std, GUIDE_STD), self.tmin, self.tmax)
        if self.planner.reward_kind != "scenarios":
            return prob, prob + guide
        scen = scenario_rewards(self.forecast.samples[i, :, :depth], std, self.tmin, self.tmax,
                                self.rng, self.draws)
        return scen.mean(axis=0), scen + guide

    def step(self) -> StepResult:
        """Plan on the forecast from the current frame, move one cell, score the landing."""
        if self.done:
            raise RuntimeError("the mission is done")
        prob, reward = self.rewards()
        plan = self.planner.plan(reward, self.water, self.position, self.visited, self.rng)
        cell = (int(plan.path[1, 0]), int(plan.path[1, 1]))
        self._check_move(cell)
        self.now += 1
        fresh = not self.visited[cell]
        truth = self.video.frames[self.now][cell]
        score = int(fresh and bool(in_band(truth, self.tmin, self.tmax)))
        expected = float(prob[0][cell]) if fresh else 0.0
        self.visited[cell] = True
        self.position = cell
        result = StepResult(step=len(self._steps), frame=self.now, position=np.array(cell),
                            plan=plan, band_probability=prob, expected_reward=expected,
                            score=score, running_score=self.running_score + score,
                            done=self.done)
        self._steps.append(result)
        return result

    def _check_move(self, cell: tuple[int, int]) -> None:
        moves = available_moves(self.water, self.position)
        step = (cell[0] - self.position[0], cell[1] - self.position[1])
        stay_ok = step == (0, 0) and not moves.any()
        allowed = {(-1, 0): 0, (1, 0): 1, (0, 1): 2, (0, -1): 3}
        if not stay_ok and not (step in allowed and moves[allowed[step]]):
            raise RuntimeError(f"planner {self.planner.name!r} made an illegal move "
                               f"{self.position} -> {cell}")

    @property
    def record(self) -> MissionRecord:
        steps = self._steps
        depth = self.planner.depth
        return MissionRecord(
            planner=self.planner.name, model=self.forecast.model, region=self.video.region,
            start=self.start, tmin=self.tmin, tmax=self.tmax, first=self.first, end=self.end,
            seed=int(self.seed),
            positions=np.array([self.start] + [tuple(s.position) for s in steps], dtype=np.int64),
            frames=np.array([s.frame for s in steps], dtype=np.int64),
            plans=np.array([s.plan.path for s in steps], dtype=np.int64).reshape(-1, depth + 1, 2),
            expected_returns=np.array([s.plan.expected_return for s in steps]),
            expected_rewards=np.array([s.expected_reward for s in steps]),
            scores=np.array([s.score for s in steps], dtype=np.int64),
            running_score=np.array([s.running_score for s in steps], dtype=np.int64),
        )


def run_mission(video: Video, forecast: Forecast, planner: Planner, start=None, **options
                ) -> MissionRecord:
    """Run a whole ``Mission`` (same arguments) and return its record."""
    mission = Mission(video, forecast, planner, start, **options)
    while not mission.done:
        mission.step()
    return mission.record
