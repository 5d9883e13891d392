"""Planning benchmark: prints one JSON object.

- MCTS simulations per second (numba, array tree) vs a plain object-tree Python MCTS written
  here, on the same problem;
- plan-step latency of MCTS at its default budget and of the exhaustive planner (branch and
  bound, and full enumeration), with the numba first-call (compile or cache load) cost apart;
- MCTS expected return as a share of the exhaustive optimum over many random problems built
  from realistic rewards (band probabilities of persistence forecasts of the synthetic test
  split; problems whose optimum is below ``MIN_OPTIMUM``, no band within reach, are left out
  and counted);
- the wall time and scores of a mission benchmark on ``--videos`` test videos;
- scenario MCTS (whole member trajectories + residual noise) vs the marginal reward, paired
  on the same starts, on a forecast with members: the bundle's first model with samples, or
  (no bundle) a lagged-persistence ensemble (member j = frame ``init - j`` held for every
  lead; std = the persistence spread).

Usage: python benchmarks/bench_planning.py [--videos 2] [--runs 2] [--problems 200]
       [--bundle DIR] [--models ...]   (default forecasts: persistence, no bundle needed)
       [--out [FILE]]                  (also store the printed JSON)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from oceanlab.forecast import Forecast
from oceanlab.planning import ExhaustivePlanner, MCTSPlanner, band_probability
from oceanlab.planning.world import MOVES, random_water_start
from oceanlab.protocol.missions import benchmark_summary, run_benchmark
from oceanlab.reporting.stored import add_out_argument, write_benchmark


class _Node:
    __slots__ = ("cell", "children", "visits", "value")

    def __init__(self, cell):
        self.cell = cell
        self.children = {}
        self.visits = 0
        self.value = 0.0


class NaiveMCTS:
    """The same UCT search (expansion, epsilon-greedy rollouts, discounted backup) with Python
    node objects and dicts: the reference the numba planner is timed against."""

    def __init__(self, simulations, depth=10, gamma=0.95, c_uct=0.5, epsilon=0.5):
        self.simulations, self.depth, self.gamma = simulations, depth, gamma
        self.c_uct, self.epsilon = c_uct, epsilon

    def plan(self, reward, water, start, visited, rng):
        ny, nx = water.shape
        root = _Node(tuple(start))
        scale = 0.0

        def moves(cell):
            out = []
            for a, (dy, dx) in enumerate(MOVES):
                y, x = cell[0] + int(dy), cell[1] + int(dx)
                if 0 <= y < ny and 0 <= x < nx and water[y, x]:
                    out.append((a, (y, x)))
            return out

        def gain(d, cell, seen):
            if cell in seen or visited[cell]:
                return 0.0
            seen.add(cell)
            return float(reward[d, cell[0], cell[1]])

        for _ in range(self.simulations):
            node, seen, rewards, trail = root, {root.cell}, [], [root]
            while len(rewards) < self.depth:
                options = moves(node.cell)
                if not options:
                    break
                untried = [(a, c) for a, c in options if a not in node.children]
                if untried:
                    a, cell = untried[rng.integers(len(untried))]
                    node.children[a] = _Node(cell)
                    node = node.children[a]
                    rewards.append(gain(len(rewards), cell, seen))
                    trail.append(node)
                    break
                log_n = math.log(node.visits)
                node = max((node.children[a] for a, _ in options), key=lambda c: (
                    (c.value / c.visits / scale if scale > 0 else 0.0)
                    + self.c_uct * math.sqrt(log_n / c.visits)))
                rewards.append(gain(len(rewards), node.cell, seen))
                trail.append(node)
            cell = node.cell
            while len(rewards) < self.depth:
                options = moves(cell)
                if not options:
                    break
                if rng.random() < self.epsilon:
                    cell = options[rng.integers(len(options))][1]
                else:
                    d = len(rewards)
                    cell = max(options, key=lambda o: 0.0 if o[1] in seen or visited[o[1]]
                               else reward[d, o[1][0], o[1][1]])[1]
                rewards.append(gain(len(rewards), cell, seen))
            rewards += [0.0] * (self.depth - len(rewards))
            g, returns = 0.0, []
            for r in reversed(rewards):
                g = r + self.gamma * g
                returns.append(g)
            returns.reverse()  # returns[k] = return from step k + 1 on
            root.visits += 1
            root.value += returns[0]
            for k, tree_node in enumerate(trail[1:]):
                tree_node.visits += 1
                tree_node.value += returns[k]
            scale = max(scale, returns[0])
        best = max(root.children.items(), key=lambda item: item[1].visits)
        return best[1].cell


def _test_videos(n: int):
    from oceanlab.data.synthetic import load_synthetic
    from oceanlab.data.videos import make_splits

    splits = make_splits(load_synthetic())
    test = splits["test"]
    step = max(len(test) // n, 1)
    return [test[i] for i in range(0, len(test), step)][:n], splits["val"]


def _forecasts(videos, val, bundle: str | None, models: list[str] | None):
    """{model: [Forecast per video]} over inits 10..179."""
    inits = np.arange(10, 180)
    if bundle:
        from oceanlab.models import load_forecasters
        from oceanlab.registry import load_bundle

        forecasters = load_forecasters(load_bundle(bundle), models)
    else:
        from oceanlab.models.baselines import fit_persistence

        forecasters = {"persistence": fit_persistence([val[i] for i in range(0, len(val), 8)])}
    return {name: [f.forecast(v, inits) for v in videos] for name, f in forecasters.items()}


def _lagged_ensemble(forecast: Forecast, video, members: int = 8) -> Forecast:
    """Persistence with members: member j persists frame ``init - j``; same mean and std."""
    lagged = np.stack([video.frames[forecast.inits - j] for j in range(members)], axis=1)
    samples = np.repeat(lagged[:, :, None], forecast.leads, axis=2)
    return Forecast(forecast.mean, forecast.std, forecast.inits, "persistence-lagged",
                    samples=samples)


MIN_OPTIMUM = 0.1  # a tenth of one sure in-band cell


def _problems(videos, forecast, n: int, rng):
    """Random (reward, water, start, visited, optimum) from realistic band probabilities;
    only problems whose optimum is at least ``MIN_OPTIMUM`` are kept (the rest are counted)."""
    exhaustive = ExhaustivePlanner()
    out, skipped = [], 0
    while len(out) < n:
        v = int(rng.integers(len(videos)))
        video, fc = videos[v], forecast[v]
        i = int(rng.integers(len(fc.inits)))
        reward = band_probability(fc.mean[i], fc.std[i])
        start = random_water_start(video.mask, rng)
        visited = np.zeros_like(video.mask)
        visited[start] = True
        best = exhaustive.plan(reward, video.mask, start, visited)
        if best.expected_return < MIN_OPTIMUM:
            skipped += 1
            continue
        out.append((reward, video.mask, start, visited, best.expected_return))
    return out, skipped


_COLD = """
import time, numpy as np
from oceanlab.planning import ExhaustivePlanner, MCTSPlanner
toy = np.random.default_rng(0).random((10, 12, 12)).astype(np.float32)
water, visited = np.ones((12, 12), bool), np.zeros((12, 12), bool)
t = time.perf_counter()
for planner in (MCTSPlanner(), ExhaustivePlanner()):
    planner.plan(toy, water, (6, 6), visited, np.random.default_rng(0))
