"""Training of the bootstrap ensemble, its residual-variance net and its per-lead calibration.

Stages (each resumable from a checkpoint written after every epoch):

1. members: B ConvLSTMs in ``member_groups`` contiguous groups, each group one vectorised
   (grouped) net; groups are independent units of work (``oceanlab.executor``), joined into
   one B-member net afterwards. Member ``b``'s training depends only on ``(seed, b)``: its
   initial weights, its resample (without replacement) of Training Set A, its own random
   stream of windows, and its own masked MSE (the loss is the sum over members), so results do
   not depend on the grouping nor on the executor. Objective ``"next-frame"`` (the paper: MSE
   of one-step predictions, all inputs true frames) or ``"rollout"`` (``warmup`` true frames,
   then the rest of the window fed with the member's own predictions; MSE over all; optionally
   after ``next_frame_epochs`` of next-frame training as a warm start). With ``select_every``,
   each member's rollouts on fixed validation windows are scored every few epochs and the
   member keeps the weights of its best check (``Selection``).
2. residual: one ConvLSTM on Training Set B predicting ln s^2 with the paper's loss
   0.5 * mean(ln s^2 + r^2 / s^2), r^2 = max((t - y)^2 - s_model^2, 0) from the frozen members
   over the same windows (with ``"rollout"`` the residual net is fed the ensemble mean past the
   warm-up, exactly as at forecast time).
3. calibration: per-lead factor c_k = the 68.27% quantile of |error| / std over validation cells.

An epoch is ``steps_per_epoch`` optimiser steps on random windows (time windows, optionally
spatial crops: the nets are fully convolutional). Everything is in normalised units. On CUDA the
convolutions may run in bf16/fp16 (``Run.precision``); recurrent cell states, losses and saved
weights stay float32.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import hashlib
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from oceanlab.data.videos import Normaliser, SplitConfig, VideoSet, make_splits
from oceanlab.evaluate import bundle_split_config, spread_indices
from oceanlab.executor import ProgressBar, Unit, run_units
from oceanlab.forecast import valid_inits
from oceanlab.models.convlstm import (
    ConvLSTMConfig,
    ConvLSTMNet,
    clock_features,
    float32_arrays,
    stack_inputs,
)
from oceanlab.models.ensemble import (
    EnsembleForecaster,
    from_component,
    residual_variance,
    spread,
    to_component,
    trained_context,
)
from oceanlab.models.member_groups import group_bounds, join_members
from oceanlab.registry import BundleError, load_bundle, save_bundle

OBJECTIVES = ("next-frame", "rollout")
COVERAGE_68 = 0.6826894921370859  # P(|Z| <= 1)
CHECKPOINT = "checkpoint.pt"


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (architecture, data sampling, schedule)."""

    members: int = 8
    filters: tuple[int, ...] = (8, 8, 8)
    kernel: int = 3
    head_time: int = 2
    delta: bool = True  # predict the change from the last frame
    clock: bool = True  # hour-of-day and day-of-year input channels
    objective: str = "rollout"
    next_frame_epochs: int = 0  # rollout: first member epochs on next-frame MSE (a warm start)
    epochs: int = 10
    steps_per_epoch: int = 60
    batch: int = 4  # windows per member per step
    window: int = 20  # frames per window (next-frame: T-1 one-step targets)
    warmup: int = 10  # rollout: true frames before the member's own predictions take over
    crop: int = 32  # spatial crop (0: whole frames)
    lr: float = 2e-3
    residual_epochs: int = 4
    residual_steps_per_epoch: int = 40
    resample_fraction: float = 5 / 8  # the paper's "50 of 80" videos per member
    leads: int = 10
    calib_videos: int = 16  # validation videos used for calibration and metrics
    calib_stride: int = 9  # every n-th valid init of those videos (coprime with 4 frames a day)
    seed: int = 0
    member_groups: int = 1  # contiguous groups of members, each trained as one unit of work
    select_every: int = 0  # keep each member's best check on validation rollouts (0: the last)
    select_videos: int = 8  # validation videos of those checks (none of the calibration ones)
    select_starts: int = 2  # evenly spaced rollout windows per selection video
    sst_gain: float = 1.0  # the nets see (sst - sst_offset) * sst_gain (normalised units)
    sst_offset: float = 0.0

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.objective == "rollout" and not 1 <= self.warmup < self.window - 1:
            raise ValueError(f"rollout needs 1 <= warmup < window - 1, got {self.warmup}, "
                             f"{self.window}")
        if self.members < 2:
            raise ValueError("the bootstrap ensemble needs at least 2 members")
        group_bounds(self.members, self.member_groups)  # raises for a bad number of groups
        if self.calib_videos < 1 or self.calib_stride < 1:
            raise ValueError(f"calib_videos and calib_stride must be >= 1, got "
                             f"{self.calib_videos}, {self.calib_stride}")
        if self.select_every < 0 or self.select_videos < 1 or self.select_starts < 1:
            raise ValueError(f"select_every must be >= 0, select_videos and select_starts >= 1, "
                             f"got {self.select_every}, {self.select_videos}, "
                             f"{self.select_starts}")

    def member_net(self) -> ConvLSTMConfig:
        return ConvLSTMConfig(clock=self.clock, filters=tuple(self.filters), kernel=self.kernel,
                              head_time=self.head_time, delta=self.delta, members=self.members,
                              sst_gain=self.sst_gain, sst_offset=self.sst_offset)

    def residual_net(self) -> ConvLSTMConfig:
        return ConvLSTMConfig(clock=self.clock, filters=tuple(self.filters), kernel=self.kernel,
                              head_time=self.head_time, delta=False, members=1,
                              sst_gain=self.sst_gain, sst_offset=self.sst_offset)

    def groups(self) -> list[tuple[int, int]]:
        """Member ranges ``[b0, b1)`` of the member groups."""
        return group_bounds(self.members, self.member_groups)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        d["filters"] = tuple(d["filters"])
        return cls(**d)


