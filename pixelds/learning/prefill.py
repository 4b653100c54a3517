"""Pre-fill a replay buffer from pixelds datasets (local folders or Hugging Face Hub repo ids).

The dataset's own ``meta/pixelds.json`` says which task and heightmap it was made for; a dataset for
another task, heightmap size, in-hand size or rotation count is refused with one clear line rather
than silently mixed in. Datasets are read by :func:`pixelds.data.reading.load_dataset_episodes`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from pixelds.data.hub import looks_like_repo_id
from pixelds.data.reading import DatasetEpisodes, load_dataset_episodes
from pixelds.env.action_space import ActionSpace
from pixelds.errors import PixeldsError
from pixelds.learning.augment import Episode
from pixelds.learning.buffer import ReplayBuffer

if TYPE_CHECKING:
    from pixelds.learning.config import TrainConfig


def resolve_dataset(source: str | Path) -> Path:
    """A local dataset folder, or a Hub repo id downloaded (metadata and data only) to the HF cache."""
    p = Path(source)
    if p.is_dir():
        return p
    text = str(source)
    if p.exists() or not looks_like_repo_id(text):
        raise PixeldsError(f"dataset {text!r} is not a folder here and not a Hub repo id (user/name)")
    from pixelds.data.lerobot_compat import download_dataset

    return download_dataset(text, allow_patterns=["meta/*", "data/*"])


def check_compatible(meta: dict, task: str, space: ActionSpace, name: str) -> None:
    gen = meta.get("generation", {})
    problems = [] if gen.get("task") == task else [f"task {gen.get('task')!r} (run: {task!r})"]
    problems += space.differences(meta.get("env_config", {}))
    if problems:
        raise PixeldsError(f"dataset {name} was made for another setup: {', '.join(problems)}")


def selected_episodes(data: DatasetEpisodes, split: str = "train", max_episodes: int | None = None):
    """The (start, stop) frame ranges of ``split``'s episodes ("train", "valid" or "all"), at most
    ``max_episodes`` of them."""
    wanted = set(data.meta["split"][f"{split}_episodes"]) if split in ("train", "valid") else None
    chosen = [r for e, r in enumerate(data.episodes()) if wanted is None or e in wanted]
    return chosen[:max_episodes]


def build_buffer(
    cfg: TrainConfig, roots: list[str], copies: Callable[[Episode], list[Episode]]
) -> tuple[ReplayBuffer, dict]:
    """The replay buffer of a run, pre-filled from its datasets (``roots``, one per ``cfg.datasets``
    entry, each read once), and the pre-fill report. The permanent part is sized to hold every
    permanent dataset's chosen episodes and their ``augment.copies`` copies."""
    loaded = [load_dataset_episodes(resolve_dataset(r)) for r in roots]
    chosen = [
        selected_episodes(data, ds.split, ds.max_episodes)
        for ds, data in zip(cfg.datasets, loaded, strict=True)
    ]
    permanent = sum(
        sum(b - a for a, b in ranges) * (1 + cfg.augment.copies)
        for ds, ranges in zip(cfg.datasets, chosen, strict=True)
        if ds.permanent
    )
    buffer = ReplayBuffer(
        max(cfg.buffer.capacity, permanent + 1024),
        cfg.env.action_space,
        permanent=permanent,
        prioritized=cfg.buffer.prioritized,
        seed=cfg.seed,
    )
    report = {"episodes": 0, "transitions": 0, "copy_transitions": 0, "sources": []}
    for ds, data, ranges in zip(cfg.datasets, loaded, chosen, strict=True):
        r = prefill(buffer, data, cfg.task, ranges, permanent=ds.permanent, copies=copies, name=ds.path)
        for key in ("episodes", "transitions", "copy_transitions"):
            report[key] += r[key]
        report["sources"].append(r["source"])
    return buffer, report


def prefill(
    buffer: ReplayBuffer,
    data: DatasetEpisodes,
    task: str,
    ranges: list[tuple[int, int]],
    permanent: bool = False,
    copies: Callable[[Episode], list[Episode]] | None = None,
    name: str | None = None,
) -> dict:
    """Add the episodes of ``data`` at the frame ``ranges`` (from :func:`selected_episodes`) to
    ``buffer``; the counts.

    ``copies`` (e.g. SE(2) augmentation) makes extra episodes from each one, stored beside it; the
    report counts dataset episodes and transitions, and the copies' transitions as ``copy_transitions``.
    """
    report = {"episodes": 0, "transitions": 0, "copy_transitions": 0}
    root = data.root
    name = name or str(root)
    check_compatible(data.meta, task, buffer.space, name)
    n_ep = n_tr = 0
    for a, b in ranges:
        sl = slice(a, b)
        t = b - a - 1  # the last frame is the state after the final action
        episode = Episode(
            depth=data.depth[sl],
            in_hand=data.in_hand[sl],
            holding=data.holding[sl],
            action=data.action[a : b - 1],
            expert_action=data.expert_action[sl],
            reward=data.reward[a : b - 1],
            tau=data.tau[sl],
            terminal=bool(data.is_terminal[b - 1]),
            is_expert=data.is_expert[a : b - 1],
        )
        extra = copies(episode) if copies is not None else []
        for ep in (episode, *extra):
            buffer.add_episode(**vars(ep), permanent=permanent)
        n_ep += 1
        n_tr += t
        report["copy_transitions"] += t * len(extra)
    report["episodes"], report["transitions"] = n_ep, n_tr
    report["source"] = {"source": name, "root": str(root), "episodes": n_ep, "transitions": n_tr}
    return report
