"""Loss terms as small pure functions over a batch (thesis 3.2, plus a strict DQfD-style margin and BC).

Every function takes tensors and returns per-sample losses (B,) so the trainer can weight them
(importance weights, expert masks) and log each term; ``masked_mean`` reduces them.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def huber(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Per-sample Huber loss (thesis eq. 3.7): 0.5 d^2 for |d| < 1, |d| - 0.5 otherwise."""
    return F.smooth_l1_loss(x, y, reduction="none", beta=1.0)


def td_target(
    reward: torch.Tensor, done: torch.Tensor, next_q_max: torch.Tensor, gamma: float
) -> torch.Tensor:
    """DQN target y = r for terminal transitions, r + gamma * max_a' Qbar(s', a') otherwise."""
    return reward + gamma * (~done).to(reward.dtype) * next_q_max


def td_loss(
    q_sa: torch.Tensor, reward: torch.Tensor, done: torch.Tensor, next_q_max: torch.Tensor, gamma: float
) -> torch.Tensor:
    """Huber TD error against the target network's bootstrapped value (thesis Alg. 6)."""
    return huber(q_sa, td_target(reward, done, next_q_max.detach(), gamma))


def qstar_target(tau_next: torch.Tensor, gamma: float) -> torch.Tensor:
    """y = gamma ** tau*(s'): 1 when s' is the goal, 0 when s' is invalid (tau* = -1)."""
    y = torch.pow(
        torch.as_tensor(gamma, dtype=torch.float32, device=tau_next.device), tau_next.clamp(min=0).float()
    )
    return torch.where(tau_next < 0, torch.zeros_like(y), y)


def qstar_loss(q_sa: torch.Tensor, tau_next: torch.Tensor, gamma: float) -> torch.Tensor:
    """Regression of Q(s, a) on the optimal value gamma ** tau*(s') (thesis Alg. 7)."""
    return huber(q_sa, qstar_target(tau_next, gamma).to(q_sa.dtype))


def flat_index(actions: torch.Tensor, q_all: torch.Tensor) -> torch.Tensor:
    """Each action's [row, col, rot] as its index into the flattened (B, R * H * W) Q map."""
    _, r, h, w = q_all.shape
    return actions[:, 2] * (h * w) + actions[:, 0] * w + actions[:, 1]


def cross_entropy(q_all: torch.Tensor, expert_action: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
    """-log softmax(Q / temperature)(a_expert) over every action of the map (thesis eq. 3.12, Alg. 9).

    ``q_all`` is (B, R, H, W); ``expert_action`` (B, 3) as [row, col, rot]. With temperature 1 this is
    the modified DAgger / behaviour-cloning loss; ADET uses it with a temperature.
    """
    b = q_all.shape[0]
    logits = q_all.reshape(b, -1) / temperature
    return F.cross_entropy(logits, flat_index(expert_action, q_all), reduction="none")


def sdqfd_margin(q_all: torch.Tensor, expert_action: torch.Tensor, margin: float = 0.1) -> torch.Tensor:
    """Strict large margin (SDQfD): every non-expert action is pushed ``margin`` below the expert's.

    Mean over the violating actions of Q(s, a) + margin - Q(s, a_E) (0 when none violates): unlike
    DQfD's max over actions, it corrects all offending pixels at once, which matters with thousands of
    actions.
    """
    b = q_all.shape[0]
    flat = q_all.reshape(b, -1)
    idx = flat_index(expert_action, q_all)
    q_e = flat.gather(1, idx.unsqueeze(1))
    viol = F.relu(flat + margin - q_e)
    viol = viol.scatter(1, idx.unsqueeze(1), 0.0)
    count = (viol > 0).sum(dim=1).clamp(min=1)
    return viol.sum(dim=1) / count


def stage_loss(predicted_tau: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
    """Per-sample Huber error of a stage head's tau* prediction (tau* in steps; unknown = -1 is masked by
    the caller)."""
    return F.smooth_l1_loss(predicted_tau, tau.clamp(min=0).to(predicted_tau.dtype), reduction="none")


def masked_mean(values: torch.Tensor, mask: torch.Tensor | None = None, weight: torch.Tensor | None = None):
    """Mean of ``values`` over ``mask`` (all when None), optionally importance-weighted; 0 if empty."""
    w = torch.ones_like(values) if weight is None else weight.to(values.dtype)
    if mask is not None:
        w = w * mask.to(values.dtype)
    total = w.sum()
    return (values * w).sum() / total.clamp(min=1e-8) if total > 0 else values.sum() * 0.0
