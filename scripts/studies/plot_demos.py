"""Held-out success against the number of demonstrations (recipes/demos/*.yaml), one PNG and its table.

Reads every finished run under results/demos/TASK/demos_NN/seed-S/ (eval_info.json), pools the test
episodes of a (task, count) point over its seeds for a 95% Wilson interval, and draws the published
parallel-jaw stack-block-pyramid reference (Equivariant Transporter and Transporter, Huang et al. 2022)
beside it. Prints the markdown table it writes next to the PNG.

    .venv/bin/python scripts/studies/plot_demos.py --out results/demos.png
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from pixelds.learning.plotting import wilson

# demonstrations -> success (%), stack-block-pyramid, parallel-jaw gripper
# (Huang et al., Equivariant Transporter Network, RSS 2022)
REFERENCE = {
    "Equivariant Transporter": {1: 62.1, 10: 85.6, 100: 98.3},
    "Transporter": {1: 16.6, 10: 63.3, 100: 75.0},
}
TRAIN_EPISODES = {1: 1, 5: 5, 10: 10, 25: 25, 50: 45}  # demos_50 trains on the 45 train-split episodes


def collect(root: Path) -> dict[str, dict[int, list[dict]]]:
    """task -> demonstrations -> finished runs (eval_info.json contents, with the seed)."""
    out: dict[str, dict[int, list[dict]]] = {}
    for info in sorted(root.glob("*/demos_*/seed-*/eval_info.json")):
        task, variant, seed = info.parts[-4], info.parts[-3], info.parts[-2]
        plain = re.fullmatch(r"demos_(\d+)", variant)
        if plain is None:  # a study on top of a point (demos_50_select, ...): its own report
            continue
        n = int(plain.group(1))
        run = json.loads(info.read_text())
        run["seed"] = int(seed.split("-")[1])
        out.setdefault(task, {}).setdefault(n, []).append(run)
    return out


def table(results: dict[str, dict[int, list[dict]]]) -> list[str]:
    rows = [
        "| task | demonstrations (train episodes) | seeds | held-out success | 95% CI | per seed "
        "| wall clock per run |",
        "|---|---|---|---|---|---|---|",
    ]
    for task, points in results.items():
        for n, runs in sorted(points.items()):
            wins = sum(round(r["pc_success"] * r["n_episodes"] / 100) for r in runs)
            total = sum(r["n_episodes"] for r in runs)
            lo, hi = wilson(wins, total)
            per_seed = ", ".join(f"{r['pc_success']:.0f}% (seed {r['seed']})" for r in runs)
            walls = ", ".join(f"{r['wall_s'] / 60:.0f}" for r in runs if r.get("wall_s"))
            rows.append(
                f"| {task} | {n} ({TRAIN_EPISODES.get(n, n)}) | {len(runs)} | {100 * wins / total:.1f}% "
                f"({total} episodes) | {100 * lo:.1f}-{100 * hi:.1f}% | {per_seed} | {walls} min |"
            )
    return rows


def plot(results: dict[str, dict[int, list[dict]]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for task, points in results.items():
        ns = sorted(points)
        rates, errs = [], [[], []]
        for n in ns:
            wins = sum(round(r["pc_success"] * r["n_episodes"] / 100) for r in points[n])
            total = sum(r["n_episodes"] for r in points[n])
            lo, hi = wilson(wins, total)
            rate = 100 * wins / total
            rates.append(rate)
            errs[0].append(max(0.0, rate - 100 * lo))  # max: float round-off at 0 or 100%
            errs[1].append(max(0.0, 100 * hi - rate))
        seeds = max(len(points[n]) for n in ns)
        ax.errorbar(
            ns, rates, yerr=errs, marker="o", capsize=3, label=f"{task} (pixelds, up to {seeds} seeds)"
        )
    for (name, ref), grey in zip(REFERENCE.items(), ("0.35", "0.65"), strict=True):
        ax.plot(list(ref), list(ref.values()), ls="--", marker="x", color=grey,
                label=f"{name}, stack-block-pyramid (published)")  # fmt: skip
    ax.set_xscale("log")
    ax.set_xticks([1, 5, 10, 25, 50, 100], labels=["1", "5", "10", "25", "50", "100"])
    ax.set_xlabel("demonstration episodes")
    ax.set_ylabel("held-out success (%), 95% Wilson CI")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--root", default="results/demos", help="the sweeps' parent folder")
    p.add_argument("--out", default="results/demos.png")
    a = p.parse_args()
    results = collect(Path(a.root))
    if not results:
        raise SystemExit(f"no finished run under {a.root}/TASK/demos_NN/seed-S/")
    plot(results, Path(a.out))
    text = "\n".join(table(results))
    Path(a.out).with_suffix(".table.md").write_text(text + "\n")
    print(text)
    print(f"wrote {a.out} and {Path(a.out).with_suffix('.table.md')}")


if __name__ == "__main__":
    main()
