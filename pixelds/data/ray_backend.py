"""Generation sharded by seed range as Ray tasks (``pixelds generate --backend ray``).

Each task rolls out one seed range on whichever node Ray gives it, writes the range as a shard (a
complete LeRobot dataset, :mod:`pixelds.data.shards`) in a temporary folder there, and returns it as a
tar archive, so nodes need no shared filesystem. The driver unpacks each shard atomically into
``.pixelds/shards/``. The ranges are a pure function of where the committed dataset ends, the number
of episodes still needed and ``--shards``, so a rerun plans the same ranges and skips every shard
already on disk. If dropped expert failures leave the plan short, further ranges follow.
"""

from __future__ import annotations

import io
import math
import os
import shutil
import tarfile
import tempfile
import time
from pathlib import Path

from pixelds.data.layout import DatasetPaths
from pixelds.data.shards import ShardInfo, list_shards, shard_name
from pixelds.data.spec import GenerationSpec
from pixelds.errors import PixeldsError

MAX_RETRIES = 2  # a task whose worker process dies is retried this often, then the run stops


def plan_ranges(base: int, need: int, shards: int) -> list[tuple[int, int]]:
    """``shards`` equal seed ranges from ``base`` covering ``need`` seeds."""
    size = max(1, math.ceil(need / max(1, shards)))
    return [(base + j * size, base + (j + 1) * size) for j in range(math.ceil(need / size))]


def roll_out_range(spec_dict: dict, seed_start: int, seed_stop: int, repo_id: str) -> tuple[bytes, dict]:
    """Body of one Ray task: roll out ``[seed_start, seed_stop)`` into a shard; return it as a tar."""
    import pixelds
    from pixelds.data.features import rollout_expert
    from pixelds.data.shards import ShardWriter

    spec = GenerationSpec.from_dict(spec_dict)
    env = pixelds.make(spec.task, **spec.env)
    timing = {"simulate_s": 0.0, "write_s": 0.0}
    with tempfile.TemporaryDirectory(prefix="pixelds-ray-") as tmp:
        paths = DatasetPaths(Path(tmp))
        writer = ShardWriter(paths, spec.features(), spec.task_text(), repo_id, seed_start)
        for seed in range(seed_start, seed_stop):
            t0 = time.perf_counter()
            rec = rollout_expert(env, seed)
            t1 = time.perf_counter()
            writer.add(rec, rec.success or spec.keep_failures)
            timing["simulate_s"] += t1 - t0
            timing["write_s"] += time.perf_counter() - t1
        t1 = time.perf_counter()
        info = writer.commit()
        timing["write_s"] += time.perf_counter() - t1
        env.close()
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as tar:
            tar.add(info.path, arcname=shard_name(seed_start, seed_stop))
    return buf.getvalue(), timing


def _unpack(paths: DatasetPaths, blob: bytes) -> ShardInfo:
    paths.tmp.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=paths.tmp, prefix="unpack-"))
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(staging, filter="data")
    (name,) = [p.name for p in staging.iterdir()]
    paths.shards.mkdir(parents=True, exist_ok=True)
    os.replace(staging / name, paths.shards / name)
    shutil.rmtree(staging, ignore_errors=True)
    return ShardInfo.load(paths.shards / name)


def _task_failure(exc: Exception, seed_start: int, seed_stop: int) -> str:
    """One line for a Ray task that raised or whose worker died (Ray's own text carries a traceback)."""
    where = f"the Ray task rolling out seeds [{seed_start}, {seed_stop})"
    cause = getattr(exc, "cause", None)
    if cause is not None:  # the task raised: name the original error
        first = str(cause).strip().splitlines()[0] if str(cause).strip() else ""
        return f"{where} failed: {type(cause).__name__}: {first}; committed shards are kept"
    return (
        f"{where} lost its worker {MAX_RETRIES + 1} times ({type(exc).__name__}: killed, out of memory or "
        "crashed in the simulator); committed shards are kept, rerun with --resume"
    )


def run_ray(
    paths: DatasetPaths,
    spec: GenerationSpec,
    need: int,
    base: int,
    shards: int,
    repo_id: str,
    address: str | None,
    progress: bool,
    result,
) -> None:
    """Make sure the shards from ``base`` hold at least ``need`` kept episodes."""
    import ray
    from tqdm import tqdm

    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(roll_out_range)
    start = base
    remaining = need
    while remaining > 0:
        plan = plan_ranges(start, remaining, shards)
        done = {(s.seed_start, s.seed_stop): s for s in list_shards(paths)}
        for s in list(done.values()):
            if s.seed_start >= start and (s.seed_start, s.seed_stop) not in plan:
                shutil.rmtree(s.path, ignore_errors=True)  # left by a different plan: not reusable
        todo = [r for r in plan if r not in done]
        bar = tqdm(
            total=len(plan), initial=len(plan) - len(todo), desc=f"{spec.task} shards", disable=not progress
        )
        pending = {task.remote(spec.to_dict(), a, b, repo_id): (a, b) for a, b in todo}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                try:
                    blob, timing = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    # Stop only tasks still running: force-cancelling one that has already ended (this
                    # one, or another that finished meanwhile) aborts Ray 2.61's driver with a failed check.
                    others = [other for other in pending if other != ref]
                    _, running = ray.wait(others, num_returns=len(others), timeout=0)
                    for other in running:
                        ray.cancel(other, force=True)
                    raise PixeldsError(_task_failure(exc, *pending[ref])) from None
                info = _unpack(paths, blob)
                del pending[ref]
                result.simulate_s += timing["simulate_s"]
                result.write_s += timing["write_s"]
                result.new_frames += info.frames
                result.discarded += len(info.discarded)
                bar.update(1)
        bar.close()
        kept = sum(len(s.kept) for s in list_shards(paths) if s.seed_start >= start)
        result.new_episodes += min(kept, remaining)
        start = plan[-1][1]
        # Expert failures that were dropped: plan more seeds for the rest (about 1 in 500).
        remaining -= kept
