"""The exact planner: the best path over every depth-``d`` path, the yardstick for MCTS.

A depth-first enumeration (numba) walks every sequence of available moves from the start,
reversals included (a reversal can be optimal: revisits earn nothing, but the way on may be
blocked or worse), with a per-cell count of the path's own visits so a revisit earns nothing.
It is a branch and bound over the at most ``4**d`` paths: a subtree is skipped only when an
upper bound on what it can add cannot lift it strictly above the best path found so far, so
the result is the exact optimum of the expected discounted reward. The bound at a cell after
``d`` moves is ``sum_j gamma**(d+j-1) * max(reward[d+j-1] within j cells)`` (``bound_table``),
a diamond max filter that ignores land and the path's own revisits, so it never undercuts
(``prune=False`` scores every path, for checks and timing). A cell with no available move
makes the glider stay there for the rest of the horizon (earning nothing more). Ties go to
the first path found; with an ``rng`` the move order at each depth is shuffled, so ties are
broken at random (without one, ``ACTIONS`` order). Random ties matter in missions: with
perfect knowledge (0/1 rewards) every path scores 0 when no band is in reach, and a fixed
order would send the glider back and forth against an edge. For a (scenario, lead, y, x)
reward the optimum of the mean over scenarios is the optimum of the expected return (the
return is linear in the reward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from oceanlab.planning.reward import expected_reward
from oceanlab.planning.world import (
    DEFAULT_DEPTH,
    DEFAULT_GAMMA,
    MOVES,
    Plan,
    actions_of,
    check_world,
)


@numba.njit(cache=True)
def bound_table(reward, visited, depth, gamma):  # pragma: no cover (numba)
    """(depth + 1, y, x) upper bound on the discounted reward still to come after d moves at
    (y, x): ``sum_{j=1..depth-d} gamma**(d+j-1) * max of reward[d+j-1] within j cells``."""
    n_lead, ny, nx = reward.shape
    bound = np.zeros((depth + 1, ny, nx), np.float64)
    grown = np.empty((ny, nx), np.float64)
    nxt = np.empty((ny, nx), np.float64)
    for k in range(depth):
        for y in range(ny):
            for x in range(nx):
                grown[y, x] = 0.0 if visited[y, x] else reward[k, y, x]
        for j in range(1, k + 2):  # grow the max filter by one cell: radius j
            for y in range(ny):
                for x in range(nx):
                    m = grown[y, x]
                    if y > 0 and grown[y - 1, x] > m:
                        m = grown[y - 1, x]
                    if y < ny - 1 and grown[y + 1, x] > m:
                        m = grown[y + 1, x]
                    if x > 0 and grown[y, x - 1] > m:
                        m = grown[y, x - 1]
                    if x < nx - 1 and grown[y, x + 1] > m:
                        m = grown[y, x + 1]
                    nxt[y, x] = m
            grown[:, :] = nxt
            bound[k + 1 - j] += gamma ** k * grown
    return bound


@numba.njit(cache=True)
def _best_path(reward, water, visited, sy, sx, depth, gamma, moves, order, prune,
               incumbent=-1.0, max_nodes=0):  # pragma: no cover (numba)
    """Exact branch and bound over all paths. reward (lead, y, x) float32; order (depth, 4)
    the move order tried at each depth; only paths worth more than ``incumbent`` are kept (the
    default -1 keeps the best of all); ``max_nodes`` > 0 stops after that many moves tried.
    Returns (best value, path, leaves scored, complete): ``best value`` is ``incumbent`` and
    ``path`` undefined when no path beats it; ``complete`` False when stopped early."""
    ny, nx = water.shape
    if prune:
        bound = bound_table(reward, visited, depth, gamma)
    else:
        bound = np.full((depth + 1, ny, nx), np.inf)
    count = np.zeros((ny, nx), np.int32)
    ys = np.empty(depth + 1, np.int64)
    xs = np.empty(depth + 1, np.int64)
    acc = np.zeros(depth + 1, np.float64)
    next_action = np.zeros(depth + 1, np.int64)
    moved = np.zeros(depth + 1, np.bool_)
    discount = np.empty(depth, np.float64)
    for k in range(depth):
        discount[k] = gamma ** k
    best = incumbent
    best_path = np.zeros((depth + 1, 2), np.int64)
    ys[0], xs[0] = sy, sx
    count[sy, sx] = 1
    leaves = 0
    nodes = 0
    d = 0
    while True:
        if d == depth:
            leaves += 1
            if acc[d] > best:
                best = acc[d]
                for k in range(depth + 1):
                    best_path[k, 0], best_path[k, 1] = ys[k], xs[k]
            count[ys[d], xs[d]] -= 1
            d -= 1
            continue
        i = next_action[d]
        if i == 4:
            if not moved[d]:  # dead end: stay here for the rest of the horizon
                leaves += 1
                if acc[d] > best:
                    best = acc[d]
                    for k in range(depth + 1):
                        j = min(k, d)
                        best_path[k, 0], best_path[k, 1] = ys[j], xs[j]
            if d == 0:
                break
            count[ys[d], xs[d]] -= 1
            d -= 1
            continue
        next_action[d] = i + 1
        nodes += 1
        if max_nodes > 0 and nodes > max_nodes:
            return best, best_path, leaves, False
        a = order[d, i]
        y = ys[d] + moves[a, 0]
        x = xs[d] + moves[a, 1]
        if y < 0 or y >= ny or x < 0 or x >= nx or not water[y, x]:
            continue
        moved[d] = True
        r = 0.0
        if count[y, x] == 0 and not visited[y, x]:
            r = reward[d, y, x]
        value = acc[d] + discount[d] * r
        if value + bound[d + 1, y, x] <= best:  # this subtree cannot beat the best path
            continue
        d += 1
        ys[d], xs[d] = y, x
        acc[d] = value
        count[y, x] += 1
        next_action[d] = 0
        moved[d] = False
    return best, best_path, leaves, True


@dataclass
class ExhaustivePlanner:
    """Exact optimum of the expected discounted reward over every depth-``depth`` path."""

    depth: int = DEFAULT_DEPTH
    gamma: float = DEFAULT_GAMMA
    prune: bool = True
    name: str = "exhaustive"
    reward_kind: str = "marginal"
    uses_forecast: bool = True

    def plan(self, reward, water, start, visited, rng=None) -> Plan:
        """An optimal path; ``rng`` breaks ties at random (None: the first in ACTIONS order)."""
        scen, water, (sy, sx), visited = check_world(reward, water, start, visited, self.depth)
        mean = np.ascontiguousarray(expected_reward(scen))
        order = np.tile(np.arange(4), (self.depth, 1))
        if rng is not None:
            order = rng.permuted(order, axis=1)
        best, path, leaves, _ = _best_path(mean, water, visited, sy, sx, self.depth,
                                        float(self.gamma), MOVES, order, bool(self.prune))
        return Plan(path=path, actions=actions_of(path), expected_return=float(best),
                    info={"leaves": int(leaves)})

    def reset(self) -> None:
        """No state between steps."""
