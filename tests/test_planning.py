"""Planners on hand-made grid worlds: exactness, legality, revisits and bad input."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import norm

from oceanlab.planning import (
    ExhaustivePlanner,
    GreedyPlanner,
    LawnmowerPlanner,
    MCTSPlanner,
    RandomPlanner,
    band_probability,
    path_return,
    scenario_rewards,
)
from oceanlab.planning.reward import residual_std
from oceanlab.planning.world import MOVES, STAY, available_moves, check_path

GAMMA = 0.9


def random_world(seed: int, size: int = 7, depth: int = 5, land: float = 0.25,
                 sparse: bool = False):
    """(reward (depth, y, x), water, start, visited) with random land and mission visits."""
    rng = np.random.default_rng(seed)
    water = rng.random((size, size)) > land
    cells = np.argwhere(water)
    start = tuple(int(v) for v in cells[rng.integers(len(cells))])
    visited = (rng.random((size, size)) < 0.15) & water
    visited[start] = True
    reward = rng.random((depth, size, size)).astype(np.float32)
    if sparse:
        reward = (reward > 0.7).astype(np.float32)  # indicator rewards, with many ties
    return reward, water, start, visited


def brute_force(reward, water, start, visited, depth, gamma):
    """Best return over all 4**depth move sequences (a blocked move invalidates a sequence
    unless the cell has no move at all, where the glider stays)."""
    best = -1.0
    for seq in itertools.product(range(4), repeat=depth):
        cell, path, legal = start, [start], True
        for a in seq:
            moves = available_moves(water, cell)
            if moves.any():
                if not moves[a]:
                    legal = False
                    break
                cell = (cell[0] + int(MOVES[a, 0]), cell[1] + int(MOVES[a, 1]))
            path.append(cell)
        if legal:
            best = max(best, path_return(reward, np.array(path), visited, gamma))
    return best


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("prune", [True, False])
def test_exhaustive_equals_brute_force(seed, prune):
    depth = 4 if seed % 2 else 5
    reward, water, start, visited = random_world(seed, depth=depth, sparse=seed % 3 == 0)
    rng = np.random.default_rng(seed) if prune else None  # random tie-breaks, or ACTIONS order
    plan = ExhaustivePlanner(depth=depth, gamma=GAMMA, prune=prune).plan(
        reward, water, start, visited, rng)
    expected = brute_force(reward, water, start, visited, depth, GAMMA)
    assert plan.expected_return == pytest.approx(expected, abs=1e-9)
    assert path_return(reward, plan.path, visited, GAMMA) == pytest.approx(expected, abs=1e-9)
    check_path(plan.path, water)


def test_exhaustive_takes_a_reversal_when_it_is_best():
    water = np.zeros((3, 5), dtype=bool)
    water[1] = True  # a corridor
    reward = np.zeros((3, 3, 5), dtype=np.float32)
    reward[0, 1, 3] = 1.0  # step east first ...
    reward[2, 1, 1] = 1.0  # ... then come back west past the start
    visited = np.zeros_like(water)
    plan = ExhaustivePlanner(depth=3, gamma=GAMMA).plan(reward, water, (1, 2), visited)
    assert plan.path.tolist() == [[1, 2], [1, 3], [1, 2], [1, 1]]
    assert plan.expected_return == pytest.approx(1 + GAMMA**2)


def test_exhaustive_breaks_ties_at_random():
    water = np.ones((9, 9), dtype=bool)
    zero = np.zeros((4, 9, 9), dtype=np.float32)
    firsts = {tuple(ExhaustivePlanner(depth=4).plan(zero, water, (4, 4), np.zeros_like(water),
                                                    np.random.default_rng(s)).first_move)
              for s in range(20)}
    assert len(firsts) == 4


def test_walled_in_glider_stays_and_earns_nothing():
    water = np.zeros((5, 5), dtype=bool)
    water[2, 2] = True
    reward = np.ones((4, 5, 5), dtype=np.float32)
    for planner in (ExhaustivePlanner(depth=4), MCTSPlanner(depth=4, simulations=50),
                    GreedyPlanner(depth=4), RandomPlanner(depth=4), LawnmowerPlanner(depth=4)):
        plan = planner.plan(reward, water, (2, 2), np.zeros_like(water), np.random.default_rng(0))
        assert (plan.path == [2, 2]).all()
        assert (plan.actions == STAY).all()
        assert plan.expected_return == 0.0


def test_mcts_reaches_the_optimum_as_its_budget_grows():
    depth = 5
    shares = {budget: [] for budget in (20, 200, 20000)}
    for seed in range(6):
        reward, water, start, visited = random_world(100 + seed, size=9, depth=depth,
                                                     sparse=seed % 2 == 0)
        best = ExhaustivePlanner(depth=depth, gamma=GAMMA).plan(reward, water, start, visited)
        for budget in shares:
            plan = MCTSPlanner(depth=depth, gamma=GAMMA, simulations=budget).plan(
                reward, water, start, visited, np.random.default_rng(seed))
            assert plan.expected_return <= best.expected_return + 1e-9
            shares[budget].append(plan.expected_return / max(best.expected_return, 1e-12))
    assert np.mean(shares[20]) <= np.mean(shares[20000])
    assert np.allclose(shares[20000], 1.0)


def test_mcts_is_reproducible_for_a_seed_and_takes_scenarios():
    reward, water, start, visited = random_world(3, size=12, depth=10)
    planner = MCTSPlanner(simulations=300)
    a = planner.plan(reward, water, start, visited, np.random.default_rng(5))
    b = planner.plan(reward, water, start, visited, np.random.default_rng(5))
    assert (a.path == b.path).all() and a.expected_return == b.expected_return
    assert (a.info["root_visits"] == b.info["root_visits"]).all()
    scenarios = (np.random.default_rng(1).random((6,) + reward.shape) < reward).astype(np.float32)
    plan = planner.plan(scenarios, water, start, visited, np.random.default_rng(5))
    check_path(plan.path, water)
    assert plan.expected_return == pytest.approx(
        path_return(scenarios.mean(axis=0), plan.path, visited, planner.gamma))


@pytest.mark.parametrize("seed", range(12))
def test_no_plan_enters_land_or_leaves_the_grid(seed):
    reward, water, start, visited = random_world(200 + seed, size=10, depth=10, land=0.4)
    rng = np.random.default_rng(seed)
    for planner in (MCTSPlanner(simulations=200), ExhaustivePlanner(), GreedyPlanner(),
                    LawnmowerPlanner(), RandomPlanner()):
        plan = planner.plan(reward, water, start, visited, rng)
        assert plan.path.shape == (11, 2) and tuple(plan.path[0]) == start
        check_path(plan.path, water)
        assert water[plan.path[:, 0], plan.path[:, 1]].all()


def test_revisits_earn_nothing():
    reward = np.ones((4, 3, 3), dtype=np.float32)
    visited = np.zeros((3, 3), dtype=bool)
    visited[0, 0] = True
    path = np.array([[1, 1], [1, 2], [1, 1], [1, 2], [0, 0]])  # back to the start, again, visited
    assert path_return(reward, path, visited, 1.0) == 1.0
    assert path_return(reward, path[:2], np.zeros_like(visited), 1.0) == 1.0
    only_old = np.zeros((4, 3, 3), dtype=np.float32)
    only_old[:, 0, 0] = 1.0
    only_old[:, 1, 1] = 1.0
    plan = ExhaustivePlanner(depth=4).plan(only_old, np.ones((3, 3), bool), (1, 1), visited)
    assert plan.expected_return == 0.0


def test_exhaustive_on_the_truth_beats_every_planner_on_a_forecast():
    rng = np.random.default_rng(7)
    size, depth = 16, 10
    y, x = np.mgrid[:size, :size]
    truth = np.stack([17.25 + 0.6 * np.sin(0.5 * x + 0.2 * k) * np.cos(0.4 * y)
                      for k in range(depth)])
    water = np.ones((size, size), dtype=bool)
    water[3:6, 8:12] = False
    visited = np.zeros_like(water)
    start = (8, 8)
    true_reward = band_probability(truth, np.zeros_like(truth))
    forecast = band_probability(truth + rng.normal(0, 0.3, truth.shape), np.full(truth.shape, 0.3))
    best = ExhaustivePlanner(gamma=GAMMA).plan(true_reward, water, start, visited)
    for planner in (MCTSPlanner(gamma=GAMMA), ExhaustivePlanner(gamma=GAMMA),
                    GreedyPlanner(gamma=GAMMA), LawnmowerPlanner(gamma=GAMMA),
                    RandomPlanner(gamma=GAMMA)):
        plan = planner.plan(forecast, water, start, visited, rng)
        assert path_return(true_reward, plan.path, visited, GAMMA) <= best.expected_return + 1e-9


def test_lawnmower_sweeps_rows_ignoring_the_forecast():
    water = np.ones((8, 8), dtype=bool)
    planner = LawnmowerPlanner(depth=6)
    reward = np.random.default_rng(0).random((6, 8, 8)).astype(np.float32)
    plan = planner.plan(reward, water, (0, 5), np.zeros_like(water), np.random.default_rng(0))
    assert plan.path.tolist() == [[0, 5], [0, 6], [0, 7], [1, 7], [1, 6], [1, 5], [1, 4]]


def test_greedy_takes_the_best_next_cell():
    reward = np.zeros((2, 5, 5), dtype=np.float32)
    reward[0, 2, 3] = 0.4
    reward[0, 1, 2] = 0.9
    plan = GreedyPlanner(depth=2).plan(reward, np.ones((5, 5), bool), (2, 2),
                                       np.zeros((5, 5), bool), np.random.default_rng(0))
    assert tuple(plan.path[1]) == (1, 2)


def test_band_probability_is_the_gaussian_band_mass():
    mean = np.array([16.0, 17.25, 18.0, np.nan, 17.2, 16.9])
    std = np.array([0.5, 0.3, 1.0, 0.4, 0.0, 0.0])
    got = band_probability(mean, std, 17.0, 17.5)
    want = norm.cdf(17.5, mean[:3], std[:3]) - norm.cdf(17.0, mean[:3], std[:3])
    assert np.allclose(got[:3], want, atol=1e-6)
    assert got[3:].tolist() == [0.0, 1.0, 0.0]


def test_scenario_rewards_draw_whole_members_with_residual_noise():
    rng = np.random.default_rng(0)
    samples = 17.25 + 0.2 * rng.standard_normal((5, 3, 4, 4)).astype(np.float32)
    std = np.full((3, 4, 4), 0.5, dtype=np.float32)
    noise = residual_std(samples, std)
    assert np.allclose(noise ** 2, 0.25 - samples.var(axis=0), atol=1e-5)
    drawn = scenario_rewards(samples, std, rng=rng, draws=400)
    assert drawn.shape == (2000, 3, 4, 4) and set(np.unique(drawn)) <= {0.0, 1.0}
    integrated = scenario_rewards(samples, std)
    assert integrated.shape == (5, 3, 4, 4)
    assert np.allclose(drawn.mean(axis=0), integrated.mean(axis=0), atol=0.05)


def test_bad_input_is_refused():
    reward, water, start, visited = random_world(1, depth=10)
    land = tuple(int(v) for v in np.argwhere(~water)[0])
    planner = ExhaustivePlanner()
    with pytest.raises(ValueError, match="on land"):
        planner.plan(reward, water, land, visited)
    with pytest.raises(ValueError, match="off the"):
        planner.plan(reward, water, (7, 0), visited)
    with pytest.raises(ValueError, match="horizon 10 is longer"):
        planner.plan(reward[:9], water, start, visited)
    with pytest.raises(ValueError, match="Tmin"):
        band_probability(reward, reward, 17.5, 17.0)
    with pytest.raises(ValueError, match="simulations"):
        MCTSPlanner(simulations=0)


def test_planning_never_imports_models_the_protocol_or_the_registry():
    """Planning works on arrays and Forecasts; building forecasters is the protocol's job."""
    code = ("import sys, oceanlab.planning; print(' '.join(m for m in sys.modules if "
            "m.startswith(('oceanlab.models', 'oceanlab.protocol', 'oceanlab.registry'))))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120, check=True)
    assert result.stdout.split() == []
