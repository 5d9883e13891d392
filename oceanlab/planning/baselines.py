"""Baseline planners: greedy (best next cell by reward), lawnmower (boustrophedon sweep,
ignoring the forecast) and random. Each plans a full ``depth`` path so missions can draw it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from oceanlab.planning.reward import expected_reward, path_return
from oceanlab.planning.world import (
    DEFAULT_DEPTH,
    DEFAULT_GAMMA,
    MOVES,
    Plan,
    actions_of,
    available_moves,
    check_world,
)

EAST, WEST, NORTH, SOUTH = 2, 3, 0, 1


def _finish(path: list, reward: np.ndarray, visited: np.ndarray, gamma: float,
            info: dict | None = None) -> Plan:
    cells = np.asarray(path, dtype=np.int64)
    return Plan(path=cells, actions=actions_of(cells),
                expected_return=path_return(reward, cells, visited, gamma), info=info or {})


def _move(cell: tuple[int, int], action: int) -> tuple[int, int]:
    return cell[0] + int(MOVES[action, 0]), cell[1] + int(MOVES[action, 1])


@dataclass
class GreedyPlanner:
    """Each step takes the available move whose cell has the highest fresh expected reward at
    that lead (ties broken at random); repeated ``depth`` times for the planned path."""

    depth: int = DEFAULT_DEPTH
    gamma: float = DEFAULT_GAMMA
    name: str = "greedy"
    reward_kind: str = "marginal"
    uses_forecast: bool = True

    def plan(self, reward, water, start, visited, rng) -> Plan:
        scen, water, cell, visited = check_world(reward, water, start, visited, self.depth)
        mean = expected_reward(scen)
        seen = visited.copy()
        seen[cell] = True
        path = [cell]
        for k in range(self.depth):
            options = np.flatnonzero(available_moves(water, cell))
            if options.size == 0:
                path.append(cell)
                continue
            cells = [_move(cell, a) for a in options]
            values = np.array([0.0 if seen[c] else mean[k, c[0], c[1]] for c in cells])
            best = np.flatnonzero(values == values.max())
            cell = cells[int(best[rng.integers(best.size)])]
            seen[cell] = True
            path.append(cell)
        return _finish(path, scen, visited, self.gamma)

    def reset(self) -> None:
        """No state between steps."""


@dataclass
class RandomPlanner:
    """A uniformly random available move each step (a random walk of ``depth`` steps)."""

    depth: int = DEFAULT_DEPTH
    gamma: float = DEFAULT_GAMMA
    name: str = "random"
    reward_kind: str = "marginal"
    uses_forecast: bool = False

    def plan(self, reward, water, start, visited, rng) -> Plan:
        scen, water, cell, visited = check_world(reward, water, start, visited, self.depth)
        path = [cell]
        for _ in range(self.depth):
            options = np.flatnonzero(available_moves(water, cell))
            if options.size:
                cell = _move(cell, int(options[rng.integers(options.size)]))
            path.append(cell)
        return _finish(path, scen, visited, self.gamma)

    def reset(self) -> None:
        """No state between steps."""


@dataclass
class LawnmowerPlanner:
    """Boustrophedon sweep that ignores the forecast: along rows (east, then west, ...),
    shifting one row (south, turning north at the edge) each time the row is blocked or
    already swept. Where land blocks both, it takes any fresh neighbour, else any neighbour.

    It keeps its sweep direction between steps: each ``plan`` assumes the mission then makes
    the plan's first move (as ``Mission`` does); ``reset()`` starts a new sweep.
    """

    depth: int = DEFAULT_DEPTH
    gamma: float = DEFAULT_GAMMA
    name: str = "lawnmower"
    reward_kind: str = "marginal"
    uses_forecast: bool = False
    _heading: tuple[int, int] = field(default=(EAST, SOUTH), repr=False)

    def reset(self) -> None:
        self._heading = (EAST, SOUTH)

    def _next(self, water, seen, cell, heading, rng):
        horizontal, vertical = heading
        moves = available_moves(water, cell)
        fresh = [a for a in range(4) if moves[a] and not seen[_move(cell, a)]]
        if horizontal in fresh:
            return horizontal, heading
        turned = EAST + WEST - horizontal
        for v in (vertical, NORTH + SOUTH - vertical):
            if moves[v]:
                return v, (turned, v)
        if fresh:
            return fresh[int(rng.integers(len(fresh)))], heading
        if moves.any():
            options = np.flatnonzero(moves)
            return int(options[rng.integers(options.size)]), heading
        return -1, heading

    def plan(self, reward, water, start, visited, rng) -> Plan:
        scen, water, cell, visited = check_world(reward, water, start, visited, self.depth)
        seen = visited.copy()
        seen[cell] = True
        heading = self._heading
        path = [cell]
        for k in range(self.depth):
            action, heading = self._next(water, seen, cell, heading, rng)
            if action >= 0:
                cell = _move(cell, action)
            seen[cell] = True
            path.append(cell)
            if k == 0:
                self._heading = heading
        return _finish(path, scen, visited, self.gamma)
