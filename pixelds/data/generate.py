"""``pixelds generate``: expert rollouts into a LeRobot dataset, resumable after any kill.

Simulator workers roll out seeds; one writer (this process) stores them, in seed order, into shards of
``commit_every`` episodes (see :mod:`pixelds.data.shards`); at the end the shards and any earlier
content are merged into the dataset at ``out`` and swapped into place. A kill at any moment loses at
most the open shard and the episodes in flight (``commit_every + 2 * workers + 2``); ``--resume``
redoes exactly those, so the result is the same dataset, bit for bit, as an uninterrupted run, with
any number of workers. The dataset holds the first ``episodes`` kept episodes in seed order from
``seed_start`` (failed expert episodes are dropped unless ``keep_failures``).
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from pixelds.data.layout import DatasetPaths, read_json, write_json_atomic, writer_lock
from pixelds.data.merge import Source, merge
from pixelds.data.rollout_pool import RolloutPool
from pixelds.data.shards import ShardInfo, ShardWriter, clear_tmp, list_shards
from pixelds.data.spec import GenerationSpec, build_metadata, check_format
from pixelds.env.seeds import check_dataset_seed_start
from pixelds.errors import PixeldsError
from pixelds.faults import fault_point


@dataclass
class GenerateResult:
    out: Path
    episodes: int
    frames: int
    new_episodes: int = 0
    new_frames: int = 0
    discarded: int = 0
    wall_s: float = 0.0
    simulate_s: float = 0.0  # summed over workers
    write_s: float = 0.0  # the writer's busy time (storing episodes, committing shards)
    wait_s: float = 0.0  # the writer waiting for the next episode
    merge_s: float = 0.0
    startup_s: float = 0.0  # starting the workers and importing lerobot (overlapped)
    notes: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------- checks and recovery
def check_target(paths: DatasetPaths, spec: GenerationSpec, resume: bool) -> GenerationSpec | None:
    """The spec already in ``paths`` (None for a new dataset); PixeldsError when it cannot be used."""
    root = paths.root
    if root.exists() and not root.is_dir():
        raise PixeldsError(f"{root} exists and is not a folder")
    # A dataset (or the spec of an unfinished run) of another format cannot be extended in this one.
    meta = read_json(paths.pixelds_meta) if paths.pixelds_meta.is_file() else None
    if meta is not None:
        check_format(meta, root)
    existing = None
    if paths.spec.is_file():
        existing = GenerationSpec.from_dict(read_json(paths.spec))
    elif meta is not None:
        existing = GenerationSpec.from_dict(meta["generation"])
    elif root.is_dir() and any(p.name != ".pixelds" for p in root.iterdir()):
        raise PixeldsError(f"{root} is not empty and holds no pixelds dataset; choose another --out")
    if existing is None:
        return None
    check_format(existing.to_dict(), root)
    diff = spec.differences(existing)
    if diff:
        raise PixeldsError(f"{root} holds a different dataset ({'; '.join(diff)}); choose another --out")
    if not resume:
        raise PixeldsError(f"{root} already holds this dataset; pass --resume to complete or extend it")
    return existing


def roll_forward_swap(paths: DatasetPaths) -> None:
    """Finish a merge swap that a kill interrupted (idempotent)."""
    if not paths.swap_journal.is_file():
        return
    journal = read_json(paths.swap_journal)
    merged = Path(journal["merged"])
    old = paths.tmp / "replaced"
    for part in ("data", "meta"):
        src = merged / part
        if src.exists():
            dst = paths.root / part
            if dst.exists():
                old.mkdir(parents=True, exist_ok=True)
                shutil.rmtree(old / part, ignore_errors=True)
                os.replace(dst, old / part)
            os.replace(src, dst)
            fault_point("swap")
    for shard in journal.get("shards", []):
        shutil.rmtree(shard, ignore_errors=True)
    shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(merged, ignore_errors=True)
    paths.swap_journal.unlink()


def _committed_meta(paths: DatasetPaths) -> dict | None:
    return read_json(paths.pixelds_meta) if paths.pixelds_meta.is_file() and paths.has_dataset() else None


# ----------------------------------------------------------------------------- producing shards
def _run_local(
    paths: DatasetPaths,
    spec: GenerationSpec,
    need: int,
    next_seed: int,
    workers: int,
    commit_every: int,
    repo_id: str,
    progress: bool,
    result: GenerateResult,
) -> None:
    from tqdm import tqdm

    features, task_text = spec.features(), spec.task_text()
    max_in_flight = 2 * workers + 2
    bar = tqdm(total=need, desc=f"{spec.task}", unit="ep", disable=not progress, smoothing=0.1)
    kept = 0
    t_start = time.perf_counter()
    with RolloutPool(spec, workers) as pool:
        seed = next_seed
        while len(pool) < max_in_flight and len(pool) < need:
            pool.submit(seed)
            seed += 1
        import lerobot.datasets.lerobot_dataset  # noqa: F401 - slow first import, overlapped with worker start-up

        pool.wait_first()
        result.startup_s += time.perf_counter() - t_start
        writer = ShardWriter(paths, features, task_text, repo_id, next_seed)
        while kept < need:
            while len(pool) < max_in_flight and kept + len(pool) < need:
                pool.submit(seed)
                seed += 1
            t0 = time.perf_counter()
            rec, sim_s = pool.next()
            fault_point("rollout")
            t1 = time.perf_counter()
            keep = rec.success or spec.keep_failures
            writer.add(rec, keep)
            if keep:
                kept += 1
                result.new_frames += rec.num_frames
                bar.update(1)
            else:
                result.discarded += 1
            if writer.num_kept >= commit_every:
                writer.commit()
                writer = ShardWriter(paths, features, task_text, repo_id, writer.info.seed_stop)
            t2 = time.perf_counter()
            result.simulate_s += sim_s
            result.wait_s += t1 - t0
            result.write_s += t2 - t1
            bar.set_postfix(frames=result.new_frames, dropped=result.discarded, refresh=False)
        t1 = time.perf_counter()
        if writer.info.seed_stop > writer.info.seed_start:
            writer.commit()
        result.write_s += time.perf_counter() - t1
    bar.close()
    result.new_episodes = kept


# ----------------------------------------------------------------------------- merging
def _merge_into_place(
    paths: DatasetPaths, spec: GenerationSpec, episodes: int, command: str, repo_id: str
) -> tuple[int, int]:
    """Merge the committed dataset and the shards' first ``episodes`` episodes, then swap it in."""
    meta = _committed_meta(paths)
    shards = list_shards(paths)
    sources: list[Source] = []
    kept: list[int] = []
    digests: list[str] = []
    discarded: list[int] = []
    failed: list[int] = []
    frames = 0
    seed_stop = spec.seed_start
    if meta is not None:
        n = meta["counts"]["episodes"]
        sources.append(Source(paths.root, list(range(n))))
        kept += meta["seeds"]["kept"]
        digests += meta["digest"]["episodes"]
        discarded += meta["seeds"]["discarded"]
        failed += meta["seeds"]["failed_kept"]
        frames += meta["counts"]["frames"]
        seed_stop = meta["seeds"]["stop"]
    used_shards = []
    for sh in shards:
        if len(kept) >= episodes:
            break
        take = min(len(sh.kept), episodes - len(kept))
        last_seed = sh.kept[take - 1] if take else sh.seed_stop - 1
        stop = last_seed + 1 if take < len(sh.kept) else sh.seed_stop
        if take:
            sources.append(Source(sh.dataset_root, list(range(take))))
            kept += sh.kept[:take]
            digests += sh.digests[:take]
            failed += [s for s in sh.failed_kept if s < stop]
        discarded += [s for s in sh.discarded if s < stop]
        frames += _frames_of(sh, take)
        seed_stop = stop
        used_shards.append(sh.path)
    merged = paths.tmp / "merged"
    shutil.rmtree(merged, ignore_errors=True)
    n_ep, n_fr = merge(sources, merged)
    if n_ep != len(kept) or n_fr != frames:
        raise RuntimeError(f"merge produced {n_ep} episodes / {n_fr} frames, expected {len(kept)} / {frames}")
    metadata = build_metadata(spec, kept, digests, frames, seed_stop, discarded, failed, command, repo_id)
    write_json_atomic(merged / "meta/pixelds.json", metadata)
    fault_point("merge")
    write_json_atomic(paths.swap_journal, {"merged": str(merged), "shards": [s.path for s in shards]})
    roll_forward_swap(paths)
    return n_ep, n_fr


