"""Dataset validation: ``validate(root)`` runs the checks and returns a report (see :mod:`.run`)."""

from .report import Check, ValidationReport
from .run import CHECKS, format_report, iter_episode_frames, schema_shapes, validate

__all__ = [
    "CHECKS",
    "Check",
    "ValidationReport",
    "format_report",
    "iter_episode_frames",
    "schema_shapes",
    "validate",
]
