"""``oceanlab train``: train the bootstrap ensemble and write a bundle (``oceanlab.training``)."""

from __future__ import annotations

import argparse
import datetime as dt
import sys
from pathlib import Path

from oceanlab.cli import command_line
from oceanlab.cli.data_options import add_data_options, spec_from_args
from oceanlab.cli.executor_options import add_executor_args, executor_from_args
from oceanlab.models.archs import ARCHS
from oceanlab.training import (
    OBJECTIVES,
    PRECISIONS,
    PRESETS,
    RESIDUAL_TARGETS,
    Run,
    Stopped,
    add_components,
    preset,
    recalibrate,
    train_ensemble,
)

COMPONENTS = ("ensemble", "gp", "baselines")
HEADS = ("delta", "advect")


def register(subparsers) -> None:
    p = subparsers.add_parser("train", help="train the ConvLSTM ensemble and write a bundle",
                              description=__doc__)
    p.add_argument("--preset", choices=sorted(PRESETS), default="cpu",
                   help="cpu: the shipped synthetic-ocean bundle on 2 cores; hadisst: the "
                        "shipped HadISST bundle (with --data hadisst); paper: the paper's "
                        "schedule (GPU)")
    p.add_argument("--out", type=Path,
                   help="bundle folder to write; it must not exist unless --resume or --force "
                        "(default: a new folder runs/bundle-PRESET-YYYYMMDD-HHMMSS, named on "
                        "stderr); with --recalibrate or --only-components, the bundle to "
                        "change (required)")
    p.add_argument("--checkpoint", type=Path, help="checkpoint folder (default OUT.partial)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted run of --out from its checkpoint")
    p.add_argument("--force", action="store_true",
                   help="replace an existing bundle at --out (by default training refuses)")
    p.add_argument("--device", default="auto", help="auto (cuda if available), cpu, cuda")
    p.add_argument("--precision", choices=PRECISIONS, default="auto",
                   help="autocast of the convolutions in training; auto: bf16 (or fp16 with "
                        "loss scaling) on CUDA, fp32 on CPU")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    p.add_argument("--seed", type=int, help="training seed (default: the preset's)")
    p.add_argument("--arch", choices=sorted(ARCHS),
                   help="member family of the members and the residual net: convlstm (the "
                        "paper's, rolled out frame by frame; the default), simvp or unet "
                        "(read the warm-up frames, write all leads at once)")
    p.add_argument("--members", type=int, help="ensemble members B")
    p.add_argument("--member-groups", type=int,
                   help="train the members in this many groups, each one unit of work for "
                        "the executor (default 1)")
    p.add_argument("--filters", type=int, help="filters of each of the 3 ConvLSTM layers")
    p.add_argument("--objective", choices=OBJECTIVES, help="next-frame (paper) or rollout")
    p.add_argument("--epochs", type=int, help="member epochs")
    p.add_argument("--minutes", type=float,
                   help="members train for this wall time (minutes, per member group) and "
                        "their learning-rate schedule ends there; --epochs is then the most "
                        "(default: all epochs, no time limit)")
    p.add_argument("--lr", type=float, help="peak learning rate of the cosine schedule")
    p.add_argument("--hidden", type=int,
                   help="simvp, unet: channels per member of the body")
    p.add_argument("--blocks", type=int,
                   help="simvp: translator blocks; unet: bottleneck blocks")
    p.add_argument("--next-frame-epochs", type=int,
                   help="rollout objective: first member epochs on next-frame MSE")
    p.add_argument("--steps-per-epoch", type=int, help="optimiser steps per epoch")
    p.add_argument("--residual-epochs", type=int, help="residual-net epochs")
    p.add_argument("--residual-steps-per-epoch", type=int)
    p.add_argument("--batch", type=int, help="windows per member per step")
    p.add_argument("--window", type=int, help="frames per training window")
    p.add_argument("--warmup", type=int, help="true frames before a rollout (rollout objective)")
    p.add_argument("--crop", type=int, help="spatial crop of training windows (0: none)")
    p.add_argument("--select-every", type=int,
                   help="score each member's validation rollouts every N epochs and keep its "
                        "best weights (0: keep the last)")
    p.add_argument("--select-starts", type=int,
                   help="rollout windows per selection video (the preset's selection windows)")
    p.add_argument("--sst-gain", type=float,
                   help="the nets see (SST - sst_offset) * GAIN, with SST normalised to [0, 1] "
                        "and the preset's sst_offset")
    p.add_argument("--head", choices=HEADS,
                   help="the members' head: delta (the change from the last frame) or advect "
                        "(a displacement and a source per cell; the last frame moved "
                        "semi-Lagrangian); default: the preset's")
    p.add_argument("--dilations", type=dilation_list,
                   help="dilation of each layer's gate convolutions (members and residual "
                        "net), e.g. 1,2,4: a wider receptive field at the same cost (default: "
                        "the preset's, all 1)")
    p.add_argument("--lead-residual", action="store_true", default=None,
                   help="tell the residual net the lead of each forecast (one more input "
                        "channel), so its variance can grow with the lead")
    p.add_argument("--residual-target", choices=RESIDUAL_TARGETS,
                   help="fit the residual variance to the error's excess over the members' "
                        "spread (excess: the paper's eq. 17, default) or the band's whole "
                        "variance, spread + residual, to the error (total)")
    p.add_argument("--calib-videos", type=int, help="validation videos for calibration")
    p.add_argument("--calib-stride", type=int, help="every n-th valid init for calibration")
    p.add_argument("--components", default=",".join(COMPONENTS),
                   help="bundle components to build (comma list of ensemble, gp, baselines)")
    p.add_argument("--only-components", metavar="LIST",
                   help="add these components (gp, baselines) to the existing bundle OUT")
    p.add_argument("--recalibrate", action="store_true",
                   help="refit the calibration, validation metrics and check slice of the bundle "
                        "at --out with this version's forecaster (no training); "
                        "--calib-videos and --calib-stride replace the bundle's")
    p.add_argument("--max-epochs-this-run", type=int, help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_data_options(p, "the embedded synthetic ocean, --split auto, 10 leads from init 10; "
                        "with --recalibrate or --only-components, the bundle's own data")
    add_executor_args(p)
    p.set_defaults(func=run)


def dilation_list(text: str) -> tuple[int, ...]:
    """``1,2,4`` -> (1, 2, 4)."""
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"dilations are integers like 1,2,4, got {text!r}") \
            from None


