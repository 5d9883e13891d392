"""Member families (``oceanlab.models.archs``): each direct family's shapes on any grid,
causality, members vectorised (B grouped members == B separate nets), leads past L rolled
out, bundles that record the family, and a tiny training that beats persistence."""

import dataclasses

import numpy as np
import pytest
import torch
from test_ensemble import blob_video
from tiny_training import SPLIT, blob_ocean, tiny_config
from tiny_training import train as train_tiny

from oceanlab.appcore.model_bundle import load_models
from oceanlab.cli import main
from oceanlab.data.io import write_ocean
from oceanlab.data.videos import Normaliser, make_splits
from oceanlab.forecast import truth_cube, valid_inits
from oceanlab.models import load_forecasters
from oceanlab.models.archs import ARCHS, arch_of, build_net, is_direct
from oceanlab.models.convlstm import ConvLSTMConfig
from oceanlab.models.direct import PhaseDilatedConv2d, grouped_conv
from oceanlab.models.ensemble import EnsembleForecaster, from_component, to_component
from oceanlab.models.member_groups import join_members
from oceanlab.registry import BundleError, load_bundle
from oceanlab.training import TrainConfig, initial_members, initial_residual, train_group
from oceanlab.training.windows import SplitArrays

torch.set_num_threads(1)
DIRECT = [arch for arch in ARCHS if is_direct(arch)]
K, L = 5, 4  # context frames and leads of the test nets


def net_config(arch, **overrides):
    """A tiny config of ``arch`` (8 channels, 2 blocks, K=5 frames in, L=4 leads out)."""
    settings = dict(clock=True, members=3, context=K, leads=L, hidden=8, blocks=2,
                    sst_gain=10.0, sst_offset=0.5)
    return ARCHS[arch].config(**{**settings, **overrides})


def perturbed(config, seed=0):
    """A net of ``config`` with its weights moved off their initial values (so heads that
    start at persistence or members that start alike differ visibly)."""
    torch.manual_seed(seed)
    net = build_net(config)
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.1 * torch.randn_like(p))
    return net


def net_inputs(n=2, b=3, ny=13, nx=17, fed=False, seed=1):
    g = torch.Generator().manual_seed(seed)
    frames = torch.rand(n, K, b, ny, nx, generator=g)
    water = torch.ones(n, b, ny, nx)
    water[..., :3, :4] = 0
    frames = frames * water[:, None]
    clock = torch.rand(n, b, 4, generator=g) * 2 - 1
    feed = torch.rand(n, L, b, ny, nx, generator=g) if fed else None
    return frames, water, clock, feed


def direct_forecaster(arch, members=3, calibration=None):
    members_net = perturbed(net_config(arch, members=members))
    residual = perturbed(net_config(arch, members=1, delta=False, fed=True), seed=1)
    return EnsembleForecaster(members_net, residual, Normaliser(10.0, 20.0), calibration,
                              chunk=4)


@pytest.mark.parametrize("arch", DIRECT)
@pytest.mark.parametrize("head", ["delta", "advect", "residual"])
@pytest.mark.parametrize("grid", [(13, 17), (24, 24), (6, 9)])
def test_each_family_writes_all_leads_at_once_on_any_grid(arch, head, grid):
    config = net_config(arch, delta=head == "delta", advect=head == "advect",
                        fed=head == "residual")
    frames, water, clock, feed = net_inputs(ny=grid[0], nx=grid[1], fed=config.fed)
    out = perturbed(config)(frames, water, clock, feed)
    assert out.shape == (2, L, 3, *grid)
    assert torch.isfinite(out).all()
    assert config.in_channels == K + 1 + 4 + (L if config.fed else 0)
    assert ARCHS[arch].config.from_dict(config.to_dict()) == config


@pytest.mark.parametrize("arch", DIRECT)
def test_heads_start_at_persistence_and_advect_water_only(arch):
    """A fresh delta or advecting head writes the last frame; an advecting net never moves
    land into water (a land value of 100 stays out)."""
    frames, water, clock, _ = net_inputs()
    for head in ("delta", "advect"):
        config = net_config(arch, delta=head == "delta", advect=head == "advect")
        torch.manual_seed(0)
        out = build_net(config)(frames, water, clock)
        wet = water[:, None].expand_as(out) > 0
        last = frames[:, -1:].expand_as(out)
        torch.testing.assert_close(out[wet], last[wet], rtol=0, atol=1e-6, msg=head)
    moved = perturbed(net_config(arch, delta=False, advect=True))
    on_land = frames + 100.0 * (1 - water[:, None])
    out = moved(on_land, water, clock)
    assert out[water[:, None].expand_as(out) > 0].max() < 5.0