PRESETS = {
    # 2 CPU cores, ~40 min with --workers 2: 4 members of 3x8 filters with clock inputs on 24x24
    # crops, in 2 groups (one per core); the SST channel enters as (sst - 0.5) * 10 (with the
    # plain [0, 1] SST, 80 epochs were 1.24x persistence at lead 10 on validation; with gains 5,
    # 10, 30: 0.87x, 0.86x, 0.88x); 20 epochs of next-frame MSE (a fast warm start: it learns the
    # diurnal cycle and short leads), then 340 epochs on rollouts (8 true frames, then 10 leads
    # of their own predictions), which is what improves the long leads; every 10 epochs each
    # member's validation rollouts (8 videos x 4 windows) are scored and it keeps its best
    # weights (long runs made some members diverge). Rollout training from scratch learned
    # nothing in a CPU budget; next-frame alone plateaus after ~8 epochs; 3x16 filters learned no
    # more per epoch than 3x8 at twice the time. Calibration takes every 9th init: a stride
    # coprime with the 4 frames a day sees every diurnal phase (every 10th saw only two).
    "cpu": TrainConfig(members=4, filters=(8, 8, 8), objective="rollout", next_frame_epochs=20,
                       epochs=360, steps_per_epoch=25, batch=4, window=18, warmup=8, crop=24,
                       lr=3e-3, residual_epochs=4, residual_steps_per_epoch=20, calib_videos=12,
                       calib_stride=9, member_groups=2, select_every=10, select_starts=4,
                       sst_gain=10.0, sst_offset=0.5),
    # The paper's schedule (GPU or cluster): 20 members, 300 epochs, residual 150, next-frame MSE;
    # an epoch of 62 steps x 8 windows x 30 frames is about one pass over a member's 75 videos.
    "paper": TrainConfig(members=20, filters=(16, 16, 16), objective="next-frame", clock=False,
                         epochs=300,
                         steps_per_epoch=62, batch=8, window=30, crop=0, lr=1e-3,
                         residual_epochs=150, residual_steps_per_epoch=100, calib_videos=80,
                         calib_stride=1),
}


def preset(name: str, **overrides) -> TrainConfig:
    """A named preset with some fields replaced (None values are ignored)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {sorted(PRESETS)}")
    return dataclasses.replace(PRESETS[name], **{k: v for k, v in overrides.items()
                                                 if v is not None})


# --- data ----------------------------------------------------------------------------------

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


# --- objectives ----------------------------------------------------------------------------

def unroll(net: ConvLSTMNet, win: Windows, warmup: int,
           feed: torch.Tensor | None = None) -> torch.Tensor:
    """Predictions of frames 1..T-1 of the windows (N, T-1, B, Y, X), float32.

    Inputs ``0..warmup-1`` are true frames; from then on the input for step s is the net's own
    prediction of frame s, or ``feed[:, s - 1]`` when ``feed`` (N, T-1, B, Y, X) is given.
    Under autocast the net's outputs are cast back to float32 at every step.
    """
    def clock(a, b):
        return None if win.clock is None else win.clock[:, a:b]
    preds, state = net(stack_inputs(win.frames[:, :warmup], win.water, clock(0, warmup)))
    outs = [preds.float()]
    for s in range(warmup, win.frames.shape[1] - 1):
        last = outs[-1][:, -1:] if feed is None else feed[:, s - 1:s]
        out, state = net(stack_inputs(last, win.water, clock(s, s + 1)), state)
        outs.append(out.float())
    return torch.cat(outs, 1)


def warmup_of(config: TrainConfig, epoch: int | None = None) -> int:
    """True input frames per window: all but the last in the first ``next_frame_epochs`` epochs
    of a rollout run, else the frames the forecaster will use (``trained_context``)."""
    if epoch is not None and epoch < config.next_frame_epochs:
        return config.window - 1
    return trained_context(config.to_dict())


def member_mse(preds: torch.Tensor, target: torch.Tensor, water: torch.Tensor) -> torch.Tensor:
    """Each member's MSE over its water cells (B,): preds, target (N, T, B, Y, X), water
    (N, 1, B, Y, X) float 0/1."""
    water = water.expand_as(preds)
    dims = (0, 1, 3, 4)
    return ((preds - target) ** 2 * water).sum(dims) / water.sum(dims).clamp_min(1.0)


def member_loss(net: ConvLSTMNet, win: Windows, config: TrainConfig,
                epoch: int | None = None) -> torch.Tensor:
    """Per member (B,): MSE over water cells of every prediction in its windows (module doc).
    Training minimises their sum, so each member's updates are those it would get alone."""
    preds = unroll(net, win, warmup_of(config, epoch))
    return member_mse(preds, win.frames[:, 1:], win.water[:, None])


