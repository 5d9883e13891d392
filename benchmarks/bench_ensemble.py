"""Speed and skill of the ConvLSTM ensemble; prints one JSON object.

- training step (forward + backward) of the vectorised B-member net vs a Python loop over B
  separate 1-member nets holding the same weights, on the same inputs;
  at a fixed small shape and at the shape of one step of the bundle's training preset; and the
  gate convolutions of that small step alone, grouped vs separate, which bound the speedup;
- a 10-lead forecast from one init, and from every init of one test video, with the bundle, in
  float32 and with bf16 convolutions (``precision="bf16"``), and how far the two differ; and
  32 inits forecast in batches of 1, 4, 8, 16 and 32 inits (the forecaster's ``chunk``);
- skill on the test split vs persistence: RMSE per lead, PICP of mean +/- std raw and with the
  calibration's std factors, and of the calibrated ensemble's 68% band (``picp_band``).

    .venv/bin/python benchmarks/bench_ensemble.py [--bundle assets/bundle-cpu] [--videos 40]
        [--store] [--out [FILE]]   # --store: record the test skill in the bundle manifest as
                                   # "test"; --out: store the printed JSON
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from oceanlab.data.videos import SplitConfig, make_splits, spread_indices
from oceanlab.forecast import band_edges, forecaster_errors, valid_inits
from oceanlab.metrics import lead_scores
from oceanlab.models import load_forecasters
from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet, stack_inputs
from oceanlab.models.member_groups import split_members
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import load_bundle, update_manifest
from oceanlab.reporting.stored import add_out_argument, write_benchmark
from oceanlab.training import evaluation_inits, forecast_errors, skill


def best_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def train_step_speed(filters, members: int, repeats: int, batch: int = 2, window: int = 10,
                     size: int = 32) -> dict:
    """Seconds per forward+backward on (batch, window, size x size) inputs: one grouped net vs a
    loop over separate nets."""
    torch.manual_seed(0)
    grouped = ConvLSTMNet(ConvLSTMConfig(filters=tuple(filters), members=members))
    singles = split_members(grouped)
    frames = torch.rand(batch, window, members, size, size)
    x = stack_inputs(frames, torch.ones(batch, members, size, size))

    def vectorised():
        grouped.zero_grad()
        out, _ = grouped(x)
        out.square().mean().backward()

    def loop():
        for b, net in enumerate(singles):
            net.zero_grad()
            out, _ = net(x[:, :, b:b + 1])
            out.square().mean().backward()

    with torch.no_grad():
        same = max(float((grouped(x)[0][:, :, b:b + 1] - net(x[:, :, b:b + 1])[0]).abs().max())
                   for b, net in enumerate(singles))
    vectorised(), loop()  # warm up
    t_vec, t_loop = best_time(vectorised, repeats), best_time(loop, repeats)
    return {"members": members, "filters": list(filters), "input": list(x.shape),
            "vectorised_s": round(t_vec, 4), "loop_s": round(t_loop, 4),
            "speedup": round(t_loop / t_vec, 2), "max_abs_output_difference": same}


def conv_bound(filters, members: int, repeats: int, batch: int = 2, window: int = 10,
               size: int = 32) -> dict:
    """The gate convolutions alone (forward + backward, every layer and step of one
    ``train_step_speed`` step): one grouped convolution vs a loop over ``members`` separate ones.

    The vectorised step runs its grouped convolutions and more, so ``loop_step_s / grouped_s``
    (a measured loop step over this time) bounds the speedup any vectorised cell built on these
    convolutions can reach.
    """
    torch.manual_seed(0)
    chans = (ConvLSTMConfig(filters=tuple(filters)).in_channels, *filters)
    shapes = [(chans[k] + filters[k], 4 * filters[k]) for k in range(len(filters))]
    grouped = [torch.nn.Conv2d(members * c_in, members * c_out, 3, padding=1, groups=members)
               for c_in, c_out in shapes]
    single = [torch.nn.Conv2d(c_in, c_out, 3, padding=1) for c_in, c_out in shapes]
    inputs = [torch.rand(batch, members * c_in, size, size).contiguous(
        memory_format=torch.channels_last).requires_grad_() for c_in, _ in shapes]

    def run_grouped():
        for _ in range(window):
            for conv, x in zip(grouped, inputs, strict=True):
                conv(x).square().mean().backward()

    def run_loop():
        for _ in range(window):
            for conv, x in zip(single, inputs, strict=True):
                for chunk in x.chunk(members, 1):
                    conv(chunk).square().mean().backward()

    run_grouped(), run_loop()  # warm up
    t_grouped, t_loop = best_time(run_grouped, repeats), best_time(run_loop, repeats)
    return {"grouped_s": round(t_grouped, 4), "loop_s": round(t_loop, 4),
            "speedup": round(t_loop / t_grouped, 2)}


def forecast_speed(model, video, all_inits, leads: int, repeats: int) -> dict:
    """Seconds for one init (the last) and for every init of ``video`` (no rollout reuse)."""
    def forecast(inits):
        model.rollout.key = None  # time the rollout, not the cache
        model.forecast(video, inits, leads)
    return {"one_init_s": round(best_time(lambda: forecast(all_inits[-1:]), repeats), 4),
            "all_inits_s": round(best_time(lambda: forecast(all_inits), 1), 3),
            "n_inits": int(all_inits.size), "leads": leads, "members": model.n_members,
            "context_frames": model.context}


def chunk_speed(model, video, inits, leads: int, chunks=(1, 4, 8, 16, 32),
                repeats: int = 2) -> dict:
    """Seconds (best of ``repeats``, sizes interleaved) to forecast ``inits`` of ``video`` in
    batches of each size in ``chunks``; restores the model's own chunk."""
    own, times = model.chunk, {c: [] for c in chunks}
    for _ in range(repeats):
        for c in chunks:
            model.chunk, model.rollout.key = c, None
            started = time.perf_counter()
            model.forecast(video, inits, leads)
            times[c].append(time.perf_counter() - started)
    model.chunk, model.rollout.key = own, None
    return {"n_inits": int(inits.size), "default_chunk": own,
            "seconds": {str(c): round(min(t), 3) for c, t in times.items()}}


