"""Publish a dataset on the Hugging Face Hub through lerobot's push_to_hub: the LeRobot files, the
pixelds card (README.md, rendered if missing or stale) and preview.png, never the .pixelds/ work area.
The token comes from HF_TOKEN or `hf auth login`; it is never printed or stored by pixelds."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", metavar="DIR", help="dataset folder (made by pixelds generate)")
    p.add_argument("--repo-id", required=True, help="target Hub dataset, 'namespace/name'")
    p.add_argument(
        "--private",
        action="store_true",
        help="create the repo private (an existing repo keeps its visibility)",
    )
    p.add_argument(
        "--branch",
        default=None,
        help="push to this branch (created from main); the v3.0 tag that LeRobot loads by default stays put",
    )
    p.add_argument(
        "--license",
        default=None,
        help="license id, used if the card has to be rendered (default: the card's)",
    )
    p.add_argument(
        "--large-folder",
        action="store_true",
        help="use huggingface_hub's resumable upload_large_folder (several commits) for very large datasets",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check the dataset, render the card if needed, list what would be uploaded; upload nothing",
    )


def run(args: argparse.Namespace) -> int:
    from pixelds.data.hub import push_dataset

    res = push_dataset(
        args.dir,
        args.repo_id,
        private=args.private,
        branch=args.branch,
        license=args.license,
        large_folder=args.large_folder,
        dry_run=args.dry_run,
    )
    for note in res.notes:
        print(note)
    if args.dry_run:
        for f in res.files:
            print(f"  {f}")
        print(f"dry run: would upload {len(res.files)} files ({res.bytes / 2**20:.1f} MiB) to {res.url}")
        return 0
    hint = f' (load with revision="{res.branch}")' if res.branch else ""
    print(f"pushed {args.dir} to {res.url}: {len(res.files)} files, {res.bytes / 2**20:.1f} MiB{hint}")
    return 0