def _frames_of(shard: ShardInfo, take: int) -> int:
    if take == len(shard.kept):
        return shard.frames
    import pyarrow.parquet as pq

    eps = pq.read_table(shard.dataset_root / "meta/episodes/chunk-000/file-000.parquet", columns=["length"])
    return int(sum(eps.column("length").to_pylist()[:take]))


# ----------------------------------------------------------------------------- entry point
def generate(
    spec: GenerationSpec,
    episodes: int,
    out: str | Path,
    *,
    workers: int = 2,
    resume: bool = False,
    repo_id: str | None = None,
    commit_every: int = 100,
    progress: bool = True,
    command: str = "",
    backend: str = "local",
    shards: int | None = None,
    address: str | None = None,
) -> GenerateResult:
    """Generate (or complete, with ``resume``) a dataset of ``episodes`` expert episodes at ``out``."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
        raise PixeldsError(f"--episodes must be a positive integer, got {episodes!r}")
    if workers < 1:
        raise PixeldsError(f"--workers must be >= 1, got {workers}")
    if backend not in ("local", "ray"):
        raise PixeldsError(f"unknown backend {backend!r}; valid: local, ray")
    if commit_every < 1:
        raise PixeldsError(f"--commit-every must be >= 1, got {commit_every}")
    check_dataset_seed_start(spec.seed_start, episodes)
    spec.task_spec()  # unknown task or option: ValueError now, before touching the disk
    spec.env_config()
    paths = DatasetPaths(Path(out))
    check_target(paths, spec, resume)
    repo_id = repo_id or f"local/{spec.task}"
    t_start = time.perf_counter()
    result = GenerateResult(out=paths.root, episodes=0, frames=0)
    paths.root.mkdir(parents=True, exist_ok=True)
    with writer_lock(paths):
        roll_forward_swap(paths)
        clear_tmp(paths)
        write_json_atomic(paths.spec, spec.to_dict())
        meta = _committed_meta(paths)
        have = meta["counts"]["episodes"] if meta else 0
        base = meta["seeds"]["stop"] if meta else spec.seed_start
        if have > episodes:
            raise PixeldsError(
                f"{paths.root} already holds {have} episodes, more than the {episodes} asked for"
            )
        if backend == "local":
            next_seed = base
            for sh in list_shards(paths):
                if sh.seed_start != next_seed:  # merged already, or after a gap left by another plan
                    shutil.rmtree(sh.path, ignore_errors=True)
                    continue
                have += len(sh.kept)
                next_seed = sh.seed_stop
            if have < episodes:
                need = episodes - have
                _run_local(paths, spec, need, next_seed, workers, commit_every, repo_id, progress, result)
        else:
            from pixelds.data.ray_backend import run_ray

            for sh in list_shards(paths):
                if sh.seed_start < base:
                    shutil.rmtree(sh.path, ignore_errors=True)
            if have < episodes:
                run_ray(
                    paths, spec, episodes - have, base, shards or workers, repo_id, address, progress, result
                )
        if list_shards(paths) or not paths.has_dataset():
            t = time.perf_counter()
            _merge_into_place(paths, spec, episodes, command, repo_id)
            result.merge_s = time.perf_counter() - t
        else:
            result.notes.append("already complete; nothing to do")
        final = read_json(paths.pixelds_meta)
    result.episodes = final["counts"]["episodes"]
    result.frames = final["counts"]["frames"]
    result.wall_s = time.perf_counter() - t_start
    return result


__all__ = ["GenerateResult", "check_target", "generate", "roll_forward_swap"]
