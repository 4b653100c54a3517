"""``pixelds validate``: check that a dataset folder is exactly what ``pixelds generate`` promises.

A dataset is used far from where it was made (copied, uploaded, extended, merged, exported), and the
ways it breaks are quiet: a truncated parquet file, an interrupted merge, an edited ``pixelds.json``,
a frame whose ``tau_star`` does not count down. :func:`validate` runs named checks, each reported as
pass/fail with a one-line reason, and never raises for a damaged dataset: what cannot be read is a
failing check, and a check that needs something an earlier one found broken is reported as skipped
(which also counts as not passing).

Checks, in order:

``structure``
    ``meta/info.json`` parses and says ``codebase_version`` v3.0, ``meta/pixelds.json`` parses and is
    in the format this pixelds reads (:func:`pixelds.data.spec.format_error`: a dataset of another
    format fails here, in one line, and every later check is skipped), the LeRobot metadata files
    exist, and no merge swap (``.pixelds/swap.json``) is pending.
``schema``
    ``info.json`` features are :func:`~pixelds.data.features.lerobot_features` for the env config in
    ``pixelds.json`` (plus lerobot's own index columns), the pictures as depth-map images
    (``info.is_depth_map``, ``depth_unit`` m).
``counts``
    episode/frame totals in ``info.json``, ``pixelds.json``, the episodes metadata and the rows in the
    data files agree; ``episode_index``, ``frame_index`` and ``index`` are contiguous.
``loadability``
    stock ``LeRobotDataset(repo_id, root=DIR)`` (asking lerobot 0.6+ for metres) opens the folder and
    yields its first and last frame, with the pictures equal to the stored heights.
``frames``
    one ``is_last`` frame per episode, at its end; ``action`` is -1s exactly there; ``next.done`` on the
    last action; ``episode_seed`` constant and equal to ``seeds.kept[i]``; seeds unique, below the
    evaluation range.
``tau_star``
    ``tau_star >= -1``; it counts down by one to 0 on successful episodes; it is 0 exactly after a
    successful step.
``split``
    the train/valid episode lists in ``pixelds.json`` follow the seed rule and partition the episodes.
``digest``
    each episode's :func:`~pixelds.data.features.episode_digest`, recomputed from the stored frames,
    and the combined digest match ``pixelds.json``: the content is bit for bit what was generated.

Everything is read with pyarrow and checked with vectorised numpy, so a 10k-frame dataset takes a few
seconds (most of it the stock lerobot load); heightmaps are streamed in record batches, so memory stays
bounded for any dataset size.

The stored-column readers, shared with the HDF5 export, are in :mod:`pixelds.data.reading`; the report
types in :mod:`pixelds.data.validation.report`; the checks in :mod:`pixelds.data.validation.meta`
(structure, schema, counts, loadability) and :mod:`pixelds.data.validation.frames` (frames, tau_star,
split, digest).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path

from pixelds.data.layout import DatasetPaths
from pixelds.data.reading import BATCH_ROWS as BATCH_ROWS
from pixelds.data.reading import BIG_FEATURE as BIG_FEATURE
from pixelds.data.reading import LEROBOT_COLUMNS as LEROBOT_COLUMNS
from pixelds.data.reading import column_to_numpy, iter_episode_frames, schema_shapes
from pixelds.data.validation.frames import _check_digest, _check_frames, _check_split, _check_tau_star
from pixelds.data.validation.meta import _check_counts, _check_loadability, _check_schema, _check_structure
from pixelds.data.validation.report import MAX_DETAILS as MAX_DETAILS
from pixelds.data.validation.report import Check, ValidationReport, _Context, _skip

CHECKS: dict[str, str] = {
    "structure": "meta/info.json (v3.0) and meta/pixelds.json parse, in the format this pixelds reads; "
    "no interrupted merge",
    "schema": "info.json features match the pixelds schema of the env config stored in the dataset",
    "counts": "episode and frame counts agree across info.json, pixelds.json, metadata and data",
    "loadability": "stock LeRobotDataset opens the folder; its first and last frame hold the stored heights",
    "frames": "is_last, action, next.done and episode_seed follow the frame conventions",
    "tau_star": "tau_star >= -1, counts down to 0 on successful episodes, 0 exactly after success",
    "split": "train/valid episode lists follow the seed rule and partition the episodes",
    "digest": "episode and combined content digests match pixelds.json",
}


# ----------------------------------------------------------------------------- entry point
def validate(
    root: str | Path,
    *,
    load: bool = True,
    only: Iterable[str] | None = None,
    repo_id: str | None = None,
) -> ValidationReport:
    """Check the dataset at ``root``; a damaged dataset gives failing checks, not an exception.

    ``load=False`` skips the (slowest) stock-lerobot load; ``only`` restricts the report to some of
    :data:`CHECKS` (the checks they build on still run, unreported).
    """
    wanted = set(CHECKS) if only is None else set(only)
    unknown = wanted - set(CHECKS)
    if unknown:
        raise ValueError(f"unknown check(s) {sorted(unknown)}; valid: {', '.join(CHECKS)}")
    ctx = _Context(DatasetPaths(Path(root)))
    report = ValidationReport(root=Path(root))
    steps: list[tuple[str, Callable[[], Check]]] = [
        ("structure", lambda: _check_structure(ctx)),
        ("schema", lambda: _check_schema(ctx)),
        ("counts", lambda: _check_counts(ctx)),
        (
            "loadability",
            (lambda: _check_loadability(ctx, repo_id))
            if load
            else (lambda: _skip("loadability", "not requested (--no-load)", on_request=True)),
        ),
        ("frames", lambda: _check_frames(ctx)),
        ("tau_star", lambda: _check_tau_star(ctx)),
        ("split", lambda: _check_split(ctx)),
        ("digest", lambda: _check_digest(ctx)),
    ]
    last_needed = max(i for i, (name, _) in enumerate(steps) if name in wanted)
    for i, (name, fn) in enumerate(steps):
        if i > last_needed:
            break
        if name not in wanted and name not in ("structure", "schema", "counts"):
            continue
        t = time.perf_counter()
        try:
            check = fn()
        except Exception as exc:  # the report must come back whatever the damage
            check = Check(name, False, f"could not check: {type(exc).__name__}: {exc}")
        check.seconds = time.perf_counter() - t
        if name in wanted:
            report.checks.append(check)
    if ctx.small is not None and ctx.lengths is not None:
        report.episodes, report.frames = len(ctx.lengths), int(ctx.lengths.sum())
    return report


def format_report(report: ValidationReport) -> str:
    """The report as text: one PASS/FAIL/SKIP line per check, further problems indented, a summary."""
    width = max((len(c.name) for c in report.checks), default=0)
    lines = [f"pixelds validate {report.root}"]
    for c in report.checks:
        lines.append(f"{c.status}  {c.name:<{width}}  {c.message}")
        lines += [f"      {'':<{width}}  - {d}" for d in c.details[1:]]
    lines.append(report.summary())
    return "\n".join(lines)


__all__ = [
    "CHECKS",
    "Check",
    "ValidationReport",
    "column_to_numpy",
    "format_report",
    "iter_episode_frames",
    "schema_shapes",
    "validate",
]
