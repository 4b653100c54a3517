"""Plot learning curves of runs (success vs online episodes, mean and standard error over seeds, the
expert's level dashed) and print a table of final held-out success with 95% confidence intervals.
Run folders are grouped by their recipe name, so the seeds of one arm average together. Runs without
an online phase (pure imitation) are drawn as training loss against updates."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "runs", nargs="+", metavar="RUN_DIR", help="run folders, or folders holding them (a sweep)"
    )
    p.add_argument(
        "--out",
        default="curves.png",
        help="PNG to write (default: curves.png); the table goes next to it as .table.md",
    )
    p.add_argument("--metric", choices=["eval", "train", "loss", "select"], default=None,
                   help="held-out evaluations (the default), training success in a moving window, the "
                        "training loss against updates (default for runs with no online phase), or the "
                        "success on the selection seeds against updates")  # fmt: skip
    p.add_argument("--x", choices=["episodes", "expert_queries"], default="episodes",
                   help="x axis of held-out evaluations: online episodes (default), or the expert queries "
                        "used (demonstration states, online labels, guided actions, tau* of online "
                        "states; a pure-imitation run is one point)")  # fmt: skip
    p.add_argument("--per-seed", action="store_true", help="also draw every seed's curve (dotted)")
    p.add_argument("--window", type=int, default=100, help="moving window for --metric train (default: 100)")
    p.add_argument("--title", default="", help="title over the plot (default: none)")


def run(args: argparse.Namespace) -> int:
    from pixelds.learning.plotting import (
        default_metric,
        find_runs,
        format_table,
        group_runs,
        load_run,
        plot_curves,
        results_table,
    )

    groups = group_runs([load_run(p) for p in find_runs(args.runs)])
    metric = args.metric or default_metric(groups)
    if args.metric is None and metric == "loss":
        print("no held-out evaluations during training in these runs: drawing the training loss")
    if args.x == "expert_queries":
        metric = "eval"
    out = plot_curves(
        groups,
        Path(args.out),
        metric=metric,
        window=args.window,
        title=args.title,
        x=args.x,
        per_seed=args.per_seed,
    )
    table = format_table(results_table(groups))
    table_path = Path(out).with_suffix(".table.md")
    table_path.write_text(table + "\n")
    print(table)
    print(f"wrote {out} and {table_path}")
    return 0
