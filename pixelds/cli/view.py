"""Write one episode of a dataset as a self-contained HTML page: for every step the heightmap with the
executed and the expert's action drawn on it, the in-hand image, tau*, reward and outcome. With
--policy, also the policy's Q map (best rotation per pixel), its greedy action, and where the expert's
action ranks under it. Open the page in any browser; it holds its pictures inline.

    pixelds view outputs/datasets/quickstart_block_stacking --episode 3 --policy runs/quickstart
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", metavar="DATASET", help="a dataset folder (pixelds generate)")
    p.add_argument("--episode", type=int, default=0, help="episode index (default: %(default)s)")
    p.add_argument(
        "--policy",
        default=None,
        metavar="RUN|ID",
        help="a run folder, checkpoint, network folder or Hub model id whose view of each state to show",
    )
    p.add_argument("--revision", default=None, help="Hub policy: branch, tag or commit (default: main)")
    p.add_argument("--out", default=None, help="HTML file to write (default: view_episode_N.html)")


def run(args: argparse.Namespace) -> int:
    from pixelds.data.cards.card import load_dataset_meta
    from pixelds.viz.view import write_page

    load_dataset_meta(args.dataset)  # a bad dataset fails before a policy is downloaded
    policy = None
    if args.policy:
        from pixelds.policies.loading import load_policy

        policy = load_policy(args.policy, revision=args.revision)
    out = write_page(args.dataset, args.out or f"view_episode_{args.episode}.html", args.episode, policy)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB): open it in a browser")
    return 0
