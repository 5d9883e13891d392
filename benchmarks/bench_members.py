"""What ensemble size buys: one ensemble of ``--members`` members trained the short way on the
shipped bundle's data and split, scored by nested subsets of 1, 2, 4, ... members on the same
test inits; prints one JSON object.

    .venv/bin/python benchmarks/bench_members.py [--members 8] [--epochs 40] [--videos 4]
        [--mission-runs 3] [--work runs/bench-members] [--out [FILE]]

The members are independent given the seed (each its own resample and initial weights), so
the first k members of one ensemble are an ensemble of k. Each subset keeps the one residual
net and gets its own calibration (std factors and quantile map, fitted on the validation
split's calibration videos as ``oceanlab train`` does). ``oceanlab.protocol.evaluate`` then
scores the raw and the calibrated subset on every init of ``--videos`` test videos: RMSE,
CRPS, PICP of each forecast's own 68% band, the worst coverage deviation over the levels
5-95%, and the forecast seconds per init; and the calibrated subset flies the MCTS glider
``--mission-runs`` times on each of those videos (the same seeded starts for every subset):
score / perfect knowledge, mean +/- SEM over videos and pooled. The trained ensemble is kept
in ``--work`` and a rerun reuses it (then no ``training_s``). A pilot at a fraction of the
preset's epochs (the members are weaker than the shipped ones): it measures what members add,
not the bundle.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from oceanlab.constants import END_FRAME
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import spread_indices
from oceanlab.forecast import valid_inits
from oceanlab.models import load_forecasters
from oceanlab.models.ensemble import from_component
from oceanlab.models.member_groups import join_members, split_members
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.protocol.evaluation import evaluate
from oceanlab.protocol.missions import run_benchmark
from oceanlab.registry import load_bundle, read_manifest
from oceanlab.reporting.stored import add_out_argument, write_benchmark
from oceanlab.training import Run, preset, train_ensemble
from oceanlab.training.bundle import selection_of
from oceanlab.training.calibration import calibrated_component


def subset_sizes(members: int) -> list[int]:
    """1, 2, 4, ... up to ``members`` (and ``members`` itself)."""
    sizes = [k for k in (2 ** i for i in range(members.bit_length())) if k <= members]
    return sizes if sizes[-1] == members else [*sizes, members]


def worst_deviation(results, model: str) -> float:
    """The largest |coverage - nominal| over levels 5-95% and every lead."""
    cover = results["coverage"].sel(model=model)
    levels = cover["level"].values
    keep = (levels >= 0.05 - 1e-9) & (levels <= 0.95 + 1e-9)
    return float(np.nanmax(np.abs(cover.values[:, keep] - levels[keep])))


def rounded(values) -> list[float]:
    return [round(float(v), 4) for v in values]


def mission_scores(model, videos, spec, runs: int) -> dict:
    """The MCTS glider on ``model``'s forecasts, ``runs`` seeded missions per video: score /
    perfect knowledge, mean and SEM over videos (None for one video), and pooled."""
    mission_inits = np.arange(spec.first, END_FRAME)
    forecasts = {"model": [model.forecast(video, mission_inits, spec.leads) for video in videos]}
    ds = run_benchmark(videos, forecasts, planners=("mcts",), runs=runs, first=spec.first)
    summary = ds.sel(model="model", planner="mcts")
    values = {key: float(summary[key]) for key in ("ratio_mean", "ratio_sem", "pooled_ratio")}
    return {key: round(v, 4) if np.isfinite(v) else None for key, v in values.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=8)
    parser.add_argument("--epochs", type=int, default=40, help="member epochs")
    parser.add_argument("--next-frame-epochs", type=int, default=5)
    parser.add_argument("--videos", type=int, default=4, help="test videos scored")
    parser.add_argument("--mission-runs", type=int, default=3,
                        help="MCTS missions per test video and subset (0: none)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--work", type=Path, default=Path("runs/bench-members"),
                        help="where the trained ensemble is kept (reused when present)")
    add_out_argument(parser, "members")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    spec = DataSpec.from_manifest(read_manifest(DEFAULT_BUNDLE))
    ocean = spec.open()
    splits = spec.splits(ocean)
    test = splits["test"]
    videos = [test[i] for i in spread_indices(len(test), args.videos)]
    config = dataclasses.replace(
        preset("cpu"), members=args.members, member_groups=1, epochs=args.epochs,
        next_frame_epochs=args.next_frame_epochs, select_every=0, residual_epochs=2,
        residual_steps_per_epoch=20, calib_videos=8)
    result = {"members": args.members, "epochs": args.epochs, "threads": args.threads,
              "videos": len(videos), "inits_per_video": int(
                  valid_inits(videos[0].n_frames, spec.leads, spec.first).size), "subsets": {}}
    out = args.work / "ensemble"
    if not (out / "manifest.json").is_file():  # a rerun with the same --work scores again
        started = time.perf_counter()
        train_ensemble(ocean, config, Run(out=out, threads=args.threads, progress=False), spec,
                       components=())
        result["training_s"] = round(time.perf_counter() - started, 1)
    trained = load_bundle(out)
    full = load_forecasters(trained, ["ensemble-raw"])["ensemble-raw"]
    singles = split_members(full.members)
    for k in subset_sizes(args.members):
        members = join_members(singles[:k]).eval()
        (component_config, arrays), _, _ = calibrated_component(  # the config: calibration
            members, full.residual, full.normaliser, splits["val"], config, len(test),
            spec.first, selection_of(trained.manifest))
        models = {"raw": from_component(component_config, arrays, calibrated=False,
                                        name="raw"),
                  "calibrated": from_component(component_config, arrays, name="calibrated")}
        probe = videos[0]
        inits = valid_inits(probe.n_frames, spec.leads, spec.first)[:32]
        models["calibrated"].rollout.key = None
        began = time.perf_counter()
        models["calibrated"].forecast(probe, inits, spec.leads)
        per_init = (time.perf_counter() - began) / inits.size
        results = evaluate(models, videos, spec.leads, spec.first,
                           scale=full.normaliser.scale, split="test")
        entry = {"forecast_s_per_init": round(per_init, 4)}
        for name in models:
            r = results.sel(model=name)
            entry[name] = {"rmse": rounded(r["rmse"].values), "crps": rounded(r["crps"].values),
                           "picp": rounded(r["picp"].values),
                           "worst_coverage_deviation": round(worst_deviation(results, name), 4)}
        if args.mission_runs:
            entry["mission"] = mission_scores(models["calibrated"], videos, spec,
                                              args.mission_runs)
        result["subsets"][str(k)] = entry
        print(f"{k} members: RMSE lead 10 {entry['calibrated']['rmse'][-1]}, CRPS lead 10 "
              f"{entry['calibrated']['crps'][-1]}, {per_init:.3f} s per init", flush=True)
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("members", result, args.out)


if __name__ == "__main__":
    main()
