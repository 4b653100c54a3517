"""Combine LeRobot v3.0 datasets with identical features into one (the shards of ``pixelds generate``).

lerobot's ``aggregate_datasets`` cannot do it on every supported lerobot (see
:func:`pixelds.data.lerobot_compat.lerobot_aggregate`). This merge stays in Arrow: it concatenates the
data and episode tables of the selected episodes, renumbers ``episode_index``, ``index``,
``task_index`` and the per-episode file pointers, aggregates the per-episode statistics with
lerobot's own ``aggregate_stats`` and writes ``info.json``/``stats.json``/``tasks.parquet`` with
lerobot's own writers. The generation, validation and cross-stack tests check the merged datasets.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pixelds.data import lerobot_compat as compat
from pixelds.data.layout import read_json

FRAMES_PER_FILE = 20_000  # a few MB of compressed 90 x 90 heightmaps per data file (about 200 B a frame)
ROW_GROUP = 1024
EPISODES_FILE = "meta/episodes/chunk-000/file-000.parquet"


@dataclass
class Source:
    """Episodes to take from one dataset, by their episode_index there, in output order."""

    root: Path
    episodes: list[int]


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` with the columns of ``schema``, in its order and types.

    The types can differ between datasets written by different lerobot versions: 0.4.4 stores the
    per-episode ``min``/``max`` statistics of integer and bool features in the feature's own type,
    0.7.1 as float64. The cast is checked (it fails rather than truncate a value)."""
    table = table.select(schema.names)
    return table if table.schema.equals(schema, check_metadata=False) else table.cast(schema)


def _concat(tables: list[pa.Table]) -> pa.Table:
    """Concatenate tables whose columns may come in different orders (or types: see ``_conform``)."""
    return pa.concat_tables([_conform(t, tables[0].schema) for t in tables])


def _read_tables(folder: Path) -> pa.Table:
    files = sorted(folder.glob("chunk-*/file-*.parquet"))
    if not files:
        raise FileNotFoundError(f"no parquet files under {folder}")
    return _concat([pq.read_table(f) for f in files])


def _take_episodes(table: pa.Table, episodes: list[int]) -> pa.Table:
    """Rows of ``episodes`` in that order (each episode's rows keep their own order)."""
    ep_col = table.column("episode_index").to_numpy()
    order = np.argsort(ep_col, kind="stable")
    sorted_eps = ep_col[order]
    parts = []
    for e in episodes:
        lo, hi = np.searchsorted(sorted_eps, [e, e + 1])
        if lo == hi:
            raise ValueError(f"episode {e} is missing from the source data")
        parts.append(order[lo:hi])
    idx = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
    return table.take(pa.array(idx))


def _write_rows(writer: pq.ParquetWriter, table: pa.Table, start: int, stop: int) -> None:
    """Rows [start, stop) in row groups of ROW_GROUP rows (one per episode would make every read slow)."""
    for a in range(start, stop, ROW_GROUP):
        writer.write_table(table.slice(a, min(ROW_GROUP, stop - a)))


def _replace(table: pa.Table, name: str, values: np.ndarray) -> pa.Table:
    i = table.schema.get_field_index(name)
    return table.set_column(i, table.schema.field(i), pa.array(values, type=table.schema.field(i).type))


def _episode_stats(row: dict, features: dict) -> dict:
    stats: dict = {}
    for key, value in row.items():
        if not key.startswith("stats/"):
            continue
        _, feat, stat = key.split("/", 2)
        if feat not in features:
            continue
        stats.setdefault(feat, {})[stat] = np.asarray(value)
    return stats


def _task_list(path: Path) -> list[tuple[int, str]]:
    """``(task_index, task)`` pairs of a ``tasks.parquet``. The task text is the table's pandas index,
    stored as ``__index_level_0__`` by lerobot 0.4.4 and as ``task`` by lerobot 0.7.1: both
    load in either lerobot, so datasets written by one can be extended with the other."""
    table = pq.read_table(path)
    text = [c for c in table.column_names if c != "task_index"]
    if len(text) != 1:
        raise ValueError(f"{path}: unexpected tasks columns {table.column_names}")
    pairs = zip(table.column("task_index").to_pylist(), table.column(text[0]).to_pylist(), strict=True)
    return sorted(pairs)


