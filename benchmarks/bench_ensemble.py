"""Speed and skill of a bundle's ensemble, of any member family (``oceanlab.models.archs``);
prints one JSON object naming the bundle, its family and its members.

- the training step (forward + backward of ``oceanlab.training``'s member loss: each member's
  masked MSE, summed) of one vectorised net of ``--members`` members vs a Python loop over the
  1-member nets ``split_members`` cuts it into (the same weights), on the same random windows;
  at a fixed small shape (2 windows of 32 x 32 cells) and at the shape of one step of the
  bundle's training config (its batch, window and crop). A ConvLSTM reads the window's frames in
  one call (10 at the small shape; teacher-forced); a direct family (``simvp``, ``unet``) makes
  what ``direct_forecasts`` makes of a window: every init with its ``context`` (the training
  warm-up) frames up to it and its ``leads`` after, all inits of the batch in one call (one init
  per window at the small shape). Both steps' losses, gradients and forecasts are compared
  (``max_abs_*_difference``: 0 up to rounding, unless the split is wrong);
- the convolutions of the small step alone, each called as in one forward of the vectorised
  net, grouped vs a loop over one convolution per member: a ConvLSTM's gate convolutions
  (``gate_convolutions``), a direct family's every convolution (``convolutions``); the
  vectorised step runs these and more, so ``speedup_bound`` (the loop step over their grouped
  time) bounds its speedup;
- a forecast of the bundle's leads from one init, and from every init of one test video, in
  float32 and with bf16 convolutions (``precision="bf16"``), and how far the two differ; and 32
  inits forecast in batches of 1, 4, 8, 16 and 32 inits (the forecaster's ``chunk``);
- skill on the test split vs persistence: RMSE per lead, PICP of mean +/- std raw and with the
  calibration's std factors, and of the calibrated ensemble's 68% band (``picp_band``).

The data, split and first init are those the bundle's manifest records (``DataSpec``).

    .venv/bin/python benchmarks/bench_ensemble.py [--bundle assets/bundle-cpu] [--videos 40]
        [--members 20] [--threads 2] [--store] [--out [FILE]]
        # --store: record the test skill in the bundle manifest as "test";
        # --out: store the printed JSON
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
import torch
from torch import nn

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import spread_indices
from oceanlab.forecast import band_edges, forecaster_errors, valid_inits
from oceanlab.metrics import lead_scores
from oceanlab.models import load_forecasters
from oceanlab.models.archs import arch_of, build_net, is_direct
from oceanlab.models.convlstm import CLOCK_CHANNELS
from oceanlab.models.direct import DirectNet
from oceanlab.models.member_groups import split_members
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import load_bundle, update_manifest
from oceanlab.reporting.stored import add_out_argument, write_benchmark
from oceanlab.training import TrainConfig, evaluation_inits, forecast_errors, skill
from oceanlab.training.losses import member_mse
from oceanlab.training.windows import Windows, window_forecasts

SMALL_BATCH, SMALL_SIZE, SMALL_WINDOW = 2, 32, 10  # the fixed small step (a ConvLSTM's window)
PROBE_INITS, PROBE_START = 32, 40  # the inits of the batch-size timing: all_inits[40:72]


def best_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def benchmark_net(config, members: int, seed: int = 0) -> nn.Module:
    """A net of ``config``'s family and architecture with ``members`` members and seeded initial
    weights; the weights its family starts at zero (a direct net's head, the ConvLSTM's
    peepholes, biases) are drawn small too, so every weight gets a gradient, as in training."""
    torch.manual_seed(seed)
    net = build_net(dataclasses.replace(config, members=members))
    with torch.no_grad():
        for p in net.parameters():
            if not p.any():
                p.normal_(0.0, 0.1)
    return net


def step_windows(config, batch: int, length: int, ny: int, nx: int, seed: int = 0) -> Windows:
    """Random training windows (N = ``batch``, T = ``length``, B = ``config.members``, ``ny`` x
    ``nx``), all water, each member its own frames; clock inputs when the net reads them."""
    gen = torch.Generator().manual_seed(seed)
    b = config.members
    frames = torch.rand(batch, length, b, ny, nx, generator=gen)
    clock = (2 * torch.rand(batch, length, b, CLOCK_CHANNELS, generator=gen) - 1
             if config.clock else None)
    return Windows(frames, torch.ones(batch, b, ny, nx), clock)


def member_windows(win: Windows, b: int) -> Windows:
    """Member ``b``'s windows alone (B = 1), contiguous."""
    return Windows(win.frames[:, :, b:b + 1].contiguous(), win.water[:, b:b + 1].contiguous(),
                   None if win.clock is None else win.clock[:, :, b:b + 1].contiguous())


