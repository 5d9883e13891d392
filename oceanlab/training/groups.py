"""Members trained in contiguous groups, each group one unit of work (``oceanlab.executor``)
with its own checkpoint, joined into one B-member net afterwards."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import torch
from torch import nn

from oceanlab.executor import ProgressBar, Unit, run_units
from oceanlab.models.archs import build_net
from oceanlab.models.convlstm import float32_arrays
from oceanlab.models.member_groups import join_members
from oceanlab.training.checkpoints import load_checkpoint, load_scaler, save_checkpoint
from oceanlab.training.config import TrainConfig
from oceanlab.training.initial import initial_members
from oceanlab.training.loop import Stage, budget_seconds, stage_finished, train_epochs
from oceanlab.training.losses import member_loss
from oceanlab.training.runtime import Run, Stopped, pick_device, pick_precision
from oceanlab.training.selection import member_selection
from oceanlab.training.windows import SplitArrays


def train_group(config: TrainConfig, data: SplitArrays, choices: np.ndarray, first: int,
                stop: int, checkpoint: str, device: str = "auto", precision: str = "auto",
                threads: int = 1, max_epochs: int | None = None, progress: bool = False,
                select_data: SplitArrays | None = None) -> dict:
    """Unit of work: members ``first..stop-1`` trained as one vectorised net for the member
    epochs. ``data`` is Training Set A, ``choices`` (stop - first, videos) those members'
    resamples, ``select_data`` the validation videos of the member selection (when
    ``config.select_every``). Resumes from ``checkpoint`` and rewrites it after every epoch;
    trains at most ``max_epochs`` epochs in this call.

    Returns ``{"params": float32 weights (each member's selected ones once training is over),
    "done": epochs finished, "finished": whether training is over (all epochs, or the
    ``member_minutes`` budget spent), "seconds": training seconds so far, "epochs": the epochs
    trained in this call, "losses": their mean loss per member, "selection":
    ``Selection.summary()`` or None}``.
    """
    torch.set_num_threads(threads)
    device_, path = pick_device(device), Path(checkpoint)
    precision_ = pick_precision(precision, device_)
    net = initial_members(config, first, stop).to(device_)
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    scaler = precision_.scaler()
    selection = member_selection(config, net, select_data, device_)
    done, spent = 0, 0.0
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
        done, spent = int(payload["done"]), float(payload.get("seconds", 0.0))
    trained, losses = [], []
    progress_ = {"done": done, "spent": spent}

    def after_epoch(epoch: int, loss: float, seconds: float) -> None:
        progress_["done"], progress_["spent"] = epoch + 1, progress_["spent"] + seconds
        save_checkpoint(path, {"config": json.dumps(config.to_dict()), "group": [first, stop],
                               "done": epoch + 1, "seconds": progress_["spent"],
                               "net": net.state_dict(),
                               "opt": opt.state_dict(), "scaler": scaler.state_dict(),
                               "selection": None if selection is None else
                               selection.state_dict()})
        trained.append(epoch)
        losses.append(loss)

    stage = Stage(f"members {first}-{stop - 1}", 0, net, opt, scaler, config.epochs,
                  config.steps_per_epoch, data, choices, range(first, stop),
                  lambda win, epoch: member_loss(net, win, config, epoch).sum(), selection)
    end = config.epochs if max_epochs is None else min(config.epochs, done + max_epochs)
    train_epochs(stage, config, done, end, device_, precision_, progress, after_epoch, spent)
    finished = stage_finished(progress_["done"], config.epochs, progress_["spent"],
                              budget_seconds(0, config))
    if selection is not None and finished:
        net.load_state_dict(selection.best)
    return {"params": float32_arrays(net), "done": progress_["done"], "finished": finished,
            "seconds": progress_["spent"], "epochs": np.array(trained, np.int64),
            "losses": np.array(losses, np.float64),
            "selection": None if selection is None else selection.summary()}


def net_of(config, arrays: dict) -> nn.Module:
    """A float32 CPU net of ``config`` (any family's) with the weights ``arrays``."""
    net = build_net(config)
    net.load_state_dict({k: torch.tensor(np.asarray(v, np.float32)) for k, v in arrays.items()})
    return net


def train_member_groups(config: TrainConfig, data: SplitArrays, choices: np.ndarray,
                        run: Run, select_data: SplitArrays | None = None
                        ) -> tuple[nn.Module, int, dict | None, list[int]]:
    """All member groups as units on ``run.executor``, joined into one B-member float32 CPU
    net; also returns the most epochs a group trained in this call, the members' selection
    summary (None when not selecting) and the epochs each group has trained. Raises
    ``Stopped`` when ``run.max_epochs_this_run`` left a group unfinished (its checkpoint holds
    its progress)."""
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
    unfinished = [key for key, result in results.items() if not result["finished"]]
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
            selected, [int(results[unit.key]["done"]) for unit in units])
