"""Member selection: each member keeps the weights of its best check on validation rollouts,
the same in this process and in member groups, and across an interrupted, resumed run."""

import dataclasses

import numpy as np
import pytest
import torch
from tiny_training import SPLIT, blob_ocean, tiny_config
from tiny_training import train as train_tiny

from oceanlab.data.videos import Normaliser, make_splits, spread_indices
from oceanlab.models import load_forecasters
from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet
from oceanlab.registry import load_bundle
from oceanlab.training import (
    Precision,
    Selection,
    SplitArrays,
    Stopped,
    add_components,
    calibration_videos,
    recalibrate,
    rollout_scores,
    selection_videos,
    selection_windows,
    warmup_of,
)

torch.set_num_threads(1)
TINY = tiny_config(members=2, epochs=3, select_every=2, select_videos=2)
FP32 = Precision("cpu", None)
CONTEXT = 6  # true frames before the test's selection rollouts
GROUPING_ATOL = 1e-6  # grouped convolutions of other widths round differently (test_train_groups)


@pytest.fixture(scope="module")
def ocean():
    return blob_ocean()


@pytest.fixture(scope="module")
def val(ocean):
    splits = make_splits(ocean, SPLIT)
    return SplitArrays.of(splits["val"], Normaliser.fit(splits["A"].frames()))


def train(ocean, folder, config=TINY, **run_options):
    return train_tiny(ocean, folder, config, **run_options)


@pytest.fixture(scope="module")
def selected(ocean, tmp_path_factory):
    return train(ocean, tmp_path_factory.mktemp("selected"))


def test_selection_and_calibration_videos_never_meet():
    chosen = selection_videos(80, 8, 12)  # the cpu preset trained the shipped bundle so
    assert chosen == [1, 12, 23, 34, 45, 56, 67, 78]
    assert calibration_videos(80, 12, chosen) == spread_indices(80, 12)  # its spread kept
    assert not set(selection_videos(80, 8, 40)) & set(spread_indices(80, 40))
    # the shipped bundle recalibrated on 40 videos: spread over the 72 selection left
    forty = calibration_videos(80, 40, chosen)
    assert len(forty) == 40 and not set(forty) & set(chosen) and np.all(np.diff(forty) >= 1)
    assert calibration_videos(80, 99, chosen) == [v for v in range(80) if v not in chosen]
    # a split of 2: calibration leaves selection one video
    assert selection_videos(2, 8, 2) == [1] and calibration_videos(2, 2, [1]) == [0]
    with pytest.raises(ValueError, match="--select-every 0"):
        selection_videos(1, 8, 1)
    with pytest.raises(ValueError, match="none is left"):
        calibration_videos(2, 1, [0, 1])


def test_selection_windows_are_whole_frames_of_context_and_leads(val):
    win = selection_windows(val, CONTEXT, leads=4, clock=True)
    n_videos, _, ny, nx = val.frames.shape
    assert win.frames.shape == (2 * n_videos, CONTEXT + 4, 1, ny, nx)
    assert win.clock.shape == (2 * n_videos, CONTEXT + 4, 1, 4)
    np.testing.assert_array_equal(win.frames[1, :, 0].numpy(),
                                  val.frames[0, -(CONTEXT + 4):])
    three = selection_windows(val, CONTEXT, leads=4, clock=True, starts=3)
    assert three.frames.shape[0] == 3 * n_videos
    np.testing.assert_array_equal(three.frames[0].numpy(), win.frames[0].numpy())
    np.testing.assert_array_equal(three.frames[2].numpy(), win.frames[1].numpy())
    with pytest.raises(ValueError, match="frames"):
        selection_windows(SplitArrays(val.frames[:1], val.water[:1], val.clock[:1]), CONTEXT,
                          leads=100, clock=True)


def test_selection_keeps_each_members_best_check(val):
    torch.manual_seed(0)
    net = ConvLSTMNet(ConvLSTMConfig(clock=True, filters=(4, 4, 4), members=2))
    bias = net.head.bias  # member b's constant change per step
    win = selection_windows(val, CONTEXT, leads=3, clock=True)
    selection = Selection.start(net, win, CONTEXT, every=1)
    with torch.no_grad():
        bias.copy_(torch.tensor([0.2, 0.1]))
    first = selection.check(net, 0, FP32)
    with torch.no_grad():
        bias.copy_(torch.tensor([0.0, 0.3]))  # member 0 gets better, member 1 worse
    second = selection.check(net, 1, FP32)
    assert second[0] < first[0] and second[1] > first[1]
    assert selection.epoch.tolist() == [1, 0]
    np.testing.assert_allclose(selection.score, [second[0], first[1]])
    assert selection.best["head.bias"].tolist() == pytest.approx([0.0, 0.1])
    net.load_state_dict(selection.best)
    np.testing.assert_allclose(rollout_scores(net, win, CONTEXT, FP32), selection.score, rtol=1e-6)


