"""Ensemble members trained in groups (units of work): per-member randomness and losses, joining
group nets, grouping and executor invariance, resumed groups, mixed precision round trip."""

import dataclasses

import numpy as np
import pytest
import torch
from tiny_training import SPLIT, blob_ocean, tiny_config
from tiny_training import train as train_tiny

from oceanlab.cli import main
from oceanlab.data.io import write_ocean
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import Normaliser, make_splits
from oceanlab.models import load_forecasters
from oceanlab.models.archs import ARCHS, build_net
from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet, masked_mse
from oceanlab.models.ensemble import from_component, to_component
from oceanlab.models.member_groups import group_bounds, join_members, split_members
from oceanlab.models.simvp import SimVPConfig
from oceanlab.models.unet import UNetConfig
from oceanlab.registry import load_bundle, save_bundle
from oceanlab.training import (
    Run,
    SplitArrays,
    Stopped,
    TrainConfig,
    frames_digest,
    groups,
    initial_members,
    initial_residual,
    member_mse,
    resamples,
    sample_windows,
    slice_rmse,
    train_ensemble,
    train_group,
    window_streams,
)

torch.set_num_threads(1)
TINY = tiny_config(members=3, epochs=2)
TINY_ARGS = ["--members", "3", "--filters", "4", "--next-frame-epochs", "0", "--epochs", "2",
             "--steps-per-epoch", "2", "--residual-epochs", "1", "--residual-steps-per-epoch",
             "1", "--batch", "2", "--window", "14", "--warmup", "6", "--crop", "12",
             "--calib-videos", "1", "--calib-stride", "10", "--select-every", "0",
             "--split", "40:20",
             "--threads", "1", "--components", "ensemble", "--quiet"]
# Grouped convolutions of 1, 2 or 3 members round differently in the last bits, so results of
# different groupings agree to a tight tolerance only; a pooled loss or windows drawn by position
# in the group would break it by orders of magnitude.
GROUPING_ATOL = 1e-6


@pytest.fixture(scope="module")
def ocean():
    return blob_ocean()


@pytest.fixture(scope="module")
def set_a(ocean):
    """Training Set A as train_ensemble sees it."""
    videos = make_splits(ocean, SPLIT)["A"]
    return SplitArrays.of(videos, Normaliser.fit(videos.frames()))


def train(ocean, folder, config=TINY, **run_options):
    return train_tiny(ocean, folder, config, **run_options)


@pytest.fixture(scope="module")
def single(ocean, tmp_path_factory):
    """The default run: 1 member group, in this process, float32."""
    return train(ocean, tmp_path_factory.mktemp("single"))


GROUPED_EPOCHS = []  # (stage, epoch) as the `grouped` run reported them


@pytest.fixture(scope="module")
def grouped(ocean, tmp_path_factory):
    """2 member groups, as units run one after the other in this process."""
    return train(ocean, tmp_path_factory.mktemp("grouped"),
                 dataclasses.replace(TINY, member_groups=2),
                 on_epoch=lambda *e: GROUPED_EPOCHS.append(e[:2]))


def weights(path) -> dict:
    return load_bundle(path).component("ensemble")[1]


def errors_of(path) -> dict:
    """The ensemble component's calibrated distribution (``QuantileMap.to_config``)."""
    return load_bundle(path).component("ensemble")[0]["errors"]


def assert_same_weights(path, expected):
    a, b = weights(path), weights(expected)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_groups_are_contiguous_and_cover_the_members():
    assert group_bounds(5, 2) == [(0, 3), (3, 5)]
    assert group_bounds(4, 4) == [(0, 1), (1, 2), (2, 3), (3, 4)]
    assert TrainConfig(members=20, member_groups=3).groups() == [(0, 7), (7, 14), (14, 20)]
    for n_groups in (0, 6):
        with pytest.raises(ValueError, match="member groups"):
            group_bounds(5, n_groups)
    with pytest.raises(ValueError, match="member groups"):
        TrainConfig(members=2, member_groups=3)


