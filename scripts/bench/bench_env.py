"""Expert success, tau* consistency and env throughput per task, with the time split.

    python scripts/bench/bench_env.py                      # 500 episodes per task (about 3 minutes)
    python scripts/bench/bench_env.py --episodes 50 --tasks block_stacking

Throughput is expert env steps per second in one process (one core), counting resets, physics,
heightmap rendering, tau* search and the expert's grounding. The split is measured by timing the
physics step, the heightmap rasteriser and the planner/expert calls.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import pybullet as pb

import pixelds
from pixelds.env import pick_place_env
from pixelds.expert.stats import expert_stats
from pixelds.sim import world as world_mod
from pixelds.tasks.catalog import TASKS

TIMERS: dict[str, float] = defaultdict(float)


def _timed(name, fn):
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TIMERS[name] += time.perf_counter() - t

    return wrapper


def instrument() -> None:
    world_mod.pb = _PhysicsTimer(pb)
    world_mod.render_heightmap = _timed("rendering", world_mod.render_heightmap)
    pick_place_env.Expert.act = _timed("planning", pick_place_env.Expert.act)
    pick_place_env.Planner.tau = _timed("planning", pick_place_env.Planner.tau)


class _PhysicsTimer:
    """Proxy for the pybullet module that times stepSimulation."""

    def __init__(self, module):
        self._m = module
        self.stepSimulation = _timed("physics", module.stepSimulation)

    def __getattr__(self, name):
        return getattr(self._m, name)


def run_task(task: str, episodes: int, seed_start: int) -> dict:
    env = pixelds.make(task)
    TIMERS.clear()
    t0 = time.perf_counter()
    stats = expert_stats(env, range(seed_start, seed_start + episodes))
    wall = time.perf_counter() - t0
    env.close()
    split = {k: TIMERS[k] / wall for k in ("physics", "rendering", "planning")}
    split["other"] = 1 - sum(split.values())
    return {
        "task": task,
        "success": stats.success_rate,
        "countdown": stats.countdown_rate,
        "reset_tau": stats.reset_rate,
        "steps_per_s": stats.steps / wall,
        "split": split,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--tasks", nargs="*", default=list(TASKS))
    ap.add_argument("--seed-start", type=int, default=100_000, help="first seed (fresh seeds by default)")
    args = ap.parse_args()
    instrument()
    print(f"{args.episodes} expert episodes per task, seeds from {args.seed_start}, one process")
    print(
        f"{'task':18} {'success':>8} {'tau countdown':>14} {'tau@reset':>10} {'steps/s':>8}   "
        "time split (physics / heightmap / planning / other)"
    )
    for task in args.tasks:
        r = run_task(task, args.episodes, args.seed_start)
        s = r["split"]
        print(
            f"{task:18} {r['success']:8.1%} {r['countdown']:14.2%} {r['reset_tau']:10.1%} "
            f"{r['steps_per_s']:8.1f}   {s['physics']:.0%} / {s['rendering']:.0%} / {s['planning']:.0%} / "
            f"{s['other']:.0%}",
            flush=True,
        )


if __name__ == "__main__":
    main()
