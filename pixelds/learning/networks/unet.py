"""Fast variant: an action-factored U-Net that outputs all R rotations at once.

In the spirit of the authors' later work (one network pass over the *unrotated* heightmap whose output
channels are the rotations), instead of the thesis's R passes over rotated inputs. At 90 pixels and R = 8
a state costs 0.8 GFLOP against 16.8 for the thesis FCN (d), and on a 2-core CPU about 1/10 of its greedy
time and 1/15 of its update time: what makes CPU runs and large sweeps practical. Trade-off: it is not
rotation-equivariant by construction; it has to learn that a block at 45 degrees wants the 45-degree
channel.

Layout (c = ``unet_channels``, D = ``unet_depth``; the input is zero-padded to a multiple of 2^D):
  encoder   level 0: two 3x3 convs 1 -> c; level l = 1..D: 2x2 max pool, two 3x3 convs -> c * 2^l
  condition global average + max pool of the bottleneck (the scene's global context, as the thesis's
            dynamic filter has) plus, for the place net, an embedding of the in-hand image -> an MLP
            -> FiLM (per-channel scale and shift) of the bottleneck and of every decoder level
  decoder   per level: 2x nearest upsample, concat the skip, one 3x3 conv, FiLM, ReLU
  head      1x1 conv -> R advantage channels (+1 value channel when ``dueling``):
            Q(x, y, r) = V(x, y) + A(x, y, r) - mean_r A(x, y, r)
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .base import PixelQNetwork, PrimitiveQNet
from .components import init_relu_
from .config import UNetConfig, register_architecture
from .rotation import pad_amounts

IN_HAND_EMBED = 64
COND_HIDDEN = 128


def _double_conv(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1),
        nn.ReLU(inplace=True),
    )


class InHandEmbedding(nn.Sequential):
    """In-hand image (N, 1, s, s) -> (N, 64): two stride-2 3x3 convs and a linear layer."""

    def __init__(self, in_hand_size: int) -> None:
        side = (in_hand_size + 1) // 2
        side = (side + 1) // 2
        super().__init__(
            nn.Conv2d(1, 16, 3, stride=2, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 32, 3, stride=2, padding=1),
            nn.ReLU(inplace=True),
            nn.Flatten(),
            nn.Linear(32 * side * side, IN_HAND_EMBED),
            nn.ReLU(inplace=True),
        )


def film_conditioning(context: int, films: int) -> nn.Sequential:
    """MLP from a context vector to a (scale, shift) pair for each of ``films`` FiLM targets."""
    return nn.Sequential(
        nn.Linear(context, COND_HIDDEN),
        nn.ReLU(inplace=True),
        nn.Linear(COND_HIDDEN, 2 * films),
    )


class UNetPrimitive(PrimitiveQNet):
    """One primitive's U-Net: (n, H, W) normalised heights -> (n, R, H, W) Q maps in one pass."""

    def __init__(self, config: UNetConfig, use_in_hand: bool) -> None:
        super().__init__(config, use_in_hand)
        c, depth, r = config.unet_channels, config.unet_depth, config.num_rotations
        unit = 2**depth
        self.padded = -(-config.pixels // unit) * unit
        self.pad = pad_amounts(config.pixels, self.padded)
        widths = [c * 2**level for level in range(depth + 1)]
        self.down = nn.ModuleList([_double_conv(1, widths[0])])
        self.down.extend(_double_conv(widths[i - 1], widths[i]) for i in range(1, depth + 1))
        self.up = nn.ModuleList(
            nn.Conv2d(widths[i + 1] + widths[i], widths[i], 3, padding=1) for i in reversed(range(depth))
        )
        # FiLM targets: the bottleneck, then each decoder level from coarse to fine.
        self.film_widths = [widths[depth], *reversed(widths[:depth])]
        self.in_hand = InHandEmbedding(config.in_hand_size) if use_in_hand else None
        cond_in = 2 * widths[depth] + (IN_HAND_EMBED if use_in_hand else 0)
        self.cond = film_conditioning(cond_in, sum(self.film_widths))
        self.head = nn.Conv2d(widths[0], r + int(config.dueling), 1)
        init_relu_(self)
        with torch.no_grad():
            # Start near the identity FiLM (scale 1, shift 0) without zeroing it, so gradients reach
            # the conditioning path from the first step.
            self.cond[-1].weight.mul_(0.1)

    def forward(
        self, depth: torch.Tensor, in_hand: torch.Tensor | None, rot_idx: torch.Tensor | None
    ) -> torch.Tensor:
        n, h, w = depth.shape
        before, after = self.pad
        x = F.pad(depth.unsqueeze(1), (before, after, before, after))
        skips = []
        for level, block in enumerate(self.down):
            if level:
                x = F.max_pool2d(x, 2)
            x = block(x)
            skips.append(x)
        context = [x.mean(dim=(2, 3)), x.amax(dim=(2, 3))]
        if self.in_hand is not None:
            if in_hand is None:
                raise ValueError("the place network needs the in-hand image")
            context.append(self.in_hand(in_hand.unsqueeze(1)))
        films = self.cond(torch.cat(context, dim=1)).split([2 * f for f in self.film_widths], dim=1)
        x = _film(x, films[0])
        for conv, skip, film in zip(self.up, reversed(skips[:-1]), films[1:], strict=True):
            x = F.interpolate(x, scale_factor=2.0, mode="nearest")
            x = F.relu(_film(conv(torch.cat([x, skip], dim=1)), film), inplace=True)
        out = self.head(x)[:, :, before : before + h, before : before + w]
        if self.config.dueling:
            value, adv = out[:, :1], out[:, 1:]
            out = value + adv - adv.mean(dim=1, keepdim=True)
        if rot_idx is None:
            return out
        return out.gather(1, rot_idx[:, :, None, None].expand(-1, -1, h, w))


def _film(x: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
    scale, shift = params.chunk(2, dim=1)
    return x * (1.0 + scale[:, :, None, None]) + shift[:, :, None, None]


@register_architecture(
    UNetConfig,
    unet="fast U-Net over the unrotated heightmap, one output channel per rotation, FiLM-conditioned",
)
class UNetQNetwork(PixelQNetwork):
    """Pick and place U-Nets (the pick net gets global context only, never the in-hand image)."""

    def __init__(self, config: UNetConfig) -> None:
        super().__init__(
            config, UNetPrimitive(config, use_in_hand=False), UNetPrimitive(config, use_in_hand=True)
        )
