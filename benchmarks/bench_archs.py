"""Training-step speed and size of each member family against the ConvLSTM; prints one JSON
object (not stored: the numbers are indicative, from whatever machine runs it).

For every family of ``oceanlab.models.archs.ARCHS``: the cpu preset's members (4 by default)
as one vectorised net, one optimiser step's forward and backward of its training loss
(``oceanlab.training.losses.member_loss``, the loss ``oceanlab train`` minimises) on a batch
of windows (4 windows of 18 frames of 24 x 24 cells: the preset's 8 true frames and 10
leads), the best of ``--repeats``; its parameters; and both as ratios to the ConvLSTM
measured in the same run. Inputs are random fields with a land corner, one torch thread
unless ``--threads``.

    .venv/bin/python benchmarks/bench_archs.py [--members 4] [--batch 4] [--size 24]
        [--repeats 10] [--threads 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import torch

from oceanlab.models.archs import ARCHS, DEFAULT_ARCH
from oceanlab.training import initial_members, preset
from oceanlab.training.losses import member_loss
from oceanlab.training.windows import Windows


def random_windows(config, size: int) -> Windows:
    """``config.batch`` random windows of ``config.window`` frames for its members."""
    g = torch.Generator().manual_seed(0)
    shape = (config.batch, config.window, config.members, size, size)
    water = torch.ones(config.batch, config.members, size, size)
    water[..., :size // 4, :size // 3] = 0
    frames = torch.rand(shape, generator=g) * water[:, None]
    clock = torch.rand(config.batch, config.window, config.members, 4, generator=g) * 2 - 1
    return Windows(frames, water, clock if config.clock else None)


def step_seconds(config, size: int, repeats: int) -> tuple[float, int]:
    """Best seconds of one forward + backward of ``member_loss`` and the net's parameters."""
    net = initial_members(config, 0, config.members)
    win = random_windows(config, size)
    epoch = config.next_frame_epochs  # past the warm start: the objective of most epochs

    def step():
        net.zero_grad(set_to_none=True)
        member_loss(net, win, config, epoch).sum().backward()

    step()  # warm up
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        step()
        best = min(best, time.perf_counter() - started)
    return best, sum(p.numel() for p in net.parameters())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--members", type=int, default=4)
    parser.add_argument("--batch", type=int, default=4, help="windows per member per step")
    parser.add_argument("--size", type=int, default=24, help="cells on each side")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    base = dataclasses.replace(preset("cpu"), members=args.members, member_groups=1,
                               batch=args.batch)
    result = {"members": args.members, "batch": args.batch, "window": base.window,
              "size": args.size, "threads": args.threads, "torch": torch.__version__,
              "families": {}}
    for arch in ARCHS:
        seconds, params = step_seconds(dataclasses.replace(base, arch=arch), args.size,
                                       args.repeats)
        result["families"][arch] = {"train_step_s": round(seconds, 4), "parameters": params}
    reference = result["families"][DEFAULT_ARCH]
    for row in result["families"].values():
        row["time_vs_convlstm"] = round(row["train_step_s"] / reference["train_step_s"], 3)
        row["parameters_vs_convlstm"] = round(row["parameters"] / reference["parameters"], 2)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