@pytest.mark.parametrize("arch", DIRECT)
def test_grouped_members_equal_separate_nets(arch):
    """B members in one grouped net give each member's output of its own 1-member net, and
    one member's inputs never reach another's outputs."""
    config = net_config(arch, advect=True, delta=False)
    singles = [perturbed(dataclasses.replace(config, members=1), seed=b) for b in range(3)]
    joined = join_members(singles)
    assert type(joined) is type(singles[0]) and joined.config == config
    frames, water, clock, _ = net_inputs()
    out = joined(frames, water, clock)
    for b, single in enumerate(singles):
        alone = single(frames[:, :, b:b + 1], water[:, b:b + 1], clock[:, b:b + 1])
        torch.testing.assert_close(out[:, :, b:b + 1], alone, rtol=1e-4, atol=1e-5)
    changed = frames.clone()
    changed[:, :, 0] += 0.5
    out2 = joined(changed, water, clock)
    assert torch.equal(out[:, :, 1:], out2[:, :, 1:])
    assert not torch.allclose(out[:, :, 0], out2[:, :, 0])


@pytest.mark.parametrize("arch", DIRECT)
def test_a_forecast_reads_its_context_frames_only(arch):
    """The forecast from init t moves when frame t changes, not when a frame after t or
    before its K context frames changes."""
    video = blob_video()
    f = direct_forecaster(arch)
    init = 20
    base = f.forecast(video, np.array([init]), 6)
    for frame, moves in ((init + 1, False), (init + 8, False), (init - K, False),
                         (init, True), (init - K + 1, True)):
        changed = dataclasses.replace(video, frames=video.frames.copy())
        changed.frames[frame][video.mask] += 2.0
        fc = f.forecast(changed, np.array([init]), 6)
        same = np.array_equal(fc.mean, base.mean, equal_nan=True) and np.array_equal(
            fc.std, base.std, equal_nan=True)
        assert same is not moves, (frame, moves)


@pytest.mark.parametrize("arch", DIRECT)
def test_leads_past_L_are_rolled_out_on_the_members_own_forecasts(arch):
    """Leads 1..L come from one pass; leads L+1.. from the same nets reading each member's
    own last K frames (truth, then its forecasts) and the residual net the ensemble mean."""
    video = blob_video()
    f = direct_forecaster(arch)
    init, leads = 22, 2 * L + 1
    mean, member_preds, resid_var = f.rollout_normalised(video, np.array([init]), leads)
    short = f.rollout_normalised(video, np.array([init]), L)
    np.testing.assert_allclose(member_preds[:, :, :L], short[1], atol=1e-6)
    np.testing.assert_allclose(resid_var[:, :L], short[2], rtol=1e-5)
    assert member_preds.shape == (1, 3, leads, 14, 18) and resid_var.shape == (1, leads, 14, 18)
    # the second block by hand: each member's history is truth then its own first block
    truth = torch.as_tensor(f.normaliser.transform(video.frames[init - K + 1:init + 1]))
    first = torch.as_tensor(member_preds[0, :, :L]).transpose(0, 1)  # (L, B, Y, X)
    history = torch.cat([truth[:, None].expand(-1, 3, -1, -1), first])[-K:][None]
    water = torch.as_tensor(video.mask, dtype=torch.float32)[None, None].expand(1, 3, -1, -1)
    clock = f.clock(video.times[init:init + L + 1])[0, -1:, 0]  # the frame init + L
    with torch.no_grad():
        second = f.members(history, water, clock[:, None].expand(-1, 3, -1))
    np.testing.assert_allclose(member_preds[0, :, L:2 * L],
                               second[0].transpose(0, 1).numpy(), atol=1e-5)
    np.testing.assert_allclose(mean, member_preds.mean(1), atol=1e-6)


@pytest.mark.parametrize("arch", DIRECT)
def test_component_records_the_family_and_round_trips(arch):
    video = blob_video()
    f = direct_forecaster(arch, calibration=np.linspace(1, 2, L).astype(np.float32))
    config, arrays = to_component(f.members, f.residual, f.normaliser, f.calibration)
    assert config["arch"] == arch
    back = from_component(config, arrays)
    assert arch_of(back.members.config) == arch and back.context == K
    inits = np.array([3, 15, 30])  # init 3 has fewer than K frames: the first is repeated
    a, b = f.forecast(video, inits, L), back.forecast(video, inits, L)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.std, b.std)
    with pytest.raises(BundleError, match="unknown architecture 'transformer'"):
        from_component({**config, "arch": "transformer"}, arrays)
    other = next(name for name in DIRECT if name != arch)
    with pytest.raises(BundleError, match="members weights do not match the architecture"):
        from_component({**config, "arch": other}, arrays)
    with pytest.raises(BundleError, match="bad members architecture"):
        from_component({**config, "arch": "convlstm"}, arrays)


