"""The glider's grid world: cells, moves, the ``Plan`` a planner returns and the planner protocol.

Positions are ``(y, x)`` array indices. Each step the glider moves one cell along one of the
four axis directions and one frame forward in time. A move onto land (``water`` False) or off
the grid is not available. A cell with no available move at all (water walled in by land and
edges) keeps the glider where it is: it "stays", action ``STAY``, and earns nothing there (the
cell is already visited).

Action names: ``N`` is ``y - 1`` (up in an image whose row 0 is on top), ``S`` is ``y + 1``,
``E`` is ``x + 1``, ``W`` is ``x - 1``. Whether ``N`` is geographic north depends on how the
grid's rows are ordered.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

ACTIONS = ("N", "S", "E", "W")
MOVES = np.array([[-1, 0], [1, 0], [0, 1], [0, -1]], dtype=np.int64)  # (action, (dy, dx))
STAY = -1
DEFAULT_DEPTH = 10
DEFAULT_GAMMA = 0.95
START_MARGIN = 5


@dataclass
class Plan:
    """A planned path from the current cell.

    path: (depth + 1, 2) int64 cells, ``path[0]`` the start.
    actions: (depth,) int8 indices into ``ACTIONS`` (``STAY`` = -1 where no move is available).
    expected_return: discounted expected reward of the whole path under the planner's reward.
    info: planner details (e.g. ``simulations``, ``nodes``, ``root_visits``).
    """

    path: np.ndarray
    actions: np.ndarray
    expected_return: float
    info: dict = field(default_factory=dict)

    @property
    def first_move(self) -> np.ndarray:
        """The cell the glider moves to now: ``path[1]``, shape (2,)."""
        return self.path[1]


@runtime_checkable
class Planner(Protocol):
    """Anything that plans: ``plan(reward, water, start, visited, rng) -> Plan``.

    reward: (lead, y, x) per-cell expected rewards (band probabilities), or
        (scenario, lead, y, x) whole sampled scenarios (band indicators or probabilities);
        a path's value is then the mean over scenarios. Lead ``k`` (1-based) is the reward of
        the cell reached after ``k`` moves.
    water: (y, x) bool. start: (y, x) cell. visited: (y, x) bool, cells visited earlier in
    the mission (no reward there). rng: ``np.random.Generator``.

    ``reward_kind`` says which reward a mission should build: "marginal" or "scenarios".
    ``uses_forecast`` is False for planners that ignore the reward (lawnmower, random).
    ``reset()`` clears any state kept between the steps of one mission.
    """

    name: str
    depth: int
    gamma: float
    reward_kind: str
    uses_forecast: bool

    def plan(self, reward: np.ndarray, water: np.ndarray, start, visited: np.ndarray,
             rng: np.random.Generator) -> Plan:
        ...

    def reset(self) -> None:
        ...


def check_world(reward: np.ndarray, water: np.ndarray, start, visited: np.ndarray,
                depth: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int], np.ndarray]:
    """Validate planner inputs; return reward as (scenario, lead, y, x) float32 and the rest.

    Raises ValueError for a start off the grid or on land, mismatched shapes, or a reward
    with fewer leads than ``depth``.
    """
    water = np.asarray(water, dtype=bool)
    visited = np.asarray(visited, dtype=bool)
    reward = np.asarray(reward, dtype=np.float32)
    if water.ndim != 2:
        raise ValueError(f"water must be (y, x), got shape {water.shape}")
    if visited.shape != water.shape:
        raise ValueError(f"visited {visited.shape} must match water {water.shape}")
    if reward.ndim == 3:
        reward = reward[None]
    if reward.ndim != 4 or reward.shape[2:] != water.shape:
        raise ValueError(
            f"reward must be (lead, y, x) or (scenario, lead, y, x) over the {water.shape} grid, "
            f"got shape {reward.shape}"
        )
    if reward.shape[1] < depth:
        raise ValueError(
            f"planning horizon {depth} is longer than the reward's {reward.shape[1]} leads"
        )
    cell = check_start(water, start)
    reward = np.where(np.isfinite(reward), reward, np.float32(0.0))
    return np.ascontiguousarray(reward[:, :depth]), water, cell, visited


def check_start(water: np.ndarray, start) -> tuple[int, int]:
    """``start`` as an (y, x) int tuple; ValueError if it is off the grid or on land."""
    if np.asarray(start).size != 2:
        raise ValueError(f"start must be one (y, x) cell, got {start!r}")
    y, x = (int(v) for v in np.asarray(start).reshape(-1))
    ny, nx = water.shape
    if not (0 <= y < ny and 0 <= x < nx):
        raise ValueError(f"start {(y, x)} is off the {ny}x{nx} grid")
    if not water[y, x]:
        raise ValueError(f"start {(y, x)} is on land")
    return y, x


def available_moves(water: np.ndarray, cell) -> np.ndarray:
    """(4,) bool: which of ``ACTIONS`` lead from ``cell`` to a water cell on the grid."""
    ny, nx = water.shape
    out = np.zeros(4, dtype=bool)
    for a, (dy, dx) in enumerate(MOVES):
        y, x = cell[0] + dy, cell[1] + dx
        out[a] = 0 <= y < ny and 0 <= x < nx and bool(water[y, x])
    return out


def actions_of(path: np.ndarray) -> np.ndarray:
    """(depth,) int8 action indices of a (depth + 1, 2) path (``STAY`` where it stays)."""
    steps = np.diff(np.asarray(path, dtype=np.int64), axis=0)
    out = np.full(len(steps), STAY, dtype=np.int8)
    for a, move in enumerate(MOVES):
        out[(steps == move).all(axis=1)] = a
    return out


def check_path(path: np.ndarray, water: np.ndarray) -> None:
    """ValueError unless every step of ``path`` is an available move, or a forced stay."""
    path = np.asarray(path, dtype=np.int64)
    ny, nx = water.shape
    for k in range(1, len(path)):
        prev, cell = path[k - 1], path[k]
        moves = available_moves(water, prev)
        if (cell == prev).all():
            if moves.any():
                raise ValueError(f"path stays at {tuple(prev)} at step {k} with moves available")
            continue
        step = cell - prev
        hit = np.flatnonzero((MOVES == step).all(axis=1))
        if hit.size == 0 or not moves[hit[0]]:
            raise ValueError(
                f"step {k} from {tuple(prev)} to {tuple(cell)} is not an available move")
        if not (0 <= cell[0] < ny and 0 <= cell[1] < nx):
            raise ValueError(f"path leaves the grid at step {k}")


def random_water_start(water: np.ndarray, rng: np.random.Generator,
                       margin: int = START_MARGIN) -> tuple[int, int]:
    """A uniformly random water cell at least ``margin`` cells from every edge (on a grid too
    small for that margin, the largest that leaves a row and a column inside it)."""
    inner = np.zeros_like(water, dtype=bool)
    ny, nx = water.shape
    margin = min(margin, (min(ny, nx) - 1) // 2)
    inner[margin:ny - margin, margin:nx - margin] = True
    cells = np.argwhere(inner & water)
    if len(cells) == 0:
        raise ValueError(f"no water cell lies at least {margin} cells from every edge")
    y, x = cells[rng.integers(len(cells))]
    return int(y), int(x)