FAMILY_CONFIGS = {  # a tiny 3-member config of each member family
    "convlstm": ConvLSTMConfig(filters=(4, 5), members=3, clock=True),
    "simvp": SimVPConfig(members=3, clock=True, context=4, leads=3, hidden=8, blocks=1,
                         sst_gain=10.0),
    "unet": UNetConfig(members=3, clock=True, context=4, leads=3, hidden=8, blocks=1,
                       sst_gain=10.0),
}


def perturbed_net(config, seed=0):
    """A net of ``config`` whose weights are moved off their initial values (a direct head
    starts at zero: every member would forecast persistence)."""
    torch.manual_seed(seed)
    net = build_net(config)
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.1 * torch.randn_like(p))
    return net.eval()


def family_forward(net, members: slice, seed: int = 1) -> torch.Tensor:
    """The forecasts (N, T or L, B, Y, X) of ``net`` on the ``members`` slice of fixed inputs
    for 3 members (different for each member), so that a net of some of the members is fed
    exactly their inputs."""
    g = torch.Generator().manual_seed(seed)
    cfg = net.config
    with torch.no_grad():
        if isinstance(net, ConvLSTMNet):
            x = torch.rand(2, 5, 3, 6, 8, 8, generator=g)[:, :, members]  # (N, T, B, C, Y, X)
            return net(x)[0]
        frames = torch.rand(2, cfg.context, 3, 9, 10, generator=g)[:, :, members]
        water = torch.ones(2, 3, 9, 10)[:, members]
        clock = (torch.rand(2, 3, 4, generator=g) * 2 - 1)[:, members]
        return net(frames, water, clock)


ALL = slice(None)  # every member


@pytest.mark.parametrize("arch", sorted(FAMILY_CONFIGS))
def test_split_members_is_the_inverse_of_join_members_in_every_family(arch):
    assert sorted(FAMILY_CONFIGS) == sorted(ARCHS)
    net = perturbed_net(FAMILY_CONFIGS[arch])
    torch.manual_seed(5)
    before = torch.rand(3)
    torch.manual_seed(5)
    singles = split_members(net)
    assert torch.equal(torch.rand(3), before)  # the global random state is untouched
    assert [type(one) for one in singles] == [type(net)] * 3
    assert all(one.config == dataclasses.replace(net.config, members=1) for one in singles)
    for joined in (join_members(singles), join_members([join_members(singles[:2]), singles[2]])):
        assert joined.config == net.config
        assert joined.state_dict().keys() == net.state_dict().keys()
        for key, value in net.state_dict().items():
            assert torch.equal(joined.state_dict()[key], value), key
        assert torch.equal(family_forward(joined.eval(), ALL), family_forward(net, ALL))
    grouped = family_forward(net, ALL)
    for b, one in enumerate(singles):  # each member alone forecasts its slice of the group's
        torch.testing.assert_close(family_forward(one.eval(), slice(b, b + 1)),
                                   grouped[:, :, b:b + 1], rtol=1e-5, atol=1e-5)
    assert not torch.allclose(grouped[:, :, 0], grouped[:, :, 1])  # the members differ
    for k in (1, 2):  # the first k members of the split are the first k members of the net
        torch.testing.assert_close(family_forward(join_members(singles[:k]).eval(), slice(k)),
                                   grouped[:, :, :k], rtol=1e-5, atol=1e-5)
    halves = split_members(net.to(torch.bfloat16))
    assert all(next(one.parameters()).dtype == torch.bfloat16 for one in halves)


def test_join_members_refuses_nets_of_another_architecture():
    torch.manual_seed(0)
    singles = split_members(ConvLSTMNet(ConvLSTMConfig(filters=(4, 5), members=3, clock=True)))
    other = ConvLSTMNet(ConvLSTMConfig(filters=(4, 4), members=1, clock=True))
    with pytest.raises(ValueError, match="architectures"):
        join_members([singles[0], other])


