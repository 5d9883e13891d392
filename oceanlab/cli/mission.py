"""``oceanlab mission``: the glider mission benchmark (paper sec. VI-C) on the test split.

Each model's forecasts of ``--videos`` test videos of the default synthetic ocean (spread
evenly over the split) are computed once per video for the inits 10..179 and shared by every
run and planner; only the current video's forecasts are held (member samples, large for an
ensemble, are kept only when a scenario planner needs them). Each video gets ``--runs``
missions with seeded random starts. Writes
``missions.nc`` and ``missions.json`` into ``--out`` and prints the summary table.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from oceanlab.paths import DEFAULT_BUNDLE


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
    parser.add_argument("--tmin", type=float, default=17.0, help="band low edge, degC (17)")
    parser.add_argument("--tmax", type=float, default=17.5, help="band high edge, degC (17.5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of starts and planners (0)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from oceanlab.data.synthetic import load_synthetic
    from oceanlab.data.videos import make_splits
    from oceanlab.models import load_forecasters
    from oceanlab.planning.mission import (
        END_FRAME,
        FIRST_FRAME,
        make_planner,
        run_benchmark,
        save_benchmark,
    )
    from oceanlab.planning.reward import check_band
    from oceanlab.registry import load_bundle

    check_band(args.tmin, args.tmax)
    if args.videos < 1 or args.runs < 1:
        raise ValueError("--videos and --runs must be at least 1")
    planners = [make_planner(name, args.simulations) for name in args.planner]
    forecasters = load_forecasters(load_bundle(args.bundle), args.models)
    if not forecasters:
        raise ValueError(f"bundle {args.bundle} provides none of the requested models")
    test = make_splits(load_synthetic(progress=True))["test"]
    if args.videos > len(test):
        raise ValueError(f"--videos {args.videos}: the test split has {len(test)} videos")
    picks = np.unique(np.linspace(0, len(test) - 1, args.videos).round().astype(int))
    videos = [test[int(i)] for i in picks]
    inits = np.arange(FIRST_FRAME, END_FRAME)
    keep_samples = any(p.reward_kind == "scenarios" for p in planners)
    forecasts = {name: VideoForecasts(f, videos, inits, keep_samples)
                 for name, f in forecasters.items()}
    with tqdm(desc="missions", unit="mission") as bar:
        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        ds = run_benchmark(videos, forecasts, planners, runs=args.runs, seed=args.seed,
                           tmin=args.tmin, tmax=args.tmax, progress=progress)
    nc_path, json_path = save_benchmark(ds, args.out)
    print(format_table(ds))
    print(f"wrote {nc_path} and {json_path}")
    return 0


class VideoForecasts(Sequence):
    """One model's forecasts of ``videos``, computed when first asked for and held for the
    latest video only (``run_benchmark`` goes through the videos in order)."""

    def __init__(self, forecaster, videos, inits, keep_samples: bool):
        self.forecaster, self.videos, self.inits = forecaster, videos, inits
        self.keep_samples = keep_samples
        self._held = (None, None)

    def __len__(self) -> int:
        return len(self.videos)

    def __getitem__(self, index: int):
        if self._held[0] != index:
            forecast = self.forecaster.forecast(self.videos[index], self.inits)
            if not self.keep_samples:
                forecast.samples = None
            self._held = (index, forecast)
        return self._held[1]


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
