"""Roll out the expert and write the episodes as a LeRobot v3.0 dataset (depth, in-hand crops,
executed and expert actions, rewards, tau*). Crash-safe: after a kill, rerun with --resume."""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from pixelds.tasks.catalog import TASKS


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--task", default="block_stacking", help=f"one of: {', '.join(TASKS)} (default: %(default)s)"
    )
    p.add_argument("--episodes", type=int, default=100, help="episodes to store (default: %(default)s)")
    p.add_argument(
        "--seed-start", type=int, default=0, help="first seed; episode k uses the k-th seed on (default: 0)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="simulator processes (default: %(default)s)",
    )
    p.add_argument("--out", default=None, help="dataset folder (default: outputs/datasets/TASK)")
    p.add_argument(
        "--repo-id",
        default=None,
        help="Hugging Face repo id to record in meta/pixelds.json (default: local/TASK)",
    )
    p.add_argument("--resume", action="store_true", help="complete or extend the dataset already in --out")
    p.add_argument("--keep-failures", action="store_true", help="also store episodes the expert failed")
    p.add_argument(
        "--commit-every",
        type=int,
        default=100,
        help="episodes per durable shard; a kill redoes at most this many",
    )
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local", help="local processes or a Ray cluster"
    )
    p.add_argument(
        "--shards", type=int, default=None, help="Ray: number of seed-range shards (default: --workers)"
    )
    p.add_argument("--address", default=None, help="Ray: cluster address (default: start a local Ray)")
    p.add_argument(
        "--config",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="environment options, e.g. num_cubes=3 pixels=64",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec
    from pixelds.env.config import EnvConfig, parse_overrides

    env = parse_overrides(args.config)
    EnvConfig.from_kwargs(**env)  # reject unknown keys before anything else
    spec = GenerationSpec(
        task=args.task, env=env, seed_start=args.seed_start, keep_failures=args.keep_failures
    )
    out = args.out or os.path.join("outputs", "datasets", args.task)
    command = "pixelds " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    res = generate(
        spec,
        args.episodes,
        out,
        workers=args.workers,
        resume=args.resume,
        repo_id=args.repo_id,
        commit_every=args.commit_every,
        progress=not args.quiet,
        command=command,
        backend=args.backend,
        shards=args.shards,
        address=args.address,
    )
    for note in res.notes:
        print(note)
    rate = res.new_frames / res.wall_s if res.wall_s > 0 else 0.0
    print(
        f"{res.out}: {res.episodes} episodes, {res.frames} frames "
        f"(+{res.new_episodes} new, {res.discarded} failed expert episodes dropped) "
        f"in {res.wall_s:.1f} s, {rate:.0f} new frames/s"
    )
    return 0
