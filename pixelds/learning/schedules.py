"""Schedules over training progress: exploration epsilon and the learning rate of each phase.

Every schedule is a pure function of a counter the checkpoint stores (updates done, episodes done), so a
resumed run continues the same ramp instead of restarting it.
"""

from __future__ import annotations

import torch

from pixelds.learning.config import TrainConfig


def linear_schedule(episode: int, start: float, end: float, episodes: int) -> float:
    """A value annealed linearly from ``start`` to ``end`` over ``episodes`` episodes, then held."""
    if episodes <= 0:
        return end
    frac = min(max(episode / episodes, 0.0), 1.0)
    return start + (end - start) * frac


def warmup_factor(done: int, warmup: int) -> float:
    """Share of the learning rate for the update after ``done`` updates: (done + 1) / warmup, then 1."""
    return 1.0 if warmup <= 0 else min(1.0, (done + 1) / warmup)


def pretrain_lr(cfg: TrainConfig, done: int) -> float:
    """Learning rate of the offline update after ``done`` updates: pretrain.lr (else algo.lr), warmed up,
    then annealed to pretrain.lr_end over the updates after the warm-up."""
    p = cfg.pretrain
    base = p.lr if p.lr is not None else cfg.algo.lr
    if p.lr_end is None or done < p.warmup:
        return base * warmup_factor(done, p.warmup)
    return linear_schedule(done - p.warmup, base, p.lr_end, p.updates - p.warmup)


def online_lr(cfg: TrainConfig, episode: int) -> float:
    """Learning rate of online updates after ``episode`` episodes: algo.lr, annealed to online.lr_end."""
    if cfg.online.lr_end is None:
        return cfg.algo.lr
    return linear_schedule(episode, cfg.algo.lr, cfg.online.lr_end, cfg.online.episodes)


def set_lr(opt: torch.optim.Optimizer, lr: float) -> None:
    for g in opt.param_groups:
        g["lr"] = lr
