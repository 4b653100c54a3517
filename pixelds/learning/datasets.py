"""The datasets a recipe pre-fills from: generated first where a ``generate`` section says how."""

from __future__ import annotations

from pathlib import Path

from pixelds.data.hub import looks_like_repo_id
from pixelds.errors import PixeldsError
from pixelds.learning.config import TrainConfig


def generate_command(cfg: TrainConfig, path: str, g) -> str:
    """The ``pixelds generate`` command equivalent to a recipe's generate section."""
    env = " ".join(f"{k}={v}" for k, v in sorted(cfg.env.overrides().items()))
    return (
        f"pixelds generate --task {cfg.task} --episodes {g.episodes} --seed-start {g.seed_start} "
        f"--workers {g.workers} --out {path}"
        + (" --keep-failures" if g.keep_failures else "")
        + (f" --config {env}" if env else "")
    )


def prepare_datasets(cfg: TrainConfig, progress: bool = True) -> list[str]:
    """The config's dataset sources, generating those that have a ``generate`` section and are missing."""
    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec

    out = []
    for i, ds in enumerate(cfg.datasets):
        local = Path(ds.path)
        if (local / "meta/pixelds.json").is_file():
            pass
        elif ds.generate is not None:
            g = ds.generate
            spec = GenerationSpec(
                task=cfg.task,
                env=cfg.env.overrides(),
                seed_start=g.seed_start,
                keep_failures=g.keep_failures,
            )
            generate(
                spec,
                g.episodes,
                local,
                workers=g.workers,
                resume=local.exists(),
                progress=progress,
                command=generate_command(cfg, ds.path, g),
            )
        elif not (local.exists() or looks_like_repo_id(ds.path)):
            raise PixeldsError(
                f"datasets[{i}].path: {ds.path} does not exist and there is no datasets[{i}].generate "
                "section to make it"
            )
        out.append(ds.path)
    return out
