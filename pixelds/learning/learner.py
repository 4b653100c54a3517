"""The learner: the Q network, its target copy, its moving average and optimiser, and one gradient
update on a batch.

The loss is :func:`pixelds.learning.algorithms.compute_loss`, a pure function of the batch; every
hyper-parameter of an update comes resolved in :class:`~pixelds.learning.config.UpdateSettings`.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import torch

from pixelds.errors import PixeldsError
from pixelds.learning.algorithms import ALGORITHMS, TensorBatch, compute_loss
from pixelds.learning.allocator import retain_freed_memory
from pixelds.learning.config import TrainConfig, UpdateSettings
from pixelds.learning.networks import PixelQNetwork, build_network, load_weights


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise PixeldsError(
            f"device {name!r} asked for, but no CUDA device is available here; use cpu "
            "(the recipe's device key, or --device cpu)"
        )
    return torch.device(name)


def configure_torch(seed: int, threads: int | None) -> None:
    """Seed torch and set up its CPU numerics for training, before any network is built."""
    torch.manual_seed(seed)
    if threads is not None:
        # Several torch processes on few cores stall each other's spinning worker threads.
        torch.set_num_threads(threads)
    retain_freed_memory()
    # A confident map-wide softmax over ~65k actions has probabilities below 1e-38, and their gradients
    # then run through every backward convolution as denormals, each one a slow microcode assist: a
    # behaviour-cloning run here slowed from 0.85 to 6.7 s per update. Flush them to zero, after numpy
    # has measured (and cached) its float limits, which it cannot do with flushing on.
    np.finfo(np.float32), np.finfo(np.float64)
    torch.set_flush_denormal(True)


class Learner:
    def __init__(self, cfg: TrainConfig, device: torch.device):
        self.net: PixelQNetwork = build_network(cfg.network).to(device)
        phase_algos = {cfg.algo.name, cfg.pretrain.algo or cfg.algo.name}
        uses_target = any(ALGORITHMS[name].uses_target_network for name in phase_algos)
        self.target: PixelQNetwork | None = copy.deepcopy(self.net).eval() if uses_target else None
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.algo.lr)
        # The optimizer's own list: net.parameters() walks the module tree through a memo set, and
        # e2cnn's basis-expansion modules hash alike and compare by value, which costs 0.14 s a call.
        self._params = [p for group in self.opt.param_groups for p in group["params"]]
        self.updates = 0  # gradient updates made, over every phase
        # online.ema: the averaged weights act and are reported; started from the trained ones online.
        self.ema: PixelQNetwork | None = copy.deepcopy(self.net).eval() if cfg.online.ema > 0 else None
        self._ema_decay = cfg.online.ema
        self._ema_params = list(self.ema.parameters()) if self.ema is not None else []

    @property
    def policy(self) -> PixelQNetwork:
        """The network that acts and is evaluated: the moving average where there is one."""
        return self.ema if self.ema is not None else self.net

    def start_average(self) -> None:
        """Restart the moving average from the trained weights (at the start of the online phase)."""
        if self.ema is not None:
            self.ema.load_state_dict(self.net.state_dict())

    def update_average(self) -> None:
        """Move the average a step towards the trained weights (after an online update)."""
        if self.ema is None:
            return
        with torch.no_grad():
            # In place, so the averaged network's filter caches see the new weights (version counters).
            torch._foreach_lerp_(self._ema_params, self._params, 1.0 - self._ema_decay)

    def update(self, batch: TensorBatch, s: UpdateSettings) -> tuple[dict[str, float], torch.Tensor]:
        """One gradient step on ``batch``; the logged loss terms and the per-sample value errors."""
        loss, terms, errors = compute_loss(
            ALGORITHMS[s.algo],
            self.net,
            self.target,
            batch,
            s.gamma,
            s.ce_weight,
            s.temperature,
            s.margin,
            s.stage_weight,
        )
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if s.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self._params, s.grad_clip)
        self.opt.step()
        self.updates += 1
        if self.target is not None and self.updates % s.target_update == 0:
            self.target.load_state_dict(self.net.state_dict())
        return terms, errors

    def set_lr(self, lr: float) -> None:
        for group in self.opt.param_groups:
            group["lr"] = lr

    def load_init(self, folder: Path) -> None:
        """Start from the network in ``folder`` (a recipe's ``init:``) instead of a fresh one."""
        try:
            load_weights(self.net, folder)
        except ValueError as exc:
            raise PixeldsError(f"init: {exc}") from None
        if self.target is not None:
            self.target.load_state_dict(self.net.state_dict())
        self.start_average()


class LossLog:
    """Loss terms of the updates since the last metrics row, averaged into that row."""

    def __init__(self) -> None:
        self._terms: list[dict[str, float]] = []

    def add(self, terms: dict[str, float]) -> None:
        self._terms.append(terms)

    def drain(self) -> dict[str, float]:
        keys = {k for d in self._terms for k in d}
        out = {k: float(np.mean([d[k] for d in self._terms if k in d])) for k in keys}
        self._terms.clear()
        return out
