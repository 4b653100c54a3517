"""What :func:`pixelds.data.validation.validate` reports, and what its checks share while they run.

A damaged dataset must give a report, never an exception: what cannot be read is a failing
:class:`Check`, and a check that needs something an earlier one found broken is reported as skipped
(which also counts as not passing). :class:`_Context` carries what each check learns to the checks
after it; the JSON helpers read hand-editable metadata without trusting its shape.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pixelds.data.layout import DatasetPaths

MAX_DETAILS = 8  # problems listed per check; the message always gives the full count


# ----------------------------------------------------------------------------- report
@dataclass
class Check:
    """One named check: ``ok`` is False for a failure and for a check that could not run."""

    name: str
    ok: bool
    message: str
    skipped: bool = False
    details: list[str] = field(default_factory=list)
    on_request: bool = False  # skipped because the caller asked (``--no-load``), not for a finding
    seconds: float = 0.0

    @property
    def status(self) -> str:
        """PASS, FAIL or SKIP (could not run because of an earlier finding)."""
        return "SKIP" if self.skipped else ("PASS" if self.ok else "FAIL")


@dataclass
class ValidationReport:
    """The result of :func:`validate`: every check, in order, and what the dataset holds."""

    root: Path
    checks: list[Check] = field(default_factory=list)
    episodes: int | None = None
    frames: int | None = None

    @property
    def ok(self) -> bool:
        # A check skipped for a finding (one it builds on failed, reported or not) fails the dataset; one
        # skipped on request (--no-load) leaves the verdict to the others.
        return any(c.ok for c in self.checks) and all(c.ok or c.on_request for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.ok and not c.skipped]

    @property
    def skipped(self) -> list[Check]:
        return [c for c in self.checks if c.skipped]

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def summary(self) -> str:
        n = len(self.checks)
        passed = sum(c.ok for c in self.checks)
        what = (
            f" ({self.episodes} episodes, {self.frames} frames)"
            if self.episodes is not None and self.frames is not None
            else ""
        )
        if self.ok and not self.skipped:
            return f"OK: all {n} checks passed{what}"
        if self.ok:
            names = ", ".join(c.name for c in self.skipped)
            return f"OK: {passed} of {n} checks passed, {len(self.skipped)} skipped ({names}){what}"
        return (
            f"INVALID: {len(self.failed)} failed, {len(self.skipped)} skipped, {passed} of {n} passed{what}"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "root": str(self.root),
            "ok": self.ok,
            "episodes": self.episodes,
            "frames": self.frames,
            "checks": [{**asdict(c), "status": c.status} for c in self.checks],
        }


class _Problems:
    """Collects problems of one check: a count per kind, and the first few examples."""

    def __init__(self) -> None:
        self.items: list[str] = []

    def add(self, text: str) -> None:
        self.items.append(text)

    def __bool__(self) -> bool:
        return bool(self.items)

    def check(self, name: str, ok_message: str) -> Check:
        if not self.items:
            return Check(name, True, ok_message)
        first = self.items[0]
        more = f" (+{len(self.items) - 1} more problems)" if len(self.items) > 1 else ""
        return Check(name, False, first + more, details=self.items[:MAX_DETAILS])


def _skip(name: str, reason: str, on_request: bool = False) -> Check:
    return Check(name, False, f"skipped: {reason}", skipped=True, on_request=on_request)


def _examples(values: Iterable, limit: int = 5) -> str:
    values = [int(v) for v in values]
    text = ", ".join(str(v) for v in values[:limit])
    return text + (", ..." if len(values) > limit else "")


# ----------------------------------------------------------------------------- context
@dataclass
class _Context:
    """What the checks learn about the dataset, for the checks after them."""

    paths: DatasetPaths
    info: dict | None = None
    meta: dict | None = None
    structure_ok: bool = False
    shapes: dict[str, tuple[str, tuple[int, ...]]] | None = None
    data_files: list[Path] = field(default_factory=list)
    small: dict[str, np.ndarray] | None = None  # small columns of all rows, storage order
    data_error: str | None = None
    counts_ok: bool = False
    grouped: bool = False  # every episode's rows are one contiguous run
    # per-row episode layout, for the vectorised frame checks (episode-sorted, stable)
    order: np.ndarray | None = None
    episodes: np.ndarray | None = None  # distinct episode_index values, ascending
    starts: np.ndarray | None = None  # first row (in `order`) of each episode
    lengths: np.ndarray | None = None


def _field(obj: Any, *keys: str) -> Any:
    """``obj[k1][k2]...``, or None where a level is missing or not an object (hand-edited JSON)."""
    for k in keys:
        if not isinstance(obj, dict):
            return None
        obj = obj.get(k)
    return obj


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _int_list(v: Any) -> bool:
    return isinstance(v, list) and all(map(_is_int, v))


def _str_list(v: Any) -> bool:
    return isinstance(v, list) and all(isinstance(d, str) for d in v)


def _typed_list(obj: Any, *keys: str, valid: Callable[[Any], bool] = _int_list) -> list | None:
    value = _field(obj, *keys)
    return value if valid(value) else None
