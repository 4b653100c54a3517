"""Rotation-equivariant U-Net (arch ``equi_unet``): the fast U-Net with the task's symmetry built in.

Rotating the scene in the table plane rotates the best action with it: the pick pixel moves with the
object and the gripper yaw turns by the same angle. This network has that by construction (after Wang et
al., CoRL 2021), so a demonstration teaches every orientation of its situation at once.

Group and fields (library: e2cnn, which builds the steerable filter bases; see the README for why):

* The group is C_{2R}, rotations by multiples of pi / R, the yaw step of the action space. Hidden layers
  carry *regular* fields (2R channels each, one per group element), so ``unet_channels`` raw channels at
  level 0 are ``unet_channels / 2R`` fields (doubled per level, as in ``unet``).
* The heightmap enters as one trivial (scalar) field. The head maps to the quotient field
  C_{2R} / C_2: exactly R channels, one per yaw over [0, pi), because yaws theta and theta + pi are the
  same grasp; rotating the input by pi / R shifts them by one. With ``dueling``, a trivial field adds
  the per-pixel value V: Q(x, y, r) = V(x, y) + A(x, y, r) - mean_r A.
* Exact to float error for rotations by 90 degrees (the pixel grid maps onto itself; the input is padded
  symmetrically to a multiple of 2^depth so every max pool and upsample maps blocks onto blocks);
  approximate for the other multiples of pi / R, which pixels cannot represent exactly.
* Activations are leaky ReLUs (slope ``leak``, 0.1), and each decoder level applies FiLM after its
  activation: a FiLM shift before it can drive a whole level below zero, where the map goes flat and
  no gradient reaches it again; the leak keeps a unit that went negative trainable.
* The Q head starts at 1/100 of the He scale, so every seed begins from a nearly flat map.
* Optional stage head (``stage_head``): a linear map from the invariant context to tau*, trained as an
  auxiliary loss, so the context has to carry how far the task has come (not only what is where).
* Conditioning stays invariant: the in-hand image is taken in the gripper frame, so rotating scene and
  pick together leaves it unchanged; it is embedded by a plain CNN. Global context is the bottleneck
  pooled over space and over each field's group channels. Both drive FiLM with one scale and shift per
  *field* (broadcast over its 2R channels), which commutes with the channel permutations of a rotation.

Only the filter-basis coefficients and biases are parameters; filters are expanded from them on every
training forward and cached in no-grad calls while the weights stay the same. :meth:`export` turns a
network into plain ``nn.Conv2d`` layers (no e2cnn at acting time).
"""

from __future__ import annotations

import copy
import math
import warnings

import torch
import torch.nn.functional as F
from torch import nn

from .base import PixelQNetwork, PrimitiveQNet
from .config import EquiUNetConfig, register_architecture
from .rotation import pad_amounts
from .unet import IN_HAND_EMBED, InHandEmbedding, film_conditioning

HEAD_INIT_SCALE = 0.01  # of the He-scaled initial head weights


def _e2cnn():
    # Imported on first use: e2cnn takes ~1.5 s to import and only this architecture needs it.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from e2cnn import gspaces
        from e2cnn import nn as enn
    return gspaces, enn


_HE_VARIANCES: dict[tuple, torch.Tensor] = {}


def _he_variances(conv, kernel_size: int) -> torch.Tensor:
    """e2cnn's generalised He variances of ``conv``'s basis weights, cached by field types and kernel.

    They depend only on the basis, and computing them was more than half of building an ``equi_unet``
    (the learner builds two, tests many); the random draw stays the caller's, so weights are unchanged.
    """
    key = (conv.in_type, conv.out_type, kernel_size)
    if key not in _HE_VARIANCES:
        from e2cnn.nn.init import _generalized_he_init_variances

        _HE_VARIANCES[key] = _generalized_he_init_variances(conv.basisexpansion)
    return _HE_VARIANCES[key]


