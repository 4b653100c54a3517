"""The one interface every Q-map architecture offers, and device helpers (autocast, torch.compile).

A :class:`PixelQNetwork` holds one network per primitive (thesis 3.3: "each primitive action has its own
network"): ``pick`` for states with holding = 0 and ``place`` for holding = 1. Each sample of a batch is
routed to its primitive's network, so algorithms pass mixed batches and never see the split.

The primitive networks implement :meth:`PrimitiveQNet.forward` on *normalised* inputs; the wrapper does
the normalisation (raw heights in metres / ``config.height_scale``) so users feed raw heightmaps.
"""

from __future__ import annotations

import contextlib
from typing import Any

import torch
from torch import nn

from .config import NetworkConfig


class PrimitiveQNet(nn.Module):
    """Q maps of one primitive (pick or place) on normalised inputs.

    ``forward(depth (n, H, W), in_hand (n, s, s) or None, rot_idx (n, k) long or None) -> (n, k, H, W)``:
    the Q maps of the rotation indices in ``rot_idx`` (all R in order when None). ``in_hand`` is None for
    the pick network, which must not use it.
    """

    def __init__(self, config: NetworkConfig, use_in_hand: bool) -> None:
        super().__init__()
        self.config = config
        self.use_in_hand = use_in_hand


