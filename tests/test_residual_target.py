"""The residual net's two targets: the paper's excess over the spread, and the band's total."""

import dataclasses

import pytest
import torch
from tiny_training import tiny_config

from oceanlab.cli import main
from oceanlab.training.losses import variance_nll


def best_constant_s2(e2: torch.Tensor, model_var: torch.Tensor, target: str) -> float:
    """The constant s^2 that minimises the mean ``variance_nll`` (a fine grid search)."""
    grid = torch.linspace(1e-3, 3.0, 3000)
    losses = torch.stack([variance_nll(e2, model_var, s2.expand_as(e2), target).mean()
                          for s2 in grid])
    return float(grid[losses.argmin()])


def test_the_total_target_matches_the_error_variance_and_the_excess_overshoots():
    # errors N(0, 1) with a spread of 0.5: the band's variance should be 1, so s^2 = 0.5
    e2 = torch.randn(200_000, generator=torch.Generator().manual_seed(0)) ** 2
    model_var = torch.full_like(e2, 0.5)
    total = best_constant_s2(e2, model_var, "total")
    excess = best_constant_s2(e2, model_var, "excess")
    assert total + 0.5 == pytest.approx(float(e2.mean()), abs=0.01)
    # E[max(e^2 - 0.5, 0)] for e ~ N(0, 1) is about 0.65: the clamp's bias, 30% too wide
    assert excess == pytest.approx(float((e2 - 0.5).clamp_min(0).mean()), abs=0.01)
    assert excess > total + 0.1


def test_the_config_and_the_cli_refuse_an_unknown_target(capsys, tmp_path):
    with pytest.raises(ValueError, match="residual_target"):
        dataclasses.replace(tiny_config(), residual_target="both")
    with pytest.raises(SystemExit):
        main(["train", "--out", str(tmp_path / "b"), "--residual-target", "both"])
    assert "invalid choice" in capsys.readouterr().err
