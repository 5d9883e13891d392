"""The training losses: each member's masked MSE, and the residual net's variance loss."""

from __future__ import annotations

import torch
from torch import nn

from oceanlab.models.ensemble import residual_variance, spread
from oceanlab.training.config import TrainConfig
from oceanlab.training.windows import Windows, warmup_of, window_forecasts


def member_mse(preds: torch.Tensor, target: torch.Tensor, water: torch.Tensor) -> torch.Tensor:
    """Each member's MSE over its water cells (B,): preds, target (N, T, B, Y, X), water
    (N, 1, B, Y, X) float 0/1."""
    water = water.expand_as(preds)
    dims = (0, 1, 3, 4)
    return ((preds - target) ** 2 * water).sum(dims) / water.sum(dims).clamp_min(1.0)


def member_loss(net: nn.Module, win: Windows, config: TrainConfig,
                epoch: int | None = None) -> torch.Tensor:
    """Per member (B,): MSE over water cells of every forecast in its windows
    (``window_forecasts``: the objective of ``oceanlab.training``). Training minimises their
    sum, so each member's updates are those it would get alone."""
    preds, targets = window_forecasts(net, win, warmup_of(config, epoch))
    return member_mse(preds, targets, win.water[:, None])


def variance_nll(e2: torch.Tensor, model_var: torch.Tensor, s2: torch.Tensor,
                 target: str) -> torch.Tensor:
    """Per cell, the Gaussian NLL (up to a constant) that fits the residual variance ``s2`` to
    the squared error ``e2`` of the ensemble mean, given the members' spread ``model_var``
    (all the same shape, normalised units squared).

    ``target`` "excess" is the paper's eq. 17: s^2 fitted to the error's excess over the
    spread, max(e^2 - var, 0), whose clamp at 0 makes spread + s^2 overshoot E[e^2] wherever the
    spread is a large part of the error. "total" fits the band's own variance, spread + s^2,
    to e^2 (the NLL of the band the ensemble issues), with no clamp."""
    if target == "total":
        var = model_var + s2
        return 0.5 * (torch.log(var) + e2 / var)
    r2 = (e2 - model_var).clamp_min(0.0)
    return 0.5 * (torch.log(s2) + r2 / s2)


def residual_loss(residual: nn.Module, members: nn.Module, win: Windows,
                  config: TrainConfig) -> torch.Tensor:
    """``variance_nll`` of ``config.residual_target`` over the water cells of one batch of
    one-member windows (frames (N, T, 1, Y, X)); the residual net is fed the ensemble mean, as
    at forecast time."""
    warmup = warmup_of(config)
    with torch.no_grad():
        member_preds, targets = window_forecasts(members, win.members(members.config.members),
                                                 warmup)
        mean, model_var = spread(member_preds, dim=2)
        e2 = (targets[:, :, 0] - mean) ** 2
    log_var = window_forecasts(residual, win, warmup, feed=mean[:, :, None])[0][:, :, 0]
    per_cell = variance_nll(e2, model_var, residual_variance(log_var), config.residual_target)
    weight = win.water.expand_as(per_cell)
    return (per_cell * weight).sum() / weight.sum().clamp_min(1.0)