def test_a_diverged_member_keeps_its_last_good_weights(val):
    net = ConvLSTMNet(ConvLSTMConfig(clock=True, filters=(4, 4, 4), members=2))
    win = selection_windows(val, CONTEXT, leads=3, clock=True)
    selection = Selection.start(net, win, CONTEXT, every=1)
    selection.check(net, 0, FP32)
    with torch.no_grad():
        net.head.bias.copy_(torch.tensor([float("nan"), 0.0]))
    scores = selection.check(net, 1, FP32)
    assert np.isnan(scores[0])
    assert selection.epoch[0] == 0 and np.isfinite(selection.score[0])
    assert not torch.isnan(selection.best["head.bias"]).any()


def test_checks_are_every_n_epochs_and_after_the_last(val):
    net = ConvLSTMNet(ConvLSTMConfig(filters=(4,), members=2))
    win = selection_windows(val, CONTEXT, leads=2, clock=False)
    selection = Selection.start(net, win, CONTEXT, every=2)
    assert [e for e in range(5) if selection.due(e, 5)] == [1, 3, 4]


def test_the_bundle_holds_the_selected_members(selected, ocean):
    bundle = load_bundle(selected)
    summary = bundle.manifest["selection"]
    assert summary["every"] == 2 and summary["context"] == warmup_of(TINY)
    assert all(epoch in (1, 2) for epoch in summary["epoch"])  # checks after epochs 2 and 3
    splits = make_splits(ocean, SPLIT)
    calib = bundle.manifest["validation"]["ensemble"]["videos"]
    assert summary["videos"] == selection_videos(len(splits["val"]), 2, TINY.calib_videos)
    assert not set(summary["videos"]) & set(calib)
    val = SplitArrays.of(splits["val"].take(summary["videos"]),
                         Normaliser.fit(splits["A"].frames()))
    win = selection_windows(val, warmup_of(TINY), TINY.leads, TINY.clock, TINY.select_starts)
    forecaster = load_forecasters(bundle, ["ensemble"])["ensemble"]
    assert forecaster.context == summary["context"]  # selected as they forecast
    np.testing.assert_allclose(rollout_scores(forecaster.members, win, warmup_of(TINY), FP32),
                               summary["rollout_mse"], rtol=1e-5)


def test_member_groups_select_the_same_members(selected, ocean, tmp_path):
    grouped = train(ocean, tmp_path, dataclasses.replace(TINY, member_groups=2))
    a, b = load_bundle(selected), load_bundle(grouped)
    assert a.manifest["selection"]["context"] == b.manifest["selection"]["context"]
    assert a.manifest["selection"]["epoch"] == b.manifest["selection"]["epoch"]
    np.testing.assert_allclose(a.manifest["selection"]["rollout_mse"],
                               b.manifest["selection"]["rollout_mse"], rtol=1e-5)
    (ca, wa), (cb, wb) = a.component("ensemble"), b.component("ensemble")
    for key in wa:
        np.testing.assert_allclose(wa[key], wb[key], err_msg=key, atol=GROUPING_ATOL)
    # the calibrated error quantiles are errors divided by std: relative differences
    np.testing.assert_allclose(ca["errors"]["quantiles"], cb["errors"]["quantiles"],
                               rtol=1e-4, atol=1e-5)


def test_a_resumed_run_keeps_its_selection(selected, ocean, tmp_path):
    with pytest.raises(Stopped):
        train(ocean, tmp_path, max_epochs_this_run=2)
    resumed = train(ocean, tmp_path, resume=True)
    a, b = load_bundle(selected), load_bundle(resumed)
    assert a.manifest["selection"] == b.manifest["selection"]
    wa, wb = a.component("ensemble")[1], b.component("ensemble")[1]
    for key in wa:
        np.testing.assert_array_equal(wa[key], wb[key], err_msg=key)


def test_calibration_never_takes_a_selection_video(ocean, tmp_path):
    """Trained (interrupted and resumed) and recalibrated, each asking for every validation
    video: calibration takes those member selection left, the ensemble's and the baselines'."""
    config = dataclasses.replace(TINY, calib_videos=99)
    with pytest.raises(Stopped):
        train(ocean, tmp_path, config, max_epochs_this_run=2)
    path = train(ocean, tmp_path, config, resume=True)
    manifest = load_bundle(path).manifest
    chosen = manifest["selection"]["videos"]
    assert chosen and not set(chosen) & set(manifest["validation"]["ensemble"]["videos"])
    add_components(path, ocean, ["baselines"])
    recalibrate(path, ocean, calib_videos=99)
    bundle = load_bundle(path)
    calib = bundle.manifest["validation"]["ensemble"]["videos"]
    assert bundle.manifest["selection"]["videos"] == chosen
    assert calib == [v for v in range(len(make_splits(ocean, SPLIT)["val"])) if v not in chosen]
    assert bundle.component("calibration")[0]["videos"] == calib  # the baselines' too
