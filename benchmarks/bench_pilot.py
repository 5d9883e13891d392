"""Member families at equal training wall time: every family (and lever variant) of the cpu
preset trained to the same member budget on this machine, scored on the same test videos;
prints one JSON object.

    .venv/bin/python benchmarks/bench_pilot.py --budgets 5 20 \
        [--variants convlstm simvp unet simvp:hidden=64] [--videos 10] [--runs runs/pilot] \
        [--out [FILE]]

A variant is a family, optionally with fields of ``TrainConfig`` after a colon
(``simvp:hidden=64,blocks=8``, ``unet:warmup=4``, ``simvp:delta=0``). Each is the cpu preset
of that family (4 members in 2 groups, one per worker, one torch thread each:
``oceanlab train --preset cpu --workers 2 --threads 1``) with ``member_minutes`` set
to the budget (``oceanlab train --minutes``): the members stop after the epoch that ends past
it and their cosine learning rate ends there. The ConvLSTM's next-frame warm start keeps the
preset's share of its run (20 of 360 epochs, 56 minutes for the ConvLSTM cpu bundle). The residual
net and calibration are the preset's. Each run's bundle stays in ``--runs`` and a run already
scored there is not trained again (the pilot resumes where it stopped), and the record holds
every run scored there, of this call and earlier ones.

Scored for each run on every ``--stride``-th init of ``--videos`` test videos spread over the
split (the same for every run), the calibrated and raw ensembles: RMSE per lead and its ratio
to persistence, CRPS, the 68% band's coverage (PICP) per lead, calibrated coverage error over
the levels; parameters, FLOPs and milliseconds of one init's forecast (members, residual net and
calibration), a whole video's forecast seconds, training seconds and epochs. The reference
bundle (``--reference``, the shipped one) is scored the same way, its training time and
family from its manifest.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import spread_indices
from oceanlab.forecast import valid_inits
from oceanlab.models import load_forecasters
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.protocol.evaluation import evaluate
from oceanlab.registry import load_bundle, read_manifest
from oceanlab.reporting.stored import add_out_argument, bundle_reference, write_benchmark
from oceanlab.training import Run, TrainConfig, preset, train_ensemble

CONVLSTM_MINUTES = 56.0  # the ConvLSTM cpu bundle's member training (manifest: 3372 s)
CONVLSTM_WARM = 20  # of its 360 epochs
FIELDS = {f.name: f.type for f in dataclasses.fields(TrainConfig)}


def parse_variant(text: str) -> tuple[str, dict]:
    """``FAMILY[:field=value,...]`` -> (family, overrides of ``TrainConfig`` fields)."""
    arch, _, rest = text.partition(":")
    overrides = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        if key not in FIELDS or not value:
            raise argparse.ArgumentTypeError(f"{item!r} is not field=value of a TrainConfig "
                                             f"field")
        kind = type(getattr(TrainConfig(), key))
        overrides[key] = bool(int(value)) if kind is bool else kind(value)
    return arch, overrides


def variant_argument(text: str) -> str:
    parse_variant(text)
    return text


def pilot_config(variant: str, minutes: float) -> TrainConfig:
    """The cpu preset of ``variant``'s family and fields, its members on a ``minutes`` budget
    (at most 100000 epochs; the ConvLSTM's warm start the preset's share of the budget)."""
    arch, overrides = parse_variant(variant)
    warm = max(1, round(CONVLSTM_WARM * minutes / CONVLSTM_MINUTES))
    return preset("cpu", arch=arch, member_minutes=minutes, epochs=100_000,
                  next_frame_epochs=warm, **overrides)


def forecast_cost(model, video, first: int, leads: int) -> dict:
    """FLOPs and the best of 3 wall times (ms) of ``model``'s forecast of one init (a new init
    each time: the forecaster keeps its last rollout), and the seconds of a whole video's."""
    with FlopCounterMode(display=False) as counter:
        model.forecast(video, np.array([first]), leads)
    times = []
    for init in range(first + 1, first + 4):
        started = time.perf_counter()
        model.forecast(video, np.array([init]), leads)
        times.append(time.perf_counter() - started)
    started = time.perf_counter()
    model.forecast(video, valid_inits(video.n_frames, leads, first), leads)
    return {"gflops_per_init": round(counter.get_total_flops() / 1e9, 3),
            "ms_per_init": round(1000 * min(times), 1),
            "s_per_video": round(time.perf_counter() - started, 2)}


