"""Action selection: greedy, Gaussian noise on the Q map (thesis Alg. 6), expert-guided (eq. 3.11)."""

from __future__ import annotations

import numpy as np
import torch

from pixelds.learning.networks import argmax_actions


def states_to_tensors(
    obs: list[dict], device: torch.device
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    depth = torch.as_tensor(np.stack([o["depth"] for o in obs]), device=device)
    in_hand = torch.as_tensor(np.stack([o["in_hand"] for o in obs]), device=device)
    holding = torch.as_tensor(np.array([o["holding"] for o in obs]), device=device)
    return depth, in_hand, holding


@torch.no_grad()
def select_actions(
    net,
    obs: list[dict],
    expert_actions: list[np.ndarray | None],
    mode: str,
    eps: float,
    noise_c: float,
    rng: np.random.Generator,
    device: torch.device,
) -> tuple[np.ndarray, np.ndarray]:
    """Actions (N, 3) for N states and whether each is the expert's.

    ``mode``: ``"greedy"``; ``"noise"`` adds N(0, (c*eps)^2) to every Q value before the arg-max (so
    exploration stays near objects, where Q is informative, rather than on empty table); ``"guided"``
    takes the expert's action with probability eps.
    """
    n = len(obs)
    take_expert = np.zeros(n, dtype=bool)
    if mode == "guided":
        take_expert = rng.random(n) < eps
        take_expert &= np.array(
            [a is not None and (np.asarray(a) >= 0).all() for a in expert_actions], dtype=bool
        )
    actions = np.zeros((n, 3), dtype=np.int64)
    need_net = np.flatnonzero(~take_expert)
    if need_net.size:
        depth, in_hand, holding = states_to_tensors([obs[i] for i in need_net], device)
        q = net.q_all(depth, in_hand, holding).float()
        if mode == "noise" and eps > 0 and noise_c > 0:
            gen = torch.Generator(device=q.device).manual_seed(int(rng.integers(0, 2**63 - 1)))
            q = q + torch.randn(q.shape, generator=gen, device=q.device) * (noise_c * eps)
        acts, _ = argmax_actions(q)
        actions[need_net] = acts.cpu().numpy()
    for i in np.flatnonzero(take_expert):
        actions[i] = np.asarray(expert_actions[i], dtype=np.int64)
    return actions, take_expert
