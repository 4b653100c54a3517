"""List the recipes that ship with pixelds: ``pixelds train NAME`` runs one, ``--show NAME`` prints it.

They are the repo's recipes/ folder, installed inside the package."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--show", metavar="NAME", default=None, help="print this recipe's YAML (to copy and edit)")


def run(args: argparse.Namespace) -> int:
    from pixelds.learning.recipes import find_recipe, packaged_recipes, recipe_summary

    if args.show:
        print(find_recipe(args.show).read_text(), end="")
        return 0
    recipes = packaged_recipes()
    width = max(map(len, recipes))
    for name, path in recipes.items():
        print(f"{name:{width}s}  {recipe_summary(path)}")
    return 0
