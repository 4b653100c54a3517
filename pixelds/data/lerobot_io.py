"""Writing episodes with lerobot's own ``LeRobotDataset`` API, without its measured hot spots.

The heightmap and the in-hand crop are written as LeRobot depth-map image features (float32 TIFF,
metres; see :mod:`pixelds.data.features`). lerobot 0.6+ writes these itself; lerobot 0.4.4 has no
depth maps, so :func:`pixelds.data.lerobot_compat.create_dataset` gives their frames a ``.tiff`` name
there (PNG holds no float32). Their statistics are computed here, over all pixels in metres (shape
(1, 1, 1), the keys of lerobot's: min, max, mean, std, count, q01 ... q99, exact quantiles), where
0.4.4 would have converted each frame to 8-bit RGB first. ``datasets.Dataset.from_dict``
fingerprints each episode's table by pickling all of it (30 ms) to name a cache entry that is never
used.

:func:`fast_save` swaps these in for the duration of one write only: the pixel-pooled statistics, a
random fingerprint (what ``datasets`` itself uses when caching is off), and no ``embed_images`` without
images. Everything else, the files and their layout included, is lerobot's own code. Where lerobot keeps
these functions depends on its version: :mod:`pixelds.data.lerobot_compat` finds them.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pixelds.data import lerobot_compat as compat
from pixelds.data.features import DEPTH_MAPS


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


def _read_depth_map(path: str | Path) -> np.ndarray:
    import PIL.Image

    with PIL.Image.open(path) as img:
        return np.asarray(img, dtype=np.float32)


def stored_frame(frame: dict[str, np.ndarray], features: dict) -> dict:
    """One in-memory frame as ``add_frame`` takes it for a dataset of ``features``: where those store a
    picture as a depth-map image, that picture as a float32 ("F" mode) image."""
    import PIL.Image

    out = {}
    for k, v in frame.items():
        if DEPTH_MAPS.get(k) in features:
            out[DEPTH_MAPS[k]] = PIL.Image.fromarray(np.ascontiguousarray(v, dtype=np.float32))
        else:
            out[k] = v
    return out


def _image_columns(dataset) -> list[str]:
    return [k for k, f in dataset.features.items() if getattr(f, "_type", "") == "Image"]


def embed_image_files(dataset):
    """``dataset`` (one episode, image columns holding file paths) with each image file's bytes in its
    row and the path cut to the file name: what lerobot's ``embed_images`` makes, without a
    ``datasets.map`` over the rows, which took half the writer's time."""
    import os

    import datasets
    import pyarrow as pa
    from datasets.table import InMemoryTable

    table = dataset.data.table
    for k in _image_columns(dataset):
        paths = table.column(k).combine_chunks().field("path").to_pylist()
        blobs = [Path(p).read_bytes() for p in paths]
        names = [os.path.basename(p) for p in paths]
        column = pa.StructArray.from_arrays(
            [pa.array(blobs, pa.binary()), pa.array(names, pa.string())], ["bytes", "path"]
        )
        i = table.schema.get_field_index(k)
        table = table.set_column(i, table.schema.field(i), column)
    return datasets.Dataset(InMemoryTable(table), info=dataset.info, split=dataset.split)


@contextlib.contextmanager
def fast_save() -> Iterator[None]:
    original_stats, _ = compat.writer_functions()
    default_quantiles = compat.default_quantiles()

    def episode_stats(episode_data, features, quantile_list=None):
        quantiles = quantile_list or default_quantiles
        # A list, not a set: the stats' column order in the episodes parquet follows it, and must be
        # the same in every process.
        depth = [k for k in episode_data if (features[k].get("info") or {}).get("is_depth_map")]
        small = {k: v for k, v in episode_data.items() if k not in depth}
        with warnings.catch_warnings():  # lerobot casts our bool features to uint8 for its histograms
            warnings.filterwarnings("ignore", "Converting input from bool", RuntimeWarning)
            stats = original_stats(small, features, quantile_list)
        for k in depth:  # (N, 1, H, W): statistics of shape (1, 1, 1), like lerobot's per-channel ones
            stats[k] = array_stats(
                np.stack([_read_depth_map(p) for p in episode_data[k]])[:, None], quantiles
            )
        return stats

    def embed(dataset):
        return embed_image_files(dataset) if _image_columns(dataset) else dataset

    with compat.replaced_writer_functions(episode_stats, embed), compat.random_fingerprints():
        yield