def residual_loss(residual: ConvLSTMNet, members: ConvLSTMNet, win: Windows,
                  config: TrainConfig) -> torch.Tensor:
    """The paper's eq. 17 on one batch of one-member windows (frames (N, T, 1, Y, X))."""
    warmup = warmup_of(config)
    with torch.no_grad():
        member_preds = unroll(members, win.members(members.config.members), warmup)
        mean, model_var = spread(member_preds, dim=2)
        r2 = ((win.frames[:, 1:, 0] - mean) ** 2 - model_var).clamp_min(0.0)
    log_var = unroll(residual, win, warmup, feed=mean[:, :, None])[:, :, 0]
    s2 = residual_variance(log_var)
    per_cell = 0.5 * (torch.log(s2) + r2 / s2)
    weight = win.water.expand_as(per_cell)
    return (per_cell * weight).sum() / weight.sum().clamp_min(1.0)


# --- member selection ----------------------------------------------------------------------

def selection_videos(n_videos: int, n: int, calibration: list[int]) -> list[int]:
    """``n`` videos spread over those of ``n_videos`` not in ``calibration``."""
    used = set(calibration)
    free = [i for i in range(n_videos) if i not in used] or list(range(n_videos))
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


def rollout_scores(net: ConvLSTMNet, win: Windows, context: int,
                   precision: Precision) -> np.ndarray:
    """Per member (B,): MSE over water (normalised units^2) of leads 1..L of rollouts after
    the first ``context`` true frames of the one-member windows ``win``."""
    many = win.members(net.config.members)
    with torch.no_grad(), precision.autocast():
        preds = unroll(net, many, context)[:, context - 1:]
    return member_mse(preds, many.frames[:, context:],
                      many.water[:, None]).cpu().numpy().astype(np.float64)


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
    def start(cls, net: ConvLSTMNet, windows: Windows, context: int, every: int) -> Selection:
        b = net.config.members
        return cls(windows, context, every, np.full(b, np.inf), np.full(b, -1, np.int64),
                   {k: v.detach().clone() for k, v in net.state_dict().items()})

    def due(self, epoch: int, epochs: int) -> bool:
        return (epoch + 1) % self.every == 0 or epoch + 1 == epochs

    def check(self, net: ConvLSTMNet, epoch: int, precision: Precision) -> np.ndarray:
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


# --- evaluation and calibration ------------------------------------------------------------

def evaluation_inits(n_frames: int, leads: int, stride: int) -> np.ndarray:
    return valid_inits(n_frames, leads)[::stride]


def forecast_errors(forecaster: EnsembleForecaster, videos: VideoSet, video_ids, inits,
                    leads: int) -> dict[str, list[np.ndarray]]:
    """Per video: errors, raw std and persistence errors over water cells, each (lead, cell)."""
    out = {"err": [], "std": [], "persistence": []}
    for v in video_ids:
        video = videos[int(v)]
        fc = forecaster.forecast(video, inits, leads)
        truth = np.stack([video.frames[inits + k] for k in range(1, leads + 1)], 1)
        last = video.frames[inits][:, None]
        water = video.mask
        out["err"].append((fc.mean - truth)[:, :, water].transpose(1, 0, 2).reshape(leads, -1))
        out["std"].append(fc.std[:, :, water].transpose(1, 0, 2).reshape(leads, -1))
        out["persistence"].append((last - truth)[:, :, water].transpose(1, 0, 2)
                                  .reshape(leads, -1))
    return out