def merge(sources: list[Source], out_root: Path) -> tuple[int, int]:
    """Write the selected episodes of ``sources`` as one new dataset at ``out_root`` (must not exist).

    Returns (episodes, frames).
    """
    sources = [s for s in sources if s.episodes]
    if not sources:
        raise ValueError("nothing to merge")
    out_root = Path(out_root)
    if out_root.exists():
        raise FileExistsError(f"{out_root} already exists")
    infos = [read_json(s.root / "meta/info.json") for s in sources]
    features = infos[0]["features"]
    for s, info in zip(sources, infos, strict=True):
        if info["features"] != features or info["fps"] != infos[0]["fps"]:
            raise ValueError(f"{s.root} has different features or fps; cannot merge")
    tasks = [_task_list(s.root / "meta/tasks.parquet") for s in sources]
    if any(t != tasks[0] for t in tasks):
        raise ValueError("sources have different task lists; cannot merge")

    (out_root / "meta/episodes/chunk-000").mkdir(parents=True)
    (out_root / "data").mkdir(parents=True)

    writer: pq.ParquetWriter | None = None
    file_index = frames_in_file = total_frames = total_episodes = 0
    episode_rows: list[pa.Table] = []
    all_stats: list[dict] = []

    def open_writer(schema: pa.Schema) -> pq.ParquetWriter:
        path = out_root / f"data/chunk-000/file-{file_index:03d}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        return pq.ParquetWriter(path, schema=schema, compression="zstd")

    for src in sources:
        data = _take_episodes(_read_tables(src.root / "data"), src.episodes)
        if writer is not None:
            data = _conform(data, writer.schema)
        eps = _take_episodes(_read_tables(src.root / "meta/episodes"), src.episodes)
        lengths = eps.column("length").to_numpy()
        ep_of_row = data.column("episode_index").to_numpy()
        remap = {old: total_episodes + i for i, old in enumerate(src.episodes)}
        data = _replace(data, "episode_index", np.array([remap[e] for e in ep_of_row], dtype=np.int64))
        data = _replace(data, "index", np.arange(total_frames, total_frames + data.num_rows, dtype=np.int64))
        data = _replace(data, "task_index", np.zeros(data.num_rows, dtype=np.int64))
        starts = total_frames + np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        file_of_ep = np.empty(len(lengths), dtype=np.int64)
        offset = 0
        segment_start = 0  # first row of this source not yet written
        for i, n in enumerate(lengths):
            if writer is not None and frames_in_file + n > FRAMES_PER_FILE:
                _write_rows(writer, data, segment_start, offset)
                segment_start = offset
                writer.close()
                writer, file_index, frames_in_file = None, file_index + 1, 0
            if writer is None:
                writer = open_writer(data.schema)
            file_of_ep[i] = file_index
            frames_in_file += int(n)
            offset += int(n)
        if writer is not None:
            _write_rows(writer, data, segment_start, offset)
        n_eps = len(lengths)
        eps = _replace(
            eps, "episode_index", np.arange(total_episodes, total_episodes + n_eps, dtype=np.int64)
        )
        eps = _replace(eps, "dataset_from_index", starts)
        eps = _replace(eps, "dataset_to_index", starts + lengths)
        eps = _replace(eps, "data/chunk_index", np.zeros(n_eps, dtype=np.int64))
        eps = _replace(eps, "data/file_index", file_of_ep)
        eps = _replace(eps, "meta/episodes/chunk_index", np.zeros(n_eps, dtype=np.int64))
        eps = _replace(eps, "meta/episodes/file_index", np.zeros(n_eps, dtype=np.int64))
        episode_rows.append(eps)
        stat_cols = [c for c in eps.column_names if c.startswith("stats/")]
        for row in eps.select(stat_cols).to_pylist():
            all_stats.append(_episode_stats(row, features))
        total_frames += data.num_rows
        total_episodes += n_eps
    if writer is not None:
        writer.close()

    episodes_table = _concat(episode_rows)
    pq.write_table(episodes_table, out_root / EPISODES_FILE, compression="zstd")
    (out_root / "meta/tasks.parquet").write_bytes((sources[0].root / "meta/tasks.parquet").read_bytes())
    info = copy.deepcopy(infos[0])
    info.update(total_episodes=total_episodes, total_frames=total_frames, total_tasks=len(tasks[0]))
    info["splits"] = {"train": f"0:{total_episodes}"}
    compat.write_info(info, out_root)
    compat.write_stats(compat.aggregate_stats(all_stats), out_root)
    return total_episodes, total_frames
