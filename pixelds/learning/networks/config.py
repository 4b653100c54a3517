"""Typed, validated configuration of the Q-map networks: one config class per architecture.

A config is everything needed to rebuild a network from scratch (it is written next to the weights in
a checkpoint), so it must be strict: an unknown key or a wrongly typed value in a recipe or in a
``config.json`` is an error that names the key, never a silently ignored setting. ``network_config``
(or ``NetworkConfig.from_dict``) picks the class from ``arch``.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Any

from pixelds.env.action_space import ActionSpace
from pixelds.typed_config import ConfigError, from_dict


@dataclass(frozen=True)
class Architecture:
    """One ``network.arch``: its one-line summary, its config class and the network class it builds."""

    name: str
    summary: str
    config: type[NetworkConfig]
    network: type


# Filled by @register_architecture on each network class, so that an architecture is declared once:
# the thesis's four (3.3 and 4.4.1) in fcn.py, ``unet`` and ``equi_unet`` in their modules.
ARCHITECTURES: dict[str, Architecture] = {}


def register_architecture(config: type[NetworkConfig], **summaries: str):
    """Class decorator: the network class builds every architecture named in ``summaries`` (name ->
    one-line summary), each configured by ``config``."""

    def register(network: type) -> type:
        for name, summary in summaries.items():
            if name in ARCHITECTURES:
                raise ValueError(f"architecture {name!r} is registered twice")
            ARCHITECTURES[name] = Architecture(name, summary, config, network)
        return network

    return register


FCN_ARCHITECTURES = ("fcn_inhand", "fcn_inhand_global", "fcn_dynamic", "fcn_dynamic_pyramid")
ROTATION_MODES = ("batched", "loop")
ACTION_SPACE_KEYS = ("pixels", "num_rotations", "in_hand_size")


@dataclass(frozen=True)
class NetworkConfig:
    """What every architecture shares: the action space it maps to and the input scale.

    ``height_scale`` is the height (metres above the table) mapped to 1.0 inside the network: users feed
    raw heightmaps and in-hand crops. It is a pure scale (no offset) so the table, the zero padding of
    the rotated input and an empty in-hand image all stay exactly 0.
    """

    arch: str = ""
    pixels: int = 90  # heightmap is pixels x pixels
    num_rotations: int = 8  # R; rotation index i means gripper yaw i * pi / R
    in_hand_size: int = 24  # the in-hand crop is in_hand_size x in_hand_size
    height_scale: float = 0.1

    def __post_init__(self) -> None:
        known = ARCHITECTURES.get(self.arch)
        if known is None or type(self) is not known.config:
            mine = [a.name for a in ARCHITECTURES.values() if a.config is type(self)]
            raise ValueError(f"arch: {type(self).__name__} is for {', '.join(mine)}, not {self.arch!r}")
        if self.pixels < 16:
            raise ValueError(f"pixels: must be >= 16, got {self.pixels}")
        if self.num_rotations < 1:
            raise ValueError(f"num_rotations: must be >= 1, got {self.num_rotations}")
        # The thesis in-hand encoder (4x4 stride 2, 4x4, 3x3, no padding) needs at least 14 pixels.
        if self.in_hand_size < 14:
            raise ValueError(f"in_hand_size: must be >= 14, got {self.in_hand_size}")
        if not self.height_scale > 0:
            raise ValueError(f"height_scale: must be > 0, got {self.height_scale}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> NetworkConfig:
        """A copy with some fields changed (validated like any other config)."""
        return NetworkConfig.from_dict({**self.to_dict(), **changes})

    @staticmethod
    def from_dict(data: typing.Mapping[str, Any], path: str = "network") -> NetworkConfig:
        """The config class of ``data['arch']`` built from a plain mapping (JSON, YAML), strictly."""
        if not isinstance(data, typing.Mapping):
            raise ConfigError(f"{path}: expected a mapping, got {type(data).__name__}")
        if "arch" not in data:
            raise ConfigError(f"{path}.arch: required key is missing")
        arch = data["arch"]
        known = ARCHITECTURES.get(arch) if isinstance(arch, str) else None
        if known is None:
            raise ConfigError(
                f"{path}.arch: unknown architecture {arch!r}; choose one of "
                + ", ".join(sorted(ARCHITECTURES))
            )
        return from_dict(known.config, dict(data), path)

    # A recipe's network section: the action space is the env's (TrainConfig fills it in), so setting it
    # here too would make two sources for one fact.
    @staticmethod
    def from_section(data: Any, path: str = "network") -> NetworkConfig:
        if isinstance(data, typing.Mapping):
            for key in ACTION_SPACE_KEYS:
                if key in data:
                    raise ConfigError(f"{path}.{key}: set env.{key}, the action space the network takes")
        return NetworkConfig.from_dict(data, path)

    def to_section(self) -> dict[str, Any]:
        return {k: v for k, v in self.to_dict().items() if k not in ACTION_SPACE_KEYS}

    @property
    def action_space(self) -> ActionSpace:
        return ActionSpace(self.pixels, self.num_rotations, self.in_hand_size)

    def with_action_space(self, space: ActionSpace) -> NetworkConfig:
        return dataclasses.replace(self, **space.as_dict())


@dataclass(frozen=True)
class FCNConfig(NetworkConfig):
    """The thesis's FCNs, which rotate the input once per gripper yaw."""

    arch: str = "fcn_dynamic_pyramid"
    # Run the R rotations as one batch of B*R images, or loop over rotations (the loop exists to
    # measure what batching buys; both give the same numbers).
    rotation_mode: str = "batched"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rotation_mode not in ROTATION_MODES:
            raise ValueError(f"rotation_mode: must be one of {ROTATION_MODES}, got {self.rotation_mode!r}")