def score(bundle: Path, test, video_ids: list[int], spec: DataSpec, persistence,
          stride: int) -> dict:
    """The calibrated and raw ensembles of ``bundle`` on every ``stride``-th init of
    ``video_ids``."""
    models = load_forecasters(load_bundle(bundle), ["ensemble", "ensemble-raw"])
    videos = [test[i] for i in video_ids]
    ds = evaluate({**models, "persistence": persistence}, videos, spec.leads, spec.first,
                  init_stride=stride)
    pers = ds["rmse"].sel(model="persistence").values

    def rounded(values):
        return [round(float(v), 4) for v in np.atleast_1d(values)]
    out = {}
    for name in models:
        rmse = ds["rmse"].sel(model=name).values
        coverage = ds["coverage"].sel(model=name)
        error = np.abs(coverage - coverage["level"]).max().item()
        out[name] = {"rmse": rounded(rmse), "ratio_to_persistence": rounded(rmse / pers),
                     "crps": rounded(ds["crps"].sel(model=name).values),
                     "mean_crps": round(float(ds["crps"].sel(model=name).mean()), 4),
                     "picp": rounded(ds["picp"].sel(model=name).values),
                     "worst_coverage_error": round(float(error), 4)}
    net = models["ensemble"]
    params = sum(p.numel() for p in net.members.parameters())
    out["parameters"] = {"members": int(params),
                         "residual": int(sum(p.numel() for p in net.residual.parameters()))}
    out["cost"] = forecast_cost(net, videos[0], spec.first, spec.leads)
    out["persistence_rmse"] = rounded(pers)
    return out


def train_run(variant: str, minutes: float, ocean, spec: DataSpec, folder: Path) -> dict:
    """Train ``variant`` on a ``minutes`` budget into ``folder`` (kept); its manifest."""
    config = pilot_config(variant, minutes)
    run = Run(out=folder, threads=1, progress=False, force=True,
              executor={"executor": "local", "workers": 2})
    started = time.perf_counter()
    train_ensemble(ocean, config, run, spec, components=())
    manifest = read_manifest(folder)
    return {"wall_s": round(time.perf_counter() - started, 1),
            "training_seconds": manifest["training_seconds"],
            "training_epochs": manifest["training_epochs"], "config": config.to_dict()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", nargs="+", type=float, default=[5.0, 20.0],
                        help="member training minutes per run")
    parser.add_argument("--variants", nargs="+", type=variant_argument,
                        default=["convlstm", "simvp", "unet"])
    parser.add_argument("--videos", type=int, default=10, help="test videos scored")
    parser.add_argument("--stride", type=int, default=9,
                        help="every n-th init of those scored (9: every diurnal phase)")
    parser.add_argument("--runs", type=Path, default=Path("runs/pilot"),
                        help="folder of each run's bundle and score (the pilot resumes there)")
    parser.add_argument("--reference", type=Path, default=DEFAULT_BUNDLE,
                        help="the reference bundle (default: the shipped one), whose data and "
                             "split every run trains on")
    add_out_argument(parser, "pilot")
    args = parser.parse_args()
    torch.set_num_threads(2)
    spec = DataSpec.from_manifest(read_manifest(args.reference))
    ocean = spec.open()
    test = spec.splits(ocean)["test"]
    video_ids = spread_indices(len(test), args.videos)
    persistence = load_forecasters(load_bundle(args.reference), ["persistence"])["persistence"]
    args.runs.mkdir(parents=True, exist_ok=True)
    runs = {}
    reference_file = args.runs / "reference.json"
    if not reference_file.is_file():
        manifest = read_manifest(args.reference)
        reference_file.write_text(json.dumps({
            "bundle": str(args.reference), "training_seconds": manifest["training_seconds"],
            "family": TrainConfig.from_dict(manifest["config"]).arch,
            **score(args.reference, test, video_ids, spec, persistence, args.stride)}))
    for minutes in args.budgets:
        for variant in args.variants:
            name = f"{variant}@{minutes:g}min"
            slug = name.replace(":", "-").replace(",", "_").replace("=", "")
            scored = args.runs / f"{slug}.json"
            if not scored.is_file():
                trained = train_run(variant, minutes, ocean, spec, args.runs / slug)
                scored.write_text(json.dumps({
                    "variant": variant, "budget_minutes": minutes, **trained,
                    **score(args.runs / slug, test, video_ids, spec, persistence, args.stride)}))
            r = json.loads(scored.read_text())["ensemble"]["ratio_to_persistence"]
            print(f"{name}: RMSE / persistence lead 1 {r[0]}, lead {len(r)} {r[-1]}", flush=True)
    for scored in sorted(args.runs.glob("*@*min.json")):  # this call's runs and earlier ones
        run = json.loads(scored.read_text())
        runs[f"{run['variant']}@{run['budget_minutes']:g}min"] = run
    reference = json.loads(reference_file.read_text())
    reference["bundle"] = bundle_reference(args.reference)
    result = {"data": spec.describe(), "videos": video_ids, "init_stride": args.stride,
              "budgets_minutes": sorted({run["budget_minutes"] for run in runs.values()}),
              "reference": reference, "runs": runs}
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("pilot", result, args.out)


if __name__ == "__main__":
    main()
