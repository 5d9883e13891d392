"""What the members' head buys: ensembles with the paper's delta head and with the advecting
head (``--head advect``), trained the same short way on the shipped bundle's data and split,
scored on the same test inits; prints one JSON object.

    .venv/bin/python benchmarks/bench_heads.py [--heads delta advect delta:1,2,4] [--epochs 60]
        [--members 2] [--videos 8] [--stride 9] [--out [FILE]]

A variant is a head, optionally with the gate convolutions' dilation per layer after a colon
(``delta:1,2,4``: ``oceanlab train --dilations 1,2,4``, a wider receptive field at the same
cost).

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

import torch
from pilot_skill import raw_skill

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import spread_indices
from oceanlab.models import load_forecasters
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import load_bundle, read_manifest
from oceanlab.reporting.stored import add_out_argument, write_benchmark
from oceanlab.training import Run, evaluation_inits, preset, train_ensemble

HEADS = ("delta", "advect")


def parse_variant(text: str) -> tuple[str, tuple[int, ...]]:
    """``HEAD[:D1,D2,...]`` -> (head, dilations); no dilations: ()."""
    head, _, dilations = text.partition(":")
    if head not in HEADS:
        raise argparse.ArgumentTypeError(f"unknown head {head!r}; choose from {HEADS}")
    try:
        return head, tuple(int(v) for v in dilations.split(",")) if dilations else ()
    except ValueError:
        raise argparse.ArgumentTypeError(f"dilations must be integers: {text!r}") from None


def variant_argument(text: str) -> str:
    """``--heads`` values: ``text`` itself once it parses (``parse_variant``)."""
    parse_variant(text)
    return text


def pilot_config(variant: str, members: int, epochs: int, next_frame_epochs: int):
    """The cpu preset, shortened, with the members' head and dilations of ``variant``."""
    head, dilations = parse_variant(variant)
    return dataclasses.replace(
        preset("cpu"), members=members, member_groups=1, epochs=epochs,
        next_frame_epochs=next_frame_epochs, select_every=0, residual_epochs=2,
        residual_steps_per_epoch=20, calib_videos=4, advect=head == "advect",
        dilations=dilations)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--heads", nargs="+", default=list(HEADS), type=variant_argument,
                        help="variants HEAD[:DILATIONS], e.g. delta advect delta:1,2,4")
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
            out = Path(tmp) / head.replace(":", "-").replace(",", "_")
            started = time.perf_counter()
            train_ensemble(ocean, config, Run(out=out, threads=args.threads, progress=False),
                           spec, components=())
            trained = round(time.perf_counter() - started, 1)
            model = load_forecasters(load_bundle(out), ["ensemble-raw"])["ensemble-raw"]
            result["heads"][head] = {"training_s": trained,
                                     **raw_skill(model, test, video_ids, inits, spec.leads)}
            print(f"{head}: lead 1 / 10 ratio "
                  f"{result['heads'][head]['ratio_to_persistence'][0]} / "
                  f"{result['heads'][head]['ratio_to_persistence'][-1]} ({trained} s)",
                  flush=True)
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("heads", result, args.out)


if __name__ == "__main__":
    main()