def test_a_component_without_a_family_loads_as_the_convlstm():
    torch.manual_seed(0)
    members = build_net(ConvLSTMConfig(filters=(4, 4, 4), members=2))
    residual = build_net(ConvLSTMConfig(filters=(4, 4, 4), members=1, delta=False))
    config, arrays = to_component(members, residual, Normaliser(10.0, 20.0), np.ones(3))
    assert config.pop("arch") == "convlstm"
    assert arch_of(from_component(config, arrays).members.config) == "convlstm"


def test_members_and_residual_net_must_be_of_one_family():
    direct = direct_forecaster("simvp")
    with pytest.raises(ValueError, match="one family"):
        EnsembleForecaster(direct.members, perturbed(net_config(
            "unet", members=1, delta=False, fed=True)), direct.normaliser, None)
    with pytest.raises(ValueError, match="one fed member"):
        EnsembleForecaster(direct.members, perturbed(net_config("simvp", members=1)),
                           direct.normaliser, None)


def test_train_config_builds_each_family_and_refuses_misfits():
    assert TrainConfig().arch == "convlstm"
    assert arch_of(TrainConfig().member_net()) == "convlstm"
    old = TrainConfig().to_dict()
    del old["arch"], old["hidden"], old["blocks"]  # a manifest from before the families
    assert TrainConfig.from_dict(old) == TrainConfig()
    for arch in DIRECT:
        config = tiny_config(arch=arch, window=16, warmup=6, hidden=12, blocks=3)
        members, residual = config.member_net(), config.residual_net()
        assert arch_of(members) == arch_of(residual) == arch
        assert (members.context, members.leads, members.hidden, members.blocks) == (6, 10, 12, 3)
        assert members.members == config.members and not members.fed
        assert residual.members == 1 and residual.fed and not (residual.delta or
                                                                residual.advect)
        assert initial_members(config, 0, 2).config == dataclasses.replace(members, members=2)
        assert initial_residual(config).head.bias.detach().mean() == pytest.approx(np.log(1e-4))
    with pytest.raises(ValueError, match="unknown architecture 'lstm'"):
        tiny_config(arch="lstm")
    with pytest.raises(ValueError, match="train it with objective rollout"):
        tiny_config(arch="simvp", objective="next-frame", window=16)
    with pytest.raises(ValueError, match="warmup \\+ leads = 16 frames or more"):
        tiny_config(arch="unet", window=14, warmup=6)


@pytest.mark.parametrize("arch", DIRECT)
def test_group_training_of_a_family_does_not_depend_on_the_grouping(arch, tmp_path):
    """Members trained as one unit or in two give the same weights (their own windows, loss
    and initial weights): the family is vectorised over members in training too."""
    config = tiny_config(arch=arch, members=3, window=16, warmup=6, hidden=8, blocks=1,
                         epochs=2, steps_per_epoch=2, select_every=1)
    splits = make_splits(blob_ocean(), SPLIT)
    data = SplitArrays.of(splits["A"], Normaliser.fit(splits["A"].frames()))
    select = SplitArrays.of(splits["val"], Normaliser.fit(splits["A"].frames()))
    choices = np.stack([np.arange(len(data.frames))] * 3)
    whole = train_group(config, data, choices, 0, 3, str(tmp_path / "whole.pt"),
                        select_data=select)
    parts = [train_group(config, data, choices[a:b], a, b, str(tmp_path / f"part{a}.pt"),
                         select_data=select) for a, b in [(0, 1), (1, 3)]]
    start = initial_members(config, 0, 3).state_dict()
    assert whole["selection"]["epoch"] != [-1, -1, -1]
    for key, value in whole["params"].items():
        joined = np.concatenate([part["params"][key] for part in parts])
        np.testing.assert_allclose(joined, value, rtol=0, atol=1e-5, err_msg=key)
    assert max(np.abs(v - start[k].numpy()).max() for k, v in whole["params"].items()) > 1e-3


