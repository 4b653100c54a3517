"""Q-map networks: shapes, rotation convention, routing, gradients, interface identities, checkpoints."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from pixelds.geometry import rotate_image
from pixelds.learning.networks import (
    ARCHITECTURES,
    FCN_ARCHITECTURES,
    NetworkConfig,
    UNetConfig,
    argmax_actions,
    autocast,
    build_network,
    compile_network,
    load_network,
    load_weights,
    network_config,
    padded_size,
    rotate_batch,
    save_network,
)

ALL_ARCHS = sorted(ARCHITECTURES)


def make_states(b: int, pixels: int, seed: int = 0, in_hand_size: int = 24) -> tuple[torch.Tensor, ...]:
    """Raw heightmaps in metres with a few blocks on the table, in-hand crops, holding alternating 0/1."""
    g = torch.Generator().manual_seed(seed)
    depth = torch.zeros(b, pixels, pixels)
    for i in range(b):
        for _ in range(3):
            r, c = torch.randint(0, pixels - 9, (2,), generator=g).tolist()
            depth[i, r : r + 9, c : c + 9] += 0.03
    depth += 0.002 * torch.rand(b, pixels, pixels, generator=g)
    in_hand = 0.03 * torch.rand(b, in_hand_size, in_hand_size, generator=g)
    holding = torch.arange(b) % 2
    return depth, in_hand, holding


def small(arch: str, **kw) -> NetworkConfig:
    return network_config(
        arch=arch, pixels=kw.pop("pixels", 32), num_rotations=kw.pop("num_rotations", 4), **kw
    )


# --- config ---------------------------------------------------------------------------------------------


def test_registry_names_the_thesis_architectures_and_the_fast_ones():
    assert set(ARCHITECTURES) == set(FCN_ARCHITECTURES) | {"unet", "equi_unet"}
    assert {a.name: a.config.__name__ for a in ARCHITECTURES.values()}["equi_unet"] == "EquiUNetConfig"
    with pytest.raises(ValueError, match="UNetConfig is for unet, not 'equi_unet'"):
        UNetConfig(arch="equi_unet")
    assert FCN_ARCHITECTURES == ("fcn_inhand", "fcn_inhand_global", "fcn_dynamic", "fcn_dynamic_pyramid")


def test_config_from_dict_round_trip_and_frozen():
    cfg = NetworkConfig.from_dict({"arch": "unet", "pixels": 64, "height_scale": 1})
    assert cfg.height_scale == 1.0 and isinstance(cfg.height_scale, float)
    assert NetworkConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.replace(num_rotations=4).num_rotations == 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.pixels = 10  # type: ignore[misc]


@pytest.mark.parametrize(
    "data, key",
    [
        ({"arch": "unet", "pixel": 90}, "pixel"),
        ({"arch": "unet", "pixels": "90"}, "pixels"),
        ({"arch": "unet", "pixels": True}, "pixels"),
        ({"arch": "unet", "height_scale": "0.1"}, "height_scale"),
        ({"arch": "unet", "dueling": 1}, "dueling"),
        ({"arch": "resnet"}, "arch"),
        ({"arch": "fcn_dynamic", "rotation_mode": "parallel"}, "rotation_mode"),
        ({"pixels": 90}, "arch"),
    ],
)
def test_config_rejects_unknown_keys_and_wrong_types_naming_the_key(data, key):
    with pytest.raises(ValueError, match=key):
        NetworkConfig.from_dict(data)


def test_padding_rule():
    # smallest multiple of 8 >= ceil(pixels * sqrt(2))
    assert padded_size(90) == 128 and padded_size(64) == 96 and padded_size(32) == 48
    for p in range(16, 200):
        s = padded_size(p)
        assert s % 8 == 0 and s >= p * math.sqrt(2) and s - 8 < math.ceil(p * math.sqrt(2))


# --- rotation helpers -----------------------------------------------------------------------------------


def _test_images() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    r, c = np.meshgrid(np.arange(30), np.arange(30), indexing="ij")
    blocks = np.zeros((30, 30))
    blocks[4:12, 6:9] = 1.0
    blocks[15:27, 18:22] = 0.5
    return [rng.random((30, 30)), blocks, np.sin(r / 3.0) * np.cos(c / 5.0), rng.random((24, 36))]


@pytest.mark.parametrize("theta", [0.0, 0.3, math.pi / 8, math.pi / 4, math.pi / 2, 2.0, -0.7, math.pi])
def test_rotate_batch_matches_geometry_rotate_image(theta):
    images = _test_images()
    for img in images:
        ref = rotate_image(img.astype(np.float64), theta, order=1)
        out = rotate_batch(torch.tensor(img)[None, None], torch.tensor([theta], dtype=torch.float64))[0, 0]
        assert np.abs(out.numpy() - ref).max() < 1e-9  # float64 path: agreement everywhere, borders included
        out32 = rotate_batch(torch.tensor(img, dtype=torch.float32)[None, None], torch.tensor([theta]))
        assert np.abs(out32[0, 0].numpy() - ref)[3:-3, 3:-3].max() < 1e-4


def test_rotate_batch_uses_a_different_angle_per_image():
    img = torch.tensor(_test_images()[0], dtype=torch.float32)
    thetas = torch.tensor([0.1, 1.0, 2.5])
    out = rotate_batch(img.expand(3, 2, 30, 30).contiguous(), thetas)
    for n, t in enumerate(thetas.tolist()):
        ref = rotate_image(img.numpy(), t)
        for ch in range(2):
            assert np.abs(out[n, ch].numpy() - ref).max() < 1e-4


def test_rotate_then_unrotate_is_identity_in_the_interior():
    r, c = torch.meshgrid(torch.arange(48.0), torch.arange(48.0), indexing="ij")
    smooth = (torch.sin(r / 4.0) + torch.cos(c / 6.0)).expand(5, 1, 48, 48)
    thetas = torch.tensor([0.0, math.pi / 8, 0.9, math.pi / 2, -2.2])
    back = rotate_batch(rotate_batch(smooth, thetas), -thetas)
    inner = (r - 23.5) ** 2 + (c - 23.5) ** 2 < 20.0**2
    assert (back - smooth)[:, 0][:, inner].abs().max() < 0.02  # bilinear twice: a slight blur only
    exact = rotate_batch(rotate_batch(smooth[:1], thetas[3:4]), -thetas[3:4])
    assert torch.allclose(exact, smooth[:1], atol=1e-5)  # a quarter turn maps pixel centres to centres


def test_bar_at_yaw_theta_lies_along_rows_after_rotation():
    # The convention: rotating by the gripper yaw puts the jaw axis (cos t, sin t) along +row.
    r, c = np.meshgrid(np.arange(41) - 20.0, np.arange(41) - 20.0, indexing="ij")
    for i in range(8):
        t = i * math.pi / 8
        dist = np.abs(-math.sin(t) * r + math.cos(t) * c)  # distance to the line along (cos t, sin t)
        bar = np.exp(-(dist**2) / 4.0) * (np.hypot(r, c) < 15)
        out = rotate_batch(torch.tensor(bar, dtype=torch.float32)[None, None], torch.tensor([t]))[0, 0]
        along_rows = out[:, 18:23].sum() / out.sum()
        assert along_rows > 0.9, (i, float(along_rows))


@pytest.mark.parametrize("num_rotations", [4, 8])
def test_one_step_rotation_of_a_rotation_symmetric_pattern(num_rotations):
    # A star with arms every pi/R is invariant under a rotation by one step pi/R.
    r, c = np.meshgrid(np.arange(49) - 24.0, np.arange(49) - 24.0, indexing="ij")
    star = np.zeros_like(r)
    for k in range(num_rotations):
        t = k * math.pi / num_rotations
        star += np.exp(-((-math.sin(t) * r + math.cos(t) * c) ** 2) / 8.0)
    star *= np.exp(-(r**2 + c**2) / (2 * 10.0**2))
    x = torch.tensor(star, dtype=torch.float32)[None, None]
    step = math.pi / num_rotations
    one = np.abs(rotate_batch(x, torch.tensor([step]))[0, 0].numpy() - star)
    half = np.abs(rotate_batch(x, torch.tensor([step / 2]))[0, 0].numpy() - star)
    assert one.max() < 0.05 * star.max() and one.mean() < 0.01  # only bilinear interpolation error
    assert half.mean() > 5 * one.mean()  # half a step is not a symmetry


# --- shapes, routing, gradients -------------------------------------------------------------------------


# equi_unet builds its filter bases in ~2 s; tests/test_equi_unet.py covers its 90 x 90, R = 8 size.
SHAPE_CASES = [
    (arch, pixels, r)
    for arch in ALL_ARCHS
    for pixels in (90, 64)
    for r in (8, 4)
    if arch != "equi_unet" or (pixels, r) == (64, 4)
]


@pytest.mark.parametrize("arch, pixels, num_rotations", SHAPE_CASES)
def test_output_shapes(arch, pixels, num_rotations):
    torch.manual_seed(0)
    net = build_network(network_config(arch=arch, pixels=pixels, num_rotations=num_rotations)).eval()
    depth, in_hand, holding = make_states(2, pixels)
    with torch.no_grad():
        q = net.q_all(depth, in_hand, holding)
    assert q.shape == (2, num_rotations, pixels, pixels) and q.dtype == torch.float32
    assert torch.isfinite(q).all()


@pytest.mark.parametrize("arch", ALL_ARCHS)
def test_gradients_reach_every_parameter_of_both_nets(arch):
    torch.manual_seed(0)
    net = build_network(small(arch, num_rotations=2))
    depth, in_hand, holding = make_states(2, 32)
    q = net.q_all(depth, in_hand, holding)
    (q.square().mean() + q.mean()).backward()
    for prefix in ("pick.", "place."):
        params = [(n, p) for n, p in net.named_parameters() if n.startswith(prefix)]
        assert params
        dead = [n for n, p in params if p.grad is None or not p.grad.abs().sum() > 0]
        assert not dead, dead
    assert not any(n.startswith("pick.") and "in_hand" in n for n, _ in net.named_parameters())


@pytest.mark.parametrize("arch", ALL_ARCHS)
def test_pick_ignores_in_hand_and_place_uses_it(arch):
    torch.manual_seed(0)
    net = build_network(small(arch)).eval()
    depth, in_hand, _ = make_states(2, 32)
    other = torch.zeros_like(in_hand)
    other[:, 6:18, 6:18] = 0.06
    # Grad mode keeps every call on the plain product (no packed weight, see packed_linear.py), so the
    # comparison can be exact.
    pick = [net.q_all(depth, h, torch.zeros(2)) for h in (in_hand, other)]
    place = [net.q_all(depth, h, torch.ones(2)) for h in (in_hand, other)]
    assert torch.equal(pick[0], pick[1])
    assert (place[0] - place[1]).abs().max() > 1e-6
    assert (pick[0] - place[0]).abs().max() > 1e-6  # separate networks


@pytest.mark.parametrize("arch", ALL_ARCHS)
def test_mixed_batches_route_each_sample_to_its_primitive(arch):
    torch.manual_seed(0)
    net = build_network(small(arch)).eval()
    depth, in_hand, _ = make_states(4, 32)
    holding = torch.tensor([True, False, False, True])
    with torch.no_grad():
        mixed = net.q_all(depth, in_hand, holding)
        for i in range(4):
            alone = net.q_all(depth[i : i + 1], in_hand[i : i + 1], holding[i : i + 1])
            torch.testing.assert_close(mixed[i : i + 1], alone, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("arch", ALL_ARCHS)
def test_q_at_equals_gathering_q_all_and_greedy_equals_argmax(arch):
    torch.manual_seed(0)
    net = build_network(small(arch)).eval()
    depth, in_hand, holding = make_states(4, 32, seed=1)
    g = torch.Generator().manual_seed(2)
    actions = torch.stack(
        [torch.randint(0, 32, (4,), generator=g), torch.randint(0, 32, (4,), generator=g),
         torch.randint(0, 4, (4,), generator=g)], dim=1
    )  # fmt: skip
    with torch.no_grad():
        q = net.q_all(depth, in_hand, holding)
        at = net.q_at(depth, in_hand, holding, actions)
    gathered = q[torch.arange(4), actions[:, 2], actions[:, 0], actions[:, 1]]
    torch.testing.assert_close(at, gathered, atol=1e-5, rtol=1e-4)
    best_actions, best_q = net.greedy(depth, in_hand, holding)
    flat = q.reshape(4, -1).argmax(dim=1)
    expected = torch.stack([(flat % (32 * 32)) // 32, flat % 32, flat // (32 * 32)], dim=1)
    assert torch.equal(best_actions, expected)
    torch.testing.assert_close(best_q, q.reshape(4, -1).max(dim=1).values)
    torch.testing.assert_close(net.q_at(depth, in_hand, holding, best_actions), best_q, atol=1e-5, rtol=1e-4)


def test_q_at_validates_actions_and_inputs():
    net = build_network(small("unet"))
    depth, in_hand, holding = make_states(2, 32)
    with pytest.raises(ValueError, match="out of range"):
        net.q_at(depth, in_hand, holding, torch.tensor([[0, 0, 4], [1, 1, 0]]))
    with pytest.raises(ValueError, match="actions"):
        net.q_at(depth, in_hand, holding, torch.zeros(2, 2, dtype=torch.long))
    with pytest.raises(ValueError, match="depth"):
        net.q_all(depth[:, :30], in_hand, holding)
    with pytest.raises(ValueError, match="in_hand"):
        net.q_all(depth, in_hand[:1], holding)


@pytest.mark.parametrize("arch", ["fcn_inhand", "fcn_dynamic_pyramid"])
def test_batched_and_loop_rotation_modes_agree(arch):
    torch.manual_seed(0)
    batched = build_network(small(arch)).eval()
    loop = build_network(small(arch, rotation_mode="loop")).eval()
    loop.load_state_dict(batched.state_dict())
    depth, in_hand, holding = make_states(2, 32)
    with torch.no_grad():
        torch.testing.assert_close(
            loop.q_all(depth, in_hand, holding), batched.q_all(depth, in_hand, holding), atol=1e-5, rtol=1e-4
        )


@pytest.mark.parametrize("arch", FCN_ARCHITECTURES)
def test_fcn_q_maps_follow_the_rotation_convention(arch):
    # Turning the scene by a quarter turn turns its Q maps and shifts the rotation index by R/2:
    # Q(rotate(s, -pi/2))[i + R/2] == rotate(Q(s)[i], -pi/2) for i < R/2 (exact up to float error).
    torch.manual_seed(0)
    net = build_network(small(arch, num_rotations=4)).eval()
    depth, in_hand, holding = make_states(2, 32, seed=5)
    turned = torch.stack([torch.tensor(rotate_image(d.numpy(), -math.pi / 2, order=0)) for d in depth])
    with torch.no_grad():
        q, q_turned = net.q_all(depth, in_hand, holding), net.q_all(turned, in_hand, holding)
    scale = q.abs().max()
    for b in range(2):
        for i in range(2):
            expected = torch.tensor(rotate_image(q[b, i].numpy(), -math.pi / 2, order=0))
            assert (q_turned[b, i + 2] - expected).abs().max() < 1e-4 * scale


def test_heights_are_normalised_inside_the_network():
    torch.manual_seed(0)
    a = build_network(small("fcn_dynamic", height_scale=0.1)).eval()
    b = build_network(small("fcn_dynamic", height_scale=0.2)).eval()
    b.load_state_dict(a.state_dict())
    depth, in_hand, holding = make_states(2, 32)
    with torch.no_grad():
        torch.testing.assert_close(a.q_all(depth, in_hand, holding), b.q_all(2 * depth, 2 * in_hand, holding))


# --- checkpoints ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("arch", ["unet", "fcn_dynamic_pyramid"])
def test_convolutions_run_channels_last_also_after_loading(arch, tmp_path: Path):
    # The inputs have one channel, so only channels-last *weights* make oneDNN/cuDNN run NHWC; a
    # channels-last input alone is silently ignored (measured: networks 10-25% slower).
    net = build_network(small(arch))
    loaded = load_network(save_network(net, tmp_path / "ckpt"))
    for model in (net, loaded):
        first = next(m for m in model.pick.modules() if isinstance(m, torch.nn.Conv2d))
        maps: list[torch.Tensor] = []
        handle = first.register_forward_hook(lambda _m, _i, out, seen=maps: seen.append(out))
        with torch.no_grad():
            model.q_all(*make_states(2, 32))
        handle.remove()
        assert maps and maps[0].is_contiguous(memory_format=torch.channels_last)
        assert not maps[0].is_contiguous()


@pytest.mark.parametrize("arch", ["unet", "fcn_inhand_global", "fcn_dynamic_pyramid"])
def test_save_load_round_trip_gives_identical_outputs(arch, tmp_path: Path):
    torch.manual_seed(0)
    net = build_network(small(arch)).eval()
    folder = save_network(net, tmp_path / "ckpt")
    meta = json.loads((folder / "config.json").read_text())
    assert meta["arch"] == arch and meta["format_version"] == 3 and meta["config"]["pixels"] == 32
    assert (folder / "model.safetensors").is_file()
    loaded = load_network(folder, expected_arch=arch).eval()
    assert loaded.config == net.config
    depth, in_hand, holding = make_states(2, 32)
    with torch.no_grad():
        assert torch.equal(loaded.q_all(depth, in_hand, holding), net.q_all(depth, in_hand, holding))


def test_loading_the_wrong_architecture_or_shapes_raises_value_error(tmp_path: Path):
    unet_dir = save_network(build_network(small("unet")), tmp_path / "unet")
    with pytest.raises(ValueError, match="holds architecture 'unet', expected 'fcn_dynamic_pyramid'"):
        load_network(unet_dir, expected_arch="fcn_dynamic_pyramid")
    with pytest.raises(ValueError, match="architecture 'unet'"):
        load_weights(build_network(small("fcn_dynamic")), unet_dir)
    with pytest.raises(ValueError, match="do not fit"):  # same arch, other sizes: shapes differ
        load_weights(build_network(small("unet", num_rotations=8)), unet_dir)
    with pytest.raises(ValueError, match="not a network checkpoint"):
        load_network(tmp_path / "nowhere")
    meta = json.loads((unet_dir / "config.json").read_text())
    meta["config"]["channels"] = 3
    (unet_dir / "config.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="channels"):
        load_network(unet_dir)
    meta["config"].pop("channels")
    meta["format_version"] = 99
    (unet_dir / "config.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="format_version"):
        load_network(unet_dir)


# --- devices, precision, compile ------------------------------------------------------------------------


def test_autocast_is_a_no_op_when_disabled_and_compile_keeps_state_dict_keys():
    net = build_network(small("unet")).eval()
    depth, in_hand, holding = make_states(2, 32)
    with torch.no_grad(), autocast("cpu", enabled=False):
        q = net.q_all(depth, in_hand, holding)
    keys = set(net.state_dict())
    compile_network(net, backend="eager")  # "eager" traces with dynamo but needs no C++ compiler
    assert set(net.state_dict()) == keys
    with torch.no_grad():
        torch.testing.assert_close(net.q_all(depth, in_hand, holding), q)


def test_cpu_autocast_is_opt_in_and_close_to_fp32():
    torch.manual_seed(0)
    net = build_network(small("unet")).eval()
    depth, in_hand, holding = make_states(2, 32)
    with torch.no_grad():
        ref = net.q_all(depth, in_hand, holding)
        with autocast("cpu"):  # CPU autocast needs cpu=True
            assert net.q_all(depth, in_hand, holding).dtype == torch.float32
        with autocast("cpu", cpu=True):
            q = net.q_all(depth, in_hand, holding)
    assert q.dtype == torch.bfloat16
    assert (q.float() - ref).abs().max() < 0.05 * ref.abs().max()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("arch", ["unet", "fcn_dynamic_pyramid"])
def test_cuda_forward_with_autocast_matches_cpu(arch):
    torch.manual_seed(0)
    net = build_network(small(arch)).eval()
    depth, in_hand, holding = make_states(2, 32)
    with torch.no_grad():
        ref = net.q_all(depth, in_hand, holding)
        net = net.cuda()
        q = net.q_all(depth.cuda(), in_hand.cuda(), holding.cuda())
        with autocast("cuda"):
            q_amp = net.q_all(depth.cuda(), in_hand.cuda(), holding.cuda())
    torch.testing.assert_close(q.cpu(), ref, atol=1e-3, rtol=1e-3)
    assert (q_amp.float().cpu() - ref).abs().max() < 0.05 * ref.abs().max() + 1e-3
    actions, _ = argmax_actions(q)
    assert actions.device.type == "cuda"


def test_library_code_never_sets_the_thread_count():
    package = Path(__file__).resolve().parents[1] / "pixelds" / "learning" / "networks"
    for path in package.glob("*.py"):
        assert "set_num_threads" not in path.read_text(), path
