"""Where and how a run computes: the ``Run`` options, the device and the autocast precision."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch

from oceanlab.training.config import TrainConfig

CHECKPOINT = "checkpoint.pt"
PRECISIONS = ("auto", "fp32", "bf16", "fp16")


class Stopped(Exception):
    """Raised when ``max_epochs_this_run`` is reached; the checkpoint holds the progress."""


@dataclass
class Run:
    """Where and how a run reads, writes and computes. ``max_epochs_this_run`` stops early
    (tests, budgets). ``executor``: ``run_units`` options for the member groups (``{}``: this
    process). ``precision``: autocast of the nets' forward passes in training, one of
    ``PRECISIONS`` ("auto": bf16 on CUDA where supported, else fp16; fp32 on CPU).
    ``out`` must not exist unless ``resume`` continues its own run (its checkpoint is there)
    or ``force`` replaces it (``check_output``)."""

    out: Path
    checkpoint_dir: Path | None = None
    resume: bool = False
    device: str = "auto"
    threads: int = 2
    max_epochs_this_run: int | None = None
    progress: bool = True
    on_epoch: Callable[[str, int, float], None] | None = None
    executor: dict = field(default_factory=dict)
    precision: str = "auto"
    force: bool = False

    def check_output(self) -> None:
        """ValueError unless this run may write ``out``: a new folder, the bundle of the
        interrupted run ``resume`` continues (its checkpoint exists), or any with ``force``."""
        out = Path(self.out)
        if self.force or not out.exists():
            return
        if self.resume and self.checkpoint.is_file():
            return
        if self.resume:
            raise ValueError(f"{out} exists and there is no checkpoint {self.checkpoint} to "
                             "resume: its run finished; --force retrains over it, or choose "
                             "another --out")
        raise ValueError(f"{out} exists and training never overwrites it: choose another "
                         "--out, or --force to replace it")

    @property
    def checkpoint(self) -> Path:
        folder = self.checkpoint_dir or self.out.with_name(self.out.name + ".partial")
        return Path(folder) / CHECKPOINT

    def group_checkpoint(self, first: int, stop: int) -> Path:
        """The checkpoint of member group ``[first, stop)`` (next to ``checkpoint``)."""
        return self.checkpoint.with_name(f"members-{first:03d}-{stop:03d}.pt")

    @property
    def in_process(self) -> bool:
        """Whether ``executor`` runs units in this process (local, 1 worker)."""
        return (self.executor.get("executor", "local") == "local"
                and self.executor.get("workers", 1) == 1)

    def groups_as_units(self, config: TrainConfig) -> bool:
        """Members train as group units with group checkpoints when there are several groups
        or an executor other than this process; else in this process with ``checkpoint``."""
        return config.member_groups > 1 or not self.in_process


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {name!r}: no CUDA device here (use --device auto or cpu)")
    return device


@dataclass(frozen=True)
class Precision:
    """Autocast of the nets' forward passes on ``device_type``; ``dtype`` None: float32.

    Under autocast only the convolutions run in ``dtype``: the cell states, gates and
    predictions of ``ConvLSTMNet`` stay float32 (float32 peephole weights and states promote
    them), ``unroll`` returns float32, and the losses are float32.
    """

    device_type: str
    dtype: torch.dtype | None

    @property
    def name(self) -> str:
        return {None: "fp32", torch.bfloat16: "bf16", torch.float16: "fp16"}[self.dtype]

    def autocast(self):
        if self.dtype is None:
            return contextlib.nullcontext()
        return torch.autocast(self.device_type, dtype=self.dtype)

    def scaler(self) -> torch.amp.GradScaler:
        """Loss scaling against fp16 gradient underflow; a pass-through for fp32 and bf16."""
        return torch.amp.GradScaler(self.device_type, enabled=self.dtype == torch.float16)


def pick_precision(name: str, device: torch.device) -> Precision:
    """The ``Precision`` a ``Run.precision`` name means on ``device``."""
    if name not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {name!r}")
    if name == "auto":
        name = "fp32" if device.type != "cuda" else (
            "bf16" if torch.cuda.is_bf16_supported() else "fp16")
    dtype = {"fp32": None, "bf16": torch.bfloat16, "fp16": torch.float16}[name]
    return Precision(device.type, dtype)