def skill_ratio(forecaster, videos, leads: int) -> np.ndarray:
    """RMSE per lead over persistence's, over the water cells of every valid init."""
    err, pers = [], []
    for i in range(len(videos)):
        video = videos[i]
        inits = valid_inits(len(video.frames), leads)
        truth = truth_cube(video, inits, leads)
        err.append((forecaster.forecast(video, inits, leads).mean - truth)[:, :, video.mask])
        pers.append((video.frames[inits][:, None] - truth)[:, :, video.mask])
    def rmse(parts):
        return np.sqrt(np.mean(np.concatenate(parts) ** 2, axis=(0, 2)))
    return rmse(err) / rmse(pers)


@pytest.mark.parametrize("arch", DIRECT)
def test_a_tiny_training_of_each_family_beats_persistence_at_lead_1_and_L(arch, tmp_path):
    """Seconds of training on a drifting blob: the bundle records the family, loads as the
    ``ensemble`` and beats persistence at lead 1 and lead L on the test split, by a margin its
    untrained members (which start at persistence) miss."""
    ocean = blob_ocean()
    config = tiny_config(arch=arch, members=2, window=16, warmup=6, hidden=8, blocks=2,
                         epochs=6, steps_per_epoch=10, lr=1e-2, batch=4, crop=0)
    bundle = load_bundle(train_tiny(ocean, tmp_path, config))
    assert bundle.manifest["config"]["arch"] == arch
    assert bundle.component("ensemble")[0]["arch"] == arch
    trained = load_forecasters(bundle)["ensemble"]
    splits = make_splits(ocean, SPLIT)
    ratio = skill_ratio(trained, splits["test"], config.leads)
    assert ratio[0] < 0.85 and ratio[-1] < 0.85, ratio
    untrained = EnsembleForecaster(initial_members(config, 0, 2), initial_residual(config),
                                   trained.normaliser, None)
    assert skill_ratio(untrained, splits["test"], config.leads)[[0, -1]].min() > 0.95


def test_cli_trains_a_direct_family(tmp_path, capsys):
    """``oceanlab train --arch unet`` with tiny options writes a unet bundle that forecasts
    and that the app loads; a bad family is a one-line error."""
    path = write_ocean(blob_ocean(), tmp_path / "blob.nc")
    out = tmp_path / "unet"
    assert main(["train", "--arch", "unet", "--out", str(out), "--data", str(path),
                 "--split", "40:20", "--members", "2", "--epochs", "1", "--steps-per-epoch",
                 "2", "--residual-epochs", "1", "--residual-steps-per-epoch", "1",
                 "--batch", "2", "--window", "16", "--warmup", "6", "--crop", "12",
                 "--calib-videos", "1", "--calib-stride", "10", "--threads", "1",
                 "--components", "ensemble", "--quiet"]) == 0
    bundle = load_bundle(out)
    assert bundle.manifest["config"]["arch"] == "unet"
    model = load_forecasters(bundle, ["ensemble"])["ensemble"]
    assert arch_of(model.members.config) == "unet" and model.context == 6
    video = make_splits(blob_ocean(), SPLIT)["test"][0]
    fc = model.forecast(video, np.array([12, 20]), 10)
    assert np.isfinite(fc.mean[:, :, video.mask]).all() and (fc.std[:, :, video.mask] > 0).all()
    assert {"ensemble", "ensemble-raw"} <= set(load_models(out).forecasters)
    with pytest.raises(SystemExit):
        main(["train", "--arch", "resnet", "--out", str(tmp_path / "never")])
    assert "invalid choice: 'resnet'" in capsys.readouterr().err


@pytest.mark.parametrize("grid", [(13, 17), (12, 12), (4, 5)])
def test_the_phase_dilated_conv_is_the_dilated_conv(grid):
    """The translator's dilated depthwise conv, run on its phase sub-grids, gives the dilated
    conv's outputs and gradients on any grid, with the same parameters."""
    torch.manual_seed(0)
    fast = grouped_conv(2, 3, 3, 7, dilation=3, depthwise=True)
    plain = torch.nn.Conv2d(6, 6, 7, padding=9, dilation=3, groups=6)
    assert isinstance(fast, PhaseDilatedConv2d)
    plain.load_state_dict(fast.state_dict())
    x = torch.randn(2, 6, *grid, requires_grad=True)
    x_plain = x.detach().clone().requires_grad_()
    out, out_plain = fast(x), plain(x_plain)
    torch.testing.assert_close(out, out_plain, rtol=1e-5, atol=1e-5)
    out.square().sum().backward()
    out_plain.square().sum().backward()
    torch.testing.assert_close(x.grad, x_plain.grad, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(fast.weight.grad, plain.weight.grad, rtol=1e-4, atol=1e-4)
