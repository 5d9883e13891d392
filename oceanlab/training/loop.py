"""The epoch loop of one training stage: optimiser steps on random windows under a cosine
learning rate, selection checks, and a hook after every epoch."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from oceanlab.training.config import TrainConfig
from oceanlab.training.runtime import Precision
from oceanlab.training.selection import Selection
from oceanlab.training.windows import SplitArrays, Windows, sample_windows, window_streams


def cosine_lr(config: TrainConfig, fraction: float) -> float:
    """The learning rate ``fraction`` (0..1) through a schedule: cosine from ``config.lr``
    down to a tenth of it."""
    return config.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, fraction))))


def budget_seconds(stage_index: int, config: TrainConfig) -> float:
    """The wall-time budget (s) of a stage: ``config.member_minutes`` for the members (stage
    0), none (0) for the residual net."""
    return 60.0 * config.member_minutes if stage_index == 0 else 0.0


def schedule_fraction(epoch: int, epochs: int, spent: float, budget: float) -> float:
    """How far through its schedule a stage is at the start of ``epoch`` of ``epochs`` after
    ``spent`` seconds of a ``budget`` (0: no budget): the further of the two."""
    by_epochs = epoch / max(1, epochs)
    return max(by_epochs, spent / budget) if budget > 0 else by_epochs


def stage_finished(done: int, epochs: int, spent: float, budget: float) -> bool:
    """Whether a stage that has trained ``done`` of ``epochs`` epochs in ``spent`` seconds of
    a ``budget`` (0: none) is over."""
    return done >= epochs or (budget > 0 and spent >= budget)


@dataclass
class Stage:
    """A training loop: ``epochs`` epochs of ``steps`` optimiser steps of ``net`` on windows of
    ``data`` for ``members`` (global indices; their rows of videos are ``choices``).
    ``loss(windows, epoch)`` is summed over the members."""

    name: str
    index: int  # 0 members, 1 residual: names the windows' random streams
    net: nn.Module  # the members' or the residual net, of any family
    opt: torch.optim.Optimizer
    scaler: torch.amp.GradScaler
    epochs: int
    steps: int
    data: SplitArrays
    choices: np.ndarray
    members: range
    loss: Callable[[Windows, int], torch.Tensor]
    selection: Selection | None = None


def train_epochs(stage: Stage, config: TrainConfig, start: int, stop: int, device: torch.device,
                 precision: Precision, progress: bool,
                 after_epoch: Callable[[int, float, float], None], spent: float = 0.0) -> None:
    """Epochs ``start..stop-1`` of ``stage``, fewer when its wall-time budget
    (``budget_seconds``) runs out, ``spent`` seconds of it having gone before ``start``;
    ``after_epoch(epoch, mean loss per member, seconds)`` after each (it writes the
    checkpoint)."""
    budget = budget_seconds(stage.index, config)
    stage.net.train()
    for epoch in range(start, stop):
        if stage_finished(epoch, stage.epochs, spent, budget):
            return
        started = time.perf_counter()
        rngs = window_streams(config.seed, stage.index, epoch, stage.members)
        for group in stage.opt.param_groups:
            group["lr"] = cosine_lr(config, schedule_fraction(epoch, stage.epochs, spent, budget))
        bar = tqdm(range(stage.steps), desc=f"{stage.name} epoch {epoch + 1}/{stage.epochs}",
                   disable=not progress, file=sys.stderr, leave=False)
        losses = []
        for _ in bar:
            win = sample_windows(rngs, stage.data, stage.choices, config.batch, config.window,
                                 config.crop, config.clock).to(device)
            with precision.autocast():
                loss = stage.loss(win, epoch)
            stage.opt.zero_grad(set_to_none=True)
            stage.scaler.scale(loss).backward()
            stage.scaler.step(stage.opt)
            stage.scaler.update()
            losses.append(loss.item() / len(stage.members))
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.3g}")
        bar.close()
        mean_loss = float(np.mean(losses))
        last = stage_finished(epoch + 1, stage.epochs, spent + time.perf_counter() - started,
                              budget)
        checked = ""
        if stage.selection is not None and (stage.selection.due(epoch, stage.epochs) or last):
            scores = stage.selection.check(stage.net, epoch, precision)
            stage.net.train()
            checked = ", validation rollout MSE " + " ".join(f"{x:.3g}" for x in scores)
        if progress:
            print(f"{stage.name} epoch {epoch + 1}/{stage.epochs}: loss {mean_loss:.4g}"
                  f"{checked} ({time.perf_counter() - started:.0f} s)", file=sys.stderr)
        seconds = time.perf_counter() - started
        spent += seconds
        after_epoch(epoch, mean_loss, seconds)
