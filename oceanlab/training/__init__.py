"""Training of the bootstrap ensemble, its residual-variance net and its per-lead calibration.

Stages (each resumable from a checkpoint written after every epoch):

1. members: B nets of the config's family (``arch``: ConvLSTMs by default, or a direct
   multi-lead family, ``oceanlab.models.archs``) in ``member_groups`` contiguous groups, each
   group one vectorised (grouped) net; groups are independent units of work
   (``oceanlab.executor``), joined into one B-member net afterwards. Member ``b``'s training
   depends only on ``(seed, b)``: its initial weights, its resample (without replacement) of
   Training Set A, its own random stream of windows, and its own masked MSE (the loss is the
   sum over members), so results do not depend on the grouping nor on the executor. Objective
   ``"next-frame"`` (the paper: MSE of one-step predictions, all inputs true frames) or
   ``"rollout"`` (``warmup`` true frames, then the rest of the window fed with the member's
   own predictions; MSE over all; optionally after ``next_frame_epochs`` of next-frame
   training as a warm start; a direct family: all leads from every init of a window with
   ``warmup`` frames up to it). With ``select_every``, each member's rollouts on fixed
   validation windows are scored every few epochs and the member keeps the weights of its
   best check (``Selection``).
2. residual: one net of the same family on Training Set B predicting ln s^2 with the paper's
   loss 0.5 * mean(ln s^2 + r^2 / s^2), r^2 = max((t - y)^2 - s_model^2, 0) from the frozen members
   over the same windows (with ``"rollout"`` the residual net is fed the ensemble mean past the
   warm-up, exactly as at forecast time).
3. calibration: per-lead factor c_k = the 68.27% quantile of |error| / std over validation cells,
   and the quantile map of the calibrated standardised errors (``oceanlab.distribution``).
4. components: the teammates' components (``oceanlab.models.FITS``: gp, baselines), then the
   calibrated baselines' maps on the ensemble's calibration cells, all in memory; the bundle is
   written once, after every stage.

An epoch is ``steps_per_epoch`` optimiser steps on random windows (time windows, optionally
spatial crops: the nets are fully convolutional). Everything is in normalised units. On CUDA the
convolutions may run in bf16/fp16 (``Run.precision``); recurrent cell states, losses and saved
weights stay float32.

Modules: ``config`` (TrainConfig, presets), ``windows`` (split arrays, random windows,
unrolling), ``losses``, ``initial`` (seeded resamples and initial weights), ``runtime`` (Run,
device, precision), ``checkpoints``, ``selection`` (member selection), ``loop`` (the epoch loop
of a stage), ``groups`` (member groups as units of work), ``calibration``, ``components`` (the
teammates' components and the baselines' calibration, fitted in memory), ``bundle`` (manifest,
components added to and recalibration of an existing bundle) and ``pipeline``
(``train_ensemble``).
"""

from oceanlab.training.bundle import add_components, recalibrate
from oceanlab.training.calibration import (
    calibration_videos,
    evaluation_inits,
    forecast_errors,
    frames_digest,
    skill,
    slice_rmse,
)
from oceanlab.training.config import OBJECTIVES, PRESETS, RESIDUAL_TARGETS, TrainConfig, preset
from oceanlab.training.groups import train_group
from oceanlab.training.initial import initial_members, initial_residual, resamples
from oceanlab.training.losses import member_mse
from oceanlab.training.pipeline import train_ensemble
from oceanlab.training.runtime import PRECISIONS, Precision, Run, Stopped
from oceanlab.training.selection import (
    Selection,
    rollout_scores,
    selection_videos,
    selection_windows,
)
from oceanlab.training.windows import SplitArrays, sample_windows, warmup_of, window_streams

__all__ = [
    "OBJECTIVES", "PRECISIONS", "PRESETS", "RESIDUAL_TARGETS", "Precision", "Run", "Selection",
    "SplitArrays", "Stopped", "TrainConfig", "add_components", "calibration_videos",
    "evaluation_inits", "forecast_errors", "frames_digest", "initial_members", "initial_residual",
    "member_mse", "preset", "recalibrate", "resamples", "rollout_scores", "sample_windows",
    "selection_videos", "selection_windows", "skill", "slice_rmse", "train_ensemble",
    "train_group", "warmup_of", "window_streams",
]
