"""The rotation-equivariant U-Net: symmetry of its Q maps, in-hand routing, caching, export, checkpoints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from pixelds.learning.networks import build_network, load_network, load_weights, network_config, save_network
from pixelds.learning.networks.equi_unet import SteerableConv


def scene(b: int, pixels: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Blocks of a few heights on the table and random in-hand crops (metres)."""
    g = torch.Generator().manual_seed(seed)
    depth = torch.zeros(b, pixels, pixels)
    for i in range(b):
        for _ in range(4):
            r, c = torch.randint(5, pixels - 15, (2,), generator=g).tolist()
            hr, wc = torch.randint(4, 10, (2,), generator=g).tolist()
            depth[i, r : r + hr, c : c + wc] += 0.03 * torch.randint(1, 3, (1,), generator=g).item()
    return depth, 0.03 * torch.rand(b, 24, 24, generator=g)


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return build_network(network_config(arch="equi_unet"))  # the recipes' size: 90 x 90, R = 8


@pytest.mark.parametrize("grad", [True, False])
@pytest.mark.parametrize("holding", [0, 1])
def test_quarter_turn_rotates_the_q_map_and_shifts_rotations_by_half(net, holding, grad):
    depth, in_hand = scene(2, 90)
    hold = torch.full((2,), holding)
    net.train(grad)
    with torch.set_grad_enabled(grad):
        q = net.q_all(depth, in_hand, hold).detach()
        for quarter in (1, 2, 3):
            turned = net.q_all(torch.rot90(depth, quarter, (1, 2)), in_hand, hold).detach()
            # np.rot90 turns (row, col) by +90 degrees in the pixelds convention (from +row to +col),
            # so the yaw of every action grows by quarter * pi / 2 = quarter * R / 2 rotation steps.
            expected = torch.roll(torch.rot90(q, quarter, (2, 3)), quarter * 4, dims=1)
            err = (turned - expected).abs().max().item()
            assert err <= 1e-5 * max(1.0, q.abs().max().item()), (quarter, err)
    net.train()
    assert q.std() > 1e-4  # not a constant map


def test_a_film_shift_below_every_pre_activation_leaves_the_map_its_detail_and_gradient():
    """FiLM comes after the activation: a shift that would switch a whole decoder level off before it
    (the map flat, no gradient back) leaves the map its detail and its gradient."""
    torch.manual_seed(0)
    model = build_network(network_config(arch="equi_unet", pixels=32, num_rotations=4))
    depth, in_hand = scene(2, 32)
    hold = torch.zeros(2, dtype=torch.long)
    pick = model.pick
    last = pick.cond[-1]
    f = pick.film_fields[-1]  # the top level's fields: their (scale, shift) are the last 2f outputs
    with torch.no_grad():  # scale 0, and a shift below every pre-activation of the level
        last.weight[-2 * f :].zero_()
        last.bias[-2 * f : -f] = 0.0
        last.bias[-f:] = -100.0
    q = model.q_all(depth, in_hand, hold)
    q.std().backward()
    grad = sum(float(p.grad.abs().sum()) for p in pick.up[-1].parameters())
    assert q.std() > 1e-4 and grad > 0


def test_a_decoder_conv_pushed_below_zero_still_gets_a_gradient():
    """The top decoder conv's pre-activations all negative: with a plain ReLU the map would go flat
    and the conv get no gradient; the leak keeps both."""
    torch.manual_seed(0)
    model = build_network(network_config(arch="equi_unet", pixels=32, num_rotations=4))
    depth, in_hand = scene(2, 32)
    top = model.pick.up[-1].conv
    with torch.no_grad():
        top.bias.fill_(-100.0)
    q = model.q_all(depth, in_hand, torch.zeros(2, dtype=torch.long))
    q.std().backward()
    grad = float(top.weights.grad.abs().sum())
    inner = max(float(m.detach().std()) for m in q[..., 2:-2, 2:-2])  # per scene; padding marks the border
    assert inner > 1e-4 and grad > 0


