"""``oceanlab mission``: the glider mission benchmark (paper sec. VI-C) on the test split.

Each model's forecasts of ``--videos`` test videos (spread evenly over the split, cut as the
bundle was trained) are computed once per video for the inits 10..179 and shared by every run
and planner (member samples, large for an ensemble, are kept only when a scenario planner
needs them). Each video gets ``--runs`` missions with seeded random starts. The work is one
unit per (video, model) plus one per video for perfect knowledge, run in this process, on
``--workers`` local processes or on a dask cluster (``--executor dask --scheduler ADDRESS``),
with the same results; finished units are kept in ``--out``/units, so a rerun resumes. Writes
``missions.nc`` and ``missions.json`` into ``--out`` and prints the summary table; ``--store``
also records the summary in the bundle manifest (``missions``), shown by the app.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from oceanlab.cli import command_line
from oceanlab.cli.data_options import add_data_options, notice_if_other, spec_from_args
from oceanlab.cli.executor_options import add_executor_args, executor_from_args
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN, END_FRAME
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.planning.world import DEFAULT_DEPTH


def register(subparsers) -> None:
    parser = subparsers.add_parser("mission", help="glider mission benchmark on the test split",
                                   description=__doc__.split("\n\n")[0])
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE,
                        help=f"model bundle folder (default {DEFAULT_BUNDLE})")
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
    parser.add_argument("--tmin", type=float,
                        help=f"band low edge, degC (default {DEFAULT_TMIN}, or from the data "
                             "when the test videos never reach the default band)")
    parser.add_argument("--tmax", type=float,
                        help=f"band high edge, degC (default {DEFAULT_TMAX}, or from the data)")
    parser.add_argument("--end", type=int,
                        help=f"the glider's last frame (default {END_FRAME}, or the last the "
                             "videos allow with the planning horizon)")
    parser.add_argument("--horizon", type=int,
                        help=f"planning depth in steps (default: the bundle's leads, at most "
                             f"{DEFAULT_DEPTH})")
    parser.add_argument("--seed", type=int, default=0, help="seed of starts and planners (0)")
    parser.add_argument("--store", action="store_true",
                        help="also record the summary in the bundle manifest (missions), "
                             "which the app's glider page shows")
    parser.add_argument("--u-from", choices=("forecast", "normal"), default="forecast",
                        help="the planners' band probability U from each forecast's own cdf "
                             "(default) or under N(mean, std), the paper's")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (finished units are kept in OUT/units)")
    add_data_options(parser, "the bundle's own data, split and leads; --first is the "
                             "glider's first frame")
    add_executor_args(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from oceanlab.data.spec import DataSpec
    from oceanlab.data.videos import spread_indices
    from oceanlab.executor import ProgressBar
    from oceanlab.planning.mission import make_planner
    from oceanlab.protocol.inputs import Inputs
    from oceanlab.protocol.missions import (
        benchmark_summary,
        default_horizon,
        mission_window,
        run_benchmark_units,
        save_benchmark,
    )
    from oceanlab.protocol.stored import store
    from oceanlab.registry import load_bundle

    if args.videos < 1 or args.runs < 1:
        raise ValueError("--videos and --runs must be at least 1")
    if (args.tmin is None) != (args.tmax is None):
        raise ValueError("give both --tmin and --tmax, or neither")
    if args.horizon is not None and args.horizon < 1:
        raise ValueError(f"--horizon must be at least 1, got {args.horizon}")
    for name in args.planner:
        make_planner(name, args.simulations)
    run_options = executor_from_args(args)
    trained_on = DataSpec.from_manifest(load_bundle(args.bundle).manifest)
    spec = spec_from_args(args, trained_on)
    notice_if_other(spec, trained_on)
    inputs = Inputs.resolve(args.bundle, "test", spec)
    models = inputs.model_names(args.models)
    if not models:
        raise ValueError(f"bundle {args.bundle} provides none of the requested models")
    videos = inputs.videos()
    if args.videos > len(videos):
        raise ValueError(f"--videos {args.videos}: the test split has {len(videos)} videos")
    indices = spread_indices(len(videos), args.videos)
    first, leads = inputs.spec.first, inputs.spec.leads
    horizon = default_horizon(leads) if args.horizon is None else args.horizon
    end = mission_window(videos.length, first, horizon, leads, args.end)
    frames = np.stack([videos[i].frames[first:end + 1] for i in indices])
    tmin, tmax = mission_band(videos, frames, first, args.tmin, args.tmax)
    ds = run_benchmark_units(inputs, models, indices, args.planner, runs=args.runs,
                             seed=args.seed, tmin=tmin, tmax=tmax, first=first, end=end,
                             simulations=args.simulations, depth=horizon,
                             store=args.out / "units", progress=ProgressBar("missions"),
                             u_from=args.u_from,
                             **run_options)
    nc_path, json_path = save_benchmark(ds, args.out)
    if args.store:
        note = (f"{len(indices)} test videos x {args.runs} runs, frames {first}..{end}, band "
                f"{tmin:g}..{tmax:g} degC, models {', '.join(models)}, planners "
                f"{', '.join(args.planner)}")
        for path in store(inputs.bundle, command_line(args), note,
                          missions=benchmark_summary(ds)):
            print(f"stored {path}")
    print(format_table(ds))
    if not ds["perfect"].any() and not ds["perfect_exhaustive"].any():
        print(f"perfect knowledge scored 0 in every mission: no cell in {tmin:g}..{tmax:g} degC "
              f"was in reach in the {end - first} step(s) from frame {first} to {end}, so no "
              "score has a ratio; choose a band the glider can reach (--tmin/--tmax)")
    print(f"wrote {nc_path} and {json_path}")
    return 0


def mission_band(videos, frames, first: int, tmin: float | None, tmax: float | None
                 ) -> tuple[float, float]:
    """The band of missions on the split ``videos`` from frame ``first``, whose chosen videos'
    mission frames are ``frames`` (video, time, y, x) degC: the one given, which some of those
    frames must reach; else ``split_band`` of the split (the default band, or one from the
    data when it never reaches the default, said on stderr), the band ``evaluate`` scores."""
    from oceanlab.planning.reward import band_share, check_band
    from oceanlab.protocol.missions import split_band

    if tmin is not None:
        check_band(tmin, tmax)
        if band_share(frames, tmin, tmax) == 0:
            raise ValueError(f"no frame of the chosen videos reaches {tmin:g}..{tmax:g} degC: "
                             f"their water lies in {np.nanmin(frames):.2f}.."
                             f"{np.nanmax(frames):.2f} degC")
        return tmin, tmax
    tmin, tmax, from_data = split_band(videos, first)
    if from_data:
        print(f"note: the test videos never reach the default band {DEFAULT_TMIN:g}.."
              f"{DEFAULT_TMAX:g} degC; using {tmin:.2f}..{tmax:.2f} degC, the 40th to 60th "
              "percentile of their water temperatures", file=sys.stderr)
    return tmin, tmax


def plus_minus(value: float, sem: float) -> str:
    """``value+-sem`` in 14 characters; ``-`` for no value (NaN), the value alone for no SEM."""
    if not np.isfinite(value):
        return f"{'-':>14}"
    if not np.isfinite(sem):
        return f"{value:>7.3f}{'':7}"
    return f"{value:>7.3f}+-{sem:<5.3f}"


def number(value: float, width: int) -> str:
    """``value`` to 3 decimals in ``width`` characters; ``-`` for NaN."""
    return f"{value:>{width}.3f}" if np.isfinite(value) else f"{'-':>{width}}"


def format_table(ds) -> str:
    """Plain-text table of the (model, planner) summaries: ratios to the same planner's perfect
    knowledge, the mean ratio to the exhaustive planner's (``vs exh``) and the pooled ratio to
    the whole mission planned on the truth (``vs whole``); ``-`` where a ratio has no value
    (every mission's perfect score 0) and no ``+-`` where its SEM has none (one video)."""
    head = (f"{'model':<15} {'planner':<15} {'ratio':>14} {'max5':>6} {'pooled':>14} "
            f"{'vs exh':>7} {'vs whole':>8} {'zero':>5}")
    lines = [head, "-" * len(head)]
    for model in ds["model"].values:
        for planner in ds["planner"].values:
            row = {k: float(v) for k, v in ds.sel(model=model, planner=planner).items()
                   if v.ndim == 0}
            lines.append(
                f"{model!s:<15} {planner!s:<15} "
                f"{plus_minus(row['ratio_mean'], row['ratio_sem'])} "
                f"{number(row['ratio_max5'], 6)} "
                f"{plus_minus(row['pooled_ratio'], row['pooled_ratio_sem'])} "
                f"{number(row['ratio_exh_mean'], 7)} {number(row['pooled_ratio_whole'], 8)} "
                f"{int(row['n_zero_perfect']):>5d}")
    return "\n".join(lines)