def test_initial_weights_depend_only_on_the_seed_and_the_member():
    whole = initial_members(TINY, 0, 3).state_dict()
    parts = join_members([initial_members(TINY, 0, 1), initial_members(TINY, 1, 3)])
    two = dataclasses.replace(TINY, members=2)
    torch.manual_seed(5)
    before = torch.rand(3)
    alone = initial_members(two, 1, 2).state_dict()  # member 1 of a 2-member ensemble
    torch.manual_seed(5)
    initial_members(TINY, 0, 3)
    assert torch.equal(torch.rand(3), before)  # the global random state is untouched
    reseeded = initial_members(dataclasses.replace(TINY, seed=1), 0, 3).state_dict()
    for key, value in whole.items():
        assert torch.equal(parts.state_dict()[key], value), key
        assert torch.equal(alone[key], value.chunk(3)[1]), key
    assert not torch.equal(reseeded["cells.0.gates.weight"], whole["cells.0.gates.weight"])


def test_the_loss_is_each_members_own_masked_mse():
    g = torch.Generator().manual_seed(0)
    preds, target = torch.rand(2, 5, 3, 6, 6, generator=g), torch.rand(2, 5, 3, 6, 6, generator=g)
    water = (torch.rand(2, 1, 3, 6, 6, generator=g) > 0.3).float()  # another mask per member
    per_member = member_mse(preds, target, water)
    assert per_member.shape == (3,)
    for b in range(3):
        own = masked_mse(preds[:, :, b], target[:, :, b], water[:, :, b])
        torch.testing.assert_close(per_member[b], own, rtol=1e-6, atol=0)


def test_each_member_draws_its_windows_from_its_own_stream(set_a):
    choices = resamples(TINY, len(set_a.frames))
    args = (set_a, 2, 14, 12, True)
    whole = sample_windows(window_streams(0, 0, 3, range(3)), set_a, choices, *args[1:])
    tail = sample_windows(window_streams(0, 0, 3, range(1, 3)), set_a, choices[1:], *args[1:])
    assert torch.equal(whole.frames[:, :, 1:], tail.frames)
    assert torch.equal(whole.water[:, 1:], tail.water)
    assert torch.equal(whole.clock[:, :, 1:], tail.clock)
    later = sample_windows(window_streams(0, 0, 4, range(3)), set_a, choices, *args[1:])
    assert not torch.equal(later.frames, whole.frames)  # another epoch, other windows


def test_group_training_does_not_depend_on_the_grouping(set_a, single, tmp_path):
    choices = resamples(TINY, len(set_a.frames))
    whole = train_group(TINY, set_a, choices, 0, 3, str(tmp_path / "whole.pt"))
    parts = [train_group(TINY, set_a, choices[a:b], a, b, str(tmp_path / f"part{a}.pt"))
             for a, b in [(0, 1), (1, 3)]]
    assert whole["done"] == 2 and whole["epochs"].tolist() == [0, 1]
    in_process = weights(single)  # the default loop: exactly the one-group unit's members
    for key, value in whole["params"].items():
        np.testing.assert_array_equal(in_process[f"members.{key}"], value, err_msg=key)
    start = initial_members(TINY, 0, 3).state_dict()
    for key, value in whole["params"].items():
        assert value.dtype == np.float32
        joined = np.concatenate([part["params"][key] for part in parts])
        np.testing.assert_allclose(joined, value, rtol=0, atol=GROUPING_ATOL, err_msg=key)
    moved = max(np.abs(value - start[key].numpy()).max() for key, value in
                whole["params"].items())
    assert moved > 1e-3  # it trained: the agreement is not that of untouched weights


def test_member_groups_give_the_in_process_result(single, grouped):
    assert sorted(GROUPED_EPOCHS) == [("members 0-1", 0), ("members 0-1", 1), ("members 2-2", 0),
                                      ("members 2-2", 1), ("residual", 0)]
    assert not grouped.with_name("bundle.partial").exists()  # group checkpoints cleaned up
    a, b = weights(single), weights(grouped)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_allclose(b[key], a[key], err_msg=key, rtol=0, atol=GROUPING_ATOL)
    # the calibrated error quantiles are errors divided by std: relative differences
    np.testing.assert_allclose(errors_of(grouped)["quantiles"], errors_of(single)["quantiles"],
                               rtol=1e-4, atol=1e-5)
    assert load_bundle(single).manifest["precision"] == "fp32"


