"""Member selection: each member keeps the weights of its best check on fixed validation
rollouts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from oceanlab.data.videos import spread_indices
from oceanlab.training.calibration import calibration_videos
from oceanlab.training.config import TrainConfig
from oceanlab.training.losses import member_mse
from oceanlab.training.runtime import Precision
from oceanlab.training.windows import SplitArrays, Windows, lead_forecasts, warmup_of


def selection_videos(n_videos: int, n: int, calib_videos: int) -> list[int]:
    """The member-selection videos among a validation split of ``n_videos``: ``n`` spread over
    the videos outside the even spread of ``calib_videos`` calibration videos
    (``calibration_videos`` with no selection yet), which leaves selection at least one, so
    calibration keeps that spread wherever it fits and selection and calibration never share
    a video."""
    if n_videos < 2:
        raise ValueError(f"member selection needs a validation video apart from calibration's, "
                         f"and the split has {n_videos}: train with --select-every 0, or cut "
                         "more videos (--split)")
    reserved = set(calibration_videos(n_videos, min(calib_videos, n_videos - 1)))
    free = [i for i in range(n_videos) if i not in reserved]
    return [free[i] for i in spread_indices(len(free), n)]


def selection_windows(data: SplitArrays, context: int, leads: int, clock: bool,
                      starts: int = 2) -> Windows:
    """Fixed one-member windows of whole frames, ``context + leads`` long, ``starts`` evenly
    spaced starts per video of ``data``."""
    length = context + leads
    if data.frames.shape[1] < length:
        raise ValueError(f"member selection needs videos of at least {length} frames "
                         f"({context} of context + {leads} leads), got "
                         f"{data.frames.shape[1]}")
    firsts = np.linspace(0, data.frames.shape[1] - length, starts).round().astype(int)
    rows = [(v, t) for v in range(len(data.frames)) for t in firsts]
    frames = np.stack([data.frames[v, t:t + length] for v, t in rows])[:, :, None]
    water = np.stack([data.water[v] for v, _ in rows])[:, None]
    clocks = np.stack([data.clock[v, t:t + length] for v, t in rows])[:, :, None]
    return Windows(torch.from_numpy(frames), torch.from_numpy(water),
                   torch.from_numpy(clocks) if clock else None)


def rollout_scores(net: nn.Module, win: Windows, context: int,
                   precision: Precision) -> np.ndarray:
    """Per member (B,): MSE over water (normalised units^2) of leads 1..L of rollouts after
    the first ``context`` true frames of the one-member windows ``win``."""
    many = win.members(net.config.members)
    with torch.no_grad(), precision.autocast():
        preds, targets = lead_forecasts(net, many, context)
    return member_mse(preds, targets, many.water[:, None]).cpu().numpy().astype(np.float64)


@dataclass
class Selection:
    """Each member's best weights by ``rollout_scores`` on fixed validation ``windows`` after
    ``context`` true frames (the forecaster's context), checked every ``every`` epochs and after
    the last: member ``b`` ends with the weights of its best check (early stopping without
    stopping: a member that diverges late keeps its best)."""

    windows: Windows
    context: int
    every: int
    score: np.ndarray  # (B,) best score so far; inf before the first check
    epoch: np.ndarray  # (B,) the epoch of that check; -1 before the first check
    best: dict[str, torch.Tensor]  # a state dict of the net holding each member's best weights

    @classmethod
    def start(cls, net: nn.Module, windows: Windows, context: int, every: int) -> Selection:
        b = net.config.members
        return cls(windows, context, every, np.full(b, np.inf), np.full(b, -1, np.int64),
                   {k: v.detach().clone() for k, v in net.state_dict().items()})

    def due(self, epoch: int, epochs: int) -> bool:
        return (epoch + 1) % self.every == 0 or epoch + 1 == epochs

    def check(self, net: nn.Module, epoch: int, precision: Precision) -> np.ndarray:
        """Score the members now; keep the weights of those that improved. Returns the scores."""
        scores = rollout_scores(net, self.windows, self.context, precision)
        better = scores < self.score  # a NaN (diverged) score never wins
        b = len(scores)
        for k, value in net.state_dict().items():
            for m in np.flatnonzero(better):  # parameters are member-major on their first axis
                self.best[k].chunk(b, 0)[m].copy_(value.detach().chunk(b, 0)[m])
        self.score = np.where(better, scores, self.score)
        self.epoch = np.where(better, epoch, self.epoch)
        return scores

    def state_dict(self) -> dict:
        return {"score": torch.from_numpy(self.score.copy()),
                "epoch": torch.from_numpy(self.epoch.copy()), "best": self.best}

    def load_state_dict(self, state: dict) -> None:
        self.score = state["score"].numpy().astype(np.float64)
        self.epoch = state["epoch"].numpy().astype(np.int64)
        self.best = {k: v.clone() for k, v in state["best"].items()}

    def summary(self) -> dict:
        """For the manifest: the context, and the epoch (0-based) and score of each member's best
        check."""
        return {"every": self.every, "context": self.context, "epoch": self.epoch.tolist(),
                "rollout_mse": [round(float(x), 9) for x in self.score]}


def member_selection(config: TrainConfig, net: nn.Module, select_data: SplitArrays | None,
                     device: torch.device) -> Selection | None:
    """The ``Selection`` of ``net``'s members on ``select_data`` (None when not selecting)."""
    if not config.select_every:
        return None
    if select_data is None:
        raise ValueError("select_every needs validation videos (select_data)")
    context = warmup_of(config)  # the forecaster's context
    windows = selection_windows(select_data, context, config.leads, config.clock,
                                config.select_starts).to(device)
    return Selection.start(net, windows, context, config.select_every)
