"""Training windows: a split as arrays, random windows drawn from it, and the forecasts of any
member family over windows (normalised units throughout)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from oceanlab.data.videos import Normaliser, VideoSet
from oceanlab.models.convlstm import ConvLSTMNet, clock_features, stack_inputs, with_lead
from oceanlab.models.direct import DirectNet
from oceanlab.models.ensemble import trained_context
from oceanlab.training.config import TrainConfig


@dataclass
class SplitArrays:
    """One split as arrays: frames (video, time, y, x) normalised, land 0; water (video, y, x);
    clock (video, time, 4) from ``clock_features``."""

    frames: np.ndarray
    water: np.ndarray
    clock: np.ndarray

    @classmethod
    def of(cls, videos: VideoSet, normaliser: Normaliser) -> SplitArrays:
        clock = np.stack([clock_features(videos[i].times) for i in range(len(videos))])
        return cls(normaliser.transform(videos.frames()), videos.masks().astype(np.float32),
                   clock)


@dataclass
class Windows:
    """A batch of training windows: frames (N, T, B, Y, X), water (N, B, Y, X), clock
    (N, T, B, 4) or None, as float32 tensors."""

    frames: torch.Tensor
    water: torch.Tensor
    clock: torch.Tensor | None

    def to(self, device) -> Windows:
        return Windows(self.frames.to(device), self.water.to(device),
                       None if self.clock is None else self.clock.to(device))

    def members(self, b: int) -> Windows:
        """The same windows for ``b`` members (from windows of one member)."""
        return Windows(self.frames.expand(-1, -1, b, -1, -1), self.water.expand(-1, b, -1, -1),
                       None if self.clock is None else self.clock.expand(-1, -1, b, -1))


def window_streams(seed: int, stage_index: int, epoch: int,
                   members: range) -> list[np.random.Generator]:
    """One random stream of training windows per member (of one stage and epoch)."""
    return [np.random.default_rng([seed, 2, stage_index, epoch, b]) for b in members]


def sample_windows(rngs: list[np.random.Generator], data: SplitArrays, choices: np.ndarray,
                   batch: int, length: int, crop: int, clock: bool) -> Windows:
    """Random windows of ``length`` frames: member ``b`` draws, from its own ``rngs[b]``,
    ``batch`` videos from ``choices[b]``, a random start and a random ``crop`` x ``crop`` square
    (0: whole frames)."""
    n_members = choices.shape[0]
    _, n_time, ny, nx = data.frames.shape
    size_y, size_x = (min(crop, ny), min(crop, nx)) if crop else (ny, nx)
    frames = np.empty((batch, length, n_members, size_y, size_x), np.float32)
    water = np.empty((batch, n_members, size_y, size_x), np.float32)
    clocks = np.empty((batch, length, n_members, data.clock.shape[-1]), np.float32)
    for b, rng in zip(range(n_members), rngs, strict=True):
        for n in range(batch):
            v = rng.choice(choices[b])
            t0 = rng.integers(0, n_time - length + 1)
            y0, x0 = rng.integers(0, ny - size_y + 1), rng.integers(0, nx - size_x + 1)
            frames[n, :, b] = data.frames[v, t0:t0 + length, y0:y0 + size_y, x0:x0 + size_x]
            water[n, b] = data.water[v, y0:y0 + size_y, x0:x0 + size_x]
            clocks[n, :, b] = data.clock[v, t0:t0 + length]
    return Windows(torch.from_numpy(frames), torch.from_numpy(water),
                   torch.from_numpy(clocks) if clock else None)


def unroll(net: ConvLSTMNet, win: Windows, warmup: int,
           feed: torch.Tensor | None = None) -> torch.Tensor:
    """Predictions of frames 1..T-1 of the windows (N, T-1, B, Y, X), float32.

    Inputs ``0..warmup-1`` are true frames; from then on the input for step s is the net's own
    prediction of frame s, or ``feed[:, s - 1]`` when ``feed`` (N, T-1, B, Y, X) is given.
    A net with a lead channel is told the lead of each output: 1 after a true frame, then
    ``s - warmup + 2``. Under autocast the net's outputs are cast back to float32 at every step.
    """
    def clock(a, b):
        return None if win.clock is None else win.clock[:, a:b]
    preds, state = net(with_lead(stack_inputs(win.frames[:, :warmup], win.water,
                                              clock(0, warmup)), net, 1))
    outs = [preds.float()]
    for s in range(warmup, win.frames.shape[1] - 1):
        last = outs[-1][:, -1:] if feed is None else feed[:, s - 1:s]
        out, state = net(with_lead(stack_inputs(last, win.water, clock(s, s + 1)), net,
                                   s - warmup + 2), state)
        outs.append(out.float())
    return torch.cat(outs, 1)


def direct_forecasts(net: DirectNet, win: Windows, feed: torch.Tensor | None = None
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """Forecasts and targets (N, I * L, B, Y, X), float32, of every init of the windows with
    the net's K frames up to it and its L leads after (I of them, init-major: init ``i``'s
    lead ``k`` at ``i * L + k - 1``). ``feed`` (N, I * L, B, Y, X), in the same order, is the
    fed net's forecast input."""
    k, leads = net.config.context, net.config.leads
    n, t, b, ny, nx = win.frames.shape
    inits = range(k - 1, t - leads)  # the last true frame of each forecast
    if not inits:
        raise ValueError(f"windows of {t} frames hold no forecast of {k} frames in and "
                         f"{leads} leads out")
    frames = torch.cat([win.frames[:, i - k + 1:i + 1] for i in inits])  # (I * N, K, B, Y, X)
    clock = None if win.clock is None else torch.cat([win.clock[:, i] for i in inits])
    fed = None if feed is None else (feed.reshape(n, len(inits), leads, *feed.shape[2:])
                                     .transpose(0, 1).reshape(-1, leads, *feed.shape[2:]))
    out = net(frames, win.water.repeat(len(inits), 1, 1, 1), clock, fed).float()
    preds = out.reshape(len(inits), n, leads, b, ny, nx).transpose(0, 1)
    targets = torch.stack([win.frames[:, i + 1:i + 1 + leads] for i in inits], 1)
    return preds.reshape(n, -1, b, ny, nx), targets.reshape(n, -1, b, ny, nx)


def window_forecasts(net: nn.Module, win: Windows, warmup: int,
                     feed: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The training forecasts of any family and their targets, (N, S, B, Y, X) each: a
    ConvLSTM's predictions of frames 1..T-1 (``unroll`` after ``warmup`` true frames), a
    direct net's ``direct_forecasts``. ``feed`` matches the forecasts (None: none)."""
    if isinstance(net, DirectNet):
        return direct_forecasts(net, win, feed)
    return unroll(net, win, warmup, feed), win.frames[:, 1:]


def lead_forecasts(net: nn.Module, win: Windows, context: int
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """Forecasts and targets (N, S, B, Y, X) of the frames after the first ``context`` true
    frames of the windows, as a forecast from that init makes them: a ConvLSTM rolled out, a
    direct net's ``direct_forecasts`` (one init for windows of ``context`` + L frames)."""
    if isinstance(net, DirectNet):
        return direct_forecasts(net, win)
    return unroll(net, win, context)[:, context - 1:], win.frames[:, context:]


def warmup_of(config: TrainConfig, epoch: int | None = None) -> int:
    """True input frames per window: all but the last in the first ``next_frame_epochs`` epochs
    of a rollout run, else the frames the forecaster will use (``trained_context``)."""
    if epoch is not None and epoch < config.next_frame_epochs:
        return config.window - 1
    return trained_context(config.to_dict())
