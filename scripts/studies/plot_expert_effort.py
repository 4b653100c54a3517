"""What each expert label buys on one task: held-out success against the expert queries used, for pure
imitation from 1-50 demonstrations (one point per demonstration count, joined: the demonstrations
curve), fine-tuning without the expert (a vertical run of points: its queries stay its demonstrations)
and DAgger (every online state labelled: the curve moves right). Writes the picture and prints its
table (mean over seeds; the final point's 95% Wilson interval over all its test episodes). A line's colour
is its demonstration count and its style its arm, so arms stay apart however many there are.

  python scripts/studies/plot_expert_effort.py --imitation results/demos/house_building_4 \\
      --arm results/no_expert/house_building_4 --arm results/no_expert/house_building_4_dagger \\
      --anchor "ASR + SDQfD, 100-200 demos + 10k steps (Wang et al. 2021)" 1000 2000 0.91 \\
      --out results/no_expert/house_building_4_expert_effort.png
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from pixelds.learning.plotting import find_runs, group_runs, load_run, query_curve, results_table
from pixelds.tasks.catalog import TASKS

COUNT_COLOURS = {1: "tab:purple", 5: "tab:red", 10: "tab:blue", 25: "tab:olive", 50: "tab:green"}
ARM_STYLES = [("-", "o"), ("--", "s"), (":", "^"), ("-.", "D"), ((0, (5, 1, 1, 1)), "v"), ((0, (1, 3)), "P")]


def label_of(name: str) -> tuple[str, int | None]:
    """'dagger-house_building_4-picks_only-demos_05' -> ('dagger picks only', 5): the arm and its count; a
    variant's suffix joins the arm ('no_expert-house_building_4-demos_05_long' -> ('no expert long', 5))."""
    m = re.search(r"-?demos_(\d+)(?:_([a-z0-9_]+))?", name)
    count = int(m.group(1)) if m else None
    parts = [p for p in (name[: m.start()] + name[m.end() :] if m else name).split("-") if p]
    if m and m.group(2):
        parts.append(m.group(2))
    arm = " ".join(p for p in parts if p not in TASKS)
    return arm.replace("_", " "), count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--imitation", type=Path, help="sweep folder of pure-imitation arms (demos_NN)")
    ap.add_argument("--arm", type=Path, action="append", default=[], help="sweep folder of online arms")
    superseded = ["before_relayout", "demos_50_select", "demos_50_no_relayout"]
    ap.add_argument("--skip", nargs="*", default=superseded, help="imitation arm folders to leave out")
    ap.add_argument(
        "--anchor",
        nargs=4,
        action="append",
        default=[],
        metavar=("LABEL", "XMIN", "XMAX", "SUCCESS"),
        help="a published result on the same axes: its expert queries (a range where a paper gives one)"
        " and its success as a fraction",
    )
    ap.add_argument("--title", default="")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    try:
        anchors = [(label, float(lo), float(hi), float(y)) for label, lo, hi, y in args.anchor]
    except ValueError:
        ap.error("--anchor takes LABEL XMIN XMAX SUCCESS, the last three numbers")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.4))
    rows = []
    if args.imitation:
        arms = [p for p in sorted(args.imitation.iterdir()) if p.is_dir() and p.name not in args.skip]
        points = []
        for arm in arms:
            groups = group_runs([load_run(r) for r in find_runs([arm])])
            for name, runs in groups.items():
                c = query_curve(runs)
                if c is not None:
                    points.append((c[0][-1], float(np.mean(c[1][:, -1])), name, runs))
        points.sort()
        ax.plot([p[0] for p in points], [p[1] for p in points], "o-", color="k", label="pure imitation")
        rows += [(name, x, y, runs) for x, y, name, runs in points]
    arm_styles: dict[str, tuple] = {}
    for sweep in args.arm:
        for name, runs in group_runs([load_run(r) for r in find_runs([sweep])]).items():
            c = query_curve(runs)
            if c is None:
                continue
            xs, ys = c
            mean = np.mean(ys, axis=0)
            arm, count = label_of(name)
            ls, marker = arm_styles.setdefault(arm, ARM_STYLES[len(arm_styles) % len(ARM_STYLES)])
            colour = COUNT_COLOURS.get(count, "tab:gray")
            seeds = f"{len(runs)} seed" + ("s" if len(runs) > 1 else "")
            label = f"{arm}, from {count} ({seeds})" if count else f"{arm} ({seeds})"
            ax.plot(xs, mean, ls=ls, marker=marker, ms=3.5, color=colour, label=label)
            # Start hollow, final filled: a run without the expert stands at one x; only these show its ends.
            ax.plot(xs[0], mean[0], marker=marker, ms=8, mfc="white", mec=colour, mew=1.5)
            ax.plot(xs[-1], mean[-1], marker=marker, ms=8, color=colour)
            rows.append((name, xs[-1], mean[-1], runs))
    for label, lo, hi, y in anchors:
        ax.plot([lo, hi], [y, y], "-", color="0.45", lw=2.5, alpha=0.7)
        ax.plot([(lo * hi) ** 0.5], [y], "*", color="0.35", ms=9, label=label)
    ax.set_xscale("log")
    ax.plot([], [], "o", ms=8, mfc="white", mec="k", label="after pretraining (online episode 0)")
    ax.plot([], [], "o", ms=8, color="k", label="final")
    ax.set_xlabel("expert queries (states whose expert action or tau* training used)")
    ax.set_ylabel("held-out success")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    if args.title:
        ax.set_title(args.title)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print("| arm | seeds | expert queries (mean) | final held-out success | 95% CI | per seed |")
    print("|---|---|---|---|---|---|")
    for name, x, _, runs in rows:
        t = results_table({name: runs})[0]
        if not t["episodes"]:
            continue
        per = ", ".join(f"{p:.0f}%" for p in t["per_seed"])
        ci = f"{t['ci95'][0]:.1%}-{t['ci95'][1]:.1%}"
        print(f"| {name} | {t['finished']} | {x:.0f} | {t['success']:.1%} | {ci} | {per} |")
    for label, lo, hi, y in anchors:
        print(f"| {label} (published) | | {lo:.0f}-{hi:.0f} | {y:.1%} | | |")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
