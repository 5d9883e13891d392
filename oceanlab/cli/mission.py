"""``oceanlab mission``: the glider mission benchmark (paper sec. VI-C) on the test split.

Each model's forecasts of ``--videos`` test videos (spread evenly over the split, cut as the
bundle was trained) are computed once per video for the inits 10..179 and shared by every run
and planner (member samples, large for an ensemble, are kept only when a scenario planner
needs them). Each video gets ``--runs`` missions with seeded random starts. The work is one
unit per (video, model) plus one per video for perfect knowledge, run in this process, on
``--workers`` local processes or on a dask cluster (``--executor dask --scheduler ADDRESS``),
with the same results; finished units are kept in ``--out``/units, so a rerun resumes. Writes
``missions.nc`` and ``missions.json`` into ``--out`` and prints the summary table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from oceanlab.cli.executor_options import add_executor_args, executor_from_args
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN
from oceanlab.paths import DEFAULT_BUNDLE


def register(subparsers) -> None:
    parser = subparsers.add_parser("mission", help="glider mission benchmark on the test split",
                                   description=__doc__.split("\n\n")[0])
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE,
                        help=f"model bundle folder (default {DEFAULT_BUNDLE})")
    parser.add_argument("--data", type=Path, default=None,
                        help="NetCDF ocean or temperature file (default: the synthetic ocean)")
    parser.add_argument("--videos", type=int, default=40,
                        help="test videos to use (default 40, the whole split)")
    parser.add_argument("--runs", type=int, default=5, help="missions per video (default 5)")
    parser.add_argument("--planner", nargs="+", default=["mcts"],
                        help="planners: mcts, mcts-scenarios, exhaustive, greedy, lawnmower, "
                             "random (default mcts)")
    parser.add_argument("--models", nargs="+", default=None,
                        help="models to compare (default: every model in the bundle)")
    parser.add_argument("--simulations", type=int, default=None,
                        help="MCTS simulations per step (default 2000)")
    parser.add_argument("--tmin", type=float, default=DEFAULT_TMIN,
                        help="band low edge, degC (%(default)s)")
    parser.add_argument("--tmax", type=float, default=DEFAULT_TMAX,
                        help="band high edge, degC (%(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seed of starts and planners (0)")
    parser.add_argument("--u-from", choices=("forecast", "normal"), default="forecast",
                        help="the planners' band probability U from each forecast's own cdf "
                             "(default) or under N(mean, std), the paper's")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (finished units are kept in OUT/units)")
    add_executor_args(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from oceanlab.executor import ProgressBar
    from oceanlab.planning.mission import make_planner
    from oceanlab.planning.reward import check_band
    from oceanlab.protocol.inputs import Inputs, spread_indices
    from oceanlab.protocol.missions import run_benchmark_units, save_benchmark

    check_band(args.tmin, args.tmax)
    if args.videos < 1 or args.runs < 1:
        raise ValueError("--videos and --runs must be at least 1")
    for name in args.planner:
        make_planner(name, args.simulations)
    run_options = executor_from_args(args)
    inputs = Inputs.resolve(args.bundle, "test", args.data)
    models = inputs.model_names(args.models)
    if not models:
        raise ValueError(f"bundle {args.bundle} provides none of the requested models")
    n_test = len(inputs.videos())
    if args.videos > n_test:
        raise ValueError(f"--videos {args.videos}: the test split has {n_test} videos")
    ds = run_benchmark_units(inputs, models, spread_indices(n_test, args.videos), args.planner,
                             runs=args.runs, seed=args.seed, tmin=args.tmin, tmax=args.tmax,
                             simulations=args.simulations, store=args.out / "units",
                             progress=ProgressBar("missions"), u_from=args.u_from,
                             **run_options)
    nc_path, json_path = save_benchmark(ds, args.out)
    print(format_table(ds))
    print(f"wrote {nc_path} and {json_path}")
    return 0


def format_table(ds) -> str:
    """Plain-text table of the (model, planner) summaries."""
    head = (f"{'model':<14} {'planner':<15} {'ratio':>14} {'max5':>6} {'pooled':>7} "
            f"{'vs exh':>7} {'zero':>5}")
    lines = [head, "-" * len(head)]
    for model in ds["model"].values:
        for planner in ds["planner"].values:
            row = ds.sel(model=model, planner=planner)
            lines.append(
                f"{model!s:<14} {planner!s:<15} "
                f"{float(row['ratio_mean']):>7.3f}+-{float(row['ratio_sem']):<5.3f} "
                f"{float(row['ratio_max5']):>6.3f} {float(row['pooled_ratio']):>7.3f} "
                f"{float(row['ratio_exh_mean']):>7.3f} {int(row['n_zero_perfect']):>5d}")
    return "\n".join(lines)
