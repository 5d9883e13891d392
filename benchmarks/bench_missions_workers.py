"""Wall time of the mission benchmark with --workers 1 vs 2 (oceanlab.executor); prints JSON.

Builds, in a temporary folder, a small synthetic ocean (``generate(regions, n_frames)``, the
default 50x50 grid and splits) as a NetCDF file and a baselines-only bundle fitted on it, then
runs ``run_benchmark_units`` (what ``oceanlab mission`` runs) on ``--videos`` test videos with
the persistence forecast and the greedy and MCTS planners, in-process (workers=1) and on 2
local worker processes (``--repeats`` alternating timings of each, best kept), checks the
results are identical and reports the speed-up. The 2-worker time includes starting the pool
(its workers import oceanlab, torch included, and load the data and bundle once each):
``workers2_fixed_s`` is that fixed cost, measured as the same units with 1-step missions. The
ideal speed-up is 2.0 on 2 idle cores for work much longer than the fixed cost; a shared
machine (see load_average_1min) gets less.

    .venv/bin/python benchmarks/bench_missions_workers.py [--videos 4] [--runs 2]
        [--simulations 200] [--repeats 2] [--regions 4] [--frames 1600] [--out [FILE]]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import xarray as xr

from oceanlab.constants import FIRST_INIT
from oceanlab.data.synthetic import generate
from oceanlab.data.videos import SplitConfig, make_splits, spread_indices
from oceanlab.models.baselines import fit_component
from oceanlab.protocol.inputs import Inputs
from oceanlab.protocol.missions import run_benchmark_units
from oceanlab.registry import save_bundle
from oceanlab.reporting.stored import add_out_argument, write_benchmark

PLANNERS = ("greedy", "mcts")


def build_inputs(folder: Path, regions: int, frames: int) -> Inputs:
    """A synthetic ocean file and a baselines-only bundle fitted on its splits."""
    ocean = generate(regions=regions, n_frames=frames)
    ocean.to_netcdf(folder / "ocean.nc")
    split = SplitConfig()
    manifest = {"split": {"config": asdict(split)}}
    bundle = save_bundle(folder / "bundle", manifest,
                         {"baselines": fit_component(make_splits(ocean, split))})
    return Inputs.resolve(bundle, "test", folder / "ocean.nc")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=int, default=4, help="test videos (default 4)")
    parser.add_argument("--runs", type=int, default=2, help="missions per video (default 2)")
    parser.add_argument("--simulations", type=int, default=200,
                        help="MCTS simulations per step (default 200)")
    parser.add_argument("--regions", type=int, default=4, help="synthetic regions (default 4)")
    parser.add_argument("--frames", type=int, default=1600,
                        help="synthetic frames (default 1600, the least the default splits take)")
    parser.add_argument("--repeats", type=int, default=2,
                        help="alternating timings of each; the best is kept (default 2)")
    add_out_argument(parser, "missions_workers")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as folder:
        inputs = build_inputs(Path(folder), args.regions, args.frames)
        n_test = len(inputs.videos())
        indices = spread_indices(n_test, args.videos)
        options = {"models": ["persistence"], "indices": indices, "planners": PLANNERS,
                   "runs": args.runs, "simulations": args.simulations}
        times, results = {1: [], 2: []}, {}
        for _ in range(args.repeats):  # alternate, so load from other users hits both alike
            for workers in (1, 2):
                start = time.perf_counter()
                results[workers] = run_benchmark_units(inputs, workers=workers, **options)
                times[workers].append(round(time.perf_counter() - start, 2))
        xr.testing.assert_identical(results[1], results[2])
        start = time.perf_counter()  # the same units with 1-step missions: the pool's fixed cost
        run_benchmark_units(inputs, workers=2, end=FIRST_INIT + 1, **options)
        pool_fixed_s = time.perf_counter() - start
        scores = results[1]["score"].sel(model="persistence")
    report = {
        "benchmark": "missions_workers",
        "videos": len(indices),
        "test_videos_available": n_test,
        "runs": args.runs,
        "planners": list(PLANNERS),
        "simulations": args.simulations,
        "units": len(indices) * 2,
        "missions": len(indices) * args.runs * (2 * len(PLANNERS) + 1),
        "workers1_s": min(times[1]),
        "workers2_s": min(times[2]),
        "speedup": round(min(times[1]) / min(times[2]), 2),
        "all_s": {"workers1": times[1], "workers2": times[2]},
        "workers2_fixed_s": round(pool_fixed_s, 2),
        "identical_results": True,
        "mean_score": {str(p): float(scores.sel(planner=p).mean()) for p in PLANNERS},
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(report, indent=2))
    if args.out:
        write_benchmark("missions_workers", report, args.out)


if __name__ == "__main__":
    main()