class PixelQNetwork(nn.Module):
    """Pick and place Q-map networks behind ``q_all`` / ``q_at`` / ``greedy``.

    Shapes: ``depth`` (B, H, W) heights in metres, ``in_hand`` (B, s, s) in metres (ignored where
    holding = 0), ``holding`` (B,) bool or 0/1, ``actions`` (B, 3) long as [row, col, rot]. Inputs are
    cast to the parameters' dtype; the caller puts modules and tensors on a device.
    """

    def __init__(self, config: NetworkConfig, pick: PrimitiveQNet, place: PrimitiveQNet) -> None:
        super().__init__()
        self.config = config
        self.pick = pick
        self.place = place
        # Channels-last conv weights make oneDNN (CPU) and cuDNN run every conv in NHWC, 10-25% faster
        # here. It has to be the weights: the inputs have one channel, so their layout alone cannot select
        # NHWC and every conv would silently stay NCHW. ``.to(device)`` and ``load_state_dict`` keep it.
        self.to(memory_format=torch.channels_last)

    @property
    def arch(self) -> str:
        return self.config.arch

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def forward(self, depth: torch.Tensor, in_hand: torch.Tensor, holding: torch.Tensor) -> torch.Tensor:
        return self.q_all(depth, in_hand, holding)

    def q_all(self, depth: torch.Tensor, in_hand: torch.Tensor, holding: torch.Tensor) -> torch.Tensor:
        """Q values of every action: (B, R, H, W), ``out[b, r, row, col]``."""
        depth, in_hand, hold = self._prepare(depth, in_hand, holding)
        return self._route(depth, in_hand, hold, None)

    def q_all_and_stage(
        self, depth: torch.Tensor, in_hand: torch.Tensor, holding: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``q_all`` and the stage head's tau* prediction (B,) from the same pass (``stage_head`` only)."""
        self._check_stage_head()
        depth, in_hand, hold = self._prepare(depth, in_hand, holding)
        return self._route(depth, in_hand, hold, None, with_stage=True)

    def q_at(
        self,
        depth: torch.Tensor,
        in_hand: torch.Tensor,
        holding: torch.Tensor,
        actions: torch.Tensor,
        with_stage: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Q values of the given actions (B,) (and the stage prediction (B,) with ``with_stage``).

        Equals gathering ``q_all``; the FCNs only run the one rotation each sample needs (R times cheaper).
        """
        if with_stage:
            self._check_stage_head()
        depth, in_hand, hold = self._prepare(depth, in_hand, holding)
        b, h, w = depth.shape
        if actions.shape != (b, 3) or actions.dtype.is_floating_point:
            raise ValueError(
                f"actions must be an integer tensor of shape ({b}, 3), got {actions.dtype} "
                f"{tuple(actions.shape)}"
            )
        actions = actions.to(device=depth.device, dtype=torch.long)
        limits = torch.tensor([h, w, self.config.num_rotations], device=actions.device)
        if bool(((actions < 0) | (actions >= limits)).any()):
            raise ValueError(
                f"actions out of range: rows < {h}, cols < {w}, rot < {self.config.num_rotations}"
            )
        out = self._route(depth, in_hand, hold, actions[:, 2:3], with_stage=with_stage)  # (B, 1, H, W)
        maps, stage = out if with_stage else (out, None)
        flat = maps.reshape(b, h * w)
        q = flat.gather(1, (actions[:, 0] * w + actions[:, 1]).unsqueeze(1)).squeeze(1)
        return (q, stage) if with_stage else q

    @torch.no_grad()
    def greedy(
        self, depth: torch.Tensor, in_hand: torch.Tensor, holding: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Arg-max action over all rotations and pixels: (actions (B, 3) long [row, col, rot], q (B,))."""
        q = self.q_all(depth, in_hand, holding)
        return argmax_actions(q)

    # -- internals -------------------------------------------------------------------------------------

    def _prepare(
        self, depth: torch.Tensor, in_hand: torch.Tensor, holding: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        cfg = self.config
        p, s = cfg.pixels, cfg.in_hand_size
        if depth.dim() != 3 or depth.shape[1:] != (p, p):
            raise ValueError(f"depth must be (B, {p}, {p}), got {tuple(depth.shape)}")
        b = depth.shape[0]
        if in_hand.shape != (b, s, s):
            raise ValueError(f"in_hand must be ({b}, {s}, {s}), got {tuple(in_hand.shape)}")
        if holding.reshape(-1).shape != (b,):
            raise ValueError(f"holding must have {b} entries, got shape {tuple(holding.shape)}")
        dtype = next(self.parameters()).dtype
        scale = 1.0 / cfg.height_scale
        depth = depth.to(dtype) * scale
        in_hand = in_hand.to(device=depth.device, dtype=dtype) * scale
        return depth, in_hand, holding.reshape(-1).to(device=depth.device) != 0

    def _check_stage_head(self) -> None:
        if not getattr(self.config, "stage_head", False):
            raise ValueError(f"this {self.arch} network has no stage head (network.stage_head: true)")

    def _route(
        self,
        depth: torch.Tensor,
        in_hand: torch.Tensor,
        hold: torch.Tensor,
        rot_idx: torch.Tensor | None,
        with_stage: bool = False,
    ):
        b = depth.shape[0]
        extra = {"with_stage": True} if with_stage else {}  # only architectures with a stage head take it
        n_place = int(hold.sum())  # one host sync per call; routing is data dependent anyway
        if n_place == 0:
            return self.pick(depth, None, rot_idx, **extra)
        if n_place == b:
            return self.place(depth, in_hand, rot_idx, **extra)
        pick_idx = (~hold).nonzero().squeeze(1)
        place_idx = hold.nonzero().squeeze(1)
        out_pick = self.pick(depth[pick_idx], None, None if rot_idx is None else rot_idx[pick_idx], **extra)
        out_place = self.place(
            depth[place_idx], in_hand[place_idx], None if rot_idx is None else rot_idx[place_idx], **extra
        )
        inverse = torch.argsort(torch.cat([pick_idx, place_idx]))
        if not with_stage:
            return torch.cat([out_pick, out_place])[inverse]
        q = torch.cat([out_pick[0], out_place[0]])[inverse]
        return q, torch.cat([out_pick[1], out_place[1]])[inverse]


def argmax_actions(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Greedy actions of Q maps (B, R, H, W): ([row, col, rot] (B, 3) long, max Q (B,))."""
    b, r, h, w = q.shape
    best, idx = q.reshape(b, -1).max(dim=1)
    rot = idx // (h * w)
    rest = idx % (h * w)
    return torch.stack([rest // w, rest % w, rot], dim=1), best


def autocast(
    device: torch.device | str, enabled: bool = True, dtype: torch.dtype = torch.bfloat16, cpu: bool = False
) -> Any:
    """Mixed-precision context for forward passes and losses: autocast on CUDA, a no-op elsewhere.

    CPU autocast (bf16) is opt-in with ``cpu=True``: on CPUs with bf16 units (AVX512-BF16 / AMX) it ran
    the U-Net ~2x faster here, on older CPUs bf16 convolutions are slower than fp32.
    """
    device_type = torch.device(device).type
    if enabled and device_type == "cuda" and torch.cuda.is_available():
        return torch.autocast(device_type="cuda", dtype=dtype)
    if enabled and cpu and device_type == "cpu":
        return torch.autocast(device_type="cpu", dtype=dtype)
    return contextlib.nullcontext()


def compile_network(net: PixelQNetwork, **compile_kwargs: Any) -> PixelQNetwork:
    """``torch.compile`` the pick and place networks in place (state-dict keys stay unchanged).

    The data-dependent routing stays eager. Batch sizes vary between calls, so ``dynamic=True`` is a
    sensible keyword; on CPU compiling needs a working C++ compiler, hence it is opt-in.
    """
    net.pick.compile(**compile_kwargs)
    net.place.compile(**compile_kwargs)
    return net