def precision_difference(model, video, inits, leads: int) -> dict:
    """RMSE per lead (C) of float32 and bf16 forecasts of ``video`` and their largest gap."""
    out = {}
    truth = np.stack([video.frames[inits + k] for k in range(1, leads + 1)], 1)
    for precision in ("fp32", "bf16"):
        model.precision, model.rollout.key = precision, None
        out[precision] = model.forecast(video, inits, leads)
    model.precision, model.rollout.key = "fp32", None
    water = video.mask

    def rmse(fc):
        return [round(float(r), 4) for r in
                np.sqrt(np.mean((fc.mean - truth)[:, :, water] ** 2, axis=(0, 2)))]
    return {"inits": inits.tolist(), "rmse_fp32": rmse(out["fp32"]), "rmse_bf16": rmse(out["bf16"]),
            "max_abs_mean_difference_c": round(float(np.nanmax(
                np.abs(out["fp32"].mean - out["bf16"].mean))), 4),
            "max_abs_std_difference_c": round(float(np.nanmax(
                np.abs(out["fp32"].std - out["bf16"].std))), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bundle", default=str(DEFAULT_BUNDLE))
    parser.add_argument("--videos", type=int, default=40, help="test videos for skill")
    parser.add_argument("--stride", type=int, default=9,
                        help="every n-th init for skill (9, coprime with the 4 frames a day, "
                             "samples every diurnal phase)")
    parser.add_argument("--members", type=int, default=20, help="B for the speed comparison")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--store", action="store_true",
                        help="record the test skill in the bundle manifest (key 'test')")
    add_out_argument(parser, "ensemble")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    bundle = load_bundle(args.bundle)
    manifest = bundle.manifest
    config = manifest["config"]
    result = {"bundle": args.bundle, "threads": args.threads,
              "train_step": train_step_speed(config["filters"], args.members, args.repeats),
              "gate_convolutions": conv_bound(config["filters"], args.members, args.repeats),
              "train_step_preset_shape": train_step_speed(
                  config["filters"], args.members, args.repeats, config["batch"],
                  config["window"], config["crop"] or 50)}
    result["gate_convolutions"]["speedup_bound"] = round(
        result["train_step"]["loop_s"] / result["gate_convolutions"]["grouped_s"], 2)

    from oceanlab.data.synthetic import load_synthetic
    if manifest["data"]["source"] != "synthetic":
        raise SystemExit("this benchmark evaluates bundles trained on the synthetic ocean")
    split = manifest["split"]["config"]
    splits = make_splits(load_synthetic(manifest["data"]["seed"]),
                         SplitConfig(**{**split, "pattern": tuple(split["pattern"])}))
    models = load_forecasters(bundle, ["ensemble", "ensemble-raw"])
    model, leads = models["ensemble"], config["leads"]
    video = splits["test"][0]
    all_inits = valid_inits(video.n_frames, leads)
    for precision in ("fp32", "bf16"):
        model.precision = precision
        result[f"forecast_{precision}"] = forecast_speed(model, video, all_inits, leads,
                                                         args.repeats)
    model.precision = "fp32"
    result["forecast_chunks"] = chunk_speed(model, video, all_inits[40:72], leads)
    result["bf16_vs_fp32"] = precision_difference(model, video, all_inits[::10], leads)

    test = splits["test"]
    video_ids = spread_indices(len(test), args.videos)
    inits = evaluation_inits(test.length, leads, args.stride)
    started = time.perf_counter()
    errs = forecast_errors(models["ensemble-raw"], test, video_ids, inits, leads)
    err, std, pers = (np.concatenate(errs[k], 1) for k in ("err", "std", "persistence"))
    factors = model.lead_factors(leads)
    scores = skill(err, std, pers, factors)
    edges = band_edges(forecaster_errors(model), leads)  # the shipped calibrated 68% band
    scores["picp_band"] = [round(float(v), 6) for v in
                           lead_scores(err, std * factors[:, None], edges)["picp"]]
    scores["rmse_ratio_to_persistence"] = [round(a / b, 4) for a, b in
                                           zip(scores["rmse"], scores["persistence_rmse"],
                                               strict=True)]
    result["test_skill"] = {"videos": video_ids, "inits": inits.tolist(),
                            "seconds": round(time.perf_counter() - started, 1), **scores}
    if args.store:
        update_manifest(args.bundle, test={"ensemble": result["test_skill"]})
    result["targets"] = {"train_step.speedup": ">= 3", "forecast_fp32.one_init_s": "< 0.15",
                         "forecast_fp32.all_inits_s": "< 15"}
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("ensemble", result, args.out)


if __name__ == "__main__":
    main()
