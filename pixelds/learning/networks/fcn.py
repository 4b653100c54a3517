"""The thesis's four rotate-the-input FCN architectures (thesis 3.3 and 4.4.1).

For a rotation index i (gripper yaw theta_i = i * pi / R) the heightmap is zero-padded to its diagonal
(90 -> 128), rotated into the gripper frame with ``rotate_batch(padded, theta_i)`` (the convention of
``pixelds.geometry.rotate_image``: jaw axis along +row), pushed through the network, and the output map
is rotated back with ``rotate_batch(out, -theta_i)`` and cropped to H x W. All requested rotations of all
samples run as one batch of N*k images (``rotation_mode="batched"``); ``"loop"`` runs the rotations one
after the other and exists to measure what the batching buys. The in-hand image is already in the gripper
frame (the env crops it that way) and is not rotated; its features are computed once per sample.

Architectures (pick network / place network):
  fcn_inhand           (a) scene FCN + expanded 16-d in-hand map   / pick: scene FCN alone
  fcn_inhand_global    (b) (a) + expanded 16-d global map           / pick: global map only
  fcn_dynamic          (c) dynamic 1x1 filter from scene + in-hand  / pick: from the scene only
  fcn_dynamic_pyramid  (d) (c) with the input pyramid (the proposed network)
"""

from __future__ import annotations

import torch
from torch import nn

from .base import PixelQNetwork, PrimitiveQNet
from .components import DynamicFilterHead, ExpandedFeatureHead, InHandEncoder, SceneEncoder, in_hand_features
from .config import FCNConfig, register_architecture
from .rotation import pad_amounts, padded_size, rotate_batch, rotation_angles

# arch -> (head kind, input pyramid)
_FCN_LAYOUT: dict[str, tuple[str, bool]] = {
    "fcn_inhand": ("expand", False),
    "fcn_inhand_global": ("expand_global", False),
    "fcn_dynamic": ("dynamic", False),
    "fcn_dynamic_pyramid": ("dynamic", True),
}


class FCNPrimitive(PrimitiveQNet):
    """One primitive's network: rotate padded input, encode, head, rotate back, crop."""

    def __init__(self, config: FCNConfig, use_in_hand: bool) -> None:
        super().__init__(config, use_in_hand)
        head_kind, pyramid = _FCN_LAYOUT[config.arch]
        self.padded = padded_size(config.pixels)
        self.pad = pad_amounts(config.pixels, self.padded)
        self.scene_encoder = SceneEncoder(pyramid)
        self.in_hand_encoder = InHandEncoder() if use_in_hand else None
        hand = in_hand_features(config.in_hand_size) if use_in_hand else 0
        if head_kind == "dynamic":
            self.head: nn.Module = DynamicFilterHead(self.padded, hand)
        else:
            self.head = ExpandedFeatureHead(self.padded, hand, use_global=head_kind == "expand_global")
        self.register_buffer("angles", rotation_angles(config.num_rotations), persistent=False)

    def forward(
        self, depth: torch.Tensor, in_hand: torch.Tensor | None, rot_idx: torch.Tensor | None
    ) -> torch.Tensor:
        n, h, w = depth.shape
        r = self.config.num_rotations
        if rot_idx is None:
            rot_idx = torch.arange(r, device=depth.device).expand(n, r)
        k = rot_idx.shape[1]
        thetas = self.angles[rot_idx]  # (n, k)
        before, after = self.pad
        padded = nn.functional.pad(depth.unsqueeze(1), (before, after, before, after))  # (n, 1, P, P)
        hand = None
        if self.in_hand_encoder is not None:
            if in_hand is None:
                raise ValueError("the place network needs the in-hand image")
            hand = self.in_hand_encoder(in_hand.unsqueeze(1))  # (n, F): once per sample, not per rotation
        if self.config.rotation_mode == "loop":
            maps = [self._rotated_q(padded, hand, thetas[:, j]) for j in range(k)]
            out = torch.stack(maps, dim=1)  # (n, k, 1, P, P)
        else:
            p = self.padded
            images = padded.unsqueeze(1).expand(n, k, 1, p, p).reshape(n * k, 1, p, p)
            hands = None if hand is None else hand.repeat_interleave(k, dim=0)
            out = self._rotated_q(images, hands, thetas.reshape(n * k)).reshape(n, k, 1, p, p)
        return out[:, :, 0, before : before + h, before : before + w]

    def _rotated_q(
        self, images: torch.Tensor, hand: torch.Tensor | None, thetas: torch.Tensor
    ) -> torch.Tensor:
        """Padded maps (N, 1, P, P), yaws (N,) -> Q maps rotated back to the heightmap frame (N, 1, P, P)."""
        scene = self.scene_encoder(rotate_batch(images, thetas))
        return rotate_batch(self.head(scene, hand), -thetas)


@register_architecture(
    FCNConfig,
    fcn_inhand="(a) FCN + expanded in-hand feature map (thesis 4.4.1, Fig. 4.3a)",
    fcn_inhand_global="(b) FCN + expanded in-hand and global feature maps (thesis 4.4.1, Fig. 4.3b)",
    fcn_dynamic="(c) FCN + dynamic filter (thesis 4.4.1, Fig. 4.3c)",
    fcn_dynamic_pyramid="(d) dynamic filter + input pyramid, the proposed network (thesis 3.3, Fig. 3.1)",
)
class FCNQNetwork(PixelQNetwork):
    """Pick and place FCNs of one of the four thesis architectures."""

    def __init__(self, config: FCNConfig) -> None:
        if config.arch not in _FCN_LAYOUT:
            raise ValueError(f"FCNQNetwork: {config.arch!r} is not an FCN architecture")
        super().__init__(
            config, FCNPrimitive(config, use_in_hand=False), FCNPrimitive(config, use_in_hand=True)
        )
