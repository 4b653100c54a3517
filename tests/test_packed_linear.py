"""PackedInferenceLinear: same results as nn.Linear, packs only when reused, follows weight changes."""

from __future__ import annotations

import copy
import pickle

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from pixelds.learning.networks import build_network, network_config
from pixelds.learning.networks.packed_linear import PackedInferenceLinear, mkl_packing_available

needs_mkl = pytest.mark.skipif(not mkl_packing_available(), reason="torch build without MKL packed linear")


def layer(seed: int = 0) -> PackedInferenceLinear:
    torch.manual_seed(seed)
    return PackedInferenceLinear(300, 64)


def reference(m: nn.Linear, x: torch.Tensor) -> torch.Tensor:
    return F.linear(x, m.weight, m.bias)


@needs_mkl
def test_packs_on_second_identical_call_and_matches_linear() -> None:
    m, x = layer(), torch.randn(8, 300)
    with torch.no_grad():
        first = m(x)
        assert m.packs == 0  # one call alone never pays for packing
        second, third = m(x), m(x)
        assert m.packs == 1  # packed once, reused by the third call
        expected = reference(m, x)
    for out in (first, second, third):
        torch.testing.assert_close(out, expected, rtol=1e-5, atol=1e-5)


@needs_mkl
def test_weight_changes_are_followed() -> None:
    m, x = layer(), torch.randn(8, 300)
    opt = torch.optim.SGD(m.parameters(), lr=0.5)
    with torch.no_grad():
        m(x), m(x)
    assert m.packs == 1
    loss = m(x).square().sum()  # grad mode: the ordinary path, and the weights get a gradient
    loss.backward()
    assert m.weight.grad is not None and m.packs == 1
    opt.step()
    with torch.no_grad():
        torch.testing.assert_close(m(x), reference(m, x), rtol=1e-5, atol=1e-5)
        m(x)
        assert m.packs == 2
        m.load_state_dict(layer(seed=1).state_dict())  # in-place copy: same storage, new version
        torch.testing.assert_close(m(x), reference(layer(seed=1), x), rtol=1e-5, atol=1e-5)


@needs_mkl
def test_other_row_counts_and_alternation_do_not_pack() -> None:
    m = layer()
    with torch.no_grad():
        for rows in (1, 1, 64, 64):  # outside the useful range
            m(torch.randn(rows, 300))
        for _ in range(3):  # a different row count every call: each is a first sighting
            m(torch.randn(8, 300))
            m(torch.randn(16, 300))
    assert m.packs == 0


@needs_mkl
def test_copies_start_without_the_packed_weight() -> None:
    m, x = layer(), torch.randn(8, 300)
    with torch.no_grad():
        m(x), m(x)
        assert m._pack_cache.entry is not None
        for twin in [copy.deepcopy(m)] + [pickle.loads(pickle.dumps(m, protocol=p)) for p in (0, 2)]:
            assert twin._pack_cache.entry is None
            torch.testing.assert_close(twin(x), reference(m, x), rtol=1e-5, atol=1e-5)
    assert set(m.state_dict()) == {"weight", "bias"}


@needs_mkl
def test_a_train_eval_switch_drops_the_packed_weight() -> None:
    m, x = layer(), torch.randn(8, 300)
    m.eval()
    with torch.no_grad():
        m(x), m(x)
        assert m.packs == 1
        m.eval()  # no switch: kept
        assert m._pack_cache.entry is not None
        m.weight.data.add_(1.0)  # bypasses the version counter ...
        m.train()  # ... but a switch drops the copy, as the trainer does around every action
        assert m._pack_cache.entry is None
        torch.testing.assert_close(m(x), reference(m, x), rtol=1e-5, atol=1e-5)


@needs_mkl
def test_weights_made_in_inference_mode_take_the_ordinary_path() -> None:
    with torch.inference_mode():
        m, x = layer(), torch.randn(8, 300)
        outs = [m(x) for _ in range(3)]
    assert m.packs == 0
    torch.testing.assert_close(outs[2], reference(m, x))


def test_dynamic_filter_greedy_is_unchanged_by_packing() -> None:
    torch.manual_seed(0)
    cfg = network_config(arch="fcn_dynamic", pixels=32, num_rotations=4, in_hand_size=16)
    net = build_network(cfg).eval()
    depth = 0.03 * (torch.rand(1, 32, 32) > 0.9).float()
    in_hand, holding = 0.03 * torch.rand(1, 16, 16), torch.ones(1)
    with torch.no_grad():
        q = [net.q_all(depth, in_hand, holding) for _ in range(3)]
    if mkl_packing_available():
        assert net.place.head.kernel.fc[0].packs == 1
    torch.testing.assert_close(q[2], q[0], rtol=1e-5, atol=1e-6)


@needs_mkl
def test_autocast_takes_the_ordinary_path() -> None:
    m, x = layer(), torch.randn(8, 300)
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        outs = [m(x) for _ in range(3)]
    assert m.packs == 0 and all(o.dtype == torch.bfloat16 for o in outs)