def parse_components(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = sorted(set(names) - set(COMPONENTS))
    if unknown:
        raise ValueError(f"unknown components {unknown}; choose from {list(COMPONENTS)}")
    return names


def default_out(preset_name: str, now: dt.datetime | None = None) -> Path:
    """A new bundle folder under ``runs/`` named by the preset and the UTC time, numbered
    (``-2``, ``-3``, ...) when that name is taken."""
    stamp = (now or dt.datetime.now(dt.UTC)).strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"bundle-{preset_name}-{stamp}"
    out, n = base, 1
    while out.exists() or out.with_name(out.name + ".partial").exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def output_folder(args) -> Path:
    """The bundle folder this command writes: ``--out``, or a new one (``default_out``) for a
    fresh training; ValueError when an option that works on an existing bundle lacks it."""
    if args.out is not None:
        return args.out
    for option, given in (("--recalibrate", args.recalibrate),
                          ("--only-components", args.only_components),
                          ("--resume", args.resume)):
        if given:
            raise ValueError(f"{option} works on an existing bundle: name it with --out BUNDLE")
    out = default_out(args.preset)
    print(f"oceanlab train: writing a new bundle {out} (--out names another)", file=sys.stderr)
    return out


def run(args) -> int:
    executor = executor_from_args(args)  # a bad option or an unreachable scheduler fails fast
    args.out = output_folder(args)
    run_ = Run(out=args.out, checkpoint_dir=args.checkpoint, resume=args.resume,
               device=args.device, threads=args.threads,
               max_epochs_this_run=args.max_epochs_this_run, progress=not args.quiet,
               executor=executor, precision=args.precision, force=args.force)
    if not (args.recalibrate or args.only_components):
        run_.check_output()  # before reading the data
    spec = spec_from_args(args)
    if args.recalibrate or args.only_components:
        # the bundle's own data unless a source is named
        named = args.data is not None or args.synthetic_seed is not None
        ocean = spec.open(progress=not args.quiet) if named else None
    else:
        ocean = spec.open(progress=not args.quiet)
        print(f"data: {spec.describe()}; {spec.split_summary(ocean)}", file=sys.stderr)
    if args.recalibrate:
        path = recalibrate(args.out, ocean, command=command_line(args),
                           calib_videos=args.calib_videos, calib_stride=args.calib_stride)
        print(f"recalibrated {path}")
        return 0
    if args.only_components:
        path = add_components(args.out, ocean, parse_components(args.only_components),
                              command=command_line(args))
        print(f"added {args.only_components} to {path}")
        return 0
    config = preset(args.preset, arch=args.arch, seed=args.seed, members=args.members,
                    member_groups=args.member_groups,
                    filters=None if args.filters is None else (args.filters,) * 3,
                    objective=args.objective, epochs=args.epochs,
                    member_minutes=args.minutes, lr=args.lr, hidden=args.hidden,
                    blocks=args.blocks, next_frame_epochs=args.next_frame_epochs,
                    steps_per_epoch=args.steps_per_epoch, residual_epochs=args.residual_epochs,
                    residual_steps_per_epoch=args.residual_steps_per_epoch, batch=args.batch,
                    window=args.window, warmup=args.warmup, crop=args.crop,
                    calib_videos=args.calib_videos, calib_stride=args.calib_stride,
                    select_every=args.select_every, select_starts=args.select_starts,
                    sst_gain=args.sst_gain, leads=spec.leads,
                    advect=None if args.head is None else args.head == "advect",
                    lead_residual=args.lead_residual, residual_target=args.residual_target,
                    dilations=args.dilations)
    components = tuple(c for c in parse_components(args.components) if c != "ensemble")
    try:
        path = train_ensemble(ocean, config, run_, spec, components,
                              command=command_line(args))
    except Stopped as stop:
        print(f"oceanlab train: {stop} --out {run_.out} (checkpoint {run_.checkpoint})",
              file=sys.stderr)
        return 3
    print(f"wrote {path}")
    return 0
