"""Train from a recipe: pre-fill from datasets (generating them if needed), pretrain offline, fine-tune
online, evaluate on held-out seeds. Dotted overrides change any recipe key, e.g.

    pixelds train quickstart algo.lr=1e-4 online.episodes=500

RECIPE is a YAML file or the name of a packaged recipe (``pixelds recipes`` lists them).

The resolved recipe is saved as RUN/config.yaml; after a kill, rerun the same command with --resume."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("recipe", help="YAML recipe file, or a packaged recipe's name (pixelds recipes)")
    p.add_argument("overrides", nargs="*", metavar="KEY.PATH=VALUE", help="recipe overrides")
    p.add_argument("--out", default=None, help="run folder (default: runs/NAME)")
    p.add_argument("--variant", default=None, help="run this variant of the recipe (see its variants:)")
    p.add_argument("--seed", type=int, default=None, help="override the recipe's seed")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from pixelds.learning.recipes import load_recipe, resolve, shadowed_overrides
    from pixelds.learning.trainer import train

    data = load_recipe(args.recipe, args.overrides)
    for note in shadowed_overrides(data, args.variant, args.overrides):
        print(note, file=sys.stderr)
    cfg = resolve(data, args.variant, args.seed)
    out = Path(args.out or Path("runs") / cfg.name)
    if args.resume and not (out / "config.yaml").is_file():
        print(f"--resume: no run in {out} yet; starting it", file=sys.stderr)
    result = train(cfg, out, resume=args.resume, progress=not args.quiet)
    print(
        f"{out}: {cfg.task} {cfg.algo.name}: held-out success {result.get('pc_success', 0):.1f}% "
        f"over {result.get('n_episodes', 0)} episodes (seeds from {cfg.eval.seed_start}); "
        f"{result['state']['episode']} online episodes, {result['state']['updates']} updates, "
        f"{result['wall_s'] / 60:.1f} min"
    )
    sel = result.get("selection")
    if sel:
        print(
            f"  reported: the best network on {sel['valid_episodes']} selection seeds "
            f"({100 * sel['valid_success']:.0f}% after online episode {sel['episode']}); "
            f"the last network scored {sel['last_pc_success']:.1f}%"
        )
    return 0
