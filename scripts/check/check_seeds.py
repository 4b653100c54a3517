"""No-dead-seed check: does every initialisation of the default networks start learning?

A "dead" seed is one whose first updates leave the action map where it began: its cross-entropy
against the expert's action stays at the uniform map's ln(R * H * W) (11.08 at 90 x 90 x 8). For each
task x architecture x seed this runs a short offline training on a small expert dataset through the
product's own trainer and reports the cross-entropy over its last updates, and it fails (exit 1)
when any run does not fall below ``--max-fraction`` of the uniform loss.

    .venv/bin/python scripts/check/check_seeds.py                      # 10 seeds x 2 archs x 2 tasks, BC
    .venv/bin/python scripts/check/check_seeds.py --algo adet_qstar --lr 3e-4 --seeds 0 1 2
    .venv/bin/python scripts/check/check_seeds.py --archs equi_unet --set network.leak=0.01  # an override

One torch thread per run; about 40 minutes for the default 40 runs on one core of this CPU.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import torch

from pixelds.learning.config import TrainConfig
from pixelds.learning.trainer import train
from pixelds.typed_config import ConfigError, apply_overrides, from_dict


def make_config(task: str, arch: str, seed: int, args: argparse.Namespace, dataset: Path) -> TrainConfig:
    recipe = {
        "name": f"seedcheck-{task}-{arch}-{seed}",
        "task": task,
        "seed": seed,
        "threads": args.threads,
        "network": {"arch": arch},
        "algo": {"name": args.algo, "lr": args.lr, "batch_size": 16},
        "datasets": [{"path": str(dataset), "generate": {"episodes": args.episodes, "workers": 1}}],
        "pretrain": {"updates": args.updates, "checkpoint_every": 0},
        "eval": {"final_episodes": 0},
    }
    return from_dict(TrainConfig, apply_overrides(recipe, args.overrides))


def run_one(cfg: TrainConfig, out: Path) -> dict:
    task, arch, seed = cfg.task, cfg.network.arch, cfg.seed
    t0 = time.perf_counter()
    train(cfg, out, progress=False)
    with open(out / "metrics.csv") as f:
        ce = [float(r["loss_ce"]) for r in csv.DictReader(f) if r.get("loss_ce")]
    tail = ce[-max(1, len(ce) // 5) :]
    return {
        "task": task,
        "arch": arch,
        "seed": seed,
        "first_ce": ce[0],
        "final_ce": sum(tail) / len(tail),
        "wall_s": time.perf_counter() - t0,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["block_stacking", "house_building_3"])
    p.add_argument("--archs", nargs="+", default=["equi_unet", "unet"])
    p.add_argument("--seeds", nargs="+", type=int, default=list(range(10)))
    p.add_argument("--algo", default="bc", help="an algorithm with a cross-entropy term (bc, adet...)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (the imitation recipes' 1e-3)")
    p.add_argument("--updates", type=int, default=100)
    p.add_argument("--episodes", type=int, default=10, help="expert episodes in each task's dataset")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--max-fraction", type=float, default=0.7, help="pass: final CE below this x uniform")
    p.add_argument("--datasets", default="outputs/datasets", help="folder for the small expert datasets")
    p.add_argument("--json", default=None, help="also write the rows here")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="a recipe override, as for pixelds train (repeatable)")  # fmt: skip
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    uniform = math.log(8 * 90 * 90)
    datasets = {task: Path(args.datasets) / f"seedcheck_{task}_{args.episodes}" for task in args.tasks}
    try:  # every config before the first run, so that a bad override fails in a second, not an hour in
        configs = {(t, a, s): make_config(t, a, s, args, datasets[t])
                   for t in args.tasks for a in args.archs for s in args.seeds}  # fmt: skip
    except ConfigError as err:
        sys.exit(f"check_seeds: {err}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for task in args.tasks:
            for arch in args.archs:
                for seed in args.seeds:
                    row = run_one(configs[task, arch, seed], Path(tmp) / f"{task}-{arch}-{seed}")
                    row["alive"] = row["final_ce"] < args.max_fraction * uniform
                    rows.append(row)
                    print(
                        f"{task:17s} {arch:10s} seed {seed:2d}: CE {row['first_ce']:6.2f} -> "
                        f"{row['final_ce']:6.2f}  {'ok' if row['alive'] else 'DEAD'}  {row['wall_s']:5.0f} s",
                        flush=True,
                    )
    dead = [r for r in rows if not r["alive"]]
    total = sum(r["wall_s"] for r in rows)
    print(
        f"\n{len(rows) - len(dead)} of {len(rows)} runs left the uniform map's loss ({uniform:.2f}; "
        f"pass below {args.max_fraction * uniform:.2f}); {args.algo} lr {args.lr:g}, {args.updates} updates "
        f"on {args.episodes} episodes; {total / 60:.1f} min"
    )
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2) + "\n")
    return 1 if dead else 0


if __name__ == "__main__":
    sys.exit(main())
