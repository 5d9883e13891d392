"""What ensemble size buys: the first 1, 2, 4, ... members of one ensemble bundle, each subset
calibrated and scored on the same test inits; prints one JSON object.

    .venv/bin/python benchmarks/bench_members.py --bundle PATH [--videos 4] [--mission-runs 3]
        [--threads 2] [--out [FILE]]
    .venv/bin/python benchmarks/bench_members.py [--members 8] [--epochs 40] [--videos 4]
        [--mission-runs 3] [--work runs/bench-members] [--out [FILE]]

With ``--bundle`` it scores an existing bundle of any member family (``oceanlab.models.archs``)
on the data, split and training config its manifest records, training nothing; the record
names the bundle (``bundle_reference``), its family, members and training seconds. Without, it
trains a pilot ensemble of ``--members`` ConvLSTM members the short way on the shipped bundle's
data and split (a fraction of the preset's epochs: the members are weaker than the shipped
ones; it measures what members add, not the bundle), keeps it in ``--work`` (a rerun reuses it,
then no ``training_s``) and scores that.

Method. The members are independent given the seed (each its own resample and initial
weights), so the first k members of one ensemble are an ensemble of k: ``split_members``
(``oceanlab.models.member_groups``) cuts the members' net into 1-member nets and
``join_members`` joins the first k, for k in 1, 2, 4, ... and all of them. Each subset keeps the
one residual net and gets its own calibration (std factors and quantile map, fitted on the
validation split's calibration videos, apart from the member-selection videos, with the
bundle's training config: ``calibrated_component``, as ``oceanlab train`` does).
``oceanlab.protocol.evaluate`` then scores the raw and the calibrated subset on every init of
``--videos`` test videos (spread over the split): RMSE per lead and its ratio to persistence's
RMSE on the same inits, CRPS, PICP of each forecast's own 68% band, the worst coverage deviation
over the levels 5-95% and leads; the calibrated subset's forecast seconds per init (a batch of
32 inits) and of a whole video's valid inits (one call); and the calibrated subset flies the
MCTS glider ``--mission-runs`` times on each of those videos (the same seeded starts for every
subset, the band ``split_band`` of the test split, the mission window ``mission_window``):
score / perfect knowledge, mean +/- SEM over videos and pooled.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import spread_indices
from oceanlab.forecast import valid_inits
from oceanlab.models.archs import arch_of
from oceanlab.models.baselines import PersistenceForecaster
from oceanlab.models.ensemble import COMPONENT, EnsembleForecaster, from_component
from oceanlab.models.member_groups import join_members, split_members
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.planning.mission import make_planner
from oceanlab.protocol.evaluation import evaluate
from oceanlab.protocol.missions import (
    default_horizon,
    mission_window,
    run_benchmark,
    split_band,
)
from oceanlab.registry import load_bundle, read_manifest
from oceanlab.reporting.stored import add_out_argument, bundle_reference, write_benchmark
from oceanlab.training import Run, TrainConfig, preset, train_ensemble
from oceanlab.training.bundle import selection_of
from oceanlab.training.calibration import calibrated_component

PROBE_INITS = 32  # inits of the per-init timing batch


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
    return [round(float(v), 4) for v in np.atleast_1d(values)]


class LatestForecast(Sequence):
    """``model``'s forecast of each of ``videos`` at ``inits``, made when asked for and only the
    latest kept (``run_benchmark`` goes through the videos in order): a 20-member forecast of a
    whole video is hundreds of MB."""

    def __init__(self, model, videos, inits: np.ndarray, leads: int):
        self.model, self.videos, self.inits, self.leads = model, videos, inits, leads
        self.latest = (None, None)

    def __len__(self) -> int:
        return len(self.videos)

    def __getitem__(self, v: int):
        if self.latest[0] != v:
            self.latest = (None, None)  # free the last one first
            self.latest = (v, self.model.forecast(self.videos[v], self.inits, self.leads))
        return self.latest[1]


def mission_scores(model, videos, spec: DataSpec, runs: int, band: tuple[float, float]
                   ) -> dict:
    """The MCTS glider on ``model``'s forecasts, ``runs`` seeded missions per video (the same
    starts for every model): score / perfect knowledge, mean and SEM over videos (None for one
    video), and pooled."""
    horizon = default_horizon(spec.leads)
    end = mission_window(min(v.n_frames for v in videos), spec.first, horizon, spec.leads)
    forecasts = {"model": LatestForecast(model, videos, np.arange(spec.first, end), spec.leads)}
    planner = make_planner("mcts", depth=horizon)
    ds = run_benchmark(videos, forecasts, planners=(planner,), runs=runs, first=spec.first,
                       end=end, tmin=band[0], tmax=band[1])
    summary = ds.sel(model="model", planner=planner.name)
    values = {key: float(summary[key]) for key in ("ratio_mean", "ratio_sem", "pooled_ratio")}
    return {key: round(v, 4) if np.isfinite(v) else None for key, v in values.items()}


def forecast_seconds(model: EnsembleForecaster, video, spec: DataSpec) -> dict:
    """The seconds of ``model``'s forecast per init (one batch of ``PROBE_INITS`` inits) and of
    a whole video's valid inits (one call), each on inits it has not just forecast."""
    inits = valid_inits(video.n_frames, spec.leads, spec.first)
    began = time.perf_counter()
    model.forecast(video, inits[:PROBE_INITS], spec.leads)
    per_init = (time.perf_counter() - began) / inits[:PROBE_INITS].size
    began = time.perf_counter()
    model.forecast(video, inits, spec.leads)
    return {"forecast_s_per_init": round(per_init, 4),
            "s_per_video": round(time.perf_counter() - began, 3)}


