"""Recipes: YAML training configs, their variants and seeds, resolved into typed TrainConfigs.

A recipe is a :class:`~pixelds.learning.config.TrainConfig` in YAML. ``variants`` (name + dotted
overrides) list the arms of a comparison and ``seeds`` the repetitions; ``pixelds train`` runs one
(``--variant``), ``pixelds sweep`` runs them all. Command-line overrides apply first, then the
variant's, then ``seed``. The recipes in the repo's ``recipes/`` ship inside the package
(``pixelds/recipes``, which that folder links to), so ``pixelds train quickstart`` works wherever
pixelds is installed; a path to any YAML file works too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pixelds.env.seeds import ONLINE_SEED_START
from pixelds.learning.config import TrainConfig
from pixelds.typed_config import ConfigError, apply_overrides, from_dict, load_yaml


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its config and where it goes."""

    config: TrainConfig
    variant: str
    seed: int
    out: Path


RECIPES_DIR = Path(__file__).resolve().parents[1] / "recipes"


def packaged_recipes() -> dict[str, Path]:
    """Name (``finetune/house_building_4``) -> file of every recipe shipped with pixelds."""
    return {
        p.relative_to(RECIPES_DIR).with_suffix("").as_posix(): p for p in sorted(RECIPES_DIR.rglob("*.yaml"))
    }


def recipe_summary(path: Path) -> str:
    """The first line of a recipe's leading comment (what it does)."""
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        text = line.lstrip("#").strip()
        if text:
            return text
    return ""


def find_recipe(name_or_path: str | Path) -> Path:
    """A recipe file: ``name_or_path`` itself when it exists, else the packaged recipe of that name."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    name = str(name_or_path).removesuffix(".yaml").removeprefix("recipes/")
    found = packaged_recipes().get(name)
    if found is None:
        raise ConfigError(
            f"recipe {name_or_path}: no such file, and no packaged recipe by that name (`pixelds recipes`)"
        )
    return found


def load_recipe(path: str | Path, overrides: list[str] | None = None) -> dict:
    """The recipe (a file or a packaged recipe's name) as plain data with overrides applied, checked by
    typing it once."""
    data = apply_overrides(load_yaml(str(find_recipe(path))), overrides or [])
    from_dict(TrainConfig, data)
    return data


def _variant(data: dict, name: str | None) -> dict | None:
    """The recipe's variant called ``name`` (None where it has none by that name)."""
    return next((v for v in data.get("variants") or [] if v.get("name") == name), None)


def shadowed_overrides(data: dict, variant: str | None, overrides: list[str]) -> list[str]:
    """A note for each command-line key that ``variant``'s own overrides set again: the variant's value
    wins (overrides apply first, then the variant's), so a user who set one should be told."""
    found = _variant(data, variant) or {}

    def key(override: str) -> str:
        return override.split("=", 1)[0].strip()

    def overlaps(a: str, b: str) -> bool:
        return a == b or a.startswith(b + ".") or b.startswith(a + ".")

    mine = [key(o) for o in found.get("overrides") or []]
    return [
        f"note: variant {variant} sets {k} itself; its value wins over the command line's"
        for k in map(key, overrides)
        if any(overlaps(k, m) for m in mine)
    ]


def resolve(data: dict, variant: str | None = None, seed: int | None = None) -> TrainConfig:
    """The TrainConfig of one variant (None: the recipe as written) and seed."""
    data = dict(data)
    if variant is not None:
        found = _variant(data, variant)
        if found is None:
            names = ", ".join(v.get("name", "?") for v in data.get("variants") or []) or "none"
            raise ConfigError(f"variant {variant!r} is not in the recipe; variants: {names}")
        data = apply_overrides(data, list(found.get("overrides", [])))
        data["name"] = f"{data.get('name', 'run')}-{variant}"
    if seed is not None:
        data["seed"] = seed
        online = dict(data.get("online") or {})
        # Different seeds see different training episodes (evaluation seeds stay the same).
        online["seed_start"] = int(online.get("seed_start", ONLINE_SEED_START)) + 1_000_000 * seed
        data["online"] = online
    return from_dict(TrainConfig, data)


def plan_runs(data: dict, out_root: Path, seeds: list[int] | None = None) -> list[RunSpec]:
    """Every (variant, seed) run of a recipe, with its run folder under ``out_root``."""
    names = [v["name"] for v in data.get("variants") or []] or [None]
    seeds = seeds if seeds is not None else (list(data.get("seeds") or []) or [int(data.get("seed", 0))])
    runs = []
    for name in names:
        for s in seeds:
            cfg = resolve(data, name, s)
            out = out_root / (name or "base") / f"seed-{s}"
            runs.append(RunSpec(cfg, name or "base", s, out))
    return runs
