"""EnsembleForecaster: batched inits, causality, band arithmetic, bundle component round trip."""

import numpy as np
import pytest
import torch

from oceanlab.data.videos import Normaliser, Video
from oceanlab.forecast import Forecaster
from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet, stack_inputs, with_lead
from oceanlab.models.ensemble import (
    DEFAULT_CONTEXT,
    VAR_FLOOR,
    EnsembleForecaster,
    from_component,
    to_component,
)
from oceanlab.registry import BundleError

torch.set_num_threads(1)
LEADS = 4


def blob_video(n_frames=40, ny=14, nx=18, seed=0) -> Video:
    """A warm blob drifting east over a cool background, land in one corner."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)[:, None, None]
    y, x = np.mgrid[:ny, :nx]
    frames = 14 + 3 * np.exp(-((x - 2 - 0.5 * t) ** 2 + (y - ny / 2) ** 2) / 8.0)
    frames = (frames + 0.05 * rng.standard_normal(frames.shape)).astype(np.float32)
    mask = np.ones((ny, nx), bool)
    mask[:4, :5] = False
    frames[:, ~mask] = np.nan
    times = np.datetime64("2015-01-01T03") + np.arange(n_frames) * np.timedelta64(6, "h")
    return Video(frames, times.astype("datetime64[ns]"), mask, np.zeros((ny, nx)),
                 np.zeros((ny, nx)), "blob")


def forecaster(calibration=None, context=None, members=3, clock=False, advect=False,
               lead_channel=0):
    torch.manual_seed(0)
    nets = ConvLSTMNet(ConvLSTMConfig(clock=clock, filters=(4, 4, 4), members=members,
                                      advect=advect))
    resid = ConvLSTMNet(ConvLSTMConfig(clock=clock, filters=(4, 4, 4), members=1, delta=False,
                                       lead_channel=lead_channel))
    with torch.no_grad():  # make the members disagree visibly
        for p in nets.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return EnsembleForecaster(nets, resid, Normaliser(10.0, 20.0), calibration,
                              context=context, chunk=4)


def test_is_a_forecaster_with_the_right_shapes():
    video = blob_video()
    f = forecaster()
    assert isinstance(f, Forecaster)
    fc = f.forecast(video, np.array([10, 20, 30]), LEADS)
    assert fc.mean.shape == fc.std.shape == (3, LEADS, 14, 18)
    assert fc.samples.shape == (3, 3, LEADS, 14, 18)
    assert np.isnan(fc.mean[:, :, ~video.mask]).all() and np.isnan(fc.std[:, :, ~video.mask]).all()
    assert np.isfinite(fc.mean[:, :, video.mask]).all()
    assert (fc.std[:, :, video.mask] > 0).all()
    np.testing.assert_allclose(fc.mean, fc.samples.mean(1), atol=1e-4)


@pytest.mark.parametrize("clock", [False, True])
def test_all_inits_in_one_call_equal_one_init_at_a_time(clock):
    video = blob_video()
    f = forecaster(context=None, clock=clock)
    inits = np.array([25, 10, 11, 30, 17, 12])  # unsorted, more than one chunk
    batched = f.forecast(video, inits, LEADS)
    for i, init in enumerate(inits):
        alone = f.forecast(video, np.array([init]), LEADS)
        np.testing.assert_allclose(batched.mean[i], alone.mean[0], atol=1e-5)
        np.testing.assert_allclose(batched.std[i], alone.std[0], atol=1e-5)


@pytest.mark.parametrize("context", [3, 8])
def test_each_init_reads_its_context_frames_only(context):
    video = blob_video()
    f = forecaster(context=context, clock=True)
    inits = np.array([4, 12, 20, 27])  # the first has fewer frames than the context
    batched = f.forecast(video, inits, LEADS)
    for i, init in enumerate(inits):
        older = video.frames.copy()
        older[:max(0, init - context + 1)] = 30.0  # frames before the context do not matter
        changed = Video(older, video.times, video.mask, video.lat, video.lon)
        alone = f.forecast(changed, np.array([init]), LEADS)
        np.testing.assert_allclose(batched.mean[i], alone.mean[0], atol=1e-5)
        np.testing.assert_allclose(batched.std[i], alone.std[0], atol=1e-5)
    first = video.frames.copy()
    first[20 - context + 1] += 1.0  # the context's first frame does
    moved = Video(first, video.times, video.mask, video.lat, video.lon)
    assert not np.allclose(batched.mean[2], f.forecast(moved, np.array([20]), LEADS).mean[0])


def test_uses_no_frame_after_the_init():
    video = blob_video()
    f = forecaster(clock=True)
    fc = f.forecast(video, np.array([15]), LEADS)
    future = video.frames.copy()
    future[16:] = 30.0
    spoiled = Video(future, video.times, video.mask, video.lat, video.lon)
    np.testing.assert_array_equal(fc.mean, f.forecast(spoiled, np.array([15]), LEADS).mean)
    past = video.frames.copy()
    past[15] += 1.0  # but the init frame itself matters
    moved = Video(past, video.times, video.mask, video.lat, video.lon)
    assert not np.allclose(fc.mean, f.forecast(moved, np.array([15]), LEADS).mean)


def test_total_std_is_model_spread_plus_residual_variance():
    video = blob_video()
    f = forecaster()
    with torch.no_grad():  # a residual net that says s^2 = 1e-3 (normalised units) everywhere
        f.residual.head.weight.zero_()
        f.residual.head.bias.fill_(np.log(1e-3))
    fc = f.forecast(video, np.array([20]), LEADS)
    water = video.mask
    model_var = fc.samples.var(1, ddof=1)[:, :, water]
    resid_var = (1e-3 + VAR_FLOOR) * f.normaliser.scale ** 2
    np.testing.assert_allclose(fc.std[:, :, water] ** 2, model_var + resid_var, rtol=1e-3)
    assert model_var.mean() > 0.1 * resid_var  # the members do disagree


def test_calibration_scales_each_lead():
    video = blob_video()
    factors = np.array([0.5, 1.0, 2.0, 3.0], np.float32)
    raw = forecaster().forecast(video, np.array([20]), LEADS)
    cal = forecaster(factors).forecast(video, np.array([20]), LEADS)
    np.testing.assert_allclose(cal.std[0][:, video.mask],
                               raw.std[0][:, video.mask] * factors[:, None], rtol=1e-5)
    np.testing.assert_array_equal(cal.mean, raw.mean)
    longer = forecaster(factors).forecast(video, np.array([20]), LEADS + 2)  # reuse the last
    np.testing.assert_allclose(longer.std[0, -1][video.mask] / factors[-1],
                               forecaster().forecast(video, np.array([20]), LEADS + 2)
                               .std[0, -1][video.mask], rtol=1e-5)


def test_component_round_trip_and_bad_components():
    video = blob_video()
    f = forecaster(np.ones(LEADS, np.float32), context=DEFAULT_CONTEXT)
    config, arrays = to_component(f.members, f.residual, f.normaliser, f.calibration)
    back = from_component(config, arrays)
    assert back.context == DEFAULT_CONTEXT  # no training config: the default
    rollout = {"objective": "rollout", "warmup": 5, "window": 12}
    assert from_component({**config, "train_config": rollout}, arrays).context == 5
    next_frame = {**rollout, "objective": "next-frame"}
    assert from_component({**config, "train_config": next_frame}, arrays).context == 11
    np.testing.assert_allclose(back.forecast(video, np.array([12]), LEADS).mean,
                               f.forecast(video, np.array([12]), LEADS).mean, atol=1e-6)
    key = next(k for k in arrays if k.startswith("members.") and k.endswith("gates.weight"))
    with pytest.raises(BundleError, match="shape"):
        from_component(config, {**arrays, key: arrays[key][:, :1]})
    with pytest.raises(BundleError, match="missing"):
        from_component(config, {k: v for k, v in arrays.items() if k != key})
    wrong = {**config, "members_net": {**config["members_net"], "filters": [8, 8, 8]}}
    with pytest.raises(BundleError):
        from_component(wrong, arrays)
    with pytest.raises(BundleError, match="architecture"):
        from_component({**config, "members_net": {"filters": [4], "colour": 1}}, arrays)
    with pytest.raises(BundleError, match="lacks"):
        from_component({k: v for k, v in config.items() if k != "calibration"}, arrays)
    unlike = {**config, "residual_net": {**config["residual_net"], "sst_gain": 3.0}}
    with pytest.raises(BundleError, match="same architecture"):
        from_component(unlike, arrays)


def test_clock_channels_change_the_forecast():
    video = blob_video()
    f = forecaster(clock=True)
    fc = f.forecast(video, np.array([20]), LEADS)
    shifted = Video(video.frames, video.times + np.timedelta64(6, "h"), video.mask, video.lat,
                    video.lon)
    assert not np.allclose(fc.mean, f.forecast(shifted, np.array([20]), LEADS).mean)


def test_calibrated_and_raw_from_one_bundle_share_one_rollout(tmp_path, monkeypatch):
    from oceanlab.models import load_forecasters
    from oceanlab.registry import load_bundle, save_bundle

    video = blob_video()
    f = forecaster(np.array([0.5, 1.0, 2.0, 3.0], np.float32))
    save_bundle(tmp_path / "b", {}, {"ensemble": to_component(f.members, f.residual,
                                                                f.normaliser, f.calibration)})
    models = load_forecasters(load_bundle(tmp_path / "b"), ["ensemble", "ensemble-raw"])
    calls = []
    original = EnsembleForecaster.rollout_normalised
    monkeypatch.setattr(EnsembleForecaster, "rollout_normalised",
                        lambda self, *a: calls.append(1) or original(self, *a))
    inits = np.array([30, 12, 20])
    cal = models["ensemble"].forecast(video, inits, LEADS)
    raw = models["ensemble-raw"].forecast(video, inits, LEADS)
    assert len(calls) == 1
    np.testing.assert_array_equal(cal.mean, raw.mean)
    np.testing.assert_allclose(cal.std[:, :, video.mask] / raw.std[:, :, video.mask],
                               np.broadcast_to(f.calibration[None, :, None], (3, LEADS,
                                               int(video.mask.sum()))), rtol=1e-5)
    other = Video(video.frames + 0.5, video.times, video.mask, video.lat, video.lon, "blob")
    models["ensemble-raw"].forecast(other, inits, LEADS)
    assert len(calls) == 2  # a different video is computed afresh


def test_bf16_precision_stays_close_to_float32_and_bad_precision_is_refused():
    video = blob_video()
    exact = forecaster(clock=True)
    fast = EnsembleForecaster(exact.members, exact.residual, exact.normaliser, None,
                              context=None, chunk=4, precision="bf16")
    inits = np.array([10, 25])
    a, b = exact.forecast(video, inits, LEADS), fast.forecast(video, inits, LEADS)
    water = video.mask
    assert b.mean.dtype == np.float32 and b.std.dtype == np.float32
    assert not np.array_equal(a.mean[:, :, water], b.mean[:, :, water])  # bf16 really ran
    np.testing.assert_allclose(b.mean[:, :, water], a.mean[:, :, water], atol=0.02)
    np.testing.assert_allclose(b.std[:, :, water], a.std[:, :, water], rtol=0.05, atol=0.02)
    with pytest.raises(ValueError, match="precision"):
        EnsembleForecaster(exact.members, exact.residual, exact.normaliser, None,
                           precision="fp8")


@pytest.mark.parametrize(("advect", "lead_channel"), [(False, 0), (True, 0), (False, LEADS)])
def test_joint_step_equals_the_members_and_residual_net_run_apart(advect, lead_channel):
    """The forecaster runs members and residual net as one grouped net (advecting members or a
    lead-aware residual net: as two calls); a plain rollout with the two nets (members fed
    their own predictions, the residual net their mean and, when it takes it, the lead)
    agrees."""
    video = blob_video()
    f = forecaster(clock=True, advect=advect, lead_channel=lead_channel)
    init = 25
    mean, member_preds, resid_var = f.rollout_normalised(video, np.array([init]), LEADS)
    water = torch.as_tensor(video.mask, dtype=torch.float32)[None]
    frames = torch.as_tensor(f.normaliser.transform(video.frames[:init + 1]))[None, :, None]
    clock = f.clock(video.times[:init + LEADS])
    x = stack_inputs(frames, water[:, None], clock[:, :init + 1])
    with torch.no_grad():
        pred_m, state_m = f.members(x.expand(-1, -1, 3, -1, -1, -1))
        pred_r, state_r = f.residual(with_lead(x, f.residual, 1))
        preds, log_vars = [pred_m[:, -1]], [pred_r[:, -1, 0]]
        for k in range(1, LEADS):
            clock_k = clock[:, init + k:init + k + 1]
            out_m, state_m = f.members(stack_inputs(preds[-1][:, None], water.expand(1, 3, -1, -1),
                                                    clock_k.expand(-1, -1, 3, -1)), state_m)
            out_r, state_r = f.residual(with_lead(stack_inputs(
                preds[-1].mean(1, keepdim=True)[:, None], water[:, None], clock_k),
                f.residual, k + 1), state_r)
            preds.append(out_m[:, 0])
            log_vars.append(out_r[:, 0, 0])
    expected = torch.stack(preds, 1).transpose(1, 2).numpy()  # (1, member, lead, y, x)
    np.testing.assert_allclose(member_preds, expected, atol=1e-5)
    np.testing.assert_allclose(resid_var, np.exp(torch.stack(log_vars, 1).numpy()) + VAR_FLOOR,
                               rtol=1e-4)
    np.testing.assert_allclose(mean, expected.mean(1), atol=1e-5)
