"""Architecture registry and the ``build_network`` factory."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from .base import PixelQNetwork
from .config import ARCHITECTURES, NetworkConfig
from .equi_unet import EquiUNetQNetwork
from .fcn import FCNQNetwork
from .unet import UNetQNetwork

# arch name -> class building the pick/place pair from a NetworkConfig
REGISTRY: dict[str, Callable[[Any], PixelQNetwork]] = {
    "fcn_inhand": FCNQNetwork,
    "fcn_inhand_global": FCNQNetwork,
    "fcn_dynamic": FCNQNetwork,
    "fcn_dynamic_pyramid": FCNQNetwork,
    "unet": UNetQNetwork,
    "equi_unet": EquiUNetQNetwork,
}
assert set(REGISTRY) == set(ARCHITECTURES), "REGISTRY and config.ARCHITECTURES must name the same archs"


def build_network(config: NetworkConfig | Mapping[str, Any]) -> PixelQNetwork:
    """A freshly initialised network for ``config`` (a NetworkConfig or a plain dict, validated)."""
    if not isinstance(config, NetworkConfig):
        config = NetworkConfig.from_dict(config)
    return REGISTRY[config.arch](config)
