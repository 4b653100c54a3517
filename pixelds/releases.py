"""Released versions and the commits they are, for messages that send a user to an older release: a
clone or a copy of the repo may carry the commits without the tags."""

from __future__ import annotations

RELEASE_COMMITS = {"0.1.0": "f4cf866"}


def checkout_hint(version: str) -> str:
    """How to get release ``version`` back: ``git checkout v0.1.0 (commit f4cf866)``."""
    return f"git checkout v{version} (commit {RELEASE_COMMITS[version]})"
