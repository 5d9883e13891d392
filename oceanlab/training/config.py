"""What defines a training run: ``TrainConfig``, the named ``PRESETS`` and ``preset``."""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

from oceanlab.models.archs import DEFAULT_ARCH, family, is_direct
from oceanlab.models.convlstm import ConvLSTMConfig
from oceanlab.models.member_groups import group_bounds

OBJECTIVES = ("next-frame", "rollout")
# what the residual net's variance s^2 is fitted to (``oceanlab.training.losses.residual_loss``)
RESIDUAL_TARGETS = ("excess", "total")


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (architecture, data sampling, schedule).

    ``arch`` names the member family (``oceanlab.models.archs.ARCHS``) of the members and the
    residual net. ``filters``, ``kernel``, ``dilations``, ``head_time`` and ``lead_residual``
    shape the ConvLSTM; ``hidden`` and ``blocks`` the direct families, which read ``warmup``
    true frames and write all ``leads`` at once: they train that objective from the first
    epoch (``objective`` must be ``rollout``; ``next_frame_epochs`` does not apply), on every
    init of a window with ``warmup`` frames up to it and ``leads`` after.

    ``member_minutes`` > 0 gives the members a wall-time budget (per member group, each on its
    own worker): they stop after the first epoch that ends past it, or after ``epochs``, and
    the cosine learning rate follows whichever of the two is further along, so a budgeted run
    ends its schedule at its budget (``oceanlab.training.loop.schedule_fraction``)."""

    arch: str = DEFAULT_ARCH
    members: int = 8
    filters: tuple[int, ...] = (8, 8, 8)
    kernel: int = 3
    dilations: tuple[int, ...] = ()  # per layer of every net's gate convolutions (empty: 1)
    head_time: int = 2
    delta: bool = True  # predict the change from the last frame
    advect: bool = False  # predict a displacement and a source; warp the last frame
    lead_residual: bool = False  # the residual net is told the lead of each forecast
    clock: bool = True  # hour-of-day and day-of-year input channels
    objective: str = "rollout"
    next_frame_epochs: int = 0  # rollout: first member epochs on next-frame MSE (a warm start)
    epochs: int = 10
    member_minutes: float = 0.0  # > 0: members stop after this wall time (epochs: the most)
    steps_per_epoch: int = 60
    batch: int = 4  # windows per member per step
    window: int = 20  # frames per window (next-frame: T-1 one-step targets)
    warmup: int = 10  # rollout: true frames before the member's own predictions take over
    crop: int = 32  # spatial crop (0: whole frames)
    lr: float = 2e-3
    residual_epochs: int = 4
    residual_target: str = "excess"  # "excess": paper eq. 17; "total": spread + s^2 is the NLL's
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
    hidden: int = 32  # direct families: channels per member of the body
    blocks: int = 4  # direct families: translator (simvp) or bottleneck (unet) blocks

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.residual_target not in RESIDUAL_TARGETS:
            raise ValueError(f"residual_target must be one of {RESIDUAL_TARGETS}, got "
                             f"{self.residual_target!r}")
        if self.objective == "rollout" and not 1 <= self.warmup < self.window - 1:
            raise ValueError(f"rollout needs 1 <= warmup < window - 1, got {self.warmup}, "
                             f"{self.window}")
        if is_direct(self.arch) and self.objective != "rollout":
            raise ValueError(f"the {self.arch} family writes all leads at once after warmup "
                             f"true frames: train it with objective rollout, not "
                             f"{self.objective}")
        if is_direct(self.arch) and self.window < self.warmup + self.leads:
            raise ValueError(f"the {self.arch} family trains on windows of warmup + leads = "
                             f"{self.warmup + self.leads} frames or more, got window "
                             f"{self.window}")
        if self.member_minutes < 0:
            raise ValueError(f"member_minutes must be >= 0 (0: train all epochs), got "
                             f"{self.member_minutes}")
        if self.members < 2:
            raise ValueError("the bootstrap ensemble needs at least 2 members")
        group_bounds(self.members, self.member_groups)  # raises for a bad number of groups
        self.member_net()  # raises for dilations that do not fit the layers
        if self.calib_videos < 1 or self.calib_stride < 1:
            raise ValueError(f"calib_videos and calib_stride must be >= 1, got "
                             f"{self.calib_videos}, {self.calib_stride}")
        if self.select_every < 0 or self.select_videos < 1 or self.select_starts < 1:
            raise ValueError(f"select_every must be >= 0, select_videos and select_starts >= 1, "
                             f"got {self.select_every}, {self.select_videos}, "
                             f"{self.select_starts}")

    def member_net(self):
        """The members' net config, of the family ``arch``."""
        if is_direct(self.arch):
            return family(self.arch).config(
                clock=self.clock, delta=self.delta, advect=self.advect, members=self.members,
                sst_gain=self.sst_gain, sst_offset=self.sst_offset, context=self.warmup,
                leads=self.leads, hidden=self.hidden, blocks=self.blocks)
        return ConvLSTMConfig(clock=self.clock, filters=tuple(self.filters), kernel=self.kernel,
                              head_time=self.head_time, delta=self.delta, members=self.members,
                              sst_gain=self.sst_gain, sst_offset=self.sst_offset,
                              advect=self.advect, dilations=tuple(self.dilations))

    def residual_net(self):
        """The residual net's config: one member of the family ``arch`` writing ln s^2 (a
        direct one also reads the ensemble-mean forecasts)."""
        if is_direct(self.arch):
            return dataclasses.replace(self.member_net(), members=1, delta=False, advect=False,
                                       fed=True)
        return ConvLSTMConfig(clock=self.clock, filters=tuple(self.filters), kernel=self.kernel,
                              head_time=self.head_time, delta=False, members=1,
                              sst_gain=self.sst_gain, sst_offset=self.sst_offset,
                              lead_channel=self.leads if self.lead_residual else 0,
                              dilations=tuple(self.dilations))

    def groups(self) -> list[tuple[int, int]]:
        """Member ranges ``[b0, b1)`` of the member groups."""
        return group_bounds(self.members, self.member_groups)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        d["filters"] = tuple(d["filters"])
        d["dilations"] = tuple(d.get("dilations", ()))
        return cls(**d)


