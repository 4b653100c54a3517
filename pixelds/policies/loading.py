"""Load a trained network wherever it is, a run folder, a checkpoint, a network folder or a Hub model
id, and act with it in the Gymnasium environment it was trained for.

    policy = pixelds.load_policy("alice/pixelds-house-building-4")
    env = policy.make_env()
    obs, info = env.reset(seed=1_000_000_000)
    obs, reward, terminated, truncated, info = env.step(policy.act(obs))
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pixelds.learning.network_source import resolve_network
from pixelds.learning.networks import PixelQNetwork, argmax_actions, load_network
from pixelds.learning.networks.checkpoint import CONFIG_FILE, read_checkpoint_config


@dataclass
class Policy:
    """A trained network with the task and environment options it was trained on."""

    network: PixelQNetwork
    task: str
    env_config: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    folder: Path | None = None

    @property
    def device(self) -> torch.device:
        return next(self.network.parameters()).device

    def make_env(self, **overrides: Any):
        """The task's Gymnasium environment with the options (and action space) of training."""
        import pixelds

        return pixelds.make(self.task, **{**self.env_config, **overrides})

    @torch.no_grad()
    def q_values(self, obs: dict) -> np.ndarray:
        """Q of every action in one state: (R, H, W), ``[rot, row, col]``."""
        return self.network.q_all(*self._tensors([obs]))[0].float().cpu().numpy()

    @torch.no_grad()
    def act(self, obs: dict) -> np.ndarray:
        """The greedy action [row, col, rot] (int64) for one observation of :meth:`make_env`'s env."""
        return self.act_batch([obs])[0]

    @torch.no_grad()
    def act_batch(self, observations: list[dict]) -> np.ndarray:
        actions, _ = argmax_actions(self.network.q_all(*self._tensors(observations)))
        return actions.cpu().numpy()

    def _tensors(self, observations: list[dict]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        from pixelds.learning.policy import states_to_tensors

        missing = {"depth", "in_hand", "holding"} - set(observations[0])
        if missing:
            raise ValueError(f"observation lacks {sorted(missing)}: pass what the env's reset/step returns")
        return states_to_tensors(observations, self.device)


def load_policy(
    source: str | Path, device: str | torch.device = "cpu", revision: str | None = None
) -> Policy:
    """The policy in a run folder, a checkpoint, a network folder or a Hub model repo (``namespace/name``).

    A run folder gives the network the run reports, the one its ``eval_info.json`` names (the best on its
    selection seeds, the moving average of the weights, or the last).
    """
    folder = resolve_network(source, revision)
    read_checkpoint_config(folder)  # a clear error for a folder that holds no pixelds network
    meta = json.loads((folder / CONFIG_FILE).read_text())
    task = meta.get("task")
    if not task:
        raise ValueError(f"{folder}: the network does not say which task it was trained on")
    net = load_network(folder, device=device).eval()
    return Policy(network=net, task=task, env_config=dict(meta["env"]), source=str(source), folder=folder)
