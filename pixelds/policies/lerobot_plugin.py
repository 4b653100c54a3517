"""What LeRobot's plugin discovery needs from pixelds (the ``lerobot_policy_pixelds`` distribution calls
:func:`register`): the policy config and class, its processors and the env type, registered by import."""

from __future__ import annotations


def register() -> list[str]:
    """Import the modules that register pixelds with LeRobot; their names."""
    import importlib

    names = [
        "pixelds.policies.configuration_pixelds",
        "pixelds.policies.modeling_pixelds",
        "pixelds.policies.processor_pixelds",
        "pixelds.env.lerobot_env",
    ]
    for name in names:
        importlib.import_module(name)
    return names
