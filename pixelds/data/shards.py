"""Shards: runs of consecutive seeds, each written as its own complete LeRobot dataset.

A shard is written into ``.pixelds/tmp/`` and renamed into ``.pixelds/shards/`` only after lerobot has
finalized it and ``shard.json`` is on disk, so a shard either exists whole or not at all. Nothing is
ever appended to a finalized dataset (lerobot 0.4.4 overwrites earlier files when you do), and a
killed writer leaves at most its open shard behind in ``tmp/``, which a resume deletes.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pixelds.data import lerobot_compat as compat
from pixelds.data.features import FPS, EpisodeRecord
from pixelds.data.layout import DatasetPaths, read_json, write_json_atomic
from pixelds.data.lerobot_io import fast_save, stored_frame
from pixelds.faults import fault_point

SHARD_JSON = "shard.json"


@dataclass
class ShardInfo:
    seed_start: int
    seed_stop: int  # every seed in [seed_start, seed_stop) was rolled out
    kept: list[int] = field(default_factory=list)  # seeds of the episodes stored, in order
    discarded: list[int] = field(default_factory=list)  # seeds whose failed episodes were dropped
    failed_kept: list[int] = field(default_factory=list)  # failed episodes stored (--keep-failures)
    digests: list[str] = field(default_factory=list)  # per stored episode
    frames: int = 0
    path: str = ""

    @property
    def attempts(self) -> int:
        return self.seed_stop - self.seed_start

    @property
    def successes(self) -> int:
        return self.attempts - len(self.discarded) - len(self.failed_kept)

    @property
    def dataset_root(self) -> Path | None:
        """The shard's LeRobot dataset (None when every episode of the shard was dropped)."""
        return Path(self.path) / "dataset" if self.kept else None

    @classmethod
    def load(cls, shard_dir: Path) -> ShardInfo:
        d = read_json(shard_dir / SHARD_JSON)
        d["path"] = str(shard_dir)
        return cls(**d)


def shard_name(seed_start: int, seed_stop: int) -> str:
    return f"shard-{seed_start:010d}-{seed_stop:010d}"


def list_shards(paths: DatasetPaths) -> list[ShardInfo]:
    """Finished shards in seed order."""
    if not paths.shards.is_dir():
        return []
    out = [ShardInfo.load(d) for d in paths.shards.iterdir() if (d / SHARD_JSON).is_file()]
    return sorted(out, key=lambda s: s.seed_start)


def clear_tmp(paths: DatasetPaths) -> None:
    """Remove what a killed writer left half-done."""
    shutil.rmtree(paths.tmp, ignore_errors=True)


class ShardWriter:
    """Streams episodes into one shard; :meth:`commit` makes it durable."""

    def __init__(self, paths: DatasetPaths, features: dict, task_text: str, repo_id: str, seed_start: int):
        self.paths = paths
        self.features = features
        self.task_text = task_text
        self.repo_id = repo_id
        self.info = ShardInfo(seed_start=seed_start, seed_stop=seed_start)
        paths.tmp.mkdir(parents=True, exist_ok=True)
        self.tmp_dir = paths.tmp / f"shard-{seed_start:010d}-{os.getpid()}"
        shutil.rmtree(self.tmp_dir, ignore_errors=True)
        self._ds = None
        self._fast = fast_save()

    def add(self, record: EpisodeRecord, keep: bool) -> None:
        """Record one rolled-out seed; store its episode when ``keep``. Seeds must come in order."""
        if record.seed != self.info.seed_stop:
            raise ValueError(f"shard expected seed {self.info.seed_stop}, got {record.seed}")
        self.info.seed_stop += 1
        if not keep:
            self.info.discarded.append(record.seed)
            return
        if self._ds is None:
            self._fast.__enter__()
            self._ds = compat.create_dataset(self.repo_id, FPS, self.features, self.tmp_dir / "dataset")
        for t in range(record.num_frames):
            frame = stored_frame({k: v[t] for k, v in record.frames.items()}, self.features)
            frame["task"] = self.task_text
            self._ds.add_frame(frame)
        fault_point("save_episode")
        self._ds.save_episode()
        self.info.kept.append(record.seed)
        if not record.success:
            self.info.failed_kept.append(record.seed)
        self.info.digests.append(record.digest())
        self.info.frames += record.num_frames

    @property
    def num_kept(self) -> int:
        return len(self.info.kept)

    def commit(self) -> ShardInfo:
        """Finalize the dataset, write shard.json, and move the shard into place."""
        if self._ds is not None:
            fault_point("finalize")
            self._ds.finalize()
            self._fast.__exit__(None, None, None)
            self._ds = None
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        final = self.paths.shards / shard_name(self.info.seed_start, self.info.seed_stop)
        self.info.path = ""
        write_json_atomic(
            self.tmp_dir / SHARD_JSON, {k: v for k, v in asdict(self.info).items() if k != "path"}
        )
        self.paths.shards.mkdir(parents=True, exist_ok=True)
        os.replace(self.tmp_dir, final)
        self.info.path = str(final)
        return self.info
