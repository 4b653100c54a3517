"""Building blocks of the thesis networks (thesis 3.3, Fig. 3.1, and the baselines of 4.4.1).

Sizes are the thesis's. Where the text is silent we chose, and say so here:

* ReLU after every hidden layer; the last layer of each Q-map head is linear (Q values are unbounded).
* Scene encoder without the input pyramid (baselines a, b, c): the single group ends in a 32x1x1 layer
  instead of 16x1x1, so every architecture hands a 32-channel scene feature map to its head and the
  dynamic kernel is 32 -> 32 (1056 numbers) in both (c) and (d).
* In-hand encoder: no padding (the thesis states padding only for the scene encoder); 24 -> 11 -> 8 -> 6,
  i.e. a 64 x 6 x 6 = 2304-d flattened in-hand feature vector.
* The global vector of baseline (b) is taken from the same 8x1x1 conv + 2x2 max-pool reduction that the
  kernel decoder uses (flattening the raw 32 x 128 x 128 map would need an 8M-weight layer for 16 numbers).
* Input pyramid: the low-resolution input is a 2x2 average pool of the rotated padded heightmap, and the
  low-resolution features are upsampled back bilinearly.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .packed_linear import PackedInferenceLinear

SCENE_CHANNELS = 32  # channels of the scene feature map handed to every head
KERNEL_HIDDEN = 1024  # first FC layer of the kernel decoder
# The thesis text says the kernel vector has "1065 = 32 x 32 + 32" units and also "1056 hidden units";
# 32 * 32 + 32 = 1056 is the consistent number (a 32 -> 32 1x1 kernel plus its bias), so we use it.
KERNEL_SIZE = SCENE_CHANNELS * SCENE_CHANNELS + SCENE_CHANNELS
REDUCED_CHANNELS = 8  # 8x1x1 conv before the 2x2 max pool in the kernel decoder
EXPANDED_FEATURES = 16  # in-hand / global vectors of the baselines (thesis 4.4.1)


def _conv(cin: int, cout: int, k: int, stride: int = 1, padding: int | None = None) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2 if padding is None else padding)


class SceneGroup(nn.Sequential):
    """One group of the scene encoder: 32x11x11, 32x5x5, 32x3x3, 32x3x3, out x1x1, stride 1, same size."""

    def __init__(self, out_channels: int) -> None:
        layers: list[nn.Module] = []
        for cin, cout, k in ((1, 32, 11), (32, 32, 5), (32, 32, 3), (32, 32, 3), (32, out_channels, 1)):
            layers += [_conv(cin, cout, k), nn.ReLU(inplace=True)]
        super().__init__(*layers)
        init_relu_(self)


class SceneEncoder(nn.Module):
    """Rotated, padded heightmap (N, 1, P, P) -> 32-channel scene feature map (N, 32, P, P)."""

    def __init__(self, pyramid: bool) -> None:
        super().__init__()
        self.pyramid = pyramid
        if pyramid:
            # Same shapes, separate weights (thesis 3.3): full resolution and a 2x-downsampled copy.
            self.full = SceneGroup(SCENE_CHANNELS // 2)
            self.low = SceneGroup(SCENE_CHANNELS // 2)
        else:
            self.full = SceneGroup(SCENE_CHANNELS)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        full = self.full(x)
        if not self.pyramid:
            return full
        low = self.low(F.avg_pool2d(x, 2))
        low = F.interpolate(low, size=x.shape[-2:], mode="bilinear", align_corners=False)
        return torch.cat([full, low], dim=1)


def in_hand_features(in_hand_size: int) -> int:
    """Length of the flattened in-hand feature map for a square in-hand image of that side."""
    n = (in_hand_size - 4) // 2 + 1  # 32x4x4, stride 2, no padding
    n = n - 3  # 64x4x4
    n = n - 2  # 64x3x3
    return 64 * n * n


class InHandEncoder(nn.Sequential):
    """In-hand image (N, 1, s, s) -> flattened 64-channel feature map (N, 64 * 6 * 6 for s = 24)."""

    def __init__(self) -> None:
        super().__init__(
            _conv(1, 32, 4, stride=2, padding=0),
            nn.ReLU(inplace=True),
            _conv(32, 64, 4, padding=0),
            nn.ReLU(inplace=True),
            _conv(64, 64, 3, padding=0),
            nn.ReLU(inplace=True),
            nn.Flatten(),
        )
        init_relu_(self)


class SceneReducer(nn.Sequential):
    """32-channel scene map (N, 32, P, P) -> flat vector (N, 8 * (P/2)^2): 8x1x1 conv + 2x2 max pool."""

    def __init__(self) -> None:
        super().__init__(
            _conv(SCENE_CHANNELS, REDUCED_CHANNELS, 1), nn.ReLU(inplace=True), nn.MaxPool2d(2), nn.Flatten()
        )

    @staticmethod
    def features(padded: int) -> int:
        return REDUCED_CHANNELS * (padded // 2) ** 2


class KernelDecoder(nn.Module):
    """Scene features (+ in-hand vector for place) -> a per-sample 32 -> 32 1x1 kernel and its bias.

    The flattened size depends on the padded input size (8 * 64 * 64 = 32768 at 128), so it is computed
    from the config; at 90 pixels the first FC layer alone has ~35M weights, as in the thesis.
    """

    def __init__(self, padded: int, hand_features: int) -> None:
        super().__init__()
        self.reduce = SceneReducer()
        self.fc = nn.Sequential(
            # Few rows (R rotations of one state) at action selection: see packed_linear.py for why.
            PackedInferenceLinear(SceneReducer.features(padded) + hand_features, KERNEL_HIDDEN),
            nn.ReLU(inplace=True),
            nn.Linear(KERNEL_HIDDEN, KERNEL_SIZE),
        )

    def forward(self, scene: torch.Tensor, hand: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        vec = self.reduce(scene)
        if hand is not None:
            vec = torch.cat([vec, hand], dim=1)
        out = self.fc(vec)
        c = SCENE_CHANNELS
        return out[:, : c * c].reshape(-1, c, c), out[:, c * c :]


def dynamic_conv1x1(features: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """Apply a different 1x1 conv to each sample: (N, C, H, W), (N, O, C), (N, O) -> (N, O, H, W).

    One batched matmul either way; the layout follows the input so no copy of the big map is made.
    """
    n, c, h, w = features.shape
    if features.is_contiguous(memory_format=torch.channels_last) and not features.is_contiguous():
        pixels = features.permute(0, 2, 3, 1).reshape(n, h * w, c)  # a view for channels-last maps
        out = torch.baddbmm(bias.unsqueeze(1), pixels, weight.transpose(1, 2))  # (N, HW, O)
        return out.reshape(n, h, w, -1).permute(0, 3, 1, 2)  # logical NCHW, channels-last memory
    out = torch.baddbmm(bias.unsqueeze(-1), weight, features.reshape(n, c, h * w))
    return out.reshape(n, -1, h, w)


def init_relu_(module: nn.Module) -> None:
    """He (Kaiming) init of every conv/linear weight and zero biases.

    PyTorch's default init shrinks the signal at every ReLU layer; through the 7-8 layers of these nets
    the initial Q maps came out nearly constant (std ~1e-4), which slows the first phase of learning.
    """
    for m in module.modules():
        if isinstance(m, nn.Conv2d | nn.Linear):
            nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)


class DynamicFilterHead(nn.Module):
    """Kernel decoder + Q-map generator (thesis Fig. 3.1 c, d): dynamic 1x1 conv, ReLU, 1x1 conv to Q."""

    def __init__(self, padded: int, hand_features: int) -> None:
        super().__init__()
        self.kernel = KernelDecoder(padded, hand_features)
        self.q = _conv(SCENE_CHANNELS, 1, 1)
        init_relu_(self)
        # The generated kernel multiplies the 32 scene channels: scale its weights by 1/sqrt(32) so the
        # dynamic conv starts with roughly the same gain as a He-initialised static one.
        with torch.no_grad():
            self.kernel.fc[-1].weight.mul_(SCENE_CHANNELS**-0.5)

    def forward(self, scene: torch.Tensor, hand: torch.Tensor | None) -> torch.Tensor:
        weight, bias = self.kernel(scene, hand)
        return self.q(F.relu(dynamic_conv1x1(scene, weight, bias), inplace=True))


class ExpandedFeatureHead(nn.Module):
    """Baselines (a) and (b): 16-d in-hand (and global) vectors expanded to maps, concatenated, 1x1 convs.

    Concatenating a spatially constant map and applying a 1x1 conv equals adding ``W_v @ v`` to every
    pixel of the conv over the scene channels, so that is how it is computed: same function and weights
    count, without materialising the 16 x P x P expanded maps. The layer after the concatenation is a
    static 32-channel 1x1 conv + ReLU + 1x1 conv to Q, the static counterpart of the dynamic-filter
    generator, so (a)/(b) and (c) differ only in how in-hand and global information enters.
    """

    def __init__(self, padded: int, hand_features: int, use_global: bool) -> None:
        super().__init__()
        self.scene = _conv(SCENE_CHANNELS, SCENE_CHANNELS, 1)
        self.hand = nn.Linear(hand_features, EXPANDED_FEATURES) if hand_features else None
        self.reduce = SceneReducer() if use_global else None
        self.glob = nn.Linear(SceneReducer.features(padded), EXPANDED_FEATURES) if use_global else None
        vector = EXPANDED_FEATURES * ((hand_features > 0) + use_global)
        # The weights that act on the expanded maps (bias lives in self.scene).
        self.expanded = nn.Linear(vector, SCENE_CHANNELS, bias=False) if vector else None
        self.q = _conv(SCENE_CHANNELS, 1, 1)
        init_relu_(self)

    def forward(self, scene: torch.Tensor, hand: torch.Tensor | None) -> torch.Tensor:
        hidden = self.scene(scene)
        vectors = []
        if self.hand is not None:
            if hand is None:
                raise ValueError("this head needs in-hand features")
            vectors.append(F.relu(self.hand(hand)))
        if self.glob is not None:
            vectors.append(F.relu(self.glob(self.reduce(scene))))
        if self.expanded is not None:
            hidden = hidden + self.expanded(torch.cat(vectors, dim=1))[:, :, None, None]
        return self.q(F.relu(hidden, inplace=True))
