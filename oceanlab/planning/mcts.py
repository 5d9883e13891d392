"""Monte Carlo tree search (UCT) over the glider's moves, with the tree in numpy arrays.

The tree lives in preallocated arrays (as DeepMind's mctx does): ``children`` (node, 4) with
-1 for "not expanded", ``visits``, ``value_sum`` and node cells (a node's depth is its
distance from the root, counted on the way down); one simulation adds at most one node, so
``simulations + 1`` nodes suffice. A simulation selects by UCT
(``q / scale + c * sqrt(ln N / n)``, with ``q`` the mean discounted return from the child and
``scale`` the best root return seen so far, so ``c`` does not depend on the reward's size),
expands one untried move, rolls out to the horizon with an epsilon-greedy policy, and backs
the discounted return up the tree. The greedy rollout move maximises the discounted expected
reward of the next cell plus an optimistic bound on the reward still reachable from it
(``exhaustive.bound_table``), which steers rollouts toward a band out of immediate sight.
Defaults (``c = 0.5``, ``epsilon = 0.1``, 2000 simulations) were tuned on band probabilities
of synthetic test videos (see benchmarks/bench_planning.py). Each node is one path from
the root, so revisits along a path are known exactly and earn nothing.

With a (scenario, lead, y, x) reward each simulation draws one whole scenario and scores the
path on it; the rollout policy still uses the expected reward.

The first move is the most visited root child (ties: the higher mean value, then at random,
so a glider with nothing in reach does not shuttle against an edge). The returned path is the
better, by its exact expected return, of (a) the most-visited chain below that move completed
greedily and (b) the best simulated trajectory through that move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from oceanlab.planning.exhaustive import bound_table
from oceanlab.planning.reward import expected_reward
from oceanlab.planning.world import (
    DEFAULT_DEPTH,
    DEFAULT_GAMMA,
    MOVES,
    Plan,
    actions_of,
    check_world,
)

DEFAULT_SIMULATIONS = 2000
DEFAULT_C_UCT = 0.5
DEFAULT_EPSILON = 0.1


@numba.njit(cache=True)
def _free(y, x, water):  # pragma: no cover (numba)
    return 0 <= y < water.shape[0] and 0 <= x < water.shape[1] and water[y, x]


@numba.njit(cache=True)
def _path_value(guide, visited, path, gamma):  # pragma: no cover (numba)
    """Exact discounted expected return of ``path`` (depth + 1, 2) under ``guide``."""
    depth = path.shape[0] - 1
    g = 0.0
    for k in range(1, depth + 1):
        y, x = path[k, 0], path[k, 1]
        if visited[y, x]:
            continue
        fresh = True
        for j in range(k):
            if path[j, 0] == y and path[j, 1] == x:
                fresh = False
                break
        if fresh:
            g += gamma ** (k - 1) * guide[k - 1, y, x]
    return g


@numba.njit(cache=True)
def _greedy_step(guide, heuristic, gamma, water, visited, stamp, mark, d, y, x,
                 moves):  # pragma: no cover (numba)
    """The available move for step d + 1 with the highest discounted fresh expected reward
    plus the optimistic reward still reachable from there (``heuristic``; ties random)."""
    best_a = -1
    best_r = -1.0
    ties = 0
    for a in range(4):
        yy, xx = y + moves[a, 0], x + moves[a, 1]
        if not _free(yy, xx, water):
            continue
        r = heuristic[d + 1, yy, xx]
        if stamp[yy, xx] != mark and not visited[yy, xx]:
            r += gamma ** d * guide[d, yy, xx]
        if r > best_r:
            best_a, best_r, ties = a, r, 1
        elif r == best_r:
            ties += 1
            if np.random.randint(ties) == 0:  # noqa: NPY002 (numba)
                best_a = a
    return best_a


@numba.njit(cache=True)
def _search(reward, guide, heuristic, water, visited, sy, sx, depth, gamma, n_sims, c_uct, epsilon,
            seed, moves):  # pragma: no cover (numba)
    """UCT search. Returns (root visits (4,), root mean values (4,), path, nodes used)."""
    np.random.seed(seed)  # noqa: NPY002 (numba)
    n_scen = reward.shape[0]
    max_nodes = n_sims + 1
    children = np.full((max_nodes, 4), -1, np.int32)
    visits = np.zeros(max_nodes, np.int32)
    value_sum = np.zeros(max_nodes, np.float64)
    node_pos = np.empty((max_nodes, 2), np.int16)
    node_pos[0, 0], node_pos[0, 1] = sy, sx
    n_nodes = 1
    stamp = np.zeros(water.shape, np.int32)
    trail = np.zeros(depth + 1, np.int32)
    traj = np.empty((depth + 1, 2), np.int64)
    rewards = np.zeros(depth, np.float64)
    best_ret = np.full(4, -1.0)
    best_traj = np.empty((4, depth + 1, 2), np.int64)
    avail = np.empty(4, np.int64)
    untried = np.empty(4, np.int64)
    scale = 0.0
    for sim in range(n_sims):
        mark = sim + 1
        s = 0 if n_scen == 1 else np.random.randint(n_scen)  # noqa: NPY002 (numba)
        node, y, x, d, tree_d = 0, sy, sx, 0, 0
        stamp[y, x] = mark
        traj[0, 0], traj[0, 1] = y, x
        first_action = -1
        while d < depth:  # selection and expansion
            n_avail, n_untried = 0, 0
            for a in range(4):
                if _free(y + moves[a, 0], x + moves[a, 1], water):
                    avail[n_avail] = a
                    n_avail += 1
                    if children[node, a] == -1:
                        untried[n_untried] = a
                        n_untried += 1
            if n_avail == 0:
                break
            expanded = n_untried > 0
            if expanded:
                a = untried[np.random.randint(n_untried)]  # noqa: NPY002 (numba)
                child = n_nodes
                n_nodes += 1
                children[node, a] = child
                node_pos[child, 0], node_pos[child, 1] = y + moves[a, 0], x + moves[a, 1]
            else:
                log_n = np.log(visits[node])
                best_score = -np.inf
                a = avail[0]
                for i in range(n_avail):
                    c = children[node, avail[i]]
                    q = value_sum[c] / visits[c] / scale if scale > 0 else 0.0
                    score = q + c_uct * np.sqrt(log_n / visits[c])
                    if score > best_score:
                        best_score, a = score, avail[i]
                child = children[node, a]
            if d == 0:
                first_action = a
            y, x = y + moves[a, 0], x + moves[a, 1]
            r = 0.0
            if stamp[y, x] != mark and not visited[y, x]:
                r = reward[s, d, y, x]
                stamp[y, x] = mark
            rewards[d] = r
            d += 1
            traj[d, 0], traj[d, 1] = y, x
            node = child
            trail[d] = child
            tree_d = d
            if expanded:
                break
        while d < depth:  # rollout
            if np.random.random() < epsilon:  # noqa: NPY002 (numba)
                n_avail = 0
                for a in range(4):
                    if _free(y + moves[a, 0], x + moves[a, 1], water):
                        avail[n_avail] = a
                        n_avail += 1
                a = avail[np.random.randint(n_avail)] if n_avail > 0 else -1  # noqa: NPY002 (numba)
            else:
                a = _greedy_step(guide, heuristic, gamma, water, visited, stamp, mark, d, y, x,
                                 moves)
            if a < 0:
                break
            y, x = y + moves[a, 0], x + moves[a, 1]
            r = 0.0
            if stamp[y, x] != mark and not visited[y, x]:
                r = reward[s, d, y, x]
                stamp[y, x] = mark
            rewards[d] = r
            d += 1
            traj[d, 0], traj[d, 1] = y, x
        for k in range(d, depth):  # a dead end: the glider stays, earning nothing
            rewards[k] = 0.0
            traj[k + 1, 0], traj[k + 1, 1] = y, x
        g = 0.0
        for k in range(depth, 0, -1):  # backup
            g = rewards[k - 1] + gamma * g
            if k <= tree_d:
                visits[trail[k]] += 1
                value_sum[trail[k]] += g
        visits[0] += 1
        value_sum[0] += g
        scale = max(scale, g)
        if first_action >= 0 and g > best_ret[first_action]:
            best_ret[first_action] = g
            best_traj[first_action] = traj

    root_visits = np.zeros(4, np.int64)
    root_values = np.zeros(4, np.float64)
    first, ties = -1, 0
    for a in range(4):  # most visits, then highest mean value, then at random
        c = children[0, a]
        if c >= 0 and visits[c] > 0:
            root_visits[a] = visits[c]
            root_values[a] = value_sum[c] / visits[c]
            if first < 0 or visits[c] > root_visits[first] or (
                    visits[c] == root_visits[first] and root_values[a] > root_values[first]):
                first, ties = a, 1
            elif visits[c] == root_visits[first] and root_values[a] == root_values[first]:
                ties += 1
                if np.random.randint(ties) == 0:  # noqa: NPY002 (numba)
                    first = a
    path = np.empty((depth + 1, 2), np.int64)
    path[0, 0], path[0, 1] = sy, sx
    if first < 0:  # no move available from the start: stay
        for k in range(1, depth + 1):
            path[k, 0], path[k, 1] = sy, sx
        return root_visits, root_values, path, n_nodes
    mark = n_sims + 1  # most-visited chain below the first move, then greedy to the horizon
    stamp[sy, sx] = mark
    node = children[0, first]
    for d in range(depth):  # d moves made so far
        y, x = path[d, 0], path[d, 1]
        if d > 0 and node >= 0:
            best_visits, child = 0, -1
            for a in range(4):
                c = children[node, a]
                if c >= 0 and visits[c] > best_visits:
                    best_visits, child = visits[c], c
            node = child
        if node >= 0:
            y, x = node_pos[node, 0], node_pos[node, 1]
        else:
            a = _greedy_step(guide, heuristic, gamma, water, visited, stamp, mark, d, y, x,
                             moves)
            if a >= 0:
                y, x = y + moves[a, 0], x + moves[a, 1]
        path[d + 1, 0], path[d + 1, 1] = y, x
        stamp[y, x] = mark
    if best_ret[first] >= 0 and _path_value(guide, visited, best_traj[first], gamma) > \
            _path_value(guide, visited, path, gamma):
        path = best_traj[first].copy()
    return root_visits, root_values, path, n_nodes


@dataclass
class MCTSPlanner:
    """UCT planner. ``reward_kind="scenarios"`` asks the mission for sampled scenarios."""

    simulations: int = DEFAULT_SIMULATIONS
    depth: int = DEFAULT_DEPTH
    gamma: float = DEFAULT_GAMMA
    c_uct: float = DEFAULT_C_UCT
    epsilon: float = DEFAULT_EPSILON
    reward_kind: str = "marginal"
    name: str = "mcts"
    uses_forecast: bool = True

    def __post_init__(self):
        if self.simulations < 1:
            raise ValueError(f"simulations must be >= 1, got {self.simulations}")
        if self.depth < 1:
            raise ValueError(f"depth must be >= 1, got {self.depth}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if self.reward_kind not in ("marginal", "scenarios"):
            raise ValueError(
                f"reward_kind must be 'marginal' or 'scenarios', got {self.reward_kind!r}")

    def plan(self, reward, water, start, visited, rng) -> Plan:
        """Search ``simulations`` simulations from ``start``; reproducible for the rng's state."""
        scen, water, (sy, sx), visited = check_world(reward, water, start, visited, self.depth)
        guide = np.ascontiguousarray(expected_reward(scen))
        seed = int(rng.integers(2**31 - 1))
        root_visits, root_values, path, nodes = _search(
            scen, guide, bound_table(guide, visited, self.depth, float(self.gamma)), water,
            visited, sy, sx, self.depth, float(self.gamma),
            int(self.simulations), float(self.c_uct), float(self.epsilon), seed, MOVES)
        value = float(_path_value(guide, visited, path, float(self.gamma)))
        return Plan(path=path, actions=actions_of(path), expected_return=value,
                    info={"simulations": int(self.simulations), "nodes": int(nodes),
                          "root_visits": root_visits, "root_values": root_values})

    def reset(self) -> None:
        """No state between steps."""
