"""Each loss term against hand-computed values on tiny tensors, and how algorithms combine them."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from pixelds.learning import losses
from pixelds.learning.algorithms import ALGORITHMS, TensorBatch, compute_loss


def test_huber():
    out = losses.huber(torch.tensor([0.0, 2.0, -0.5]), torch.tensor([0.5, 0.0, 0.0]))
    assert torch.allclose(out, torch.tensor([0.125, 1.5, 0.125]))


def test_td_target_and_loss():
    r = torch.tensor([0.0, 1.0])
    done = torch.tensor([False, True])
    nxt = torch.tensor([0.8, 5.0])
    assert torch.allclose(losses.td_target(r, done, nxt, 0.5), torch.tensor([0.4, 1.0]))
    assert torch.allclose(
        losses.td_loss(torch.tensor([0.4, 3.0]), r, done, nxt, 0.5), torch.tensor([0.0, 1.5])
    )


def test_qstar_target():
    tau = torch.tensor([0, 1, 3, -1])
    assert torch.allclose(losses.qstar_target(tau, 0.5), torch.tensor([1.0, 0.5, 0.125, 0.0]))
    q = torch.tensor([1.0, 0.0, 0.125, 0.5])
    assert torch.allclose(losses.qstar_loss(q, tau, 0.5), torch.tensor([0.0, 0.125, 0.0, 0.125]))


def _qmap():
    # (B=1, R=2, H=1, W=2): flat order is rot-major, then row, then col -> [0, 1, 2, 3]
    return torch.tensor([[[[0.0, 1.0]], [[2.0, 3.0]]]])


def test_cross_entropy_over_the_whole_map():
    q = _qmap()
    a = torch.tensor([[0, 1, 1]])  # row 0, col 1, rot 1 -> flat index 3
    expected = math.log(sum(math.exp(v) for v in (0, 1, 2, 3))) - 3
    assert losses.cross_entropy(q, a).item() == pytest.approx(expected, abs=1e-6)
    expected_t = math.log(sum(math.exp(v / 2) for v in (0, 1, 2, 3))) - 1.5
    assert losses.cross_entropy(q, a, temperature=2.0).item() == pytest.approx(expected_t, abs=1e-6)


def test_sdqfd_margin_averages_all_violations():
    q = _qmap()
    # expert = 3; with margin 1.5 only the action worth 2 violates: 2 + 1.5 - 3 = 0.5
    assert losses.sdqfd_margin(q, torch.tensor([[0, 1, 1]]), margin=1.5).item() == pytest.approx(0.5)
    # expert = 0; margin 0.5: violations 1.5, 2.5, 3.5 -> mean 2.5
    assert losses.sdqfd_margin(q, torch.tensor([[0, 0, 0]]), margin=0.5).item() == pytest.approx(2.5)


def test_masked_mean():
    v = torch.tensor([1.0, 2.0, 3.0])
    assert losses.masked_mean(v).item() == pytest.approx(2.0)
    assert losses.masked_mean(v, torch.tensor([True, False, True])).item() == pytest.approx(2.0)
    assert losses.masked_mean(v, torch.tensor([False, False, False])).item() == 0.0
    assert losses.masked_mean(v, weight=torch.tensor([1.0, 0.0, 3.0])).item() == pytest.approx(2.5)


class TableNet(nn.Module):
    """Q maps that are parameters: a stand-in network exposing the PixelQNetwork interface."""

    def __init__(self, q):
        super().__init__()
        self.q = nn.Parameter(q.clone())

    def q_all(self, depth, in_hand, holding):
        return self.q

    def q_at(self, depth, in_hand, holding, actions):
        b, r, h, w = self.q.shape
        idx = actions[:, 2] * h * w + actions[:, 0] * w + actions[:, 1]
        return self.q.reshape(b, -1).gather(1, idx.unsqueeze(1)).squeeze(1)

    def greedy(self, depth, in_hand, holding):
        b = self.q.shape[0]
        return None, self.q.reshape(b, -1).max(dim=1).values


def _batch(b=2):
    z = torch.zeros(b, 1, 2)
    return TensorBatch(
        depth=z, in_hand=z, holding=torch.zeros(b, dtype=torch.bool),
        action=torch.tensor([[0, 0, 0], [0, 1, 1]]),
        expert_action=torch.tensor([[0, 1, 1], [0, 1, 1]]),
        reward=torch.tensor([0.0, 1.0]), done=torch.tensor([False, True]),
        tau=torch.tensor([3, 1]), tau_next=torch.tensor([2, 0]), next_depth=z, next_in_hand=z,
        next_holding=torch.zeros(b, dtype=torch.bool),
        is_expert=torch.tensor([False, True]), weight=torch.ones(b),
    )  # fmt: skip


def test_algorithms_compose_their_terms():
    q = torch.arange(8, dtype=torch.float32).reshape(2, 2, 1, 2) / 10
    net, target = TableNet(q), TableNet(q + 1)
    b = _batch()
    q_sa = net.q_at(None, None, None, b.action)
    ce = losses.cross_entropy(net.q, b.expert_action, 2.0)
    qstar = losses.qstar_loss(q_sa, b.tau_next, 0.5).mean()
    td = losses.td_loss(q_sa, b.reward, b.done, target.greedy(None, None, None)[1], 0.5).mean()

    total, terms, _ = compute_loss(
        ALGORITHMS["adet_qstar"], net, target, b, 0.5, ce_weight=0.3, temperature=2.0
    )
    # ADET's imitation term uses expert samples only (the second one).
    assert total.item() == pytest.approx((qstar + 0.3 * ce[1]).item(), abs=1e-6)
    total, _, _ = compute_loss(ALGORITHMS["adet"], net, target, b, 0.5, ce_weight=0.3, temperature=2.0)
    assert total.item() == pytest.approx((td + 0.3 * ce[1]).item(), abs=1e-6)
    # DAgger labels every state, weight 1, temperature 1.
    total, _, _ = compute_loss(ALGORITHMS["dagger"], net, target, b, 0.5)
    assert total.item() == pytest.approx(losses.cross_entropy(net.q, b.expert_action).mean().item(), abs=1e-6)
    total, _, _ = compute_loss(ALGORITHMS["dqn_qstar"], net, target, b, 0.5)
    assert total.item() == pytest.approx(qstar.item(), abs=1e-6)
    total, _, _ = compute_loss(ALGORITHMS["bc"], net, target, b, 0.5)
    assert total.item() == pytest.approx(losses.cross_entropy(net.q, b.expert_action)[1].item(), abs=1e-6)
    total, terms, _ = compute_loss(ALGORITHMS["sdqfd"], net, target, b, 0.5, ce_weight=1.0, margin=0.2)
    assert set(terms) >= {"loss_td", "loss_sdqfd"}
    total.backward()
    assert net.q.grad is not None and net.q.grad.abs().sum() > 0


def test_every_algorithm_of_the_thesis_table_is_named():
    assert {"dqn", "dqn_qstar", "dqn_guided", "dqn_qstar_guided", "dagger", "adet", "adet_qstar"} <= set(
        ALGORITHMS
    )
    assert {"sdqfd", "bc"} <= set(ALGORITHMS)
