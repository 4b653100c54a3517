"""Writing episodes with lerobot's own ``LeRobotDataset`` API, without its measured hot spots.

For our heightmaps lerobot 0.4.4 would compute *per-column* statistics: it reduces a (90, 90) feature
over the frame axis and the first image axis only, so each episode gets ten (90,) arrays (min, max, mean,
std, q01 ... q99: 5 KB of floats per feature, measured with ``compute_episode_stats``), one value per
heightmap column, which means nothing for an image; they are re-encoded into ``stats.json`` after every
episode (pure-Python JSON) and each goes through a 5000-bin histogram per column. pixelds summarises
heightmaps and in-hand crops the way lerobot summarises images: over all pixels, as statistics of shape
(1, 1) that broadcast over the array, with
the same keys (min, max, mean, std, count, q01 ... q99; exact quantiles). Two more costs do no work
for us: ``datasets.Dataset.from_dict`` fingerprints each episode's table by pickling all of it (30 ms)
to name a cache entry that is never used, and ``embed_images`` runs a ``datasets.map`` per episode
although there are no image features (9 ms).

:func:`fast_save` swaps these in for the duration of one write only: the pixel-pooled statistics, a
random fingerprint (what ``datasets`` itself uses when caching is off), and no ``embed_images`` without
images. Everything else, the files and their layout included, is lerobot's own code. Where lerobot keeps
these functions depends on its version: :mod:`pixelds.data.lerobot_compat` finds them.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from pixelds.data import lerobot_compat as compat
from pixelds.data.features import FPS, EpisodeRecord

BIG_ARRAY = 64  # elements per frame above which statistics take the vectorised path


def array_stats(data: np.ndarray, quantiles: list[float]) -> dict[str, np.ndarray]:
    """Statistics of an (N, *shape) array pooled over frames and elements, keyed like lerobot's.

    Each statistic has shape (1,) * len(shape), so it broadcasts over the feature like lerobot's
    per-channel image statistics; ``count`` is the number of frames, as lerobot counts them.
    """
    x = np.asarray(data, dtype=np.float64)
    keep = (1,) * (x.ndim - 1)
    flat = x.reshape(-1)
    out = {
        "min": np.full(keep, flat.min()),
        "max": np.full(keep, flat.max()),
        "mean": np.full(keep, flat.mean()),
        "std": np.full(keep, flat.std()),
        "count": np.array([x.shape[0]]),
    }
    for q, v in zip(quantiles, np.quantile(flat, quantiles), strict=True):
        out[f"q{int(q * 100):02d}"] = np.full(keep, v)
    return out


@contextlib.contextmanager
def fast_save() -> Iterator[None]:
    original_stats, original_embed = compat.writer_functions()
    default_quantiles = compat.default_quantiles()

    def episode_stats(episode_data, features, quantile_list=None):
        quantiles = quantile_list or default_quantiles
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

    with compat.replaced_writer_functions(episode_stats, embed), compat.random_fingerprints():
        yield


def write_episodes(
    root: Path, repo_id: str, features: dict, task_text: str, episodes: Iterable[EpisodeRecord]
) -> tuple[int, int]:
    """Create a new LeRobot dataset at ``root`` (must not exist) holding ``episodes``; returns
    (episodes, frames) written. The dataset is finalized before returning."""
    dataset_class = compat.lerobot_dataset_class()
    ds = dataset_class.create(repo_id, fps=FPS, features=features, root=root, use_videos=False)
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
