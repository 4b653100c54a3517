"""Reading a dataset's stored feature columns back into the arrays ``pixelds generate`` produced: one
episode exactly (:func:`read_episode`), every frame in bounded memory (:func:`iter_episode_frames`),
or the whole dataset in memory for a replay buffer (:func:`load_dataset_episodes`).

:func:`pixelds.data.validation.validate` and the HDF5 export both need the frames exactly as they were
generated: a content digest is over dtype, shape and bytes, so a column is only accepted when every
list level matches the schema's shape and the leaf type is the schema's dtype exactly. Everything is
read with pyarrow; heightmaps are streamed in record batches, so memory stays bounded for any dataset
size. The pictures are stored as depth-map images and read back into the in-memory 2-D arrays
(:data:`pixelds.data.features.DEPTH_MAPS`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pixelds.data.features import DEPTH_MAPS, feature_table, stored_name
from pixelds.errors import PixeldsError

LEROBOT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
BIG_FEATURE = 16  # elements per frame above which a feature is only read by the streaming passes
BATCH_ROWS = 1024  # rows per record batch in the streaming passes (~33 MB of 90 x 90 heightmaps)


def _arrow_value_type(dtype: str):
    import pyarrow as pa

    return {"float32": pa.float32(), "int64": pa.int64(), "bool": pa.bool_()}[dtype]


def stored_columns(names: list[str], available: list[str]) -> dict[str, str]:
    """In-memory feature name -> the column that stores it (:func:`~pixelds.data.features.stored_name`).

    ``available`` (a data file's or info.json's names) is only looked at to refuse, with the line of
    :func:`pixelds.data.spec.format_error`, a file that holds a picture as a 2-D array under its
    in-memory name: a schema-1 file reached by a caller that did not check ``pixelds.json`` first.
    """
    old = [n for n in names if n in DEPTH_MAPS and DEPTH_MAPS[n] not in available and n in available]
    if old:
        from pixelds.data.spec import check_format

        check_format({"format": "pixelds-dataset/1"}, f"a data file storing {old[0]!r} as a 2-D array")
    return {n: stored_name(n) for n in names}


def decode_depth_maps(column: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A stored depth-map image column (``struct<bytes, path>``, one float32 TIFF per row) as a
    ``(rows, *shape)`` float32 array; ValueError unless every image is exactly that."""
    import io

    import PIL.Image
    import pyarrow as pa

    if isinstance(column, pa.ChunkedArray):
        column = pa.concat_arrays(column.chunks) if column.num_chunks != 1 else column.chunk(0)
    blobs = column.field("bytes")
    if blobs.null_count:
        raise ValueError(f"{blobs.null_count} images without bytes")
    out = np.empty((len(blobs), *shape), dtype=np.float32)
    for i, blob in enumerate(blobs.to_pylist()):
        with PIL.Image.open(io.BytesIO(blob)) as img:
            if img.mode != "F":
                raise ValueError(f"row {i}: image mode {img.mode!r}, want 'F' (float32 metres)")
            a = np.asarray(img)
        if a.shape != tuple(shape):
            raise ValueError(f"row {i}: image of shape {a.shape}, want {tuple(shape)}")
        out[i] = a
    return out


