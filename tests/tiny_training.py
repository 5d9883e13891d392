"""Shared test helper: the tiny ensemble trainings of the member-group and selection tests."""

from oceans import drifting_blob_ocean

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import SplitConfig
from oceanlab.training import Run, TrainConfig, preset, train_ensemble

SPLIT = SplitConfig(length=40, overlap=20)


def tiny_config(**overrides) -> TrainConfig:
    """The cpu preset shrunk to seconds: 4-filter members, 2 steps an epoch, 12x12 crops; one
    member group and no member selection unless ``overrides`` say otherwise."""
    settings = dict(filters=(4, 4, 4), next_frame_epochs=0, steps_per_epoch=2, residual_epochs=1,
                    residual_steps_per_epoch=1, batch=2, window=14, warmup=6, crop=12,
                    calib_videos=1, calib_stride=10, member_groups=1, select_every=0)
    return preset("cpu", **{**settings, **overrides})


def blob_ocean():
    """One 16x16 region of 320 frames with a drifting warm blob."""
    return drifting_blob_ocean(1, 320, 16, 0, base=15.0, amplitude=3.0, width=10.0,
                               speed=(0.05, 0.4))


def train(ocean, folder, config: TrainConfig, components=(), **run_options):
    """Train ``config`` on ``ocean`` into ``folder / "bundle"``, with the teammates'
    ``components`` (default none: no GP or baselines)."""
    run = Run(folder / "bundle", progress=False, threads=1, **run_options)
    return train_ensemble(ocean, config, run, DataSpec(split=SPLIT), components=components)
