"""Action selection: greedy, Gaussian noise on the Q map (thesis Alg. 6), sampled from the map's softmax,
expert-guided (eq. 3.11)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from pixelds.errors import PixeldsError
from pixelds.learning.networks import argmax_actions

if TYPE_CHECKING:
    from pixelds.learning.config import TrainConfig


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
    temperature: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Actions (N, 3) for N states and whether each is the expert's.

    ``mode``: ``"greedy"``; ``"noise"`` adds N(0, (c*eps)^2) to every Q value before the arg-max (so
    exploration stays near objects, where Q is informative, rather than on empty table); ``"sample"``
    draws, with probability eps, from softmax(Q / temperature) over the whole map, the policy behaviour
    cloning trained (its other picks of a similar score, not uniform noise); ``"guided"`` takes the
    expert's action with probability eps.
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
        acts = argmax_actions(q)[0].cpu().numpy()
        if mode == "sample" and eps > 0:
            drawn = rng.random(len(acts)) < eps
            for k in np.flatnonzero(drawn):
                acts[k] = _sample_action(q[k], temperature, rng)
        actions[need_net] = acts
    for i in np.flatnonzero(take_expert):
        actions[i] = np.asarray(expert_actions[i], dtype=np.int64)
    return actions, take_expert


def _sample_action(q: torch.Tensor, temperature: float, rng: np.random.Generator) -> np.ndarray:
    """One [row, col, rot] drawn from softmax(q / temperature) over a (R, H, W) map."""
    p = torch.softmax(q.flatten().double() / temperature, dim=0).cpu().numpy()
    flat = int(rng.choice(p.size, p=p / p.sum()))
    rot, rest = divmod(flat, q.shape[1] * q.shape[2])
    return np.array([rest // q.shape[2], rest % q.shape[2], rot], dtype=np.int64)


def resolve_exploration(cfg: TrainConfig) -> str:
    """The online exploration mode (the algorithm's own under ``auto``), refused where it needs a live
    expert that ``online.expert_access: false`` takes away."""
    from pixelds.learning.algorithms import ALGORITHMS

    algo = ALGORITHMS[cfg.algo.name]
    mode = algo.exploration if cfg.online.exploration == "auto" else cfg.online.exploration
    if cfg.online.episodes > 0 and not cfg.online.expert_access:
        needs = algo.online_needs(mode)
        if needs:
            raise PixeldsError(
                f"algorithm {algo.name} online needs a live expert ({'; '.join(needs)}), but "
                "online.expert_access is false; enable it, or pick another algorithm"
                + (" or online.exploration=noise" if mode == "guided" else "")
            )
    return mode