print(time.perf_counter() - t)
"""


def _cold_compile_s() -> float:
    """First-call cost with an empty numba cache (a fresh process, its own cache folder)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        done = subprocess.run([sys.executable, "-c", _COLD], env=env, check=True,
                              capture_output=True, text=True)
    return float(done.stdout.strip().splitlines()[-1])


def _timed(fn, repeats: int) -> float:
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=int, default=2)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--problems", type=int, default=200)
    parser.add_argument("--bundle", default=None)
    parser.add_argument("--models", nargs="*", default=None)
    parser.add_argument("--planners", nargs="*", default=["mcts", "greedy", "lawnmower"])
    parser.add_argument("--scenario-runs", type=int, default=3,
                        help="runs per video of the scenarios-vs-marginal comparison")
    parser.add_argument("--seed", type=int, default=0)
    add_out_argument(parser, "planning")
    args = parser.parse_args(argv)
    os.environ.setdefault("OCEANLAB_CACHE", "/tmp/oceanlab-cache")
    rng = np.random.default_rng(args.seed)
    out = {}

    t0 = time.perf_counter()
    mcts, exhaustive = MCTSPlanner(), ExhaustivePlanner()
    full = ExhaustivePlanner(prune=False)
    toy = np.random.default_rng(0).random((10, 12, 12)).astype(np.float32)
    water, visited = np.ones((12, 12), bool), np.zeros((12, 12), bool)
    for planner in (mcts, exhaustive, full):
        planner.plan(toy, water, (6, 6), visited, rng)
    out["first_call_s"] = round(time.perf_counter() - t0, 3)  # numba cache load (or compile)
    out["first_call_cold_compile_s"] = round(_cold_compile_s(), 2)

    videos, val = _test_videos(max(args.videos, 2))
    forecasts = _forecasts(videos, val, args.bundle, args.models)
    model = next(iter(forecasts))
    problems, skipped = _problems(videos, forecasts[model], args.problems, rng)

    reward, water, start, visited, _ = problems[0]
    naive_sims = 300
    naive = NaiveMCTS(naive_sims)
    naive_s = _timed(lambda: naive.plan(reward, water, start, visited, rng), 3)
    fast_s = _timed(lambda: mcts.plan(reward, water, start, visited, rng), 50)
    out["mcts_sims_per_s"] = round(mcts.simulations / fast_s)
    out["naive_python_sims_per_s"] = round(naive_sims / naive_s)
    out["mcts_speedup_vs_naive"] = round(out["mcts_sims_per_s"] / out["naive_python_sims_per_s"], 1)

    lat_mcts, lat_exh, lat_full, shares = [], [], [], []
    cpu_mcts, cpu_exh = [], []  # CPU time: the latency on an idle core (the host is shared)
    for reward, water, start, visited, best in problems:
        t, c = time.perf_counter(), time.process_time()
        plan = mcts.plan(reward, water, start, visited, rng)
        lat_mcts.append(time.perf_counter() - t)
        cpu_mcts.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        exhaustive.plan(reward, water, start, visited)
        lat_exh.append(time.perf_counter() - t)
        cpu_exh.append(time.process_time() - c)
        shares.append(plan.expected_return / best)
    for reward, water, start, visited, _ in problems[:10]:
        t = time.perf_counter()
        full.plan(reward, water, start, visited)
        lat_full.append(time.perf_counter() - t)
    out["mcts_simulations"] = mcts.simulations
    out["mcts_latency_ms_median"] = round(1e3 * float(np.median(lat_mcts)), 3)
    out["mcts_latency_ms_p95"] = round(1e3 * float(np.percentile(lat_mcts, 95)), 3)
    out["mcts_cpu_ms_median"] = round(1e3 * float(np.median(cpu_mcts)), 3)
    out["exhaustive_cpu_ms_median"] = round(1e3 * float(np.median(cpu_exh)), 3)
    out["load_average_1min"] = round(os.getloadavg()[0], 2)
    out["exhaustive_latency_ms_median"] = round(1e3 * float(np.median(lat_exh)), 3)
    out["exhaustive_latency_ms_p95"] = round(1e3 * float(np.percentile(lat_exh, 95)), 3)
    out["exhaustive_full_enumeration_ms_median"] = round(1e3 * float(np.median(lat_full)), 2)
    out["problems"] = len(problems)
    out["problems_below_min_optimum_skipped"] = skipped
    out["min_optimum"] = MIN_OPTIMUM
    out["mcts_share_of_optimum_mean"] = round(float(np.mean(shares)), 4)
    out["mcts_share_of_optimum_min"] = round(float(np.min(shares)), 4)
    out["mcts_share_at_optimum"] = round(float(np.mean(np.isclose(shares, 1.0))), 3)

    t = time.perf_counter()
    ds = run_benchmark(videos[:args.videos], forecasts, planners=args.planners, runs=args.runs,
                       seed=args.seed)
    out["mission_benchmark"] = {
        "videos": args.videos, "runs": args.runs, "models": list(forecasts),
        "planners": args.planners, "wall_s": round(time.perf_counter() - t, 2),
        "summary": benchmark_summary(ds)["summary"]}

    with_samples = [m for m, fcs in forecasts.items() if fcs[0].samples is not None]
    if with_samples:
        ensemble = {with_samples[0]: forecasts[with_samples[0]][:args.videos]}
    else:
        ensemble = {"persistence-lagged": [_lagged_ensemble(fc, v) for fc, v in
                                           zip(forecasts[model], videos, strict=False)]}
    t = time.perf_counter()
    ds = run_benchmark(videos[:args.videos], ensemble, planners=["mcts", "mcts-scenarios"],
                       runs=args.scenario_runs, seed=args.seed + 1)
    name = next(iter(ensemble))
    row = ds.sel(model=name)
    diff = (row["score"].sel(planner="mcts-scenarios") - row["score"].sel(planner="mcts"))
    out["scenarios_vs_marginal"] = {
        "model": name, "videos": args.videos, "runs": args.scenario_runs,
        "wall_s": round(time.perf_counter() - t, 2),
        "score_mean": {p: float(row["score"].sel(planner=p).mean()) for p in row["planner"].values},
        "ratio_exh_mean": {p: float(row["ratio_exh_mean"].sel(planner=p))
                           for p in row["planner"].values},
        "paired_score_diff_mean": float(diff.mean()),
        "paired_score_diff_sem": float(diff.std(ddof=1) / np.sqrt(diff.size)),
        "scenarios_better_missions": int((diff > 0).sum()),
        "marginal_better_missions": int((diff < 0).sum()),
    }
    out["targets"] = {"mcts_speedup_vs_naive": ">= 10", "mcts_latency_ms_median": "< 10",
                      "exhaustive_latency_ms_median": "< 100",
                      "mcts_share_of_optimum_mean": ">= 0.97"}
    print(json.dumps(out, indent=2))
    if args.out:
        write_benchmark("planning", out, args.out,
                        None if argv is None else [__file__, *argv])
    return out


if __name__ == "__main__":
    main()
