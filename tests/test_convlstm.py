"""ConvLSTM of eqs. 8-12: peepholes, causal head, any grid size, masked loss, vectorised members."""

import numpy as np
import pytest
import torch

from oceanlab.data.synthetic import advect
from oceanlab.models.convlstm import (
    MAX_DISPLACEMENT,
    ConvLSTMConfig,
    ConvLSTMNet,
    masked_mse,
    semi_lagrangian,
    stack_inputs,
    with_lead,
)
from oceanlab.models.member_groups import split_members

torch.set_num_threads(1)


def tiny_net(members=1, **kw):
    torch.manual_seed(0)
    return ConvLSTMNet(ConvLSTMConfig(filters=(4, 4, 4), members=members, **kw))


def inputs(n=2, t=6, b=1, ny=12, nx=12, seed=1):
    g = torch.Generator().manual_seed(seed)
    frames = torch.rand(n, t, b, ny, nx, generator=g)
    water = torch.ones(n, b, ny, nx)
    water[..., :3, :3] = 0
    return stack_inputs(frames, water)


def test_peepholes_are_parameters_that_learn_and_are_saved():
    net = tiny_net()
    out, _ = net(inputs())
    out.square().mean().backward()
    state = net.state_dict()
    for k, cell in enumerate(net.cells):
        for name in ("w_ci", "w_cf", "w_co"):
            assert f"cells.{k}.{name}" in state
            grad = getattr(cell, name).grad
            assert grad is not None and grad.abs().sum() > 0, (k, name)
            assert getattr(cell, name).shape == (1, 4, 1, 1)  # per channel, not per cell


def test_prediction_for_t_plus_1_does_not_see_frame_t_plus_1():
    net = tiny_net(head_time=3)
    x = inputs(t=8)
    before, _ = net(x)
    changed = x.clone()
    changed[:, 5, :, 0] += 1.0  # input frame 5
    after, _ = net(changed)
    # prediction index t forecasts frame t + 1: indices 0..4 must not move, index 5 must
    assert torch.equal(before[:, :5], after[:, :5])
    assert not torch.allclose(before[:, 5], after[:, 5])


def test_dilated_layers_see_further_in_one_step_at_the_same_cost():
    """Gate dilations (1, 2, 4) and a 3 x 3 head reach 1 + 2 + 4 + 1 = 8 cells in one step;
    undilated layers 4. The parameters are the same."""
    plain, dilated = tiny_net(), tiny_net(dilations=(1, 2, 4))
    assert [p.shape for p in plain.parameters()] == [p.shape for p in dilated.parameters()]
    x = inputs(n=1, t=1, ny=24, nx=24)
    moved = x.clone()
    moved[0, 0, 0, 0, 12, 12 + 6] += 1.0  # 6 cells east of the watched cell (12, 12)
    for net, sees in ((plain, False), (dilated, True)):
        before, after = net(x)[0], net(moved)[0]
        assert bool(before[0, 0, 0, 12, 12] != after[0, 0, 0, 12, 12]) is sees
    assert ConvLSTMConfig.from_dict(dilated.config.to_dict()) == dilated.config
    with pytest.raises(ValueError, match="one integer >= 1 per layer"):
        ConvLSTMConfig(filters=(4, 4, 4), dilations=(1, 2))


def test_stepwise_equals_sequence():
    net = tiny_net(head_time=3)
    x = inputs(t=7)
    whole, _ = net(x)
    state, steps = None, []
    for t in range(7):
        out, state = net(x[:, t:t + 1], state)
        steps.append(out)
    assert torch.allclose(whole, torch.cat(steps, 1), atol=1e-6)


def test_runs_on_other_grid_sizes():
    net = tiny_net()
    out, state = net(inputs(ny=24, nx=40))
    assert out.shape == (2, 6, 1, 24, 40)
    assert state.h[0].shape == (2, 24, 40, 1, 4)


def test_land_is_masked_out_of_the_loss():
    pred = torch.rand(2, 3, 1, 8, 8)
    target = torch.rand(2, 3, 1, 8, 8)
    water = torch.ones(2, 1, 1, 8, 8)
    water[..., :4] = 0
    loss = masked_mse(pred, target, water)
    other = target.clone()
    other[..., :4] += 100.0  # change the target on land only
    assert torch.equal(loss, masked_mse(pred, other, water))
    other[..., 5] += 1.0  # and on water: the loss must change
    assert masked_mse(pred, other, water) > loss


def test_members_are_independent_and_match_separate_nets():
    net = tiny_net(members=3)
    x = inputs(b=3)
    out, _ = net(x)
    singles = split_members(net)
    for b, single in enumerate(singles):
        alone, _ = single(x[:, :, b:b + 1])
        assert torch.allclose(out[:, :, b:b + 1], alone, atol=1e-5)
    changed = x.clone()
    changed[:, :, 0] += 1.0
    out2, _ = net(changed)
    assert torch.equal(out[:, :, 1:], out2[:, :, 1:])
    assert not torch.allclose(out[:, :, 0], out2[:, :, 0])


