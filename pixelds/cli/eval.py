"""Evaluate a trained network: the greedy policy on held-out seeds (never dataset or training seeds),
with the expert and a random policy on the same seeds for reference; or, with --dataset, offline
agreement with a dataset's expert on its held-out split.

The results go, as JSON, to --out; without it, into the run folder evaluated (or the run a checkpoint
given lies in), as RUN/eval_<task>_seeds_<first>-<last>.json, or RUN/eval_offline_<dataset>_<split>.json
with --dataset (a checkpoint's name comes first: RUN/eval_ckpt-<updates>-<episode>_...), so the
training's own eval_info.json is never overwritten; for a Hub model id or a folder outside any run,
into the current folder as eval_<name>_<...>.json (a Hub id's / written as --). The path written is
printed."""

from __future__ import annotations

import argparse
import json
import os
import re
from pathlib import Path

from pixelds.env.seeds import EVAL_SEED_START


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "checkpoint",
        help="a run folder, a checkpoint folder, a network folder (config.json), or a Hub model id "
        "(namespace/name, published with pixelds push)",
    )
    p.add_argument(
        "--revision", default=None, help="Hub model: branch, tag or commit (default: main; not for folders)"
    )
    p.add_argument("--task", default=None, help="task (default: the one the network was trained on)")
    p.add_argument(
        "--episodes", type=int, default=100, help="held-out episodes, one per seed (default: %(default)s)"
    )
    p.add_argument(
        "--seed-start", type=int, default=EVAL_SEED_START, help="first held-out seed (default: %(default)s)"
    )
    p.add_argument("--video", default=None, help="write the first episodes to a .gif or .mp4")
    p.add_argument(
        "--dataset", default=None, help="offline: evaluate against this dataset instead of the simulator"
    )
    p.add_argument(
        "--split", default="valid", choices=["train", "valid"], help="offline split (default: valid)"
    )
    p.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:N or auto (default: cpu)")
    p.add_argument(
        "--gamma",
        type=float,
        default=0.5,
        help="discount of the reported return, and of the value target gamma ** tau* offline "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--failures",
        action="store_true",
        help="classify the policy's failed episodes by their first step that made no progress",
    )
    p.add_argument("--no-reference", action="store_true", help="skip the expert and random reference runs")
    p.add_argument(
        "--config",
        nargs="*",
        default=None,
        metavar="KEY=VALUE",
        help="environment options, in place of the ones the network was trained with (the default)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="JSON file to write the results to, or a folder to write the default name into (default: "
        "RUN/eval_<task>_seeds_<first>-<last>.json for a run folder, ./eval_<name>_... for a Hub id or "
        "another folder)",
    )


def run(args: argparse.Namespace) -> int:
    from pixelds.env.config import parse_overrides
    from pixelds.env.seeds import check_eval_seed_start
    from pixelds.learning.evaluate import (
        FAILURE_MODES,
        Evaluator,
        classify_failures,
        evaluate_offline,
        expert_policy,
        random_policy_factory,
    )
    from pixelds.learning.learner import resolve_device
    from pixelds.learning.networks import load_network
    from pixelds.learning.networks.checkpoint import CONFIG_FILE

    if args.episodes <= 0:
        raise ValueError("--episodes must be positive")
    if args.video is not None and Path(args.video).suffix.lower() not in (".gif", ".mp4"):
        raise ValueError(f"--video must end in .gif or .mp4, got {Path(args.video).name}")
    device = resolve_device(args.device)
    from pixelds.learning.network_source import resolve_network

    folder = resolve_network(args.checkpoint, args.revision)
    meta = json.loads((folder / CONFIG_FILE).read_text())
    net = load_network(folder).to(device).eval()
    out: dict = {"checkpoint": str(folder), "source": args.checkpoint, "arch": net.config.arch}
    if args.revision:
        out["revision"] = args.revision
    if args.dataset:
        res = evaluate_offline(net, Path(args.dataset), args.split, device, args.gamma)
        out.update(offline=res)
        print(
            f"offline {args.split}: {res['n_frames']} frames, top-1 agreement {res['top1_agreement']:.1%}, "
            f"within one pixel/rotation {res['within_one_pixel_and_rotation']:.1%}, "
            f"|Q - gamma^tau*| {res['q_expert_mae']:.4f}"
        )
    else:
        task = args.task or meta.get("task")
        if not task:
            raise ValueError("--task is needed: the checkpoint does not say which task it was trained on")
        check_eval_seed_start(args.seed_start, args.episodes)
        env_cfg = dict(meta["env"]) if args.config is None else parse_overrides(args.config)
        env_cfg.update(net.config.action_space.as_dict())  # --config options cannot change what it maps to
        evaluator = Evaluator(task, env_cfg, device, args.gamma)
        policies = {"policy": net}
        if not args.no_reference:
            policies.update(expert=expert_policy, random=random_policy_factory(0))
        last = args.seed_start + args.episodes - 1
        print(f"{task}: {args.episodes} held-out episodes, seeds {args.seed_start}..{last}")
        for name, pol in policies.items():
            video = args.video if name == "policy" else None
            traced = args.failures and name == "policy"
            res = evaluator.run(pol, args.seed_start, args.episodes, video=video, trace=traced)
            out[name] = res
            print(
                f"  {name:7s} success {res['pc_success']:5.1f}%  mean steps {res['mean_steps']:.2f}  "
                f"discounted return {res['avg_discounted_return']:.3f}"
            )
            if traced:
                out["failures"] = report = classify_failures(res["episodes"], net.config.num_rotations)
                print(f"  failures of the policy ({report['failed']} of {report['episodes']} episodes):")
                for mode, count in report["modes"].items():
                    if count:
                        where = ", ".join(f"{n} at tau* {t}" for t, n in report["at_tau"][mode].items())
                        print(f"    {mode:18s} {count:4d}  {FAILURE_MODES[mode]} ({where})")
                print(f"    {'loops':18s} {report['loops']:4d}  came back to an earlier tau* (put back)")
        out.update(
            task=task,
            env=env_cfg,
            seed_start=args.seed_start,
            **{k: out["policy"][k] for k in ("pc_success", "avg_sum_reward", "n_episodes")},
        )
    what = (
        f"offline_{Path(args.dataset).resolve().name}_{args.split}"
        if args.dataset
        else f"{out['task']}_seeds_{args.seed_start}-{args.seed_start + args.episodes - 1}"
    )
    path = output_path(args.checkpoint, args.revision, what, args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


def _is_run(folder: Path) -> bool:
    return (folder / "config.yaml").is_file() and (folder / "checkpoints").is_dir()


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._@-]+", "-", name).strip("-") or "network"


def output_path(source: str, revision: str | None, what: str, out: str | None) -> Path:
    """Where ``pixelds eval SOURCE`` writes its JSON; ``what`` names the evaluation (task and seeds, or
    offline dataset and split).

    ``out``, when given, is the file (or a folder to put the default name in: one that exists, or a
    name ending in ``/``). Otherwise: inside the
    run folder that ``source`` is or lies in, ``eval_[CHECKPOINT_]WHAT.json``; for a Hub id or a
    folder outside any run, ``./eval_NAME_WHAT.json`` in the current folder (NAME: the folder's name,
    or the id with ``/`` as ``--``).
    """
    if out is not None:
        path = Path(out).expanduser()
        if not (path.is_dir() or out.endswith(("/", os.sep))):
            return path
        folder = path
    else:
        folder = None
    local = Path(source).expanduser()
    if local.exists():
        local = local.resolve()
        root = next((p for p in (local, *local.parents)[:4] if _is_run(p)), None)
        if root is not None:
            inside = [part for part in local.relative_to(root).parts if part != "checkpoints"]
            name = f"eval_{_safe('-'.join(inside))}_{what}.json" if inside else f"eval_{what}.json"
            return (folder or root) / name
        name = f"eval_{_safe(local.name)}_{what}.json"
    else:
        hub = str(source).replace("/", "--") + (f"@{revision}" if revision else "")
        name = f"eval_{_safe(hub)}_{what}.json"
    return (folder or Path.cwd()) / name