@dataclass(frozen=True)
class UNetConfig(NetworkConfig):
    """The U-Net: ``unet_channels`` at level 0, doubled at each of ``unet_depth`` 2x downsamplings.

    ``dueling``: Q = V(x, y) + A(x, y, r) - mean_r A, else one plain output channel per rotation.
    """

    arch: str = "unet"
    unet_channels: int = 16
    unet_depth: int = 4
    dueling: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.unet_channels < 1:
            raise ValueError(f"unet_channels: must be >= 1, got {self.unet_channels}")
        if not 1 <= self.unet_depth <= 5:
            raise ValueError(f"unet_depth: must be in 1..5, got {self.unet_depth}")


@dataclass(frozen=True)
class EquiUNetConfig(UNetConfig):
    """The rotation-equivariant U-Net; ``unet_channels`` is a multiple of 2R (one regular field).

    ``stage_head``: a linear head on each primitive's invariant global context that predicts tau*, the
    optimal steps to go, trained by ``algo.stage_weight``: it makes the context carry the task's stage.

    ``leak``: the negative slope of every leaky ReLU. 0.1 passes a tenth of the gradient through a unit
    below zero, so a decoder level pushed there keeps learning. FiLM comes after the activation, because
    a FiLM shift before it can push a whole decoder level below zero, where the map goes flat.
    """

    arch: str = "equi_unet"
    stage_head: bool = False
    leak: float = 0.1

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 <= self.leak < 1:
            raise ValueError(f"leak: the leaky ReLU's negative slope must be in [0, 1), got {self.leak}")
        if self.unet_channels % (2 * self.num_rotations):
            raise ValueError(
                f"unet_channels: equi_unet needs a multiple of 2 * num_rotations = {2 * self.num_rotations} "
                f"(the channels of one regular field), got {self.unet_channels}"
            )


def network_config(arch: str, **fields: Any) -> NetworkConfig:
    """``network_config("equi_unet", pixels=32)``: the validated config of ``arch``."""
    return NetworkConfig.from_dict({"arch": arch, **fields})