@dataclasses.dataclass
class Step:
    """One training step's nets and inputs: the vectorised net, its members as 1-member nets
    (``split_members``), the windows and each member's share of them, and the ConvLSTM's true
    input frames (None: a direct net, which reads ``context`` frames per init)."""

    grouped: nn.Module
    singles: list[nn.Module]
    win: Windows
    parts: list[Windows]
    warmup: int | None

    @classmethod
    def make(cls, config, members: int, batch: int, window: int, ny: int, nx: int) -> Step:
        """The step of ``members`` members of ``config``'s architecture on ``batch`` windows of
        ``window`` frames (a ConvLSTM reads ``window`` frames and is scored on the next ones),
        ``ny`` x ``nx`` cells."""
        grouped = benchmark_net(config, members)
        direct = isinstance(grouped, DirectNet)
        win = step_windows(grouped.config, batch, window if direct else window + 1, ny, nx)
        return cls(grouped, split_members(grouped), win,
                   [member_windows(win, b) for b in range(members)],
                   None if direct else window)

    @property
    def members(self) -> int:
        return self.grouped.config.members

    def losses(self, net: nn.Module, win: Windows) -> tuple[torch.Tensor, torch.Tensor]:
        """Per member (B,): the training loss of ``net`` on ``win`` (``member_loss``), and the
        forecasts it scores (N, S, B, Y, X)."""
        preds, targets = window_forecasts(net, win, self.warmup)
        return member_mse(preds, targets, win.water[:, None]), preds

    def vectorised(self) -> torch.Tensor:
        """One forward + backward of the vectorised net; its per-member losses."""
        self.grouped.zero_grad()
        loss = self.losses(self.grouped, self.win)[0]
        loss.sum().backward()
        return loss.detach()

    def loop(self) -> torch.Tensor:
        """One forward + backward of each 1-member net on its member's windows; their losses."""
        out = []
        for net, part in zip(self.singles, self.parts, strict=True):
            net.zero_grad()
            loss = self.losses(net, part)[0]
            loss.sum().backward()
            out.append(loss.detach())
        return torch.cat(out)

    def input_shape(self) -> list[int]:
        """The vectorised net's input: a ConvLSTM's (N, T, B, C, Y, X) stack, a direct net's
        frames (N * inits, K, B, Y, X)."""
        n, t, b, ny, nx = self.win.frames.shape
        cfg = self.grouped.config
        if self.warmup is not None:
            return [n, self.warmup, b, cfg.in_channels, ny, nx]
        return [n * self.inits_per_window(), cfg.context, b, ny, nx]

    def inits_per_window(self) -> int:
        cfg = self.grouped.config
        return self.win.frames.shape[1] - cfg.context - cfg.leads + 1

    def differences(self) -> dict:
        """The largest gap between the vectorised net and the loop over its members: in each
        member's loss and gradients (one step of each, which leaves the gradients in the nets)
        and in its forecasts; 0 up to rounding when ``singles`` are the net's members in order."""
        vec, loop = self.vectorised(), self.loop()
        grads = 0.0
        for name, p in self.grouped.named_parameters():
            for b, net in enumerate(self.singles):
                mine = net.get_parameter(name).grad
                ours = None if p.grad is None else p.grad.chunk(self.members, 0)[b]
                if (mine is None) != (ours is None):  # a weight one of them did not train
                    grads = float("inf")
                elif mine is not None:
                    grads = max(grads, float((mine - ours).abs().max()))
        with torch.no_grad():
            preds = self.losses(self.grouped, self.win)[1]
            outputs = max(float((preds[:, :, b:b + 1] - self.losses(net, part)[1]).abs().max())
                          for b, (net, part) in enumerate(zip(self.singles, self.parts,
                                                              strict=True)))
        return {"max_abs_output_difference": outputs,
                "max_abs_loss_difference": float((vec - loop).abs().max()),
                "max_abs_gradient_difference": grads}