def column_to_numpy(column: Any, dtype: str, shape: tuple[int, ...]) -> np.ndarray:
    """A stored feature column as a ``(rows, *shape)`` array of ``dtype``; ValueError if it is not one.

    Scalar ``(1,)`` features are stored as plain columns, vectors as lists and the pictures as
    depth-map images, ``struct<bytes, path>`` (decoded by :func:`decode_depth_maps`). Every list level
    is checked against the schema's shape and the leaf type must be ``dtype`` exactly, so a digest
    computed from the result is over the very bytes that were generated.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    if pa.types.is_struct(column.type) and column.type.get_field_index("bytes") >= 0:
        if dtype != "float32":
            raise ValueError(f"stored as depth-map images, schema says {dtype}")
        return decode_depth_maps(column, shape)
    if isinstance(column, pa.ChunkedArray):
        if column.num_chunks == 1:
            column = column.chunk(0)
        else:  # one chunk per row group, and merged files hold one row group per episode
            if not column.chunks:
                return np.zeros((0, *shape), dtype=dtype)
            column = pa.concat_arrays(column.chunks)
    rows = len(column)
    arr = column
    dims = list(shape)
    level = 0
    while (
        pa.types.is_list(arr.type)
        or pa.types.is_large_list(arr.type)
        or pa.types.is_fixed_size_list(arr.type)
    ):
        if arr.null_count:
            raise ValueError(f"{arr.null_count} null lists")
        if level >= len(dims):
            raise ValueError(f"stored with more nesting than the schema shape {tuple(shape)}")
        lengths = pc.list_value_length(arr).to_numpy(zero_copy_only=False)
        if len(lengths) and not np.all(lengths == dims[level]):
            raise ValueError(
                f"stored lists of length {int(lengths.min())}..{int(lengths.max())}, want {dims}"
            )
        arr = arr.flatten()
        level += 1
    if level != len(dims) and not (level == 0 and tuple(shape) == (1,)):
        raise ValueError(f"stored with {level} list levels, schema shape is {tuple(shape)}")
    want = _arrow_value_type(dtype)
    if arr.type != want:
        raise ValueError(f"stored as {arr.type}, schema says {dtype}")
    if arr.null_count:
        raise ValueError(f"{arr.null_count} null values")
    values = arr.to_numpy(zero_copy_only=False)
    if values.size != rows * int(np.prod(shape)):
        raise ValueError(f"{values.size} values for {rows} rows of shape {tuple(shape)}")
    return np.ascontiguousarray(values.astype(dtype, copy=False).reshape((rows, *shape)))


def schema_shapes(pixels: int, in_hand: int) -> dict[str, tuple[str, tuple[int, ...]]]:
    """Feature name -> (numpy dtype, per-frame shape), as in ``EpisodeRecord.frames``.

    Digests are over dtype, shape and bytes, so the stored columns must be rebuilt exactly like this.
    """
    return {name: (d, tuple(s)) for name, (d, s, _, _) in feature_table(pixels, in_hand).items()}


def iter_episode_frames(
    files: list[Path], shapes: dict[str, tuple[str, tuple[int, ...]]], batch_rows: int = BATCH_ROWS
) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """Yield ``(episode_index, frames)`` for each run of rows of one episode, in storage order.

    ``frames`` maps every name in ``shapes`` to a ``(n, *shape)`` array, the way
    ``EpisodeRecord.frames`` holds them. Rows are read in record batches (an episode may span batches
    and files), so memory stays at a batch plus one episode. An episode whose rows are not contiguous
    comes out more than once; callers treat that as damage.
    """
    import pyarrow.parquet as pq

    names = list(shapes)
    carry: dict[str, list[np.ndarray]] | None = None
    carry_ep = -1

    def flush() -> tuple[int, dict[str, np.ndarray]]:
        assert carry is not None
        return carry_ep, {n: (p[0] if len(p) == 1 else np.concatenate(p)) for n, p in carry.items()}

    for path in files:
        pf = pq.ParquetFile(path)
        cols = stored_columns(names, pf.schema_arrow.names)
        for batch in pf.iter_batches(batch_size=batch_rows, columns=[*cols.values(), "episode_index"]):
            if batch.num_rows == 0:
                continue
            ep = batch.column("episode_index").to_numpy(zero_copy_only=False)
            arrays = {}
            for n in names:
                try:
                    arrays[n] = column_to_numpy(batch.column(cols[n]), *shapes[n])
                except ValueError as exc:
                    raise ValueError(f"{path.name}: column {n!r}: {exc}") from exc
            starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
            ends = np.r_[starts[1:], len(ep)]
            for lo, hi in zip(starts.tolist(), ends.tolist(), strict=True):
                e = int(ep[lo])
                if carry is not None and e == carry_ep:
                    for n in names:
                        carry[n].append(arrays[n][lo:hi])
                    continue
                if carry is not None:
                    yield flush()
                carry, carry_ep = {n: [arrays[n][lo:hi]] for n in names}, e
    if carry is not None:
        yield flush()


def read_episode(
    root: str | Path, info: dict, episode: int, names: list[str] | None = None
) -> dict[str, np.ndarray]:
    """The stored frames of one episode (``episode_index``), frame-ordered, as ``EpisodeRecord.frames``
    holds them: every schema feature, or only ``names``. Reads only that episode's rows of its file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pixelds.data.layout import DatasetPaths, parquet_files
    from pixelds.errors import PixeldsError

    paths = DatasetPaths(Path(root))
    eps = pa.concat_tables(
        pq.read_table(f, columns=["episode_index", "data/chunk_index", "data/file_index"])
        for f in parquet_files(paths.meta / "episodes")
    ).to_pylist()
    row = next((r for r in eps if r["episode_index"] == episode), None)
    if row is None:
        raise PixeldsError(f"{paths.root} has no episode {episode} (it has {len(eps)}: 0..{len(eps) - 1})")
    feats = info["features"]
    wanted = names or list(feature_table(1, 1))
    cols = {n: c for n, c in stored_columns(wanted, list(feats)).items() if names or c in feats}
    shapes = {}
    for n, c in cols.items():
        f = feats[c]  # a depth-map image is (H, W, 1) float32; pixelds holds it as (H, W)
        shapes[n] = (
            ("float32", tuple(f["shape"][:2])) if f["dtype"] == "image" else (f["dtype"], tuple(f["shape"]))
        )
    rel = info["data_path"].format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
    table = pq.read_table(
        paths.root / rel, columns=[*cols.values(), "frame_index"], filters=[("episode_index", "==", episode)]
    ).sort_by("frame_index")
    return {n: column_to_numpy(table.column(cols[n]), d, s) for n, (d, s) in shapes.items()}


