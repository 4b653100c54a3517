"""Q-map networks for pixel-wise pick/place learning (thesis 3.3 and 4.4.1, plus a fast U-Net).

Every architecture is a :class:`PixelQNetwork` holding a pick and a place network with one interface:

* ``q_all(depth (B,H,W), in_hand (B,s,s), holding (B,)) -> (B, R, H, W)``
* ``q_at(depth, in_hand, holding, actions (B,3) long [row, col, rot]) -> (B,)``
* ``greedy(depth, in_hand, holding) -> (actions (B,3) long, q (B,))``

Build with ``build_network(network_config(arch, ...))``; save/load with ``save_network``/``load_network``.
"""

from .base import PixelQNetwork, PrimitiveQNet, argmax_actions, autocast, compile_network
from .checkpoint import load_network, load_weights, read_checkpoint_config, save_network
from .config import (
    ARCHITECTURES,
    FCN_ARCHITECTURES,
    EquiUNetConfig,
    FCNConfig,
    NetworkConfig,
    UNetConfig,
    network_config,
)
from .equi_unet import EquiUNetQNetwork
from .factory import build_network
from .fcn import FCNQNetwork
from .rotation import padded_size, rotate_batch, rotation_angles
from .unet import UNetQNetwork

__all__ = [
    "ARCHITECTURES",
    "EquiUNetConfig",
    "EquiUNetQNetwork",
    "FCNConfig",
    "FCN_ARCHITECTURES",
    "FCNQNetwork",
    "NetworkConfig",
    "PixelQNetwork",
    "PrimitiveQNet",
    "UNetConfig",
    "UNetQNetwork",
    "argmax_actions",
    "autocast",
    "build_network",
    "compile_network",
    "load_network",
    "load_weights",
    "network_config",
    "padded_size",
    "read_checkpoint_config",
    "rotate_batch",
    "rotation_angles",
    "save_network",
]