def small_window(config) -> int:
    """The small step's window: ``SMALL_WINDOW`` frames for a ConvLSTM, one init's ``context +
    leads`` for a direct family."""
    return config.context + config.leads if is_direct(arch_of(config)) else SMALL_WINDOW


def architecture(config) -> dict:
    """The figures of a member architecture the record shows: a ConvLSTM's filters, a direct
    family's hidden channels, blocks, context frames and leads."""
    if is_direct(arch_of(config)):
        return {"hidden": config.hidden, "blocks": config.blocks, "context": config.context,
                "leads": config.leads}
    return {"filters": list(config.filters)}


def train_step_speed(config, members: int, repeats: int, batch: int = SMALL_BATCH,
                     window: int | None = None, ny: int = SMALL_SIZE,
                     nx: int | None = None) -> dict:
    """Seconds per forward + backward of the training loss: one vectorised net of ``members``
    members of ``config``'s architecture vs a loop over its members as separate nets, on
    ``batch`` windows of ``window`` frames (default: the small step's, ``SMALL_WINDOW`` for a
    ConvLSTM, ``context + leads`` for a direct family) of ``ny`` x ``nx`` cells; and how far
    the two differ."""
    window = small_window(config) if window is None else window
    step = Step.make(config, members, batch, window, ny, ny if nx is None else nx)
    same = step.differences()  # also the warm-up
    t_vec, t_loop = best_time(step.vectorised, repeats), best_time(step.loop, repeats)
    shape = {"input": step.input_shape()}
    if step.warmup is None:
        shape["inits_per_window"] = step.inits_per_window()
    return {"members": members, **architecture(step.grouped.config), **shape,
            "vectorised_s": round(t_vec, 4), "loop_s": round(t_loop, 4),
            "speedup": round(t_loop / t_vec, 2), **same}


def conv_calls(step: Step) -> list[tuple[nn.Conv2d, torch.Size, bool]]:
    """Every ``nn.Conv2d`` call of one forward of ``step``'s vectorised net, in order: the
    convolution, its input's shape and whether that input is channels-last."""
    calls = []

    def record(conv, args):
        x = args[0]
        calls.append((conv, x.shape, not x.is_contiguous()
                      and x.is_contiguous(memory_format=torch.channels_last)))
    hooks = [m.register_forward_pre_hook(record) for m in step.grouped.modules()
             if isinstance(m, nn.Conv2d)]
    try:
        with torch.no_grad():
            step.losses(step.grouped, step.win)
    finally:
        for hook in hooks:
            hook.remove()
    return calls


