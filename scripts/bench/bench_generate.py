"""Dataset generation throughput end to end (simulate, write, finalize, merge), with the time split.

    python scripts/bench/bench_generate.py                     # block_stacking, 400 episodes, 1 and 2 workers
    python scripts/bench/bench_generate.py --task house_building_4 --episodes 100 --workers 2

For each worker count it prints frames per second of the whole command (process start-up included)
and in steady state (excluding the one-time start-up and the final merge), how busy the single
writer was, how long it waited for the simulators, the bytes per frame on disk, and the dataset
digest, which must be the same for every worker count. It ends with a depth round-trip check.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def du_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file() and ".pixelds" not in p.parts)


def run_once(task: str, episodes: int, workers: int, out: Path) -> dict:
    code = (
        "import json, sys, time; t0 = time.perf_counter()\n"
        "from pixelds.data.generate import generate\n"
        "from pixelds.data.spec import GenerationSpec\n"
        f"r = generate(GenerationSpec(task={task!r}), {episodes}, {str(out)!r}, workers={workers},\n"
        "             progress=False)\n"
        "print(json.dumps({'inner_s': time.perf_counter() - t0, **{k: getattr(r, k) for k in "
        "('frames', 'new_frames', 'wall_s', 'simulate_s', 'write_s', 'wait_s', 'merge_s', 'startup_s')}}))\n"
    )
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    total = time.perf_counter() - t0
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["total_s"] = total
    res["digest"] = json.loads((out / "meta/pixelds.json").read_text())["digest"]["value"]
    res["bytes_per_frame"] = du_bytes(out) / res["frames"]
    return res


def depth_round_trip(out: Path, task: str) -> float:
    import pixelds
    from pixelds.data.lerobot_compat import open_lerobot_dataset

    ds = open_lerobot_dataset("local/bench", out)  # depth maps in metres on every lerobot
    env = pixelds.make(task)
    worst = 0.0
    for ep in range(3):
        seed = int(ds[int(ds.meta.episodes[ep]["dataset_from_index"])]["episode_seed"])
        obs, info = env.reset(seed=seed)
        frames = range(
            int(ds.meta.episodes[ep]["dataset_from_index"]), int(ds.meta.episodes[ep]["dataset_to_index"])
        )
        for i in frames:
            stored = ds[i]["observation.images.depth"].numpy()[0]  # a (1, H, W) depth-map image
            worst = max(worst, float(np.abs(stored - obs["depth"]).max()))
            if ds[i]["is_last"].item():
                break
            obs, *_ = env.step(ds[i]["action"].numpy())
    env.close()
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="block_stacking")
    ap.add_argument("--episodes", type=int, default=400)
    ap.add_argument("--workers", type=int, nargs="*", default=[1, 2])
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="pixelds-bench-"))
    print(f"{args.task}, {args.episodes} episodes per run, machine: {subprocess.getoutput('nproc')} cores")
    print(
        f"{'workers':>7} {'frames':>7} {'fps total':>9} {'fps steady':>10} {'writer busy':>11} "
        f"{'writer waits':>12} {'sim (sum)':>9} {'merge':>6} {'bytes/frame':>11}  digest"
    )
    digests = set()
    for w in args.workers:
        out = tmp / f"w{w}"
        r = run_once(args.task, args.episodes, w, out)
        loop = r["write_s"] + r["wait_s"]  # the writer's steady-state loop
        steady = loop
        startup = r["total_s"] - r["wall_s"] + r["startup_s"]
        print(
            f"{w:7d} {r['frames']:7d} {r['frames'] / r['total_s']:9.1f} {r['new_frames'] / steady:10.1f} "
            f"{r['write_s'] / loop:11.0%} {r['wait_s'] / loop:12.0%} {r['simulate_s']:8.1f}s "
            f"{r['merge_s']:5.1f}s "
            f"{r['bytes_per_frame']:11.0f}  {r['digest'][:16]}   (start-up {startup:.1f} s)",
            flush=True,
        )
        digests.add(r["digest"])
    print("same digest for every worker count:", len(digests) == 1)
    worst = depth_round_trip(tmp / f"w{args.workers[0]}", args.task)
    print(f"depth round trip (replaying stored actions): max |stored - simulated| = {worst * 1e3:.4f} mm")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
