"""What a dataset is: the generation spec, and the pixelds metadata written into ``meta/pixelds.json``."""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pixelds.data.features import lerobot_features
from pixelds.env.config import EnvConfig
from pixelds.env.seeds import seed_ranges, split_of, split_rule
from pixelds.errors import PixeldsError
from pixelds.releases import checkout_hint
from pixelds.tasks.spec import TaskSpec

FORMAT = "pixelds-dataset/2"  # the one storage pixelds writes and reads: pictures as depth-map images
# Formats pixelds once wrote, with how to get at their content: the last release that reads them.
OLD_FORMATS = {"pixelds-dataset/1": ("schema 1, written by pixelds 0.1.0 or earlier", "0.1.0")}


def format_error(meta: dict, where: str | Path) -> str | None:
    """The one line refusing the dataset at ``where`` whose ``pixelds.json`` (or generation spec) is
    ``meta``, None when it is in :data:`FORMAT`. Every reader of a dataset asks this before its data."""
    fmt = meta.get("format")
    if fmt == FORMAT:
        return None
    if fmt in OLD_FORMATS:
        what, release = OLD_FORMATS[fmt]
        return (
            f"{where}: dataset format {fmt} ({what}); this pixelds reads {FORMAT}: regenerate it with "
            f"pixelds generate (the same seeds give the same content digests) or read it after "
            f"{checkout_hint(release)}"
        )
    return f"{where}: dataset format {fmt!r} is not one pixelds writes; this pixelds reads {FORMAT}"


def check_format(meta: dict, where: str | Path) -> None:
    """PixeldsError with :func:`format_error`'s line unless ``meta`` is in :data:`FORMAT`."""
    error = format_error(meta, where)
    if error is not None:
        raise PixeldsError(error)


@dataclass(frozen=True)
class GenerationSpec:
    """Everything that decides a dataset's content, except how many episodes it has."""

    task: str
    env: dict = field(default_factory=dict)  # EnvConfig overrides (num_cubes, pixels, ...)
    seed_start: int = 0
    keep_failures: bool = False
    format: str = FORMAT

    def env_config(self) -> EnvConfig:
        return EnvConfig.from_kwargs(**self.env)

    def task_spec(self) -> TaskSpec:
        return self.env_config().task_spec(self.task)

    def features(self) -> dict:
        cfg = self.env_config()
        return lerobot_features(cfg.pixels, cfg.in_hand_size)

    def task_text(self) -> str:
        return self.task_spec().description

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> GenerationSpec:
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})

    def differences(self, other: GenerationSpec) -> list[str]:
        # Env options compare as configs: an option set to its default is the same dataset as one left out.
        a = {**self.to_dict(), "env": self.env_config().to_dict()}
        b = {**other.to_dict(), "env": other.env_config().to_dict()}
        return [f"{k}: {b.get(k)!r} here vs {a.get(k)!r} requested" for k in a if a.get(k) != b.get(k)]


def combined_digest(episode_digests: list[str]) -> str:
    """Dataset content digest: SHA-256 over the per-episode digests in episode order."""
    h = hashlib.sha256()
    for d in episode_digests:
        h.update(bytes.fromhex(d))
    return h.hexdigest()


def build_metadata(
    spec: GenerationSpec,
    kept: list[int],
    digests: list[str],
    frames: int,
    seed_stop: int,
    discarded: list[int],
    failed_kept: list[int],
    command: str,
    repo_id: str = "",
) -> dict[str, Any]:
    import lerobot

    from pixelds import __version__

    splits = [split_of(s) for s in kept]
    attempts = seed_stop - spec.seed_start
    successes = attempts - len(discarded) - len(failed_kept)
    return {
        "format": FORMAT,
        "pixelds_version": __version__,
        "lerobot_version": getattr(lerobot, "__version__", "unknown"),
        "generation": spec.to_dict(),
        "env_config": spec.env_config().to_dict(),
        "task_description": spec.task_text(),
        "command": command,
        "repo_id": repo_id,
        "counts": {"episodes": len(kept), "frames": frames},
        "seeds": {
            "start": spec.seed_start,
            "stop": seed_stop,
            "kept": kept,
            "discarded": discarded,
            "failed_kept": failed_kept,
        },
        "seed_ranges": seed_ranges(),
        "split": {
            **split_rule(),
            "train_episodes": [i for i, s in enumerate(splits) if s == "train"],
            "valid_episodes": [i for i, s in enumerate(splits) if s == "valid"],
        },
        "expert": {
            "attempts": attempts,
            "successes": successes,
            "success_rate": successes / attempts if attempts else None,
        },
        "digest": {
            "algorithm": "sha256 over per-episode sha256 (episode_digest) in episode order",
            "value": combined_digest(digests),
            "episodes": digests,
        },
    }
