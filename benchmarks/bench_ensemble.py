"""Speed and skill of the ConvLSTM ensemble; prints one JSON object.

- training step (forward + backward) of the vectorised B-member net vs a Python loop over B
  separate 1-member nets holding the same weights, on the same inputs;
- a 10-lead forecast from one init, and from every init of one test video, with the bundle;
- skill on the test split vs persistence: RMSE per lead, PICP of the calibrated and raw bands.

    .venv/bin/python benchmarks/bench_ensemble.py [--bundle assets/bundle-cpu] [--videos 40]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from oceanlab.data.videos import SplitConfig, make_splits
from oceanlab.forecast import valid_inits
from oceanlab.models import load_forecasters
from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet, split_members, stack_inputs
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import load_bundle
from oceanlab.train import evaluation_inits, evaluation_videos, forecast_errors, skill


def best_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def train_step_speed(filters, members: int, repeats: int) -> dict:
    """Seconds per forward+backward: one grouped net vs a loop over separate nets."""
    torch.manual_seed(0)
    grouped = ConvLSTMNet(ConvLSTMConfig(filters=tuple(filters), members=members))
    singles = split_members(grouped)
    frames = torch.rand(2, 10, members, 32, 32)
    x = stack_inputs(frames, torch.ones(2, members, 32, 32))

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bundle", default=str(DEFAULT_BUNDLE))
    parser.add_argument("--videos", type=int, default=40, help="test videos for skill")
    parser.add_argument("--stride", type=int, default=10, help="every n-th init for skill")
    parser.add_argument("--members", type=int, default=20, help="B for the speed comparison")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    bundle = load_bundle(args.bundle)
    manifest = bundle.manifest
    config = manifest["config"]
    result = {"bundle": args.bundle, "threads": args.threads,
              "train_step": train_step_speed(config["filters"], args.members, args.repeats)}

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
    result["forecast"] = {
        "one_init_s": round(best_time(lambda: model.forecast(video, all_inits[-1:], leads),
                                      args.repeats), 4),
        "all_inits_s": round(best_time(lambda: model.forecast(video, all_inits, leads), 1), 3),
        "n_inits": int(all_inits.size), "leads": leads, "members": model.n_members}

    test = splits["test"]
    video_ids = evaluation_videos(len(test), args.videos)
    inits = evaluation_inits(test.length, leads, args.stride)
    started = time.perf_counter()
    errs = forecast_errors(models["ensemble-raw"], test, video_ids, inits, leads)
    err, std, pers = (np.concatenate(errs[k], 1) for k in ("err", "std", "persistence"))
    factors = model.lead_factors(leads)
    scores = skill(err, std, pers, factors)
    scores["rmse_ratio_to_persistence"] = [round(a / b, 4) for a, b in
                                           zip(scores["rmse"], scores["persistence_rmse"],
                                               strict=True)]
    result["test_skill"] = {"videos": video_ids.tolist(), "inits": inits.tolist(),
                            "seconds": round(time.perf_counter() - started, 1), **scores}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
