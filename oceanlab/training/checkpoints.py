"""Checkpoint files of a run: written atomically after every epoch, checked against the config
when read, removed once the bundle is written."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from oceanlab.atomic import atomic_path
from oceanlab.training.config import TrainConfig
from oceanlab.training.runtime import Run


def save_checkpoint(path: Path, payload: dict) -> None:
    """Write ``payload`` (tensors, numbers, strings) to ``path`` atomically."""
    with atomic_path(path) as temporary:
        torch.save(payload, temporary)


def load_checkpoint(path: Path, config: TrainConfig) -> dict:
    """The payload at ``path``; raises ValueError when it was made with another config."""
    payload = torch.load(path, weights_only=True, map_location="cpu")
    saved = json.loads(payload["config"])
    if saved != json.loads(json.dumps(config.to_dict())):
        raise ValueError(f"checkpoint {path} was made with another config: {saved}; "
                         "start without --resume or use the same options")
    return payload


def load_scaler(scaler: torch.amp.GradScaler, state: dict) -> None:
    """Restore a checkpointed loss scale (skipped when either side does not scale)."""
    if scaler.is_enabled() and state:
        scaler.load_state_dict(state)


def remove_checkpoints(run: Run, config: TrainConfig) -> None:
    """Delete the run's checkpoint and its member groups' ones, and their folder once empty."""
    folder = run.checkpoint.parent
    for finished in [run.checkpoint, *(run.group_checkpoint(*g) for g in config.groups())]:
        finished.unlink(missing_ok=True)
    if folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()
