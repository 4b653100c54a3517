"""Publish on the Hugging Face Hub. A dataset folder goes up through lerobot's push_to_hub: the LeRobot
files, the pixelds card (README.md, rendered if missing or stale) and preview.png, never the .pixelds/
work area. A run folder goes up as a policy (model repo): the network the run reports as config.json +
model.safetensors (LeRobot's policy layout), a model card with its held-out success, the resolved
recipe, eval_info.json, metrics.csv and the learning curve. The token comes from HF_TOKEN or
`hf auth login`; it is never printed or stored by pixelds."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "dir",
        metavar="DIR",
        help="a dataset folder (pixelds generate) or a finished run folder (pixelds train)",
    )
    p.add_argument("--repo-id", required=True, help="target Hub dataset or model repo, 'namespace/name'")
    p.add_argument(
        "--private",
        action="store_true",
        help="create the repo private (an existing repo keeps its visibility)",
    )
    p.add_argument(
        "--branch",
        default=None,
        help="push to this branch (created from main); for a dataset, the v3.0 tag that LeRobot loads by "
        "default stays put",
    )
    p.add_argument(
        "--license",
        default=None,
        help="license id, used if the card has to be rendered (default: the card's; MIT for a policy)",
    )
    p.add_argument(
        "--dataset",
        default=None,
        metavar="REPO_ID",
        help="policy: the Hub dataset the run's (one) dataset was pushed to, named in the card and its "
        "front matter (default: the local folder's path and content digest)",
    )
    p.add_argument(
        "--large-folder",
        action="store_true",
        help="use huggingface_hub's resumable upload_large_folder (several commits) for very large datasets",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check everything, render the card (a policy's is printed), list what would be uploaded; "
        "upload nothing and need no token",
    )


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pixelds.data.hub import push_dataset

    root = Path(args.dir).expanduser()
    if not (root / "meta/info.json").is_file() and (root / "config.yaml").is_file():
        return _push_policy(args)
    if args.dataset:
        raise ValueError("--dataset names a policy's demonstrations; DIR is not a run folder")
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
        return _dry_run_summary(res)
    hint = f' (load with revision="{res.branch}")' if res.branch else ""
    print(f"pushed {args.dir} to {res.url}: {len(res.files)} files, {res.bytes / 2**20:.1f} MiB{hint}")
    return 0


def _push_policy(args: argparse.Namespace) -> int:
    from pixelds.policies.publish import push_policy

    if args.large_folder:
        raise ValueError("--large-folder is for datasets; a policy is a few files")
    res = push_policy(
        args.dir,
        args.repo_id,
        private=args.private,
        branch=args.branch,
        license=args.license,
        dataset_repo_id=args.dataset,
        dry_run=args.dry_run,
    )
    if args.dry_run:
        print(res.notes[0])  # the model card
        return _dry_run_summary(res)
    print(f"pushed the policy of {args.dir} to {res.url}: {len(res.files)} files")
    if res.branch:
        print(f'load it with pixelds.load_policy("{args.repo_id}", revision="{res.branch}") or '
              f"pixelds eval {args.repo_id} --revision {res.branch}")  # fmt: skip
    else:
        print(f'load it with pixelds.load_policy("{args.repo_id}") or pixelds eval {args.repo_id}')
    return 0


def _dry_run_summary(res) -> int:
    for f in res.files:
        print(f"  {f}")
    print(f"dry run: would upload {len(res.files)} files ({res.bytes / 2**20:.1f} MiB) to {res.url}")
    return 0