PRESETS = {
    # 2 CPU cores (README: what goes beyond the paper, and why): 4 ConvLSTM members of 3x8
    # filters with clock inputs on 24x24 crops, in 2 groups (one per core). The shipped
    # synthetic-ocean bundle is this preset with `--arch simvp --members 20 --epochs 100000
    # --minutes 55 --residual-epochs 16` (the pilot's family at the paper's B; its manifest).
    # The SST channel enters as (sst - 0.5) * 10: normalised SST changes little between frames
    # against the scale the cells' initial weights and gates work at. Next-frame MSE first (a
    # warm start that learns the diurnal cycle and the short leads), then rollouts (8 true
    # frames, then 10 leads of the members' own predictions), which train the long leads. Every
    # 10 epochs each member's validation rollouts (8 videos x 4 windows) are scored and it keeps
    # its best weights, so a member that diverges late keeps its best. Calibration takes every
    # 9th init: a stride coprime with the 4 frames a day sees every diurnal phase.
    "cpu": TrainConfig(members=4, filters=(8, 8, 8), objective="rollout", next_frame_epochs=20,
                       epochs=360, steps_per_epoch=25, batch=4, window=18, warmup=8, crop=24,
                       lr=3e-3, residual_epochs=4, residual_steps_per_epoch=20, calib_videos=12,
                       calib_stride=9, member_groups=2, select_every=10, select_starts=4,
                       sst_gain=10.0, sst_offset=0.5),
    # A real ocean on 2 CPU cores: HadISST's monthly 5-degree SST (`--data hadisst`, the whole
    # 13x57 grid as one region, the climate split). SimVP members (the pilot's winner at equal
    # wall time, docs/benchmarks.md#pilot) read a year of months (12 frames and their
    # day-of-year clock) and write 6 months at once; 15 minutes of member training in 2 groups,
    # a member's best check on the validation years kept, every init calibrated. 15 years of
    # training months are few: 8 narrow members (16 channels) scored lower validation RMSE at
    # every lead than 4 of 32 channels, whose members kept checks from epochs 30-160.
    "hadisst": TrainConfig(arch="simvp", members=8, hidden=16, objective="rollout", epochs=5000,
                           member_minutes=15.0, steps_per_epoch=25, batch=4, window=18,
                           warmup=12, leads=6, crop=0, lr=3e-3, residual_epochs=4,
                           residual_steps_per_epoch=20, calib_videos=2, calib_stride=1,
                           member_groups=2, select_every=10, select_videos=1, select_starts=4,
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
