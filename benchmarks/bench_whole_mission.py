"""Whole-mission yardstick benchmark: prints one JSON object.

- small missions (random 7x7 grids, a fifth land, each cell in band at each step with
  probability 0.3; 6, 8 and 10 steps) and short missions on the synthetic test split (50x50,
  band 17.0-17.5 C, random starts and first frames; 16 and 32 steps), where the exact optimum is
  enumerated (``mission_optimum``): the yardstick's score as a share of it, how often it is the
  optimum and its largest shortfall in cells;
- whole missions (frames 10-180) on ``--videos`` test videos x ``--runs`` random starts: the
  yardstick's CPU time per mission, its score against the paper's perfect knowledge (the
  exhaustive planner replanning 10 steps ahead on the true frames, also its seed), and how many
  the branch and bound proves optimal within ``--max-nodes`` moves.

Usage: python benchmarks/bench_whole_mission.py [--small 60] [--short 24] [--videos 8]
       [--runs 2] [--max-nodes 30000000] [--seed 0] [--out [FILE]]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from oceanlab.planning import ExhaustivePlanner, perfect_forecast, run_mission
from oceanlab.planning.whole_mission import WholeMissionPlanner, mission_hits, mission_optimum
from oceanlab.planning.world import random_water_start
from oceanlab.reporting.stored import add_out_argument, write_benchmark

SMALL_STEPS = (6, 8, 10)
SHORT_STEPS = (16, 32)


def _small_case(rng, steps: int, size: int = 7):
    water = rng.random((size, size)) > 0.2
    cells = np.argwhere(water)
    start = tuple(int(v) for v in cells[rng.integers(len(cells))])
    return rng.random((steps, size, size)) < 0.3, water, start


def _short_case(rng, videos, steps: int):
    video = videos[int(rng.integers(len(videos)))]
    first = int(rng.integers(10, 180 - steps + 1))
    hits = mission_hits(video.frames, video.mask, 17.0, 17.5, first, first + steps)
    return hits, video.mask, random_water_start(video.mask, rng)


def _against_optimum(cases, planner: WholeMissionPlanner) -> dict:
    """The yardstick against the enumerated optimum of each (hits, water, start)."""
    found, optimum, seconds = [], [], []
    for hits, water, start in cases:
        t = time.process_time()
        found.append(planner.plan(hits, water, start).total_score)
        seconds.append(time.process_time() - t)
        optimum.append(mission_optimum(hits, water, start)[0])
    found, optimum = np.array(found), np.array(optimum)
    scored = optimum > 0
    return {"missions": len(cases), "missions_with_optimum_0": int((~scored).sum()),
            "share_of_optimum_mean": round(float(np.mean(found[scored] / optimum[scored])), 4),
            "share_of_optimum_min": round(float(np.min(found[scored] / optimum[scored])), 4),
            "at_optimum": round(float(np.mean(found == optimum)), 3),
            "largest_shortfall_cells": int(np.max(optimum - found)),
            "pooled_share": round(float(found.sum() / max(optimum.sum(), 1)), 4),
            "cpu_s_median": round(float(np.median(seconds)), 3)}


def _whole_missions(videos, runs: int, max_nodes: int, rng, planner) -> dict:
    paper, strong, unseeded, proven, seconds = [], [], [], [], []
    exhaustive = ExhaustivePlanner()
    for video in videos:
        truth = perfect_forecast(video, np.arange(10, 180), exhaustive.depth)
        hits = mission_hits(video.frames, video.mask, 17.0, 17.5, 10, 180)
        for _ in range(runs):
            start = random_water_start(video.mask, rng)
            seed = int(rng.integers(2**31))
            record = run_mission(video, truth, exhaustive, start=start, seed=seed)
            t = time.process_time()
            plan = planner.plan(hits, video.mask, start, seeds=[record.positions])
            seconds.append(time.process_time() - t)
            paper.append(record.total_score)
            strong.append(plan.total_score)
            unseeded.append(plan.info["beam_score"])
            proven.append(mission_optimum(hits, video.mask, start, plan.total_score,
                                          max_nodes)[2])
    paper, strong = np.array(paper), np.array(strong)
    return {"missions": len(paper), "steps": 170,
            "paper_perfect_score_mean": round(float(paper.mean()), 2),
            "whole_score_mean": round(float(strong.mean()), 2),
            "beam_alone_score_mean": round(float(np.mean(unseeded)), 2),
            "pooled_paper_over_whole": round(float(paper.sum() / max(strong.sum(), 1)), 4),
            "whole_above_paper_missions": int((strong > paper).sum()),
            "whole_below_paper_missions": int((strong < paper).sum()),
            "largest_gain_cells": int(np.max(strong - paper)),
            "proven_optimal_missions": int(np.sum(proven)), "max_nodes": max_nodes,
            "cpu_s_per_mission_median": round(float(np.median(seconds)), 3),
            "cpu_s_per_mission_max": round(float(np.max(seconds)), 3)}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", type=int, default=60, help="random small missions per length")
    parser.add_argument("--short", type=int, default=24,
                        help="short missions on test videos per length")
    parser.add_argument("--videos", type=int, default=8, help="test videos of whole missions")
    parser.add_argument("--runs", type=int, default=2, help="whole missions per video")
    parser.add_argument("--max-nodes", type=int, default=30_000_000,
                        help="moves the optimality proof of a whole mission may try")
    parser.add_argument("--seed", type=int, default=0)
    add_out_argument(parser, "whole_mission")
    args = parser.parse_args(argv)
    os.environ.setdefault("OCEANLAB_CACHE", "/tmp/oceanlab-cache")
    from oceanlab.data.synthetic import load_synthetic
    from oceanlab.data.videos import make_splits

    rng = np.random.default_rng(args.seed)
    planner = WholeMissionPlanner()
    t0 = time.perf_counter()
    planner.plan(*_small_case(np.random.default_rng(0), 4))
    mission_optimum(*_small_case(np.random.default_rng(0), 4))
    out = {"first_call_s": round(time.perf_counter() - t0, 2), "settings": {
        "width": planner.width, "per_cell": planner.per_cell, "horizon": planner.horizon,
        "window": planner.window}}
    for steps in SMALL_STEPS:
        cases = [_small_case(rng, steps) for _ in range(args.small)]
        out[f"small_7x7_{steps}_steps"] = _against_optimum(cases, planner)
    test = make_splits(load_synthetic())["test"]
    videos = [test[i] for i in range(len(test))]
    for steps in SHORT_STEPS:
        cases = [_short_case(rng, videos, steps) for _ in range(args.short)]
        out[f"test_videos_{steps}_steps"] = _against_optimum(cases, planner)
    step = max(len(videos) // args.videos, 1)
    out["whole_missions"] = _whole_missions(videos[::step][:args.videos], args.runs,
                                            args.max_nodes, rng, planner)
    out["load_average_1min"] = round(os.getloadavg()[0], 2)
    out["targets"] = {"small_7x7_10_steps.share_of_optimum_mean": ">= 0.99",
                      "test_videos_32_steps.share_of_optimum_mean": ">= 0.99",
                      "whole_missions.whole_below_paper_missions": "0",
                      "whole_missions.cpu_s_per_mission_median": "< 3"}
    print(json.dumps(out, indent=2))
    if args.out:
        write_benchmark("whole_mission", out, args.out,
                        None if argv is None else [__file__, *argv])
    return out


if __name__ == "__main__":
    main()
