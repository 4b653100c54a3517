"""Probe a candidate fix online: a short run of a recipe variant with the network's Q heads changed at
initialisation, printing the cross-entropy and training success every --every episodes.

    .venv/bin/python scripts/probe_online.py recipes/thesis_cpu/4.3_block_stacking.yaml adet_qstar \
        --seed 1 --head-scale 0 --episodes 150 --out /tmp/probe
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import torch

from pixelds.learning.recipes import load_recipe, resolve
from pixelds.learning.trainer import Trainer


def scale_heads(net, scale: float) -> None:
    """Multiply the initial weights (and bias) of both Q heads of an equi_unet by ``scale``."""
    with torch.no_grad():
        for head in (net.pick.head.conv, net.place.head.conv):
            head.weights.mul_(scale)
            if head.bias is not None:
                head.bias.mul_(scale)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recipe")
    p.add_argument("variant")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--episodes", type=int, default=150)
    p.add_argument("--head-scale", type=float, default=1.0, help="scale of the heads' initial weights")
    p.add_argument("--every", type=int, default=50)
    p.add_argument("--out", required=True)
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    args = p.parse_args()
    data = load_recipe(args.recipe, [*args.overrides, "threads=1", f"online.episodes={args.episodes}",
                                     "eval.every=0", "eval.final_episodes=0"])  # fmt: skip
    cfg = resolve(data, args.variant, args.seed)
    trainer = Trainer(cfg, Path(args.out), progress=False)
    if args.head_scale != 1.0:
        scale_heads(trainer.net, args.head_scale)
        if trainer.target is not None:
            trainer.target.load_state_dict(trainer.net.state_dict())
    trainer.train()
    rows = [r for r in csv.DictReader((Path(args.out) / "metrics.csv").open()) if r["phase"] == "online"]
    for lo in range(0, len(rows), args.every):
        chunk = rows[lo : lo + args.every]
        ce = [float(r["loss_ce"]) for r in chunk if r["loss_ce"]]
        success = sum(float(r["train_success"]) for r in chunk) / len(chunk)
        print(
            f"episodes {lo + 1}-{lo + len(chunk)}: updates {chunk[-1]['updates']}, "
            f"CE {sum(ce) / max(len(ce), 1):.2f}, training success {success:.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
