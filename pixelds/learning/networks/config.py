"""Typed, validated configuration of the Q-map networks.

A config is everything needed to rebuild a network from scratch (it is written next to the weights in
a checkpoint), so it must be strict: an unknown key or a wrongly typed value in a recipe or in a
``config.json`` is an error that names the key, never a silently ignored setting.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Any

# The four architectures of the thesis (3.3 and 4.4.1) and the fast variant, with one line each.
ARCHITECTURES: dict[str, str] = {
    "fcn_inhand": "(a) FCN + expanded in-hand feature map (thesis 4.4.1, Fig. 4.3a)",
    "fcn_inhand_global": "(b) FCN + expanded in-hand and global feature maps (thesis 4.4.1, Fig. 4.3b)",
    "fcn_dynamic": "(c) FCN + dynamic filter (thesis 4.4.1, Fig. 4.3c)",
    "fcn_dynamic_pyramid": "(d) dynamic filter + input pyramid, the proposed network (thesis 3.3, Fig. 3.1)",
    "unet": "fast U-Net over the unrotated heightmap, one output channel per rotation, FiLM-conditioned",
    "equi_unet": "rotation-equivariant U-Net (C_2R steerable filters, e2cnn), R channels from the group",
}
FCN_ARCHITECTURES = ("fcn_inhand", "fcn_inhand_global", "fcn_dynamic", "fcn_dynamic_pyramid")
ROTATION_MODES = ("batched", "loop")


@dataclass(frozen=True)
class NetworkConfig:
    """Architecture and sizes of a pick/place Q-map network pair.

    ``height_scale`` is the height (metres above the table) mapped to 1.0 inside the network: users feed
    raw heightmaps and in-hand crops. It is a pure scale (no offset) so the table, the zero padding of
    the rotated input and an empty in-hand image all stay exactly 0.
    """

    arch: str
    pixels: int = 90  # heightmap is pixels x pixels
    num_rotations: int = 8  # R; rotation index i means gripper yaw i * pi / R
    in_hand_size: int = 24  # the in-hand crop is in_hand_size x in_hand_size
    height_scale: float = 0.1
    # FCN architectures only: run the R rotations as one batch of B*R images, or loop over rotations
    # (the loop exists to measure what batching buys; both give the same numbers).
    rotation_mode: str = "batched"
    # unet and equi_unet: channels of the first level (doubled per level; equi_unet: a multiple of 2R, the
    # channels of one regular field), number of 2x downsamplings, and
    # whether Q = V(x, y) + A(x, y, r) - mean_r A (dueling) or one plain output channel per rotation.
    unet_channels: int = 16
    unet_depth: int = 4
    dueling: bool = True
    # equi_unet: a linear head on each primitive's invariant global context that predicts tau*, the
    # optimal steps to go, trained by ``algo.stage_weight``. It makes the context carry the task's stage
    # (house_building_4: is the cube pair already built? then the brick, else a cube).
    stage_head: bool = False
    # equi_unet: FiLM after each decoder ReLU instead of before it. Before it, one FiLM shift shared by a
    # whole field can drive every pre-activation of a level below zero: that level, and the Q map after
    # it, goes flat and no gradient reaches it again (house_building_4 seeds 1 and 2 died so within 200
    # behaviour-cloning updates). Off by default so that existing checkpoints mean what they meant.
    film_after_relu: bool = False
    # equi_unet: negative slope of the activations (0: ReLU). A decoder conv whose pre-activations all went
    # negative also flattens the map (seed 2); with a leak it still gets a gradient and can recover.
    leaky_relu: float = 0.0
    # equi_unet: channels of a plain CNN over the whole heightmap whose pooled features, averaged over the
    # four quarter turns of the scene (so exactly invariant to them), join the invariant global context
    # (0: none). The equivariant bottleneck gives the context only 2 numbers per field (32 at the default
    # size), and on house_building_4 they could not tell 'the cube pair stands' (tau* 8) from the first
    # step (tau* 10) even on training scenes: the stage head said 9.4 for both.
    context_cnn: int = 0
    # equi_unet: factor on the Q head's initial filters. With He init through the U-Net's 15 layers the
    # initial Q map's scale depends on the seed (block_stacking: std 0.19, 0.82 and 0.21 for seeds 0-2,
    # far outside the [0, 1] of the value targets); a small factor starts every seed near Q = 0. It did not
    # rescue seed 1 of thesis_cpu ADET+Q* (0% with 0.1; results/ablation/thesis_cpu_seed1.md): there the
    # scale is not what failed it (seed 0's initial weights there: 9%, after 49-57% early on).
    head_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.arch not in ARCHITECTURES:
            raise ValueError(
                f"arch: unknown architecture {self.arch!r}; choose one of {sorted(ARCHITECTURES)}"
            )
        if self.pixels < 16:
            raise ValueError(f"pixels: must be >= 16, got {self.pixels}")
        if self.num_rotations < 1:
            raise ValueError(f"num_rotations: must be >= 1, got {self.num_rotations}")
        # The thesis in-hand encoder (4x4 stride 2, 4x4, 3x3, no padding) needs at least 14 pixels.
        if self.in_hand_size < 14:
            raise ValueError(f"in_hand_size: must be >= 14, got {self.in_hand_size}")
        if not self.height_scale > 0:
            raise ValueError(f"height_scale: must be > 0, got {self.height_scale}")
        if self.rotation_mode not in ROTATION_MODES:
            raise ValueError(f"rotation_mode: must be one of {ROTATION_MODES}, got {self.rotation_mode!r}")
        if self.unet_channels < 1:
            raise ValueError(f"unet_channels: must be >= 1, got {self.unet_channels}")
        if not 1 <= self.unet_depth <= 5:
            raise ValueError(f"unet_depth: must be in 1..5, got {self.unet_depth}")
        if self.arch == "equi_unet" and self.unet_channels % (2 * self.num_rotations):
            raise ValueError(
                f"unet_channels: equi_unet needs a multiple of 2 * num_rotations = {2 * self.num_rotations} "
                f"(the channels of one regular field), got {self.unet_channels}"
            )
        if self.stage_head and self.arch != "equi_unet":
            raise ValueError(f"stage_head: only equi_unet has one, not {self.arch!r}")
        if not 0.0 <= self.leaky_relu < 1.0:
            raise ValueError(f"leaky_relu: must be in [0, 1), got {self.leaky_relu}")
        if self.leaky_relu and self.arch != "equi_unet":
            raise ValueError(f"leaky_relu: only for equi_unet, not {self.arch!r}")
        if self.film_after_relu and self.arch != "equi_unet":
            raise ValueError(f"film_after_relu: only for equi_unet, not {self.arch!r}")
        if not self.head_scale > 0:
            raise ValueError(f"head_scale: must be > 0, got {self.head_scale}")
        if self.head_scale != 1.0 and self.arch != "equi_unet":
            raise ValueError(f"head_scale: only for equi_unet, not {self.arch!r}")
        if self.context_cnn < 0:
            raise ValueError(f"context_cnn: must be >= 0, got {self.context_cnn}")
        if self.context_cnn and self.arch != "equi_unet":
            raise ValueError(f"context_cnn: only for equi_unet, not {self.arch!r}")

    @property
    def is_fcn(self) -> bool:
        """Whether this is one of the thesis's rotate-the-input FCN architectures."""
        return self.arch in FCN_ARCHITECTURES

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> NetworkConfig:
        """A copy with some fields changed (validated like any other config)."""
        return NetworkConfig.from_dict({**self.to_dict(), **changes})

    @classmethod
    def from_dict(cls, data: typing.Mapping[str, Any]) -> NetworkConfig:
        """Build a config from a plain mapping (JSON, YAML), rejecting unknown keys and wrong types."""
        if not isinstance(data, typing.Mapping):
            raise ValueError(f"network config must be a mapping, got {type(data).__name__}")
        hints = typing.get_type_hints(cls)
        known = {f.name for f in dataclasses.fields(cls)}
        for key in data:
            if key not in known:
                raise ValueError(f"network config: unknown key {key!r}; known keys: {sorted(known)}")
        if "arch" not in data:
            raise ValueError("network config: missing required key 'arch'")
        for key, value in data.items():
            _check_type(key, value, hints[key])
        return cls(**{k: (float(v) if hints[k] is float else v) for k, v in data.items()})


def _check_type(key: str, value: Any, expected: type) -> None:
    # bool is a subclass of int in Python; a config saying `pixels: true` is a mistake, not 1.
    if expected is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif expected is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, expected)
    if not ok:
        raise ValueError(
            f"network config: key {key!r} must be {expected.__name__}, got {type(value).__name__} {value!r}"
        )
