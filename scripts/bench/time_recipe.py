"""How long one run of a recipe takes on this machine, from a short run of it.

Runs the recipe with few offline updates and online episodes in a temporary folder, measures the rates
(behaviour-cloning updates per second, seconds per online episode with its updates, seconds per
evaluation episode) and multiplies them out to the recipe's full budget. Run it alone on the machine:
the figure is only as quiet as the CPU it was measured on.

    python scripts/bench/time_recipe.py recipes/finetune/house_building_4.yaml
    python scripts/bench/time_recipe.py recipes/finetune/house_building_3.yaml --updates 300 --episodes 30

The estimate leans high: the short run's online episodes come from a barely trained network, which
fails and so takes the full step limit, and every evaluation episode is charged as much as a test
episode plus an expert episode (what the final evaluation runs).
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
import time
from pathlib import Path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("recipe")
    p.add_argument("overrides", nargs="*", metavar="KEY.PATH=VALUE", help="recipe overrides, as for train")
    p.add_argument("--variant", default=None)
    p.add_argument("--updates", type=int, default=200, help="offline updates in the short run")
    p.add_argument("--episodes", type=int, default=20, help="online episodes in the short run")
    p.add_argument("--eval-episodes", type=int, default=10, help="final test episodes in the short run")
    args = p.parse_args()

    from pixelds.learning.recipes import load_recipe, resolve
    from pixelds.learning.trainer import train

    full = resolve(load_recipe(args.recipe, args.overrides), args.variant)
    updates = min(args.updates, full.pretrain.updates)
    episodes = min(args.episodes, full.online.episodes)
    short = resolve(
        load_recipe(
            args.recipe,
            [
                *args.overrides,
                f"pretrain.updates={updates}",
                f"pretrain.checkpoint_every={max(updates, 1)}",
                # a warm-up as long as the short run would leave no updates to anneal (a rate is a rate)
                f"pretrain.warmup={min(full.pretrain.warmup, updates // 2)}",
                f"online.episodes={episodes}",
                "eval.every=0",
                "eval.valid_episodes=0",
                f"eval.final_episodes={args.eval_episodes}",
                f"checkpoint_every={max(episodes, 1)}",
            ],
        ),
        args.variant,
    )
    threads = short.threads or "torch default"
    print(
        f"{args.recipe}: short run of {updates} offline updates, {episodes} online episodes "
        f"({threads} threads)"
    )
    with tempfile.TemporaryDirectory(prefix="pixelds-time-") as tmp:
        t0 = time.perf_counter()
        train(short, Path(tmp) / "run", progress=False)
        wall = time.perf_counter() - t0
        with open(Path(tmp) / "run" / "metrics.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        info = json.loads((Path(tmp) / "run" / "eval_info.json").read_text())

    pre = [r for r in rows if r["phase"] == "pretrain"]
    online = [r for r in rows if r["phase"] == "online"]
    bc_rate = None
    if len(pre) >= 2:
        du = int(pre[-1]["updates"]) - int(pre[0]["updates"])
        bc_rate = du / (float(pre[-1]["wall_s"]) - float(pre[0]["wall_s"]))
    setup = float(pre[0]["wall_s"]) - int(pre[0]["updates"]) / bc_rate if bc_rate else 0.0
    s_episode = None
    if len(online) >= 2:
        s_episode = (float(online[-1]["wall_s"]) - float(online[0]["wall_s"])) / (len(online) - 1)
    last = float((online or pre)[-1]["wall_s"])
    s_eval_pair = (float(info["wall_s"]) - last) / max(1, args.eval_episodes)

    ev, on = full.eval, full.online
    n_evals = (on.episodes // ev.every + 1) if ev.every > 0 and on.episodes > 0 else 0
    eval_eps = n_evals * (ev.episodes + ev.valid_episodes)
    parts = {
        "setup (dataset, buffer, copies)": setup,
        f"offline, {full.pretrain.updates} updates": full.pretrain.updates / bc_rate if bc_rate else 0.0,
        f"online, {on.episodes} episodes": on.episodes * (s_episode or 0.0),
        f"evaluations, {eval_eps} episodes": eval_eps * s_eval_pair,
        f"final, {ev.final_episodes} test + expert episodes": ev.final_episodes * s_eval_pair,
    }
    print(f"  measured: short run {wall / 60:.1f} min")
    if bc_rate:
        print(f"  offline: {bc_rate:.2f} updates/s")
    if s_episode:
        print(f"  online: {s_episode:.2f} s per episode ({on.updates_per_step} updates per step)")
    print(f"  evaluation: {s_eval_pair:.2f} s per test + expert episode")
    print("  estimate for the full recipe:")
    for name, seconds in parts.items():
        print(f"    {name:<45} {seconds / 60:6.1f} min")
    print(f"    {'total':<45} {sum(parts.values()) / 60:6.1f} min")


if __name__ == "__main__":
    main()