def subset_models(members, full: EnsembleForecaster, splits, config: TrainConfig,
                  first: int, selection) -> tuple[dict[str, EnsembleForecaster], list[float]]:
    """The raw and the calibrated forecaster of a subset's ``members`` net (``full``'s residual
    net and normaliser), calibrated as ``oceanlab train`` does; they share one net and one last
    rollout (``evaluate`` lets them take turns on each chunk of inits). And its std factors."""
    (component_config, arrays), _, _ = calibrated_component(
        members, full.residual, full.normaliser, splits["val"], config, len(splits["test"]),
        first, selection)
    calibrated = from_component(component_config, arrays, name="calibrated")
    raw = EnsembleForecaster(calibrated.members, calibrated.residual, calibrated.normaliser,
                             None, name="raw", chunk=calibrated.chunk,
                             context=calibrated.context, precision=calibrated.precision)
    raw.rollout = calibrated.rollout
    return {"raw": raw, "calibrated": calibrated}, component_config["calibration"]


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def score_subsets(bundle: str | Path, videos: int = 4, mission_runs: int = 3, ocean=None,
                  sizes: list[int] | None = None) -> dict:
    """The first k members of the ensemble of ``bundle``, for k in ``sizes`` (default
    ``subset_sizes`` of its members), each calibrated and scored on ``videos`` test videos
    and flown ``mission_runs`` missions per video (0: none), on the data, split and training
    config of its manifest (``ocean``: that data when already open). The benchmark's JSON:
    the bundle and what its manifest says of it, the settings, persistence's RMSE and one
    entry per subset size."""
    bundle = load_bundle(bundle)
    manifest = bundle.manifest
    spec = DataSpec.from_manifest(manifest)
    config = TrainConfig.from_dict(manifest["config"])
    ocean = spec.open() if ocean is None else ocean
    splits = spec.splits(ocean)
    test = splits["test"]
    if not 1 <= videos <= len(test):
        raise ValueError(f"--videos {videos}: the test split has {len(test)} videos")
    chosen = spread_indices(len(test), videos)
    scored = [test[i] for i in chosen]
    full = from_component(*bundle.component(COMPONENT), calibrated=False)
    n_members = full.n_members
    sizes = subset_sizes(n_members) if sizes is None else sizes
    if not all(1 <= k <= n_members for k in sizes):
        raise ValueError(f"subset sizes {sizes} must lie in 1..{n_members} (the members)")
    persistence = evaluate({"persistence": PersistenceForecaster(np.ones(spec.leads))},
                           scored, spec.leads, spec.first, split="test")
    persistence_rmse = persistence["rmse"].sel(model="persistence").values
    band = split_band(test, spec.first)[:2]
    result = {"bundle": bundle_reference(bundle.path), "family": arch_of(full.members.config),
              "members": n_members, "training_seconds": manifest.get("training_seconds"),
              "data": spec.describe(), "threads": torch.get_num_threads(),
              "videos": len(scored), "test_videos": [int(i) for i in chosen],
              "inits_per_video": int(valid_inits(scored[0].n_frames, spec.leads,
                                                 spec.first).size),
              "mission_runs": mission_runs, "band": [float(b) for b in band],
              "bundle_calibration": bundle.component(COMPONENT)[0]["calibration"],
              "persistence_rmse": rounded(persistence_rmse), "subsets": {}}
    singles = split_members(full.members)
    for k in sizes:
        began = time.perf_counter()
        models, factors = subset_models(join_members(singles[:k]).eval(), full, splits, config,
                                        spec.first, selection_of(manifest))
        entry = {"calibration_s": round(time.perf_counter() - began, 1),
                 "calibration_factors": rounded(factors),
                 **forecast_seconds(models["calibrated"], scored[0], spec)}
        results = evaluate(models, scored, spec.leads, spec.first,
                           scale=full.normaliser.scale, split="test")
        for name in models:
            r = results.sel(model=name)
            entry[name] = {"rmse": rounded(r["rmse"].values),
                           "ratio_to_persistence": rounded(r["rmse"].values / persistence_rmse),
                           "crps": rounded(r["crps"].values), "picp": rounded(r["picp"].values),
                           "worst_coverage_deviation": round(worst_deviation(results, name), 4)}
        if mission_runs:
            entry["mission"] = mission_scores(models["calibrated"], scored, spec, mission_runs,
                                              band)
        entry["seconds"] = round(time.perf_counter() - began, 1)
        result["subsets"][str(k)] = entry
        cal = entry["calibrated"]
        log(f"{k} members: RMSE / persistence last lead {cal['ratio_to_persistence'][-1]}, "
            f"CRPS last lead {cal['crps'][-1]}, {entry['forecast_s_per_init']:.3f} s per init, "
            f"{entry['s_per_video']:.1f} s per video, {entry['seconds']:.0f} s in all")
    return result