def member_conv(conv: nn.Conv2d, members: int) -> nn.Conv2d:
    """One member's share of the member-grouped ``conv`` as a convolution of its own."""
    if conv.groups % members:
        raise ValueError(f"{conv} is not grouped over {members} members")
    return nn.Conv2d(conv.in_channels // members, conv.out_channels // members, conv.kernel_size,
                     stride=conv.stride, padding=conv.padding, dilation=conv.dilation,
                     groups=conv.groups // members, bias=conv.bias is not None)


def conv_bound(config, members: int, repeats: int) -> tuple[str, dict]:
    """The convolutions of the small ``train_step_speed`` step alone (forward + backward, each
    called as in one forward of the vectorised net: for a ConvLSTM every layer's gate
    convolution at every step), one grouped convolution vs a loop over ``members`` separate
    ones; the record's key (``gate_convolutions`` for a ConvLSTM, else ``convolutions``) and
    its figures.

    The vectorised step runs these grouped convolutions and more, so ``loop_step_s /
    grouped_s`` (a measured loop step over this time: ``speedup_bound``, set by the caller)
    bounds the speedup any vectorised net built on them can reach.
    """
    step = Step.make(config, members, SMALL_BATCH, small_window(config), SMALL_SIZE, SMALL_SIZE)
    calls = conv_calls(step)
    singles = {conv: member_conv(conv, members) for conv, _, _ in calls}
    inputs = {}
    for _, shape, last in calls:
        if (shape, last) not in inputs:
            x = torch.rand(shape)
            inputs[shape, last] = (x.contiguous(memory_format=torch.channels_last) if last
                                   else x).requires_grad_()

    def run_grouped():
        for conv, shape, last in calls:
            conv(inputs[shape, last]).square().mean().backward()

    def run_loop():
        for conv, shape, last in calls:
            for chunk in inputs[shape, last].chunk(members, 1):
                singles[conv](chunk).square().mean().backward()

    run_grouped(), run_loop()  # warm up
    t_grouped, t_loop = best_time(run_grouped, repeats), best_time(run_loop, repeats)
    if is_direct(arch_of(config)):
        key, which = "convolutions", ("every convolution of one forward of the small step "
                                      "(encoder, body, decoder, head)")
    else:
        key, which = "gate_convolutions", ("the gate convolution of every layer at every "
                                           "frame of the small step")
    return key, {"which": which, "calls": len(calls), "grouped_s": round(t_grouped, 4),
                 "loop_s": round(t_loop, 4), "speedup": round(t_loop / t_grouped, 2)}


def probe_inits(all_inits: np.ndarray, n: int = PROBE_INITS, start: int = PROBE_START
                ) -> np.ndarray:
    """``n`` consecutive inits of ``all_inits`` from its ``start``-th (earlier when the video
    holds fewer)."""
    start = max(0, min(start, all_inits.size - n))
    return all_inits[start:start + n]


def forecast_speed(model, video, all_inits, leads: int, repeats: int) -> dict:
    """Seconds for one init (the last) and for every init of ``video`` (no rollout reuse)."""
    def forecast(inits):
        model.rollout.clear()  # time the rollout, not the cache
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
            model.chunk = c
            model.rollout.clear()
            started = time.perf_counter()
            model.forecast(video, inits, leads)
            times[c].append(time.perf_counter() - started)
    model.chunk = own
    model.rollout.clear()
    return {"n_inits": int(inits.size), "default_chunk": own,
            "seconds": {str(c): round(min(t), 3) for c, t in times.items()}}


def precision_difference(model, video, inits, leads: int) -> dict:
    """RMSE per lead (C) of float32 and bf16 forecasts of ``video`` and their largest gap."""
    out = {}
    truth = np.stack([video.frames[inits + k] for k in range(1, leads + 1)], 1)
    for precision in ("fp32", "bf16"):
        model.precision = precision
        model.rollout.clear()  # its key does not hold the precision
        out[precision] = model.forecast(video, inits, leads)
    model.precision = "fp32"
    model.rollout.clear()
    water = video.mask

    def rmse(fc):
        return [round(float(r), 4) for r in
                np.sqrt(np.mean((fc.mean - truth)[:, :, water] ** 2, axis=(0, 2)))]
    return {"inits": inits.tolist(), "rmse_fp32": rmse(out["fp32"]), "rmse_bf16": rmse(out["bf16"]),
            "max_abs_mean_difference_c": round(float(np.nanmax(
                np.abs(out["fp32"].mean - out["bf16"].mean))), 4),
            "max_abs_std_difference_c": round(float(np.nanmax(
                np.abs(out["fp32"].std - out["bf16"].std))), 4)}


def train_steps(config, train: TrainConfig, members: int, repeats: int,
                grid: tuple[int, int]) -> dict:
    """The training-step figures of ``members`` members of the architecture ``config``: the
    small step, its convolutions and the step of the training config ``train`` (its batch,
    window and crop of a ``grid`` of cells; crop 0: the whole grid)."""
    ny, nx = (min(train.crop, grid[0]), min(train.crop, grid[1])) if train.crop else grid
    out = {"train_step": train_step_speed(config, members, repeats)}
    key, convs = conv_bound(config, members, repeats)
    convs["speedup_bound"] = round(out["train_step"]["loop_s"] / convs["grouped_s"], 2)
    out[key] = convs
    out["train_step_preset_shape"] = train_step_speed(config, members, repeats, train.batch,
                                                      train.window, ny, nx)
    return out


def forecasts(model, video, leads: int, repeats: int, first: int) -> dict:
    """The forecast figures of ``model`` on ``video``: one init and every init in fp32 and
    bf16, ``PROBE_INITS`` inits in batches of each size, and bf16 against fp32 on every 10th
    init."""
    all_inits = valid_inits(video.n_frames, leads, first)
    out = {}
    for precision in ("fp32", "bf16"):
        model.precision = precision
        out[f"forecast_{precision}"] = forecast_speed(model, video, all_inits, leads, repeats)
    model.precision = "fp32"
    out["forecast_chunks"] = chunk_speed(model, video, probe_inits(all_inits), leads)
    out["bf16_vs_fp32"] = precision_difference(model, video, all_inits[::10], leads)
    return out


def skill_on_test(model, raw, test, videos: int, stride: int, leads: int, first: int) -> dict:
    """The skill of the raw and calibrated ensemble (``raw``, ``model``) on ``videos`` test
    videos spread over the split, every ``stride``-th init: RMSE, PICP raw, with the std
    factors and of the calibrated 68% band, and persistence's RMSE per lead."""
    video_ids = spread_indices(len(test), videos)
    inits = evaluation_inits(test.length, leads, stride, first)
    started = time.perf_counter()
    errs = forecast_errors(raw, test, video_ids, inits, leads)
    err, std, pers = (np.concatenate(errs[k], 1) for k in ("err", "std", "persistence"))
    factors = model.lead_factors(leads)
    scores = skill(err, std, pers, factors)
    edges = band_edges(forecaster_errors(model), leads)  # the shipped calibrated 68% band
    scores["picp_band"] = [round(float(v), 6) for v in
                           lead_scores(err, std * factors[:, None], edges)["picp"]]
    scores["rmse_ratio_to_persistence"] = [round(a / b, 4) for a, b in
                                           zip(scores["rmse"], scores["persistence_rmse"],
                                               strict=True)]
    return {"videos": video_ids, "inits": inits.tolist(),
            "seconds": round(time.perf_counter() - started, 1), **scores}


def main(argv: list[str] | None = None) -> dict:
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
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    bundle = load_bundle(args.bundle)
    manifest = bundle.manifest
    train = TrainConfig.from_dict(manifest["config"])
    spec = DataSpec.from_manifest(manifest)
    splits = spec.splits(spec.open())
    models = load_forecasters(bundle, ["ensemble", "ensemble-raw"])
    model, leads = models["ensemble"], train.leads
    config = model.members.config
    test = splits["test"]
    video = test[0]
    result = {"bundle": args.bundle, "family": arch_of(config), "members": model.n_members,
              "threads": args.threads,
              **train_steps(config, train, args.members, args.repeats, video.mask.shape),
              **forecasts(model, video, leads, args.repeats, spec.first),
              "test_skill": skill_on_test(model, models["ensemble-raw"], test, args.videos,
                                       args.stride, leads, spec.first)}
    if args.store:
        update_manifest(args.bundle, test={"ensemble": result["test_skill"]})
    result["targets"] = {"train_step.speedup": ">= 3", "forecast_fp32.one_init_s": "< 0.15",
                         "forecast_fp32.all_inits_s": "< 15"}
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("ensemble", result, args.out,
                        argv=None if argv is None else [__file__, *argv])
    return result


if __name__ == "__main__":
    main()
