"""pybullet, imported without the build-time banner its C code writes straight to file descriptor 2,
so that a command's error stays the one line it prints. Modules use ``from pixelds.sim.bullet import pb``."""

from __future__ import annotations

import os
import sys
import tempfile
from types import ModuleType

STDERR = 2


def _import_quietly() -> ModuleType:
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    try:
        os.fstat(STDERR)
        sys.stderr.flush()
        saved = os.dup(STDERR)
    except (OSError, ValueError, AttributeError):  # no descriptor 2 to quiet: import as it is
        import pybullet

        return pybullet
    # What the import writes goes to a file, given back to stderr if the import fails (the reason why).
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), STDERR)
        try:
            import pybullet
        except BaseException:
            os.dup2(saved, STDERR)
            captured.seek(0)
            os.write(STDERR, captured.read())
            raise
        finally:
            os.dup2(saved, STDERR)
            os.close(saved)
    return pybullet


pb = _import_quietly()
