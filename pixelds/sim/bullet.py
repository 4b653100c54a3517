"""pybullet, imported without the build-time banner its C code writes straight to file descriptor 2,
so that a command's error stays the one line it prints. Modules use ``from pixelds.sim.bullet import pb``."""

from __future__ import annotations

import os
import sys
from types import ModuleType


def _import_quietly() -> ModuleType:
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # a captured or replaced stderr has no descriptor
        import pybullet

        return pybullet
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        import pybullet
    finally:
        os.dup2(saved, fd)
        os.close(saved)
    return pybullet


pb = _import_quietly()