@pytest.mark.slow  # 2 worker processes import torch
def test_training_is_the_same_on_2_local_workers(ocean, grouped, tmp_path):
    """Exactly the weights of the groups run in this process (the next test: on dask)."""
    local = train(ocean, tmp_path, dataclasses.replace(TINY, member_groups=2),
                  executor={"executor": "local", "workers": 2})
    assert_same_weights(local, grouped)


@pytest.mark.slow  # 2 dask worker processes import torch
def test_cli_trains_member_groups_on_a_dask_scheduler(ocean, grouped, local_cluster, tmp_path,
                                                      monkeypatch, capsys):
    """``--member-groups 2 --executor dask``: the weights of the in-process groups."""
    data = write_ocean(ocean, tmp_path / "blobs.nc")
    out = tmp_path / "bundle"
    assert main(["train", "--out", str(out), *TINY_ARGS, "--data", str(data),
                 "--member-groups", "2",
                 "--executor", "dask", "--scheduler", local_cluster.scheduler_address]) == 0
    assert load_bundle(out).manifest["config"] == load_bundle(grouped).manifest["config"]
    assert_same_weights(out, grouped)
    capsys.readouterr()
    assert main(["train", "--out", str(out), *TINY_ARGS, "--data", str(data),
                 "--member-groups", "4"]) == 2  # other groups over a bundle (mixing: above)
    assert "exists and training never overwrites it" in capsys.readouterr().err
    assert main(["train", "--out", str(out), *TINY_ARGS, "--scheduler", "tcp://x:1"]) == 2
    assert "--executor dask" in capsys.readouterr().err
    if not torch.cuda.is_available():
        assert main(["train", "--out", str(tmp_path / "other"), *TINY_ARGS,
                     "--device", "cuda"]) == 2
        assert "no CUDA device" in capsys.readouterr().err


def test_a_failed_group_stops_the_run_and_a_resumed_run_continues_it(ocean, grouped, tmp_path,
                                                                     monkeypatch):
    save = groups.save_checkpoint
    failed = []

    def save_then_fail_once(path, payload):
        save(path, payload)
        if payload.get("group") == [2, 3] and not failed:  # after group 2-2's first epoch
            failed.append(path)
            raise OSError("the disk went away")

    monkeypatch.setattr(groups, "save_checkpoint", save_then_fail_once)
    config = dataclasses.replace(TINY, member_groups=2)
    # A unit's own exception is not retried (only a lost worker is): UnitError, a RuntimeError.
    with pytest.raises(RuntimeError, match="'members-002-003' failed: OSError: the disk went"):
        train(ocean, tmp_path, config)
    seen = []
    path = train(ocean, tmp_path, config, resume=True, on_epoch=lambda *e: seen.append(e[:2]))
    assert failed and ("members 2-2", 1) in seen and ("members 2-2", 0) not in seen
    assert_same_weights(path, grouped)


def test_a_rerun_continues_unfinished_groups_and_keeps_finished_ones(ocean, set_a, grouped,
                                                                     tmp_path):
    config = dataclasses.replace(TINY, member_groups=2)
    seen = []
    run = Run(tmp_path / "resumed" / "bundle", progress=False, threads=1, max_epochs_this_run=1,
              on_epoch=lambda *e: seen.append(e[:2]))
    with pytest.raises(Stopped, match="unfinished"):
        train_ensemble(ocean, config, run, DataSpec(split=SPLIT), components=())
    assert sorted(seen) == [("members 0-1", 0), ("members 2-2", 0)]
    first = run.group_checkpoint(0, 2)
    assert torch.load(first, weights_only=True)["done"] == 1 and not run.checkpoint.exists()
    # group 0-1 finishes on its own (as a retried unit would), group 2-2 stays at epoch 1
    choices = resamples(config, len(set_a.frames))
    assert train_group(config, set_a, choices[:2], 0, 2, str(first))["epochs"].tolist() == [1]
    seen.clear()
    run.resume, run.max_epochs_this_run = True, None
    train_ensemble(ocean, config, run, DataSpec(split=SPLIT), components=())
    assert seen == [("members 2-2", 1), ("residual", 0)]  # nothing redone
    assert_same_weights(run.out, grouped)  # = the uninterrupted run