class SteerableConv(nn.Module):
    """A convolution with e2cnn steerable filters, equivariant from one field type to another.

    Wraps ``e2cnn.nn.R2Conv`` for its basis but keeps the state dict mode-independent: R2Conv stores its
    expanded filter as a buffer in eval mode (so a checkpoint would depend on the mode it was saved in);
    here the only saved tensors are its basis ``weights`` and trivial-irrep ``bias``, and the R2Conv is
    never switched out of training mode.
    """

    def __init__(self, in_type, out_type, kernel_size: int) -> None:
        super().__init__()
        _, enn = _e2cnn()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e2cnn's basis sampling warns about uint8 masks
            self.conv = enn.R2Conv(in_type, out_type, kernel_size, padding=kernel_size // 2, initialize=False)
        with torch.no_grad():  # e2cnn's own init, its per-basis variances computed once per layer shape
            weights = self.conv.weights
            weights.copy_(_he_variances(self.conv, kernel_size) * torch.randn_like(weights))
        for module in self.conv.modules():
            for name, _ in module.named_buffers(recurse=False):
                module._non_persistent_buffers_set.add(name)  # the sampled basis is rebuilt from the types
        self.padding = kernel_size // 2
        self._cache: tuple[tuple, torch.Tensor, torch.Tensor | None] | None = None
        self.expansions = 0  # filters expanded for no-grad calls (for tests and benchmarks)
        with torch.no_grad():
            # e2cnn's generalised He init gives filters of variance ~1/fan_in (0.7x He's std, and 0.16x
            # for the scalar -> regular lifting layer): through the 15 ReLU layers of a U-Net the signal
            # then shrinks ~100x, and some seeds sat at the uniform map's loss for 80+ updates. The
            # filter is linear in the basis weights, so scaling them sets He's std sqrt(2 / fan_in).
            weight, _ = self.conv.expand_parameters()
            fan_in = weight.shape[1] * weight.shape[2] * weight.shape[3]
            self.conv.weights.mul_(math.sqrt(2.0 / fan_in) / weight.std().clamp(min=1e-12))

    def train(self, mode: bool = True) -> SteerableConv:
        # Not R2Conv.train, which expands and stores a filter of its own on every switch to eval. The cache
        # is kept across switches (the version key sees optimizer steps and loads): online training
        # switches to eval and back around every action, and expanding all 15 filters again made half of
        # each greedy call.
        self.training = mode
        return self

    def _version(self) -> tuple:
        w, b = self.conv.weights, self.conv.bias
        return (
            w.data_ptr(),
            w._version,
            w.device,
            w.dtype,
            None if b is None else (b.data_ptr(), b._version),
        )

    def filters(self) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The expanded (out, in, k, k) filter (channels-last, see PixelQNetwork) and bias."""
        if torch.is_grad_enabled():
            weight, bias = self.conv.expand_parameters()
            return weight.contiguous(memory_format=torch.channels_last), bias
        key = self._version()
        if self._cache is None or self._cache[0] != key:
            self.expansions += 1
            weight, bias = self.conv.expand_parameters()
            self._cache = (key, weight.contiguous(memory_format=torch.channels_last), bias)
        return self._cache[1], self._cache[2]

    def clear_cache(self) -> None:
        """Forget the expanded filter, so the next no-grad call expands it again (benchmarks time that)."""
        self._cache = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weight, bias = self.filters()
        return F.conv2d(x, weight, bias, padding=self.padding)

    def to_conv2d(self) -> nn.Conv2d:
        """A plain ``nn.Conv2d`` with the current expanded filter (same outputs)."""
        with torch.no_grad():
            weight, bias = self.filters()
            out, cin, k, _ = weight.shape
            conv = nn.Conv2d(cin, out, k, padding=self.padding, bias=bias is not None)
            conv = conv.to(device=weight.device, dtype=weight.dtype)
            conv.weight.copy_(weight)
            if bias is not None:
                conv.bias.copy_(bias)
        return conv.to(memory_format=torch.channels_last)


class EquiUNetPrimitive(PrimitiveQNet):
    """One primitive's equivariant U-Net: (n, H, W) normalised heights -> (n, R, H, W) Q maps."""

    def __init__(self, config: EquiUNetConfig, use_in_hand: bool) -> None:
        super().__init__(config, use_in_hand)
        gspaces, enn = _e2cnn()
        r, depth = config.num_rotations, config.unet_depth
        self.group_order = n = 2 * r
        gspace = gspaces.Rot2dOnR2(N=n)

        def regular(fields: int):
            return enn.FieldType(gspace, fields * [gspace.regular_repr])

        unit = 2**depth
        self.padded = -(-config.pixels // unit) * unit
        self.pad = pad_amounts(config.pixels, self.padded)
        fields = [config.unet_channels // n * 2**level for level in range(depth + 1)]
        self.fields = fields
        scalar = enn.FieldType(gspace, [gspace.trivial_repr])
        self.down = nn.ModuleList()
        for level in range(depth + 1):
            cin = scalar if level == 0 else regular(fields[level - 1])
            self.down.append(
                nn.ModuleList(
                    [
                        SteerableConv(cin, regular(fields[level]), 3),
                        SteerableConv(regular(fields[level]), regular(fields[level]), 3),
                    ]
                )
            )
        self.up = nn.ModuleList(
            SteerableConv(regular(fields[i + 1] + fields[i]), regular(fields[i]), 3)
            for i in reversed(range(depth))
        )
        self.film_fields = [fields[depth], *reversed(fields[:depth])]
        self.in_hand = InHandEmbedding(config.in_hand_size) if use_in_hand else None
        cond_in = 2 * fields[depth] + (IN_HAND_EMBED if use_in_hand else 0)
        self.cond = film_conditioning(cond_in, sum(self.film_fields))
        # Invariant like the context it reads, so the prediction is the same for every rotation of the scene.
        self.stage = nn.Linear(cond_in, 1) if config.stage_head else None
        head_type = [gspace.quotient_repr(2)] + ([gspace.trivial_repr] if config.dueling else [])
        self.head = SteerableConv(regular(fields[0]), enn.FieldType(gspace, head_type), 3)
        with torch.no_grad():
            self.cond[-1].weight.mul_(0.1)  # near-identity FiLM at the start, as in ``unet``
            # The Q map starts nearly flat (its softmax near uniform) on every seed: at the He scale its
            # spread differed 4x between seeds, and a map far outside the value targets' [0, 1] made the
            # value term's first updates flatten the decoder instead of ranking actions.
            self.head.conv.weights.mul_(HEAD_INIT_SCALE)

    def _act(self, x: torch.Tensor) -> torch.Tensor:
        # Pointwise, so equivariant on regular fields.
        return F.leaky_relu(x, self.config.leak, inplace=True)

    def forward(
        self,
        depth: torch.Tensor,
        in_hand: torch.Tensor | None,
        rot_idx: torch.Tensor | None,
        with_stage: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        n, h, w = depth.shape
        before, after = self.pad
        x = F.pad(depth.unsqueeze(1), (before, after, before, after))
        skips = []
        for level, (conv_a, conv_b) in enumerate(self.down):
            if level:
                x = F.max_pool2d(x, 2)
            x = self._act(conv_b(self._act(conv_a(x))))
            skips.append(x)
        # Invariant global context: pooled over space, then over each field's group channels.
        g = self.group_order
        pooled = torch.cat([x.mean(dim=(2, 3)), x.amax(dim=(2, 3))], dim=1)
        context = [pooled.reshape(n, -1, g).amax(dim=2)]
        if self.in_hand is not None:
            if in_hand is None:
                raise ValueError("the place network needs the in-hand image")
            context.append(self.in_hand(in_hand.unsqueeze(1)))
        context = torch.cat(context, dim=1)
        films = self.cond(context).split([2 * f for f in self.film_fields], dim=1)
        x = _field_film(x, films[0], g)
        for conv, skip, film in zip(self.up, reversed(skips[:-1]), films[1:], strict=True):
            x = F.interpolate(x, scale_factor=2.0, mode="nearest")
            x = conv(torch.cat([x, skip], dim=1))
            x = _field_film(self._act(x), film, g)
        out = self.head(x)[:, :, before : before + h, before : before + w]
        if self.config.dueling:
            adv, value = out[:, :-1], out[:, -1:]
            out = value + adv - adv.mean(dim=1, keepdim=True)
        if rot_idx is not None:
            out = out.gather(1, rot_idx[:, :, None, None].expand(-1, -1, h, w))
        if with_stage:
            return out, self.stage(context).squeeze(1)
        return out


def _field_film(x: torch.Tensor, params: torch.Tensor, group_order: int) -> torch.Tensor:
    """FiLM with one scale and one shift per field, shared by the field's ``group_order`` channels."""
    scale, shift = params.chunk(2, dim=1)
    scale = scale.repeat_interleave(group_order, dim=1)[:, :, None, None]
    shift = shift.repeat_interleave(group_order, dim=1)[:, :, None, None]
    return x * (1.0 + scale) + shift


@register_architecture(
    EquiUNetConfig,
    equi_unet="rotation-equivariant U-Net (C_2R steerable filters, e2cnn), R channels from the group",
)
class EquiUNetQNetwork(PixelQNetwork):
    """Pick and place equivariant U-Nets (the pick net gets global context only, never the in-hand image)."""

    def __init__(self, config: EquiUNetConfig) -> None:
        super().__init__(
            config,
            EquiUNetPrimitive(config, use_in_hand=False),
            EquiUNetPrimitive(config, use_in_hand=True),
        )

    def export(self) -> EquiUNetQNetwork:
        """An eval-mode copy whose convolutions are plain ``nn.Conv2d`` (for acting; not for training)."""
        plain = copy.deepcopy(self).eval()
        for primitive in (plain.pick, plain.place):
            for parent in list(primitive.modules()):
                for name, child in list(parent.named_children()):
                    if isinstance(child, SteerableConv):
                        setattr(parent, name, child.to_conv2d())
        return plain