def test_delta_net_starts_near_persistence():
    net = tiny_net(delta=True)
    x = inputs()
    out, _ = net(x)
    assert (out - x[:, :, :, 0]).abs().mean() < 0.1


def test_sst_gain_is_a_reparametrisation_of_the_first_layer_and_head():
    """A net that sees (sst - o) * g equals a plain net whose first layer weighs SST by g and
    the water mask by (its weight - g * o * SST weight), and whose head is divided by g."""
    gain, offset = 10.0, 0.5
    scaled = tiny_net(delta=True, sst_gain=gain, sst_offset=offset)
    plain = tiny_net(delta=True)
    state = {k: v.clone() for k, v in scaled.state_dict().items()}
    w = state["cells.0.gates.weight"]  # (4F, Cin + F, k, k): input channel 0 SST, 1 water
    w[:, 1] -= gain * offset * w[:, 0]
    w[:, 0] *= gain
    state["head.weight"] /= gain
    state["head.bias"] /= gain
    plain.load_state_dict(state)
    x = inputs()
    out_scaled, _ = scaled(x)
    out_plain, _ = plain(x)
    assert torch.allclose(out_scaled, out_plain, atol=1e-5)
    assert not torch.allclose(out_scaled, tiny_net(delta=True)(x)[0], atol=1e-3)


def test_semi_lagrangian_matches_the_generators_advection_over_water():
    """All water: the same bilinear departure-point sampling as the synthetic ocean's own
    advection step (edges clamped), for a displacement that varies over the grid."""
    rng = np.random.default_rng(0)
    field = rng.random((2, 10, 13)).astype(np.float32)
    v, u = (rng.uniform(-2, 2, (2, 10, 13)).astype(np.float32) for _ in range(2))
    moved = semi_lagrangian(torch.as_tensor(field), torch.ones(2, 10, 13),
                            torch.as_tensor(np.stack([v, u], 1)))
    np.testing.assert_allclose(moved.numpy(), advect(field, u, v), atol=1e-5)


def test_semi_lagrangian_never_pulls_land_into_the_water():
    """Water at 5 beside land filled with 0: every water cell stays 5 whatever the motion;
    a cell whose departure point is all land keeps its own value."""
    field = torch.full((1, 8, 8), 5.0)
    water = torch.ones(1, 8, 8)
    water[:, :, :3] = 0
    field = field * water
    displacement = torch.zeros(1, 2, 8, 8)
    displacement[:, 1] = 2.5  # from 2.5 cells west: into the land strip near x = 3..5
    moved = semi_lagrangian(field, water, displacement)
    np.testing.assert_allclose(moved[water > 0].numpy(), 5.0, atol=1e-6)


def test_advecting_net_starts_near_persistence_and_learns_its_displacement():
    net = tiny_net(advect=True)
    assert net.head.out_channels == 3  # dy, dx, source
    x = inputs()
    out, _ = net(x)
    assert out.shape == x[:, :, :, 0].shape
    assert (out - x[:, :, :, 0]).abs().mean() < 0.1
    # A frame shifted one cell east is fitted by moving water east: gradients reach the head.
    target = torch.roll(x[:, :, :, 0], 1, dims=-1)
    loss = masked_mse(out, target, x[:, :, :, 1])
    loss.backward()
    assert net.head.weight.grad.abs().sum() > 0
    assert torch.isfinite(net.head.weight.grad).all()
    with torch.no_grad():  # a bias of atanh(1 / MAX) moves everything one cell along +x
        net.head.weight.zero_()
        net.head.bias.copy_(torch.tensor([0.0, float(np.arctanh(1 / MAX_DISPLACEMENT)), 0.0]))
    shifted, _ = net(x)
    interior = (slice(None), slice(None), slice(None), slice(4, None), slice(4, None))
    np.testing.assert_allclose(shifted[interior].detach().numpy(),
                               x[:, :, :, 0][..., 4:, 3:-1].numpy(), atol=1e-5)


def test_lead_channel_is_one_more_input_holding_the_lead_over_the_leads():
    net = tiny_net(lead_channel=10)
    assert net.config.in_channels == tiny_net().config.in_channels + 1
    x = inputs()
    told = with_lead(x, net, 3)
    assert told.shape[3] == x.shape[3] + 1
    assert torch.equal(told[:, :, :, :-1], x) and torch.all(told[:, :, :, -1] == 0.3)
    per_step = with_lead(x, net, torch.arange(1, 7, dtype=torch.float32).expand(2, 6))
    assert torch.allclose(per_step[0, :, 0, -1, 0, 0], torch.arange(1, 7) / 10)
    assert with_lead(x, tiny_net(), 3) is x  # a net without the channel gets x itself
    out_a, _ = net(with_lead(x, net, 1))
    out_b, _ = net(with_lead(x, net, 9))
    assert not torch.allclose(out_a, out_b)  # the lead reaches the output
