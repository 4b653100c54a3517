"""``build_network``: a fresh network for a config, by the architecture registered for its ``arch``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from . import equi_unet, fcn, unet  # noqa: F401 (each registers its architectures)
from .base import PixelQNetwork
from .config import ARCHITECTURES, NetworkConfig


def build_network(config: NetworkConfig | Mapping[str, Any]) -> PixelQNetwork:
    """A freshly initialised network for ``config`` (a NetworkConfig or a plain dict, validated)."""
    if not isinstance(config, NetworkConfig):
        config = NetworkConfig.from_dict(config)
    return ARCHITECTURES[config.arch].network(config)
