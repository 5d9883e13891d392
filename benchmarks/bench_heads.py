"""What the members' head buys: ensembles with the paper's delta head and with the advecting
head (``--head advect``), trained the same short way on the shipped bundle's data and split,
scored on the same test inits; prints one JSON object.

    .venv/bin/python benchmarks/bench_heads.py [--heads delta advect] [--epochs 60]
        [--members 2] [--videos 8] [--stride 9] [--out [FILE]]

Each variant is the ``cpu`` preset with ``--members`` members in one group and ``--epochs``
member epochs (the first ``--next-frame-epochs`` on next-frame MSE, as the preset warms up),
the same seed, windows, crops and learning rate, trained in this process with 2 threads. Then,
for the raw ensemble (mean and std, no calibration) and persistence on every ``--stride``-th
init of ``--videos`` test videos spread over the split: RMSE per lead, its ratio to
persistence, raw PICP of mean +/- std per lead; and the training seconds and the forecast
seconds per init. A pilot at a fraction of the preset's 360 epochs: it compares heads at equal
cost, it does not give the shipped bundle's figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from oceanlab.data.spec import DataSpec
from oceanlab.models import load_forecasters
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.protocol.inputs import spread_indices
from oceanlab.registry import load_bundle, read_manifest
from oceanlab.reporting.stored import add_out_argument, write_benchmark
from oceanlab.training import Run, evaluation_inits, forecast_errors, preset, train_ensemble

HEADS = ("delta", "advect")


def pilot_config(head: str, members: int, epochs: int, next_frame_epochs: int):
    """The cpu preset, shortened, with the members' ``head``."""
    return dataclasses.replace(
        preset("cpu"), members=members, member_groups=1, epochs=epochs,
        next_frame_epochs=next_frame_epochs, select_every=0, residual_epochs=2,
        residual_steps_per_epoch=20, calib_videos=4, advect=head == "advect")


def scores(model, test, video_ids, inits, leads: int) -> dict:
    """RMSE (degC), persistence RMSE, their ratio and raw PICP per lead on the given inits."""
    started = time.perf_counter()
    errs = forecast_errors(model, test, video_ids, inits, leads)
    seconds = time.perf_counter() - started
    err, std, pers = (np.concatenate(errs[k], 1) for k in ("err", "std", "persistence"))
    rmse = np.sqrt(np.mean(err.astype(np.float64) ** 2, 1))
    pers_rmse = np.sqrt(np.mean(pers.astype(np.float64) ** 2, 1))
    return {"rmse": [round(float(v), 4) for v in rmse],
            "persistence_rmse": [round(float(v), 4) for v in pers_rmse],
            "ratio_to_persistence": [round(float(v), 4) for v in rmse / pers_rmse],
            "picp_raw": [round(float(v), 4) for v in np.mean(np.abs(err) <= std, 1)],
            "forecast_s_per_init": round(seconds / (len(video_ids) * inits.size), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--heads", nargs="+", choices=HEADS, default=list(HEADS))
    parser.add_argument("--epochs", type=int, default=60, help="member epochs per variant")
    parser.add_argument("--next-frame-epochs", type=int, default=5)
    parser.add_argument("--members", type=int, default=2)
    parser.add_argument("--videos", type=int, default=8, help="test videos scored")
    parser.add_argument("--stride", type=int, default=9, help="every n-th init scored")
    parser.add_argument("--threads", type=int, default=2)
    add_out_argument(parser, "heads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    spec = DataSpec.from_manifest(read_manifest(DEFAULT_BUNDLE))
    ocean = spec.open()
    test = spec.splits(ocean)["test"]
    video_ids = spread_indices(len(test), args.videos)
    inits = evaluation_inits(test.length, spec.leads, args.stride, spec.first)
    result = {"data": spec.describe(),
              "members": args.members, "epochs": args.epochs,
              "next_frame_epochs": args.next_frame_epochs, "threads": args.threads,
              "videos": video_ids, "inits": inits.tolist(), "heads": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for head in args.heads:
            config = pilot_config(head, args.members, args.epochs, args.next_frame_epochs)
            out = Path(tmp) / head
            started = time.perf_counter()
            train_ensemble(ocean, config, Run(out=out, threads=args.threads, progress=False),
                           spec, components=())
            trained = round(time.perf_counter() - started, 1)
            model = load_forecasters(load_bundle(out), ["ensemble-raw"])["ensemble-raw"]
            result["heads"][head] = {"training_s": trained,
                                     **scores(model, test, video_ids, inits, spec.leads)}
            print(f"{head}: lead 1 / 10 ratio "
                  f"{result['heads'][head]['ratio_to_persistence'][0]} / "
                  f"{result['heads'][head]['ratio_to_persistence'][-1]} ({trained} s)",
                  flush=True)
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("heads", result, args.out)


if __name__ == "__main__":
    main()