def test_a_yaw_step_of_the_scene_shifts_the_rotation_channels_forward():
    # Quarter turns shift the channels by R/2, which cannot tell +R/2 from -R/2, and pixels cannot turn a
    # scene by pi/R exactly. So check the library's conventions the network is built on: e2cnn's
    # rotation by +90 degrees is np.rot90 (pixelds' +90 degrees, from +row to +col), and its +pi/R
    # element maps the head's channel i to i + 1: the yaw index grows with the scene's rotation.
    from pixelds.learning.networks.equi_unet import _e2cnn

    gspaces, enn = _e2cnn()
    gspace = gspaces.Rot2dOnR2(N=16)
    x = torch.rand(1, 1, 8, 8)
    turned = enn.GeometricTensor(x, enn.FieldType(gspace, [gspace.trivial_repr])).transform(4).tensor
    assert torch.equal(turned, torch.rot90(x, 1, (2, 3)))
    step = gspace.quotient_repr(2)(1)  # the head's field under the +pi/8 rotation
    np.testing.assert_allclose(step, np.roll(np.eye(8), 1, axis=0), atol=1e-6)


def test_pick_ignores_in_hand_and_place_uses_it(net):
    depth, in_hand = scene(2, 90)
    other = torch.zeros_like(in_hand)
    pick = [net.q_all(depth, h, torch.zeros(2)) for h in (in_hand, other)]
    place = [net.q_all(depth, h, torch.ones(2)) for h in (in_hand, other)]
    assert torch.equal(pick[0], pick[1])
    assert (place[0] - place[1]).abs().max() > 1e-6


def test_filters_start_at_he_scale_so_the_signal_survives_the_depth(net):
    from pixelds.learning.networks.equi_unet import HEAD_INIT_SCALE

    convs = [m for m in net.pick.modules() if isinstance(m, SteerableConv)]
    for conv in convs:
        weight, _ = conv.filters()
        fan_in = weight[0].numel()
        he = math.sqrt(2.0 / fan_in) * (HEAD_INIT_SCALE if conv is net.pick.head else 1.0)
        assert weight.std().item() == pytest.approx(he, rel=1e-3)
    depth, _ = scene(4, 90)
    net.eval()
    with torch.no_grad():
        x = torch.nn.functional.pad(depth.unsqueeze(1) / net.config.height_scale, (3, 3, 3, 3))
        stds = []
        for level, (conv_a, conv_b) in enumerate(net.pick.down):
            x = torch.relu(conv_b(torch.relu(conv_a(torch.nn.functional.max_pool2d(x, 2) if level else x))))
            stds.append(x.std().item())
    net.train()
    assert min(stds) > 0.5 * stds[0], stds  # with e2cnn's own init the bottleneck had 1/5 of level 0


def test_state_dict_is_the_same_in_train_and_eval_mode_and_holds_only_parameters(net):
    train_keys = set(net.train().state_dict())
    eval_keys = set(net.eval().state_dict())
    net.train()
    assert train_keys == eval_keys == {n for n, _ in net.named_parameters()}


def test_cached_filters_follow_optimizer_steps_and_loaded_weights(tmp_path: Path):
    torch.manual_seed(1)
    model = build_network(network_config(arch="equi_unet", pixels=32, num_rotations=4))
    depth, in_hand = scene(2, 32)
    hold = torch.tensor([0, 1])
    model.eval()
    with torch.no_grad():
        before = model.q_all(depth, in_hand, hold)
        assert torch.equal(model.q_all(depth, in_hand, hold), before)  # cached filters, same result
        convs = [m for m in model.modules() if isinstance(m, SteerableConv)]
        expanded = sum(m.expansions for m in convs)
        model.train()  # online training switches around every action: that alone must not re-expand
        model.eval()
        assert torch.equal(model.q_all(depth, in_hand, hold), before)
        assert sum(m.expansions for m in convs) == expanded
    saved = save_network(model, tmp_path / "ckpt")
    model.train()
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    model.q_all(depth, in_hand, hold).square().mean().backward()
    opt.step()
    model.eval()
    with torch.no_grad():
        after = model.q_all(depth, in_hand, hold)
        assert (after - before).abs().max() > 1e-6  # the step reached the cached filters
        load_weights(model, saved)
        torch.testing.assert_close(model.q_all(depth, in_hand, hold), before)


