"""Render the dataset card: DIR/README.md (task, features, statistics, expert success, the generation
command, seeds and split, digest, how to load it, citation) and DIR/preview.png (the first episode's
heightmaps with the actions drawn), both computed from the dataset itself."""

from __future__ import annotations

import argparse

from pixelds.data.cards.card import DEFAULT_LICENSE


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", metavar="DIR", help="dataset folder (made by pixelds generate)")
    p.add_argument(
        "--out",
        default=None,
        help="card file (default: DIR/README.md); preview.png is written next to it",
    )
    p.add_argument(
        "--repo-id",
        default=None,
        help="Hub repo id shown in the loading snippets (pixelds push fills it in by itself)",
    )
    p.add_argument(
        "--license",
        default=DEFAULT_LICENSE,
        help="license id for the card's metadata, e.g. mit, cc-by-4.0 (default: %(default)s)",
    )


def run(args: argparse.Namespace) -> int:
    from pixelds.data.cards.card import write_card
    from pixelds.data.hub import check_repo_id

    if args.repo_id is not None:
        check_repo_id(args.repo_id)
    res = write_card(args.dir, out=args.out, repo_id=args.repo_id, license=args.license)
    print(f"wrote {res.readme} and {res.preview}")
    return 0
