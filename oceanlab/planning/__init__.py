"""Glider mission planning on arrays and Forecasts; it never loads bundles or builds models.

``world`` (grid, moves, ``Plan``, ``Planner``), ``reward`` (band probability, scenarios,
path returns), planners ``mcts``, ``exhaustive`` and ``baselines``, ``mission``
(receding-horizon missions: stepwise ``Mission``, ``run_mission``, ``perfect_forecast``) and
``whole_mission`` (the whole mission planned at once on the truth: the strong yardstick).
The mission benchmark over a bundle's models is ``oceanlab.protocol.missions``.
"""

from oceanlab.planning.baselines import GreedyPlanner, LawnmowerPlanner, RandomPlanner
from oceanlab.planning.exhaustive import ExhaustivePlanner
from oceanlab.planning.mcts import MCTSPlanner
from oceanlab.planning.mission import (
    PLANNERS,
    Mission,
    MissionRecord,
    StepResult,
    forecast_blind,
    make_planner,
    perfect_forecast,
    run_mission,
)
from oceanlab.planning.reward import band_probability, path_return, scenario_rewards
from oceanlab.planning.world import ACTIONS, Plan, Planner

__all__ = [
    "ACTIONS", "PLANNERS", "ExhaustivePlanner", "GreedyPlanner", "LawnmowerPlanner",
    "MCTSPlanner", "Mission", "MissionRecord", "Plan", "Planner", "RandomPlanner", "StepResult",
    "band_probability", "forecast_blind", "make_planner", "path_return", "perfect_forecast",
    "run_mission", "scenario_rewards",
]