def test_export_gives_plain_convolutions_with_the_same_q_maps(net):
    depth, in_hand = scene(2, 90, seed=5)
    hold = torch.tensor([0, 1])
    plain = net.export()
    assert not any(isinstance(m, SteerableConv) for m in plain.modules())
    assert sum(isinstance(m, torch.nn.Conv2d) for m in plain.pick.modules()) == 2 * 5 + 4 + 1
    net.eval()
    with torch.no_grad():
        torch.testing.assert_close(plain.q_all(depth, in_hand, hold), net.q_all(depth, in_hand, hold))
    net.train()


def test_checkpoints_load_back_and_refuse_another_arch(tmp_path: Path):
    torch.manual_seed(2)
    model = build_network(network_config(arch="equi_unet", pixels=32, num_rotations=4)).eval()
    folder = save_network(model, tmp_path / "equi")
    loaded = load_network(folder, expected_arch="equi_unet").eval()
    depth, in_hand = scene(2, 32)
    with torch.no_grad():
        assert torch.equal(
            loaded.q_all(depth, in_hand, torch.ones(2)), model.q_all(depth, in_hand, torch.ones(2))
        )
    with pytest.raises(ValueError, match="holds architecture 'equi_unet', expected 'unet'"):
        load_network(folder, expected_arch="unet")
    with pytest.raises(ValueError, match="architecture 'equi_unet'"):
        load_weights(build_network(network_config(arch="unet", pixels=32, num_rotations=4)), folder)


def test_the_leak_sets_how_much_gradient_a_unit_below_zero_passes():
    """Same weights, a decoder level pushed below zero: its gradient scales with ``leak``."""
    grads = {}
    for leak in (0.01, 0.1):
        torch.manual_seed(0)
        model = build_network(network_config(arch="equi_unet", pixels=32, num_rotations=4, leak=leak))
        depth, in_hand = scene(2, 32)
        top = model.pick.up[-1].conv
        with torch.no_grad():
            top.bias.fill_(-100.0)
        model.q_all(depth, in_hand, torch.zeros(2, dtype=torch.long)).std().backward()
        grads[leak] = float(top.weights.grad.abs().sum())
    assert grads[0.1] / grads[0.01] > 3
    with pytest.raises(ValueError, match="leak"):
        network_config(arch="equi_unet", leak=1.0)


def test_channels_must_be_whole_regular_fields():
    with pytest.raises(ValueError, match="multiple of 2 \\* num_rotations = 16"):
        network_config(arch="equi_unet", unet_channels=24)
    assert network_config(arch="equi_unet", num_rotations=4, unet_channels=24).unet_channels == 24


