"""Where things live in a pixelds dataset folder, and the small atomic-file helpers around it.

::

    DIR/
      meta/ data/            the LeRobot v3.0 dataset (what stock lerobot loads)
      meta/pixelds.json      pixelds's own metadata: generation spec, seeds, split rule, digest, ...
      README.md preview.png  dataset card (pixelds card)
      .pixelds/              work area, ignored by lerobot and not uploaded
        lock                 held by the one process allowed to write DIR
        spec.json            what is being generated, so a resume can check it is the same dataset
        shards/              finished shards, each a complete LeRobot dataset (+ shard.json)
        tmp/                 shards being written and merges in progress (discarded on resume)
        swap.json            journal of a merge being swapped into place (rolled forward on resume)
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from pixelds.atomic import write_text_atomic
from pixelds.errors import PixeldsError


@dataclass(frozen=True)
class DatasetPaths:
    root: Path

    @property
    def meta(self) -> Path:
        return self.root / "meta"

    @property
    def data(self) -> Path:
        return self.root / "data"

    @property
    def info(self) -> Path:
        return self.meta / "info.json"

    @property
    def pixelds_meta(self) -> Path:
        return self.meta / "pixelds.json"

    @property
    def work(self) -> Path:
        return self.root / ".pixelds"

    @property
    def lock(self) -> Path:
        return self.work / "lock"

    @property
    def spec(self) -> Path:
        return self.work / "spec.json"

    @property
    def shards(self) -> Path:
        return self.work / "shards"

    @property
    def tmp(self) -> Path:
        return self.work / "tmp"

    @property
    def swap_journal(self) -> Path:
        return self.work / "swap.json"

    def has_dataset(self) -> bool:
        return self.info.is_file()


def write_json_atomic(path: Path, obj) -> None:
    """Dataset metadata as JSON (sorted keys), written whole or not at all."""
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True))


def parquet_files(folder: Path) -> list[Path]:
    """The ``chunk-*/file-*.parquet`` files under ``folder`` (``data/``, ``meta/episodes/``), sorted."""
    return sorted(folder.glob("*/*.parquet"))


def read_json(path: Path):
    with open(path) as f:
        return json.load(f)


class DatasetLockedError(PixeldsError):
    pass


@contextlib.contextmanager
def writer_lock(paths: DatasetPaths) -> Iterator[None]:
    """Exclusive, non-blocking lock: two processes writing one dataset would corrupt it."""
    paths.work.mkdir(parents=True, exist_ok=True)
    fd = os.open(paths.lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise DatasetLockedError(
                f"another pixelds process is writing {paths.root}; wait for it or stop it first"
            ) from exc
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)
