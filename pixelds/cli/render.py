"""Roll out the expert on one episode and save a picture with, for every step, a camera view of the
scene, the heightmap the agent sees (with the expert's action drawn on it) and the in-hand image."""

from __future__ import annotations

import argparse

from pixelds.tasks.catalog import TASKS


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--task", default="block_stacking", help=f"one of: {', '.join(TASKS)} (default: %(default)s)"
    )
    p.add_argument("--seed", type=int, default=0, help="episode seed (default: %(default)s)")
    p.add_argument("--out", default="episode.png", help="output PNG path (default: %(default)s)")
    p.add_argument(
        "--config",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="environment options, e.g. num_cubes=3 pixels=64",
    )


def run(args: argparse.Namespace) -> int:
    from pixelds.env.config import parse_overrides
    from pixelds.env.pick_place_env import PickPlaceEnv, check_seed
    from pixelds.viz.episode import record_expert_episode, save_episode_figure

    seed = check_seed(args.seed)
    env = PickPlaceEnv(args.task, **parse_overrides(args.config))
    frames = record_expert_episode(env, seed)
    save_episode_figure(frames, args.out, title=f"{env.task.name}  seed {seed}")
    last = frames[-1]
    outcome = (
        "success" if last.info["success"] else ("invalid scene" if last.info["invalid"] else "not solved")
    )
    print(f"{env.task.name} seed {seed}: {len(frames) - 1} steps, {outcome}; wrote {args.out}")
    env.close()
    return 0