def calibrate(err: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Per-lead factor c_k: the 68.27% quantile of |err| / std (both (lead, cell))."""
    return np.quantile(np.abs(err) / std, COVERAGE_68, axis=1).astype(np.float32)


def skill(err: np.ndarray, std: np.ndarray, persistence: np.ndarray,
          factors: np.ndarray) -> dict[str, list[float]]:
    """RMSE, PICP (raw and with ``factors``) and persistence RMSE per lead (arrays (lead, cell))."""
    def rounded(a):
        return [round(float(x), 6) for x in a]
    return {"rmse": rounded(np.sqrt(np.mean(err ** 2, 1))),
            "picp_raw": rounded(np.mean(np.abs(err) <= std, 1)),
            "picp_calibrated": rounded(np.mean(np.abs(err) <= std * factors[:, None], 1)),
            "persistence_rmse": rounded(np.sqrt(np.mean(persistence ** 2, 1)))}


def slice_rmse(forecaster, videos: list, inits: np.ndarray, leads: int) -> np.ndarray:
    """RMSE per lead (float64, degC) of ``forecaster`` over ``videos`` x ``inits``, water only."""
    squares = []
    for video in videos:
        fc = forecaster.forecast(video, inits, leads)
        truth = np.stack([video.frames[inits + k] for k in range(1, leads + 1)], 1)
        squares.append(((fc.mean - truth)[:, :, video.mask].astype(np.float64) ** 2)
                       .transpose(1, 0, 2).reshape(leads, -1))
    return np.sqrt(np.concatenate(squares, 1).mean(1))


def frames_digest(videos: list) -> str:
    """SHA-256 of the videos' frames: proves a check runs on the same data."""
    digest = hashlib.sha256()
    for video in videos:
        digest.update(np.ascontiguousarray(video.frames, dtype=np.float32).tobytes())
    return digest.hexdigest()


def check_slice(forecaster: EnsembleForecaster, videos: VideoSet, leads: int) -> dict:
    """A small, recomputable slice of the validation split: two videos of its first region
    (first and last of that region), two inits each, and the ensemble's RMSE on exactly that."""
    same_region = np.flatnonzero(videos.region_index == videos.region_index[0])
    chosen = [videos[int(i)] for i in np.unique(same_region[[0, -1]])]
    inits = valid_inits(videos.length, leads)[[0, -1]]
    rmse = slice_rmse(forecaster, chosen, inits, leads)
    return {"split": "val", "region": chosen[0].region,
            "region_index": int(videos.region_index[0]),
            "starts": [int(v.start) for v in chosen], "length": int(videos.length),
            "inits": inits.tolist(), "leads": leads, "model": forecaster.name,
            "frames_sha256": frames_digest(chosen),
            "rmse_lead_1": float(rmse[0]), "rmse_lead_last": float(rmse[-1])}


# --- checkpoints ---------------------------------------------------------------------------

def save_checkpoint(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def load_checkpoint(path: Path, config: TrainConfig) -> dict:
    payload = torch.load(path, weights_only=True, map_location="cpu")
    saved = json.loads(payload["config"])
    if saved != json.loads(json.dumps(config.to_dict())):
        raise ValueError(f"checkpoint {path} was made with another config: {saved}; "
                         "start without --resume or use the same options")
    return payload


# --- the run -------------------------------------------------------------------------------

PRECISIONS = ("auto", "fp32", "bf16", "fp16")


@dataclass
class Run:
    """Where and how a run reads, writes and computes. ``max_epochs_this_run`` stops early
    (tests, budgets). ``executor``: ``run_units`` options for the member groups (``{}``: this
    process). ``precision``: autocast of the nets' forward passes in training, one of
    ``PRECISIONS`` ("auto": bf16 on CUDA where supported, else fp16; fp32 on CPU)."""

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


def load_scaler(scaler: torch.amp.GradScaler, state: dict) -> None:
    """Restore a checkpointed loss scale (skipped when either side does not scale)."""
    if scaler.is_enabled() and state:
        scaler.load_state_dict(state)


def resamples(config: TrainConfig, n_videos: int) -> np.ndarray:
    """(member, video) indices: each member's videos of Training Set A, without replacement."""
    rng = np.random.default_rng([config.seed, 1])
    size = max(1, round(config.resample_fraction * n_videos))
    return np.stack([np.sort(rng.choice(n_videos, size, replace=False))
                     for _ in range(config.members)])


def stream_seed(*key: int) -> int:
    """A torch seed for the random stream named by ``key``."""
    return int(np.random.SeedSequence(list(key)).generate_state(1)[0])


def initial_members(config: TrainConfig, first: int, stop: int) -> ConvLSTMNet:
    """Members ``first..stop-1`` at their initial weights, as one net; member ``b``'s weights
    depend on ``(config.seed, b)`` only. The global torch random state is left as it was."""
    single = dataclasses.replace(config.member_net(), members=1)
    nets = []
    for b in range(first, stop):
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(stream_seed(config.seed, 3, b))
            nets.append(ConvLSTMNet(single))
    return join_members(nets)


def initial_residual(config: TrainConfig) -> ConvLSTMNet:
    """The residual net at its initial weights, its output near a small variance."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(stream_seed(config.seed, 4))
        residual = ConvLSTMNet(config.residual_net())
    with torch.no_grad():
        residual.head.bias.fill_(math.log(1e-4))
    return residual


def cosine_lr(config: TrainConfig, epoch: int, epochs: int) -> float:
    return config.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * epoch / max(1, epochs))))


class Stopped(Exception):
    """Raised when ``max_epochs_this_run`` is reached; the checkpoint holds the progress."""


@dataclass
class Stage:
    """A training loop: ``epochs`` epochs of ``steps`` optimiser steps of ``net`` on windows of
    ``data`` for ``members`` (global indices; their rows of videos are ``choices``).
    ``loss(windows, epoch)`` is summed over the members."""

    name: str
    index: int  # 0 members, 1 residual: names the windows' random streams
    net: ConvLSTMNet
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
                 after_epoch: Callable[[int, float, float], None]) -> None:
    """Epochs ``start..stop-1`` of ``stage``; ``after_epoch(epoch, mean loss per member,
    seconds)`` after each (it writes the checkpoint)."""
    stage.net.train()
    for epoch in range(start, stop):
        started = time.perf_counter()
        rngs = window_streams(config.seed, stage.index, epoch, stage.members)
        for group in stage.opt.param_groups:
            group["lr"] = cosine_lr(config, epoch, stage.epochs)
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
        checked = ""
        if stage.selection is not None and stage.selection.due(epoch, stage.epochs):
            scores = stage.selection.check(stage.net, epoch, precision)
            stage.net.train()
            checked = ", validation rollout MSE " + " ".join(f"{x:.3g}" for x in scores)
        if progress:
            print(f"{stage.name} epoch {epoch + 1}/{stage.epochs}: loss {mean_loss:.4g}"
                  f"{checked} ({time.perf_counter() - started:.0f} s)", file=sys.stderr)
        after_epoch(epoch, mean_loss, time.perf_counter() - started)


def net_of(config: ConvLSTMConfig, arrays: dict) -> ConvLSTMNet:
    """A float32 CPU net of ``config`` with the weights ``arrays``."""
    net = ConvLSTMNet(config)
    net.load_state_dict({k: torch.tensor(np.asarray(v, np.float32)) for k, v in arrays.items()})
    return net


def member_selection(config: TrainConfig, net: ConvLSTMNet, select_data: SplitArrays | None,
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


def train_group(config: TrainConfig, data: SplitArrays, choices: np.ndarray, first: int,
                stop: int, checkpoint: str, device: str = "auto", precision: str = "auto",
                threads: int = 1, max_epochs: int | None = None, progress: bool = False,
                select_data: SplitArrays | None = None) -> dict:
    """Unit of work: members ``first..stop-1`` trained as one vectorised net for the member
    epochs. ``data`` is Training Set A, ``choices`` (stop - first, videos) those members'
    resamples, ``select_data`` the validation videos of the member selection (when
    ``config.select_every``). Resumes from ``checkpoint`` and rewrites it after every epoch;
    trains at most ``max_epochs`` epochs in this call.

    Returns ``{"params": float32 weights (each member's selected ones once all epochs are done),
    "done": epochs finished, "epochs": the epochs trained in this call, "losses": their mean loss
    per member, "selection": ``Selection.summary()`` or None}``.
    """
    torch.set_num_threads(threads)
    device_, path = pick_device(device), Path(checkpoint)
    precision_ = pick_precision(precision, device_)
    net = initial_members(config, first, stop).to(device_)
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    scaler = precision_.scaler()
    selection = member_selection(config, net, select_data, device_)
    done = 0
    if path.is_file():
        payload = load_checkpoint(path, config)
        if list(payload["group"]) != [first, stop]:
            raise ValueError(f"checkpoint {path} holds members {payload['group']}, not "
                             f"{[first, stop]}")
        net.load_state_dict(payload["net"])
        opt.load_state_dict(payload["opt"])
        load_scaler(scaler, payload["scaler"])
        if selection is not None:
            selection.load_state_dict(payload["selection"])
        done = int(payload["done"])
    trained, losses = [], []

    def after_epoch(epoch: int, loss: float, seconds: float) -> None:
        save_checkpoint(path, {"config": json.dumps(config.to_dict()), "group": [first, stop],
                               "done": epoch + 1, "net": net.state_dict(),
                               "opt": opt.state_dict(), "scaler": scaler.state_dict(),
                               "selection": None if selection is None else
                               selection.state_dict()})
        trained.append(epoch)
        losses.append(loss)

    stage = Stage(f"members {first}-{stop - 1}", 0, net, opt, scaler, config.epochs,
                  config.steps_per_epoch, data, choices, range(first, stop),
                  lambda win, epoch: member_loss(net, win, config, epoch).sum(), selection)
    end = config.epochs if max_epochs is None else min(config.epochs, done + max_epochs)
    train_epochs(stage, config, done, end, device_, precision_, progress, after_epoch)
    finished = max(done, end) >= config.epochs
    if selection is not None and finished:
        net.load_state_dict(selection.best)
    return {"params": float32_arrays(net), "done": max(done, end),
            "epochs": np.array(trained, np.int64), "losses": np.array(losses, np.float64),
            "selection": None if selection is None else selection.summary()}


def train_member_groups(config: TrainConfig, data: SplitArrays, choices: np.ndarray,
                        run: Run, select_data: SplitArrays | None = None
                        ) -> tuple[ConvLSTMNet, int, dict | None]:
    """All member groups as units on ``run.executor``, joined into one B-member float32 CPU
    net; also returns the most epochs a group trained in this call and the members' selection
    summary (None when not selecting). Raises ``Stopped`` when ``run.max_epochs_this_run`` left
    a group unfinished (its checkpoint holds its progress)."""
    bounds = config.groups()
    if not run.resume:
        for first, stop in bounds:
            run.group_checkpoint(first, stop).unlink(missing_ok=True)
    units = [Unit(f"members-{first:03d}-{stop:03d}", train_group, {
        "config": config, "data": data, "choices": choices[first:stop], "first": first,
        "stop": stop, "checkpoint": str(run.group_checkpoint(first, stop)),
        "device": run.device, "precision": run.precision, "threads": run.threads,
        "max_epochs": run.max_epochs_this_run, "progress": run.progress and run.in_process,
        "select_data": select_data})
        for first, stop in bounds]
    bar = ProgressBar("member groups") if run.progress and not run.in_process else None
    results = run_units(units, progress=bar, **run.executor)
    for unit, (first, stop) in zip(units, bounds, strict=True):
        result = results[unit.key]
        for epoch, loss in zip(result["epochs"], result["losses"], strict=True):
            if run.on_epoch:
                run.on_epoch(f"members {first}-{stop - 1}", int(epoch), float(loss))
    unfinished = [key for key, result in results.items() if result["done"] < config.epochs]
    if unfinished:
        raise Stopped(f"stopped with member groups {unfinished} unfinished; resume with --resume")
    single = dataclasses.replace(config.member_net(), members=1)
    nets = [net_of(dataclasses.replace(single, members=stop - first), results[unit.key]["params"])
            for unit, (first, stop) in zip(units, bounds, strict=True)]
    summaries = [results[unit.key]["selection"] for unit in units]
    selected = None if summaries[0] is None else {
        "every": summaries[0]["every"], "context": summaries[0]["context"],
        **{k: [x for part in summaries for x in part[k]] for k in ("epoch", "rollout_mse")}}
    return (join_members(nets), max(len(result["epochs"]) for result in results.values()),
            selected)


def train_ensemble(ocean, config: TrainConfig, run: Run, data_info: dict,
                   split_config: SplitConfig | None = None, components=("gp", "baselines"),
                   command: str | None = None) -> Path:
    """Train (or resume) and write the bundle to ``run.out``. Returns the bundle path."""
    split_config = split_config or SplitConfig()
    torch.set_num_threads(run.threads)
    device = pick_device(run.device)
    precision = pick_precision(run.precision, device)
    splits = make_splits(ocean, split_config)
    normaliser = Normaliser.fit(splits["A"].frames())
    members = initial_members(config, 0, config.members).to(device)
    residual = initial_residual(config).to(device)
    opt_m = torch.optim.Adam(members.parameters(), lr=config.lr)
    opt_r = torch.optim.Adam(residual.parameters(), lr=config.lr)
    scalers = {"members": precision.scaler(), "residual": precision.scaler()}
    val = splits["val"]
    calib_videos = spread_indices(len(val), config.calib_videos)
    select_videos = selection_videos(len(val), config.select_videos, calib_videos)
    select_data = (SplitArrays.of(val.take(select_videos), normaliser) if config.select_every
                   else None)
    selection = (None if run.groups_as_units(config) else
                 member_selection(config, members, select_data, device))
    selected = None  # the members' selection summary, once they are trained
    done = {"members": 0, "residual": 0}
    seconds = {"members": 0.0, "residual": 0.0}
    if run.resume and run.checkpoint.is_file():
        payload = load_checkpoint(run.checkpoint, config)
        members.load_state_dict(payload["members"])
        residual.load_state_dict(payload["residual"])
        opt_m.load_state_dict(payload["opt_members"])
        opt_r.load_state_dict(payload["opt_residual"])
        for stage, state in payload["scalers"].items():
            load_scaler(scalers[stage], state)
        if selection is not None and payload["selection"] is not None:
            selection.load_state_dict(payload["selection"])
        selected = json.loads(payload["selected"])
        done = {k: int(v) for k, v in payload["done"].items()}
        seconds = {k: float(v) for k, v in payload["seconds"].items()}

    epochs_this_run = 0

    def checkpoint() -> None:
        save_checkpoint(run.checkpoint, {
            "config": json.dumps(config.to_dict()), "done": done, "seconds": seconds,
            "members": members.state_dict(), "residual": residual.state_dict(),
            "opt_members": opt_m.state_dict(), "opt_residual": opt_r.state_dict(),
            "scalers": {k: s.state_dict() for k, s in scalers.items()},
            "selection": None if selection is None else selection.state_dict(),
            "selected": json.dumps(selected)})

    def count_epochs(n: int) -> None:
        nonlocal epochs_this_run
        epochs_this_run += n
        if run.max_epochs_this_run is not None and epochs_this_run >= run.max_epochs_this_run:
            raise Stopped(f"stopped after {epochs_this_run} epochs; resume with --resume")

    def after_epoch(stage: str):
        def record(epoch: int, loss: float, spent: float) -> None:
            done[stage] = epoch + 1
            seconds[stage] += spent
            checkpoint()
            if run.on_epoch:
                run.on_epoch(stage, epoch, loss)
            count_epochs(1)
        return record

    if done["members"] < config.epochs:
        data = SplitArrays.of(splits["A"], normaliser)
        choices = resamples(config, len(splits["A"]))
        if not run.groups_as_units(config):
            stage = Stage("members", 0, members, opt_m, scalers["members"], config.epochs,
                          config.steps_per_epoch, data, choices, range(config.members),
                          lambda win, epoch: member_loss(members, win, config, epoch).sum(),
                          selection)
            train_epochs(stage, config, done["members"], config.epochs, device, precision,
                         run.progress, after_epoch("members"))
        elif done["members"] > 0:
            raise ValueError(f"checkpoint {run.checkpoint} was made by training the members in "
                             "this process; resume it without --member-groups/--workers/"
                             "--executor")
        else:
            started = time.perf_counter()
            joined, trained, selected = train_member_groups(config, data, choices, run,
                                                            select_data)
            members.load_state_dict(joined.state_dict())
            done["members"] = config.epochs
            seconds["members"] += time.perf_counter() - started
            checkpoint()
            count_epochs(trained)
        del data
    if selection is not None:  # trained in this process: each member's best check
        members.load_state_dict(selection.best)
        selected = selection.summary()

    if done["residual"] < config.residual_epochs:
        data = SplitArrays.of(splits["B"], normaliser)
        members.train(False)
        stage = Stage("residual", 1, residual, opt_r, scalers["residual"],
                      config.residual_epochs, config.residual_steps_per_epoch, data,
                      np.arange(len(splits["B"]))[None], range(1),
                      lambda win, epoch: residual_loss(residual, members, win, config))
        train_epochs(stage, config, done["residual"], config.residual_epochs, device, precision,
                     run.progress, after_epoch("residual"))
        del data

    members = members.eval().to("cpu", torch.float32)
    residual = residual.eval().to("cpu", torch.float32)
    started = time.perf_counter()
    component, validation, check = calibrated_component(members, residual, normaliser, val,
                                                        config)
    seconds["calibration"] = time.perf_counter() - started
    built = {"ensemble": component}
    manifest = {
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": command or "oceanlab.train.train_ensemble (python)",
        "config": config.to_dict(),
        "data": data_info,
        "split": {"config": asdict(split_config), "videos": {k: len(v) for k, v in
                                                              splits.items()}},
        "normaliser": normaliser.to_dict(),
        "training_seconds": {k: round(v, 1) for k, v in seconds.items()},
        "validation": {"ensemble": validation},
        "selection": None if selected is None else {"videos": select_videos, **selected},
        "check": check,
        "torch": torch.__version__,
        "device": str(device),
        "precision": precision.name,
    }
    path = save_bundle(run.out, manifest, built)
    folder = run.checkpoint.parent
    for finished in [run.checkpoint, *(run.group_checkpoint(*g) for g in config.groups())]:
        finished.unlink(missing_ok=True)
    if folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()
    for name in components:  # the teammates' components; the ensemble is safe on disk already
        try:
            add_components(path, ocean, [name])
        except Exception as err:  # noqa: BLE001 - report and keep the ensemble bundle
            print(f"oceanlab train: component {name!r} failed ({type(err).__name__}: {err}); "
                  f"add it later with `oceanlab train --only-components {name} --out {path}`",
                  file=sys.stderr)
    return path


def calibrated_component(members: ConvLSTMNet, residual: ConvLSTMNet, normaliser: Normaliser,
                         val: VideoSet, config: TrainConfig) -> tuple[tuple[dict, dict], dict,
                                                                      dict]:
    """Fit the per-lead calibration on the validation split's calibration videos: the bundle
    component, the validation metrics and the check slice."""
    calib_videos = spread_indices(len(val), config.calib_videos)
    context = warmup_of(config)  # what the bundle's forecaster will use
    raw = EnsembleForecaster(members, residual, normaliser, None, name="ensemble-raw",
                             context=context)
    inits = evaluation_inits(val.length, config.leads, config.calib_stride)
    errs = forecast_errors(raw, val, calib_videos, inits, config.leads)
    err, std, pers = (np.concatenate(errs[k], 1) for k in ("err", "std", "persistence"))
    factors = calibrate(err, std)
    validation = {"videos": calib_videos, "inits": inits.tolist(),
                  "calibration_factors": factors.tolist(), **skill(err, std, pers, factors)}
    calibrated = EnsembleForecaster(members, residual, normaliser, factors, context=context)
    check = check_slice(calibrated, val, config.leads)
    component = to_component(members, residual, normaliser, factors,
                             {"train_config": config.to_dict()})
    return component, validation, check


def recalibrate(out: Path, ocean, command: str | None = None, calib_videos: int | None = None,
                calib_stride: int | None = None) -> Path:
    """Refit an existing bundle's calibration, validation metrics and check slice with this
    version's forecaster (the weights stay as trained); the manifest records it under
    ``recalibrated``. ``calib_videos`` and ``calib_stride`` (None: the bundle's) replace those
    fields of the bundle's config and are written to it."""
    changed = {k: v for k, v in (("calib_videos", calib_videos), ("calib_stride", calib_stride))
               if v is not None}
    bundle = load_bundle(out)
    manifest = {k: v for k, v in bundle.manifest.items()
                if k not in ("format", "version", "components")}
    config = dataclasses.replace(TrainConfig.from_dict(manifest["config"]), **changed)
    manifest["config"] = config.to_dict()
    splits = make_splits(ocean, bundle_split_config(manifest))
    forecaster = from_component(*bundle.component("ensemble"))
    started = time.perf_counter()
    component, validation, check = calibrated_component(
        forecaster.members, forecaster.residual, forecaster.normaliser, splits["val"], config)
    manifest["validation"] = {"ensemble": validation}
    manifest["check"] = check
    manifest.pop("test", None)  # test figures of the old calibration no longer hold
    manifest.pop("test_results", None)
    manifest["recalibrated"] = {
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": command or "oceanlab.train.recalibrate (python)",
        "overrides": changed,
        "seconds": round(time.perf_counter() - started, 1)}
    existing = {name: bundle.component(name) for name in bundle.arrays}
    existing["ensemble"] = component
    return save_bundle(out, manifest, existing)


def fit_components(splits: dict, names, seed: int, seconds: dict) -> dict:
    """The teammates' components ("gp", "baselines") that are importable, by name."""
    import importlib
    built = {}
    for name in names:
        if name == "ensemble":
            continue
        if name not in ("gp", "baselines"):
            raise ValueError(f"unknown component {name!r}; use ensemble, gp, baselines")
        module = importlib.import_module(f"oceanlab.models.{name}")
        started = time.perf_counter()
        built[name] = (module.fit_component(splits, seed) if name == "gp"
                       else module.fit_component(splits))
        seconds[name] = round(time.perf_counter() - started, 1)
    return built


def add_components(out: Path, ocean, names, command: str | None = None) -> Path:
    """Fit components into an existing bundle, on the data and splits its manifest names."""
    bundle = load_bundle(out)
    manifest = {k: v for k, v in bundle.manifest.items()
                if k not in ("format", "version", "components")}
    try:
        split_config = SplitConfig(**{**manifest["split"]["config"],
                                      "pattern": tuple(manifest["split"]["config"]["pattern"])})
        seed = int(manifest["config"]["seed"])
    except (KeyError, TypeError) as err:
        raise BundleError(f"{out}: the manifest lacks its split or config ({err})") from None
    splits = make_splits(ocean, split_config)
    seconds = dict(manifest.get("training_seconds", {}))
    existing = {name: bundle.component(name) for name in bundle.arrays}
    existing.update(fit_components(splits, names, seed, seconds))
    manifest["training_seconds"] = seconds
    if command:
        manifest.setdefault("component_commands", []).append(command)
    return save_bundle(out, manifest, existing)