# ----------------------------------------------------------------------------- whole datasets
EPISODE_COLUMNS = [
    "episode_index",
    "observation.depth",
    "observation.in_hand",
    "observation.state",
    "action",
    "action_expert",
    "tau_star",
    "next.reward",
    "is_expert",
    "is_last",
    "is_terminal",
    "episode_seed",
]


@dataclass
class DatasetEpisodes:
    """All episodes of one dataset as arrays (heights in metres)."""

    root: Path
    meta: dict
    episode_index: np.ndarray  # (F,) per frame
    depth: np.ndarray
    in_hand: np.ndarray
    holding: np.ndarray
    action: np.ndarray
    expert_action: np.ndarray
    tau: np.ndarray
    reward: np.ndarray
    is_expert: np.ndarray
    is_last: np.ndarray
    is_terminal: np.ndarray
    seed: np.ndarray

    def episodes(self) -> list[tuple[int, int]]:
        """(start, stop) frame ranges per episode, in order."""
        ep = self.episode_index
        cuts = np.flatnonzero(np.diff(ep)) + 1
        starts = np.concatenate([[0], cuts])
        stops = np.concatenate([cuts, [len(ep)]])
        return list(zip(starts.tolist(), stops.tolist(), strict=True))


def load_dataset_episodes(root: Path) -> DatasetEpisodes:
    """Every frame of a dataset as arrays in memory, read column by column with pyarrow (a
    LeRobotDataset ``__getitem__`` per frame would be ~100x slower for a buffer fill)."""
    import pyarrow.parquet as pq

    from pixelds.data.spec import check_format

    meta_path = root / "meta/pixelds.json"
    if not meta_path.is_file():
        raise PixeldsError(f"{root} is not a pixelds dataset (no meta/pixelds.json)")
    meta = json.loads(meta_path.read_text())
    check_format(meta, root)
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not files:
        raise PixeldsError(f"{root} has no data files")
    stored = [stored_columns(EPISODE_COLUMNS, pq.read_schema(f).names) for f in files]
    tables = [pq.read_table(f, columns=list(c.values())) for f, c in zip(files, stored, strict=True)]
    cols = {
        name: [t.column(c[name]) for t, c in zip(tables, stored, strict=True)] for name in EPISODE_COLUMNS
    }

    def arr(name, dtype=None):
        parts = [np.asarray(c.combine_chunks().to_numpy(zero_copy_only=False)) for c in cols[name]]
        out = np.concatenate(parts)
        if out.dtype == object:
            out = np.stack([np.asarray(x) for x in out])
        return out.astype(dtype) if dtype else out

    env = meta.get("env_config", {})

    def grid(name):
        side = env.get("pixels", 90) if name == "observation.depth" else env.get("in_hand_size", 24)
        return np.concatenate([decode_depth_maps(c, (side, side)) for c in cols[name]])

    order = np.argsort(arr("episode_index"), kind="stable")
    fields = {
        "episode_index": arr("episode_index", np.int64),
        "depth": grid("observation.depth"),
        "in_hand": grid("observation.in_hand"),
        "holding": arr("observation.state", np.float32).reshape(-1) > 0.5,
        "action": arr("action", np.int64).reshape(-1, 3),
        "expert_action": arr("action_expert", np.int64).reshape(-1, 3),
        "tau": arr("tau_star", np.int64).reshape(-1),
        "reward": arr("next.reward", np.float32).reshape(-1),
        "is_expert": arr("is_expert").astype(bool).reshape(-1),
        "is_last": arr("is_last").astype(bool).reshape(-1),
        "is_terminal": arr("is_terminal").astype(bool).reshape(-1),
        "seed": arr("episode_seed", np.int64).reshape(-1),
    }
    fields = {k: v[order] for k, v in fields.items()}
    return DatasetEpisodes(root=root, meta=meta, **fields)