def test_mixed_precision_bundle_is_float32_and_reproduces_its_check(ocean, single, tmp_path):
    """bf16 autocast on the CPU runs the CUDA code path; the bundle loads, its nets are float32
    on the CPU, and they reproduce the manifest's check slice."""
    path = train(ocean, tmp_path, precision="bf16")
    bundle = load_bundle(path)
    assert bundle.manifest["precision"] == "bf16" and bundle.manifest["device"] == "cpu"
    arrays = bundle.component("ensemble")[1]  # the nets' weights (the quantiles are config)
    assert all(a.dtype == np.float32 for a in arrays.values())
    fp32 = weights(single)
    assert max(np.abs(arrays[k] - fp32[k]).max() for k in arrays) > 1e-5  # autocast was on
    model = load_forecasters(bundle, ["ensemble"])["ensemble"]
    for net in (model.members, model.residual):
        assert {(p.dtype, p.device.type) for p in net.parameters()} == {(torch.float32, "cpu")}
    check = bundle.manifest["check"]
    val = make_splits(ocean, SPLIT)["val"]
    videos = [val[i] for i in range(len(val))
              if val[i].start in check["starts"] and val.region_index[i] == check["region_index"]]
    assert frames_digest(videos) == check["frames_sha256"]
    rmse = slice_rmse(model, videos, np.array(check["inits"]), check["leads"])
    np.testing.assert_allclose([rmse[0], rmse[-1]],
                               [check["rmse_lead_1"], check["rmse_lead_last"]], rtol=1e-5)


def test_nets_in_bf16_are_saved_as_float32(ocean, tmp_path):
    members = initial_members(TINY, 0, 3).to(torch.bfloat16)
    residual = initial_residual(TINY).to(torch.bfloat16)
    normaliser = Normaliser.fit(make_splits(ocean, SPLIT)["A"].frames())
    component = to_component(members, residual, normaliser, np.ones(10, np.float32),
                             {"train_config": TINY.to_dict()})
    for prefix, net in (("members", members), ("residual", residual)):
        for key, value in net.state_dict().items():
            saved = component[1][f"{prefix}.{key}"]
            assert saved.dtype == np.float32 and value.dtype == torch.bfloat16  # not converted
            np.testing.assert_array_equal(saved, value.float().numpy())
    bundle = load_bundle(save_bundle(tmp_path / "bundle", {}, {"ensemble": component}))
    model = from_component(*bundle.component("ensemble"))
    video = make_splits(ocean, SPLIT)["test"][0]
    fc = model.forecast(video, np.array([20]), 3)
    assert fc.mean.dtype == np.float32 and np.isfinite(fc.mean[:, :, video.mask]).all()


def test_fp16_training_scales_the_loss_and_resumes_the_scale(set_a, tmp_path):
    """fp16 autocast (on the CPU here) with a GradScaler whose state is checkpointed."""
    choices = resamples(TINY, len(set_a.frames))[:1]
    checkpoint = str(tmp_path / "group.pt")
    first = train_group(TINY, set_a, choices, 0, 1, checkpoint, precision="fp16", max_epochs=1)
    assert first["done"] == 1
    assert torch.load(checkpoint, weights_only=True)["scaler"]["_growth_tracker"] == 2
    rest = train_group(TINY, set_a, choices, 0, 1, checkpoint, precision="fp16")
    assert rest["done"] == 2 and rest["epochs"].tolist() == [1]
    scaler = torch.load(checkpoint, weights_only=True)["scaler"]
    assert scaler["scale"] > 1 and scaler["_growth_tracker"] == 4  # 2 steps x 2 epochs: resumed
    fp32 = train_group(TINY, set_a, choices, 0, 1, str(tmp_path / "fp32.pt"), precision="fp32")
    for value in rest["params"].values():
        assert value.dtype == np.float32 and np.isfinite(value).all()
    assert max(np.abs(rest["params"][k] - fp32["params"][k]).max() for k in fp32["params"]) > 0
