"""Members trained to a wall-time budget (``TrainConfig.member_minutes``, ``--minutes``): the
schedule ends at the budget, training stops there in-process and in member groups, and the
manifest records the epochs trained."""

import json

import pytest
from tiny_training import blob_ocean, tiny_config, train

from oceanlab.training import TrainConfig
from oceanlab.training.loop import cosine_lr, schedule_fraction, stage_finished


def test_the_schedule_follows_the_further_of_epochs_and_time():
    assert schedule_fraction(5, 10, 0.0, 0.0) == 0.5
    assert schedule_fraction(1, 10, 30.0, 60.0) == 0.5  # half the budget, a tenth of epochs
    assert schedule_fraction(8, 10, 30.0, 60.0) == 0.8
    config = TrainConfig(lr=1e-3)
    assert cosine_lr(config, 0.0) == pytest.approx(1e-3)
    assert cosine_lr(config, 1.0) == pytest.approx(1e-4)
    assert cosine_lr(config, 3.0) == pytest.approx(1e-4)  # past the budget: the floor
    assert not stage_finished(3, 10, 59.0, 60.0)
    assert stage_finished(3, 10, 60.0, 60.0)
    assert stage_finished(10, 10, 1.0, 0.0)
    assert not stage_finished(9, 10, 1e9, 0.0)  # no budget: epochs only


def test_a_negative_budget_is_refused():
    with pytest.raises(ValueError, match="member_minutes"):
        TrainConfig(member_minutes=-1)


@pytest.mark.parametrize("groups", [1, 2])
def test_members_stop_at_their_budget_and_the_manifest_says_how_many_epochs(tmp_path, groups):
    # a budget far below one epoch: each group trains exactly one of its 50 epochs
    config = tiny_config(epochs=50, member_minutes=1e-6, member_groups=groups)
    path = train(blob_ocean(), tmp_path, config)
    manifest = json.loads((path / "manifest.json").read_text())
    assert manifest["config"]["member_minutes"] == 1e-6
    assert manifest["training_epochs"]["members"] == 1
    if groups == 2:
        assert manifest["training_epochs"]["member_groups"] == [1, 1]
    assert manifest["training_epochs"]["residual"] == config.residual_epochs
