"""Imported by LeRobot's plugin discovery (``register_third_party_plugins``): registers the ``pixelds``
policy type, its processors and the ``pixelds`` env type."""

from pixelds.policies.lerobot_plugin import register

register()
