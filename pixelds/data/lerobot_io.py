"""Writing episodes with lerobot's own ``LeRobotDataset`` API, without its two measured hot spots.

lerobot 0.4.4's ``save_episode`` spends most of its time, for our features, in three places (measured
on this project's 2-core machine, 7-frame episodes): per-element statistics of a 90 x 90 array go
through a 5000-bin histogram per element (19 ms per episode); ``stats.json``, which then holds ten
90 x 90 arrays, is re-encoded with the pure-Python JSON encoder after every episode (about 170 ms);
``datasets.Dataset.from_dict`` fingerprints each episode's table by pickling all of it (30 ms), only to
name a cache entry that is never used; and ``embed_images`` runs a ``datasets.map`` over every episode
although the dataset has no image features (9 ms). :func:`fast_save` swaps these, for the duration of
one write only, for equivalents: vectorised statistics with the same keys and shapes (exact quantiles
instead of histogram estimates), ``stats.json`` written once when the dataset is finalized, a random
fingerprint (what ``datasets`` itself uses when caching is off), and no ``embed_images`` without images.
Everything else, the files and their metadata included, is lerobot's own code.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from pixelds.data.features import FPS, EpisodeRecord

BIG_ARRAY = 64  # elements per frame above which statistics take the vectorised path


def array_stats(data: np.ndarray, quantiles: list[float]) -> dict[str, np.ndarray]:
    """Per-element statistics over axis 0, keyed like lerobot's ``get_feature_stats``."""
    x = np.asarray(data, dtype=np.float64)
    out = {
        "min": x.min(axis=0),
        "max": x.max(axis=0),
        "mean": x.mean(axis=0),
        "std": x.std(axis=0),
        "count": np.array([x.shape[0]]),
    }
    qs = np.quantile(x, quantiles, axis=0)
    for q, v in zip(quantiles, qs, strict=True):
        out[f"q{int(q * 100):02d}"] = v
    return out


@contextlib.contextmanager
def fast_save() -> Iterator[None]:
    import datasets.arrow_dataset as arrow_dataset
    import lerobot.datasets.lerobot_dataset as lds
    from datasets.fingerprint import generate_random_fingerprint
    from lerobot.datasets import compute_stats

    original_stats, original_embed, original_write_stats = (
        lds.compute_episode_stats,
        lds.embed_images,
        lds.write_stats,
    )
    pending: dict = {}

    def episode_stats(episode_data, features, quantile_list=None):
        quantiles = quantile_list or compute_stats.DEFAULT_QUANTILES
        # A list, not a set: the stats' column order in the episodes parquet follows it, and must be
        # the same in every process.
        big = [
            k
            for k, v in episode_data.items()
            if features[k]["dtype"] not in ("string", "image", "video", "bool")
            and int(np.prod(features[k]["shape"])) > BIG_ARRAY
        ]
        stats = original_stats(
            {k: v for k, v in episode_data.items() if k not in big}, features, quantile_list
        )
        for k in big:
            stats[k] = array_stats(episode_data[k], quantiles)
        return stats

    def embed(dataset):
        has_images = any(getattr(f, "_type", "") == "Image" for f in dataset.features.values())
        return original_embed(dataset) if has_images else dataset

    def defer_stats(stats, root):
        pending["args"] = (stats, root)

    original_fingerprint = arrow_dataset.generate_fingerprint
    lds.compute_episode_stats, lds.embed_images, lds.write_stats = episode_stats, embed, defer_stats
    arrow_dataset.generate_fingerprint = lambda dataset: generate_random_fingerprint()
    try:
        yield
    finally:
        arrow_dataset.generate_fingerprint = original_fingerprint
        lds.compute_episode_stats, lds.embed_images, lds.write_stats = (
            original_stats,
            original_embed,
            original_write_stats,
        )
        if "args" in pending:
            original_write_stats(*pending["args"])


def write_episodes(
    root: Path, repo_id: str, features: dict, task_text: str, episodes: Iterable[EpisodeRecord]
) -> tuple[int, int]:
    """Create a new LeRobot dataset at ``root`` (must not exist) holding ``episodes``; returns
    (episodes, frames) written. The dataset is finalized before returning."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset.create(repo_id, fps=FPS, features=features, root=root, use_videos=False)
    n_ep = n_fr = 0
    with fast_save():
        try:
            for ep in episodes:
                names = list(ep.frames)
                for t in range(ep.num_frames):
                    frame = {k: ep.frames[k][t] for k in names}
                    frame["task"] = task_text
                    ds.add_frame(frame)
                ds.save_episode()
                n_ep += 1
                n_fr += ep.num_frames
        finally:
            ds.finalize()
    return n_ep, n_fr
