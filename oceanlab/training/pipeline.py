"""``train_ensemble``: the members, the residual net and the calibration of one run, resumable
after every epoch, and the teammates' components, all fitted in memory and written once as a
bundle."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import Normaliser, make_splits
from oceanlab.models.calibrated import COMPONENT as CALIBRATION
from oceanlab.models.ensemble import COMPONENT as ENSEMBLE
from oceanlab.registry import Bundle, save_bundle
from oceanlab.training.bundle import training_manifest
from oceanlab.training.calibration import calibrated_component
from oceanlab.training.checkpoints import (
    load_checkpoint,
    load_scaler,
    remove_checkpoints,
    save_checkpoint,
)
from oceanlab.training.components import fit_each_component, try_calibration
from oceanlab.training.config import TrainConfig
from oceanlab.training.groups import train_member_groups
from oceanlab.training.initial import initial_members, initial_residual, resamples
from oceanlab.training.loop import Stage, budget_seconds, stage_finished, train_epochs
from oceanlab.training.losses import member_loss, residual_loss
from oceanlab.training.runtime import Run, Stopped, pick_device, pick_precision
from oceanlab.training.selection import member_selection, selection_videos
from oceanlab.training.windows import SplitArrays, warmup_of


def train_ensemble(ocean, config: TrainConfig, run: Run, spec: DataSpec,
                   components=("gp", "baselines"), command: str | None = None) -> Path:
    """Train (or resume) on ``ocean`` (the frames ``spec`` names, cut by its split), fit the
    teammates' ``components`` and the baselines' calibration on the same splits in memory (one
    that fails is reported and skipped), and write the bundle to ``run.out``, once; the
    checkpoint goes only after that. Returns the bundle path. Every check that the data, split
    and config fit runs before any training (``check_training``), as does the check that
    ``run.out`` may be written (``Run.check_output``: never an existing folder unless resuming
    its run or forced)."""
    run.check_output()
    spec = check_training(ocean, config, spec)
    torch.set_num_threads(run.threads)
    device = pick_device(run.device)
    precision = pick_precision(run.precision, device)
    splits = make_splits(ocean, spec.split)
    normaliser = Normaliser.fit(splits["A"].frames())
    members = initial_members(config, 0, config.members).to(device)
    residual = initial_residual(config).to(device)
    opt_m = torch.optim.Adam(members.parameters(), lr=config.lr)
    opt_r = torch.optim.Adam(residual.parameters(), lr=config.lr)
    scalers = {"members": precision.scaler(), "residual": precision.scaler()}
    val = splits["val"]
    select_videos = (selection_videos(len(val), config.select_videos, config.calib_videos)
                     if config.select_every else [])
    select_data = (SplitArrays.of(val.take(select_videos), normaliser) if config.select_every
                   else None)
    selection = (None if run.groups_as_units(config) else
                 member_selection(config, members, select_data, device))
    selected = None  # the members' selection summary, once they are trained
    done = {"members": 0, "residual": 0}
    seconds = {"members": 0.0, "residual": 0.0}
    group_epochs = None  # the epochs each member group trained, when trained as groups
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
        group_epochs = payload.get("group_epochs")

    epochs_this_run = 0

    def checkpoint() -> None:
        save_checkpoint(run.checkpoint, {
            "config": json.dumps(config.to_dict()), "done": done, "seconds": seconds,
            "members": members.state_dict(), "residual": residual.state_dict(),
            "opt_members": opt_m.state_dict(), "opt_residual": opt_r.state_dict(),
            "scalers": {k: s.state_dict() for k, s in scalers.items()},
            "selection": None if selection is None else selection.state_dict(),
            "selected": json.dumps(selected), "group_epochs": group_epochs})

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

    if not stage_finished(done["members"], config.epochs, seconds["members"],
                          budget_seconds(0, config)):
        data = SplitArrays.of(splits["A"], normaliser)
        choices = resamples(config, len(splits["A"]))
        if not run.groups_as_units(config):
            stage = Stage("members", 0, members, opt_m, scalers["members"], config.epochs,
                          config.steps_per_epoch, data, choices, range(config.members),
                          lambda win, epoch: member_loss(members, win, config, epoch).sum(),
                          selection)
            train_epochs(stage, config, done["members"], config.epochs, device, precision,
                         run.progress, after_epoch("members"), seconds["members"])
        elif done["members"] > 0:
            raise ValueError(f"checkpoint {run.checkpoint} was made by training the members in "
                             "this process; resume it without --member-groups/--workers/"
                             "--executor")
        else:
            started = time.perf_counter()
            joined, trained, selected, group_epochs = train_member_groups(
                config, data, choices, run, select_data)
            members.load_state_dict(joined.state_dict())
            done["members"] = max(group_epochs)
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
    component, validation, check = calibrated_component(
        members, residual, normaliser, val, config, len(splits["test"]), spec.first,
        select_videos)
    seconds["calibration"] = time.perf_counter() - started
    parts = {ENSEMBLE: component, **fit_each_component(splits, components, spec, config.seed,
                                                       seconds, run.out)}
    baselines = try_calibration(Bundle.held(run.out, parts), splits, config, spec.first,
                                select_videos)
    if baselines is not None:
        parts[CALIBRATION] = baselines[0]
    manifest = training_manifest(
        command=command, config=config, spec=spec, ocean=ocean, splits=splits,
        normaliser=normaliser, seconds=seconds, validation=validation,
        calibration=None if baselines is None else baselines[1],
        epochs={"members": done["members"], "residual": done["residual"],
                **({} if group_epochs is None else {"member_groups": group_epochs})},
        selection=None if selected is None else {"videos": select_videos, **selected},
        check=check, device=device, precision=precision)
    path = save_bundle(run.out, manifest, parts)
    remove_checkpoints(run, config)
    return path


def check_training(ocean, config: TrainConfig, spec: DataSpec) -> DataSpec:
    """``spec`` resolved for ``ocean``, after checking that its videos hold the training
    windows, the rollout context and the forecast window; each misfit is one line."""
    if config.leads != spec.leads:
        raise ValueError(f"the config forecasts {config.leads} leads but the data spec "
                         f"{spec.leads}; give both the same --leads")
    spec = spec.resolved(ocean)
    length = spec.split.length
    if config.window > length:
        raise ValueError(f"training windows of {config.window} frames do not fit videos of "
                         f"{length} frames; use --window {length} or longer videos (--split)")
    context = warmup_of(config)
    if spec.first < context:
        raise ValueError(f"the members forecast from {context} true frames, so the first init "
                         f"must be at least {context}, got --first {spec.first}")
    return spec
