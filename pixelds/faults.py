"""Crash-test hook for the kill and failure tests; does nothing unless ``PIXELDS_FAULT`` is set.

``PIXELDS_FAULT=name:k`` SIGKILLs the process the k-th time it reaches ``fault_point(name)`` (the dataset
kill tests stop the writer mid-episode, mid-write, before finalize, mid-swap); ``name:k:raise`` raises
:class:`InjectedFault` there instead, as a real error would (a simulator that cannot start).
"""

from __future__ import annotations

import os
import signal

_hits: dict[str, int] = {}


class InjectedFault(RuntimeError):
    """The error ``PIXELDS_FAULT=name:k:raise`` raises."""


def fault_point(name: str) -> None:
    spec = os.environ.get("PIXELDS_FAULT")
    if not spec:
        return
    want, _, rest = spec.partition(":")
    if want != name:
        return
    count, _, mode = rest.partition(":")
    _hits[name] = _hits.get(name, 0) + 1
    if _hits[name] < int(count or 1):
        return
    if mode == "raise":
        raise InjectedFault(f"injected fault at {name} (PIXELDS_FAULT={spec})")
    os.kill(os.getpid(), signal.SIGKILL)