def test_stage_head_is_rotation_invariant_routed_per_sample_and_trains_the_encoder():
    from pixelds.learning.algorithms import ALGORITHMS, TensorBatch, compute_loss

    torch.manual_seed(0)
    net = build_network(network_config(arch="equi_unet", stage_head=True))
    depth, in_hand = scene(4, 90)
    hold = torch.tensor([0, 1, 0, 1])
    net.eval()
    with torch.no_grad():
        q, stage = net.q_all_and_stage(depth, in_hand, hold)
        assert torch.equal(q, net.q_all(depth, in_hand, hold)) and stage.shape == (4,)
        for quarter in (1, 2, 3):
            _, turned = net.q_all_and_stage(torch.rot90(depth, quarter, (1, 2)), in_hand, hold)
            assert torch.allclose(turned, stage, atol=1e-5)
        # A mixed batch gives each sample the prediction of its own primitive.
        _, pick_only = net.q_all_and_stage(depth[[0, 2]], in_hand[[0, 2]], hold[[0, 2]])
        _, place_only = net.q_all_and_stage(depth[[1, 3]], in_hand[[1, 3]], hold[[1, 3]])
        assert torch.allclose(stage[[0, 2]], pick_only, atol=1e-5)
        assert torch.allclose(stage[[1, 3]], place_only, atol=1e-5)
        actions = torch.tensor([[10, 20, 3]] * 4)
        q_at, stage_at = net.q_at(depth, in_hand, hold, actions, with_stage=True)
        assert torch.allclose(stage_at, stage, atol=1e-5)
    net.train()
    # The loss term: only states with a known tau* count, and its gradient reaches the encoder.
    n = 4
    batch = TensorBatch(
        depth=depth, in_hand=in_hand, holding=hold, action=actions, expert_action=actions,
        reward=torch.zeros(n), done=torch.zeros(n, dtype=torch.bool), tau=torch.tensor([6, 5, -1, 3]),
        tau_next=torch.tensor([5, 4, 3, 2]), next_depth=depth, next_in_hand=in_hand, next_holding=hold,
        is_expert=torch.ones(n, dtype=torch.bool), weight=torch.ones(n),
    )  # fmt: skip
    bc = ALGORITHMS["bc"]
    loss, terms, _ = compute_loss(bc, net, None, batch, 0.5, stage_weight=1.0)
    plain, plain_terms, _ = compute_loss(bc, net, None, batch, 0.5)
    assert "loss_stage" in terms and "loss_stage" not in plain_terms
    with torch.no_grad():
        _, pred = net.q_all_and_stage(depth, in_hand, hold)
    known = torch.tensor([0, 1, 3])
    expected = torch.nn.functional.smooth_l1_loss(pred[known], torch.tensor([6.0, 5.0, 3.0]))
    assert terms["loss_stage"] == pytest.approx(float(expected), rel=1e-4)
    net.zero_grad()
    (loss - plain).backward()  # the stage term alone
    first = net.pick.down[0][0].conv.weights.grad
    assert first is not None and first.abs().sum() > 0


def test_stage_options_are_checked():
    from pixelds.learning.config import TrainConfig
    from pixelds.typed_config import ConfigError, from_dict

    with pytest.raises(ValueError, match="network.stage_head: unknown key"):
        network_config(arch="unet", stage_head=True)
    base = {
        "task": "block_stacking",
        "network": {"arch": "equi_unet"},
        "algo": {"name": "bc", "stage_weight": 1.0},
    }
    with pytest.raises(ConfigError, match="needs network.stage_head"):
        from_dict(TrainConfig, base)
    base["network"]["stage_head"] = True
    assert from_dict(TrainConfig, base).algo.stage_weight == 1.0


def test_every_seed_starts_from_a_nearly_flat_q_map():
    # At the He scale the untrained map's spread differed 4x between seeds (std 0.19 / 0.82 / 0.21 on
    # block_stacking scenes); the head's 1/100 start makes every seed's softmax nearly uniform.
    depth, in_hand = scene(4, 90)
    holding = torch.zeros(4)
    for seed in range(3):
        torch.manual_seed(seed)
        net = build_network(network_config(arch="equi_unet"))
        with torch.no_grad():
            q = net.q_all(depth, in_hand, holding).reshape(4, -1)
        assert q.std(dim=1).max() < 0.02, seed
        uniform = math.log(q.shape[1])
        ce = -torch.log_softmax(q / 0.1, dim=1)[:, 0]  # any action's cross-entropy at temperature 0.1
        assert (ce - uniform).abs().max() < 0.5, seed
