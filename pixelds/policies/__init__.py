"""Trained policies outside their run folder: load one from a run, a folder or the Hub and act in the
env (:mod:`.loading`), publish one with a model card (:mod:`.publish`), and the same network as a
LeRobot policy of type ``pixelds`` (:mod:`.configuration_pixelds`, :mod:`.modeling_pixelds`).

``from pixelds.policies import PixeldsPolicy`` imports lerobot and registers the policy type with it;
loading and acting alone never import lerobot (it takes seconds).
"""

from __future__ import annotations

from typing import Any

from .loading import Policy, load_policy, resolve_network

_LEROBOT = {
    "PixeldsConfig": "pixelds.policies.configuration_pixelds",
    "PixeldsPolicy": "pixelds.policies.modeling_pixelds",
}


def __getattr__(name: str) -> Any:
    if name in _LEROBOT:
        import importlib

        return getattr(importlib.import_module(_LEROBOT[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["PixeldsConfig", "PixeldsPolicy", "Policy", "load_policy", "resolve_network"]