def train_pilot(args) -> tuple[Path, object, dict]:
    """The pilot ensemble of ``args`` trained the short way on the shipped bundle's data and
    split into ``args.work`` (reused when there): its folder, the data and what the record
    says of the training."""
    spec = DataSpec.from_manifest(read_manifest(DEFAULT_BUNDLE))
    ocean = spec.open()
    config = dataclasses.replace(
        preset("cpu"), members=args.members, member_groups=1, epochs=args.epochs,
        next_frame_epochs=args.next_frame_epochs, select_every=0, residual_epochs=2,
        residual_steps_per_epoch=20, calib_videos=8)
    out = args.work / "ensemble"
    training = {"epochs": args.epochs}
    if not (out / "manifest.json").is_file():  # a rerun with the same --work scores again
        started = time.perf_counter()
        train_ensemble(ocean, config, Run(out=out, threads=args.threads, progress=False), spec,
                       components=())
        training["training_s"] = round(time.perf_counter() - started, 1)
    return out, ocean, training


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bundle", type=Path,
                        help="score this bundle's members (no training); without it, train a "
                             "pilot ensemble")
    parser.add_argument("--members", type=int, default=8, help="pilot members")
    parser.add_argument("--epochs", type=int, default=40, help="pilot member epochs")
    parser.add_argument("--next-frame-epochs", type=int, default=5)
    parser.add_argument("--videos", type=int, default=4, help="test videos scored")
    parser.add_argument("--mission-runs", type=int, default=3,
                        help="MCTS missions per test video and subset (0: none)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--work", type=Path, default=Path("runs/bench-members"),
                        help="where the pilot ensemble is kept (reused when present)")
    add_out_argument(parser, "members")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.bundle is not None:
        result = score_subsets(args.bundle, args.videos, args.mission_runs)
    else:
        path, ocean, training = train_pilot(args)
        result = {**score_subsets(path, args.videos, args.mission_runs, ocean), **training}
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("members", result, args.out,
                        argv=None if argv is None else [__file__, *argv])
    return result


if __name__ == "__main__":
    main()
