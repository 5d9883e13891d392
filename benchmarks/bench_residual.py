"""Residual nets of several recipes, each trained the same way on the shipped bundle's own
members and scored on the same test inits; prints one JSON object.

    .venv/bin/python benchmarks/bench_residual.py [--epochs 4] [--steps 20] [--videos 8]
        [--stride 9] [--variants rolled lead-aware total] [--out [FILE]]

The members stay as shipped. Each residual net starts from the same initial weights and is
trained on Training Set B by the bundle's own rollout windows (true frames, then the members'
mean fed back, the loss of paper eq. 17 on every step), ``--epochs`` x ``--steps`` optimiser
steps: ``rolled`` is the paper's net (it cannot tell lead 2 from lead 10), ``lead-aware`` has
the lead of each output as one more input channel (``TrainConfig.lead_residual``), ``total`` is
the paper's net fitted to the band's whole variance, spread + s^2, rather than to the error's
excess over the spread (``TrainConfig.residual_target``). Scored with
the raw ensemble (no calibration) on every ``--stride``-th init of ``--videos`` test videos:
raw PICP of mean +/- std per lead, the mean predicted std against the RMSE per lead, and the
same for the bundle's own residual net.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
import torch
from pilot_skill import raw_skill

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import spread_indices
from oceanlab.models import load_forecasters
from oceanlab.models.ensemble import EnsembleForecaster
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import load_bundle
from oceanlab.reporting.stored import add_out_argument, write_benchmark
from oceanlab.training import (
    SplitArrays,
    TrainConfig,
    evaluation_inits,
    initial_residual,
    warmup_of,
)
from oceanlab.training.loop import Stage, train_epochs
from oceanlab.training.losses import residual_loss
from oceanlab.training.runtime import pick_precision

# variant -> the TrainConfig fields it changes from the bundle's own
VARIANTS = {"rolled": {"lead_residual": False, "residual_target": "excess"},
            "lead-aware": {"lead_residual": True, "residual_target": "excess"},
            "total": {"lead_residual": False, "residual_target": "total"}}


def train_residual(members, config: TrainConfig, data: SplitArrays, n_videos: int):
    """A residual net trained on ``data`` (Training Set B) with ``config``'s residual schedule."""
    residual = initial_residual(config)
    opt = torch.optim.Adam(residual.parameters(), lr=config.lr)
    precision = pick_precision("fp32", torch.device("cpu"))
    stage = Stage("residual", 1, residual, opt, precision.scaler(), config.residual_epochs,
                  config.residual_steps_per_epoch, data, np.arange(n_videos)[None], range(1),
                  lambda win, epoch: residual_loss(residual, members, win, config))
    train_epochs(stage, config, 0, config.residual_epochs, torch.device("cpu"), precision,
                 False, lambda *_: None)
    return residual.eval()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=4, help="residual epochs")
    parser.add_argument("--steps", type=int, default=20, help="optimiser steps per epoch")
    parser.add_argument("--videos", type=int, default=8, help="test videos scored")
    parser.add_argument("--stride", type=int, default=9, help="every n-th init scored")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    add_out_argument(parser, "residual")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    bundle = load_bundle(DEFAULT_BUNDLE)
    shipped = load_forecasters(bundle, ["ensemble-raw"])["ensemble-raw"]
    members, normaliser = shipped.members.eval(), shipped.normaliser
    config = dataclasses.replace(TrainConfig.from_dict(bundle.manifest["config"]),
                                 residual_epochs=args.epochs,
                                 residual_steps_per_epoch=args.steps)
    spec = DataSpec.from_manifest(bundle.manifest)
    splits = spec.splits(spec.open())
    test = splits["test"]
    video_ids = spread_indices(len(test), args.videos)
    inits = evaluation_inits(test.length, spec.leads, args.stride, spec.first)
    data = SplitArrays.of(splits["B"], normaliser)
    result = {"bundle": str(DEFAULT_BUNDLE), "epochs": args.epochs, "steps": args.steps,
              "videos": video_ids, "inits": inits.tolist(),
              "shipped": raw_skill(shipped, test, video_ids, inits, spec.leads)}
    for name in args.variants:
        variant = dataclasses.replace(config, **VARIANTS[name])
        started = time.perf_counter()
        residual = train_residual(members, variant, data, len(splits["B"]))
        trained = round(time.perf_counter() - started, 1)
        model = EnsembleForecaster(members, residual, normaliser, None, name="ensemble-raw",
                                   context=warmup_of(variant))
        result[name] = {"training_s": trained,
                        **raw_skill(model, test, video_ids, inits, spec.leads)}
        print(f"{name}: raw PICP lead 1 / 10 {result[name]['picp_raw'][0]} / "
              f"{result[name]['picp_raw'][-1]} ({trained} s)", flush=True)
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("residual", result, args.out)


if __name__ == "__main__":
    main()
