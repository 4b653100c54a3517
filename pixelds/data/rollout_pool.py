"""Expert rollouts in spawned simulator processes, handed back in seed order; failures end the run loudly.

``multiprocessing.Pool`` replaces a worker that dies, forever, and never hands back the task it held: a
simulator that could not start (pybullet missing in the workers' environment) made ``pixelds generate``
hang. Here a worker that cannot start says why with its first result and the run stops at once; workers
that die (killed, out of memory, a crash inside PyBullet) are replaced up to ``max_restarts`` times, with
their seeds rolled out again, and then the run stops naming what happened.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import threading
import time
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from pixelds.data.features import EpisodeRecord
from pixelds.data.spec import GenerationSpec
from pixelds.errors import PixeldsError
from pixelds.faults import fault_point

_ENV = None
_START_ERROR: str | None = None


class WorkerStartError(RuntimeError):
    """A simulator worker could not build its environment (the message says why)."""


def _start(spec_dict: dict, parent: int) -> None:
    global _ENV, _START_ERROR
    # Simulators yield the CPU to the single writer, so episodes never pile up waiting to be stored.
    os.nice(5)
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True).start()
    try:
        fault_point("worker_start")
        import pixelds

        spec = GenerationSpec.from_dict(spec_dict)
        _ENV = pixelds.make(spec.task, **spec.env)
    except Exception as exc:  # an initializer that raises only breaks the pool, without the reason
        _START_ERROR = f"{type(exc).__name__}: {exc}"


def _exit_with_parent(parent: int) -> None:
    # A worker holds both ends of its task queue, so it would wait forever for a writer that was killed
    # (and keep the killed command's output pipes open).
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


def _rollout(seed: int) -> tuple[EpisodeRecord, float]:
    if _START_ERROR is not None:
        raise WorkerStartError(_START_ERROR)
    from pixelds.data.features import rollout_expert

    t = time.perf_counter()
    rec = rollout_expert(_ENV, seed)
    return rec, time.perf_counter() - t


def _script_hint() -> str:
    """Spawned workers import the main script: one that calls pixelds unguarded kills each at start-up."""
    main = getattr(sys.modules.get("__main__"), "__file__", None)
    if not main or {"pixelds", "pytest", "_pytest"} & set(Path(main).parts):
        return ""
    return f', or {Path(main).name} calls pixelds outside `if __name__ == "__main__":` (workers import it)'


class RolloutPool:
    """``workers`` simulator processes rolling out the expert on submitted seeds; :meth:`next` in order."""

    def __init__(self, spec: GenerationSpec, workers: int, max_restarts: int = 3):
        self.spec, self.workers, self.max_restarts = spec, workers, max_restarts
        self.restarts = 0
        self._window: deque[tuple[int, Future | None]] = deque()
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        ctx = mp.get_context("spawn")  # no inherited PyBullet state or dataset lock in the workers
        return ProcessPoolExecutor(
            self.workers, mp_context=ctx, initializer=_start, initargs=(self.spec.to_dict(), os.getpid())
        )

    def __len__(self) -> int:
        return len(self._window)

    def submit(self, seed: int) -> None:
        try:
            future: Future | None = self._pool.submit(_rollout, seed)
        except BrokenProcessPool:
            future = None  # :meth:`next` restarts the pool and resubmits it
        self._window.append((seed, future))

    def wait_first(self) -> None:
        """Block until the oldest seed is done (or failed)."""
        future = self._window[0][1]
        if future is not None:
            wait_futures([future])

    def next(self) -> tuple[EpisodeRecord, float]:
        """The rollout of the oldest submitted seed, and the seconds it took."""
        while True:
            seed, future = self._window[0]
            try:
                if future is None:
                    raise BrokenProcessPool
                out = future.result()
            except BrokenProcessPool:
                self._restart(seed)
                continue
            except WorkerStartError as exc:
                raise PixeldsError(f"the simulator workers could not start: {exc}") from None
            except Exception as exc:
                raise PixeldsError(
                    f"the expert rollout of seed {seed} failed in a worker: {type(exc).__name__}: {exc}"
                ) from None
            self._window.popleft()
            return out

    def _restart(self, seed: int) -> None:
        self.restarts += 1
        if self.restarts > self.max_restarts:
            raise PixeldsError(
                f"simulator worker processes died {self.restarts} times (the last while rolling out seed "
                f"{seed}): killed, out of memory or crashed in the simulator{_script_hint()}; committed "
                "shards are kept, rerun with --resume"
            )
        self._kill()
        self._pool = self._new_pool()
        seeds = [s for s, _ in self._window]
        self._window.clear()
        for s in seeds:
            self.submit(s)

    def _kill(self) -> None:
        # shutdown() alone would let every running rollout finish first.
        processes = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)

    def close(self) -> None:
        self._kill()
        self._window.clear()

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
