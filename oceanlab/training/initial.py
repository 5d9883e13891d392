"""Where a run starts, from its seed alone: each member's resample of Training Set A and
initial weights, and the residual net's initial weights."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
from torch import nn

from oceanlab.models.archs import build_net
from oceanlab.models.member_groups import join_members
from oceanlab.training.config import TrainConfig


def resamples(config: TrainConfig, n_videos: int) -> np.ndarray:
    """(member, video) indices: each member's videos of Training Set A, without replacement."""
    rng = np.random.default_rng([config.seed, 1])
    size = max(1, round(config.resample_fraction * n_videos))
    return np.stack([np.sort(rng.choice(n_videos, size, replace=False))
                     for _ in range(config.members)])


def stream_seed(*key: int) -> int:
    """A torch seed for the random stream named by ``key``."""
    return int(np.random.SeedSequence(list(key)).generate_state(1)[0])


def initial_members(config: TrainConfig, first: int, stop: int) -> nn.Module:
    """Members ``first..stop-1`` at their initial weights, as one net of the config's family
    (``arch``); member ``b``'s weights
    depend on ``(config.seed, b)`` only. The global torch random state is left as it was."""
    single = dataclasses.replace(config.member_net(), members=1)
    nets = []
    for b in range(first, stop):
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(stream_seed(config.seed, 3, b))
            nets.append(build_net(single))
    return join_members(nets)


def initial_residual(config: TrainConfig) -> nn.Module:
    """The residual net at its initial weights, its output near a small variance."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(stream_seed(config.seed, 4))
        residual = build_net(config.residual_net())
    with torch.no_grad():
        residual.head.bias.fill_(math.log(1e-4))
    return residual
