"""Check a pixelds dataset folder: structure, schema, counts, stock-lerobot loading, frame conventions,
tau* consistency, the train/valid split and the content digests. Prints one PASS/FAIL/SKIP line per
check and a summary; exits 0 when every check passes, 1 otherwise."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pixelds.data.validation import CHECKS


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``pixelds validate``."""
    p.add_argument("root", metavar="DIR", help="dataset folder (the one holding meta/ and data/)")
    p.add_argument(
        "--no-load",
        action="store_true",
        help="skip the stock LeRobotDataset load (the slowest check); the others decide",
    )
    p.add_argument("--repo-id", default=None, help="repo id to open the dataset with (default: local/TASK)")
    p.add_argument("--json", action="store_true", help="print the report as JSON instead of text")
    p.add_argument(
        "--only", nargs="+", choices=list(CHECKS), default=None, metavar="CHECK", help="report only these"
    )


def run(args: argparse.Namespace) -> int:
    """Print the report; the exit status (0 valid, 1 not) lets scripts and CI gate on it."""
    from pixelds.data.validation import format_report, validate

    if not Path(args.root).is_dir():
        raise ValueError(f"{args.root} is not a folder")
    report = validate(args.root, load=not args.no_load, only=args.only, repo_id=args.repo_id)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(format_report(report))
    return 0 if report.ok else 1
