"""What ``augment.relayout`` does to a dataset's pick states: a figure of a few states and their
re-laid-out versions (the expert's pick marked), and how many objects are free per tau* (with the next
state, as training moves them).

    .venv/bin/python scripts/studies/show_relayout.py outputs/datasets/finetune_house_building_4 \
        --out relayout.png
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pixelds.data.reading import load_dataset_episodes  # noqa: E402
from pixelds.learning.relayout import relayout  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="PNG to write")
    ap.add_argument("--picks", type=int, nargs="+", default=[0, 1, 2], help="which picks to draw per episode")
    ap.add_argument("--episodes", type=int, default=2, help="episodes to draw")
    ap.add_argument("--layouts", type=int, default=3, help="re-laid-out versions per state")
    args = ap.parse_args()

    data = load_dataset_episodes(args.dataset)
    env = data.meta.get("env_config", {})
    res = env.get("workspace_size", 0.3) / env.get("pixels", 90)
    rotations = env.get("num_rotations", 8)
    rng = np.random.default_rng(0)

    free = defaultdict(list)  # tau* -> objects moved per state
    began = time.perf_counter()
    for start, stop in data.episodes():
        for f in range(start, stop - 1):  # the last frame is the goal state, with no action
            if data.holding[f]:
                continue
            acts = [data.action[f], data.expert_action[f]]
            _, _, moves = relayout(data.depth[f], data.depth[f + 1], acts, res, rotations, rng)
            free[int(data.tau[f])].append(len(moves))
    took = (time.perf_counter() - began) / sum(len(v) for v in free.values())
    print(f"relayout: {took * 1e3:.1f} ms per pick transition (state and next state)")
    print("tau*  pick states  with a free object  objects moved (mean)")
    for tau in sorted(free, reverse=True):
        n = np.array(free[tau])
        print(f"{tau:4d}  {len(n):11d}  {(n > 0).mean():17.0%}  {n.mean():.2f}")

    frames = []
    for start, stop in data.episodes()[: args.episodes]:
        picks = [f for f in range(start, stop - 1) if not data.holding[f]]
        frames += [picks[p] for p in args.picks if p < len(picks)]
    cols = 1 + args.layouts
    fig, axes = plt.subplots(len(frames), cols, figsize=(2.2 * cols, 2.2 * len(frames)))
    for row, f in zip(np.atleast_2d(axes), frames, strict=True):
        a = data.expert_action[f]
        acts = [data.action[f], a]
        later = data.depth[f + 1]
        shown = [data.depth[f]] + [
            relayout(data.depth[f], later, acts, res, rotations, rng)[0] for _ in range(args.layouts)
        ]
        for i, (ax, img) in enumerate(zip(row, shown, strict=True)):
            ax.imshow(img, cmap="viridis", vmin=0, vmax=0.12)
            ax.plot(a[1], a[0], "r+", ms=10, mew=2)
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_title(f"tau* {data.tau[f]}" + (" (stored)" if i == 0 else ""), fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
