"""LeRobot's own commands on pixelds: plugin discovery, lerobot-eval beside pixelds eval on the same
held-out seeds (episode by episode), and optionally lerobot-train of the pixelds policy.

  python scripts/check/lerobot_end_to_end.py --policy RUN --task house_building_4 --episodes 100
  python scripts/check/lerobot_end_to_end.py --policy RUN --task block_stacking --episodes 20 \\
      --train-dataset outputs/datasets/finetune_block_stacking --train-steps 4000 --out results/lerobot_e2e

Every command runs with this interpreter's environment (``sys.executable``'s bin folder), so the same
script checks the default stack and ``.venv312``. Prints one block per check and, with ``--out``, writes
them as JSON. Exit status 1 when discovery fails or the two evaluations disagree on an episode.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
DISCOVER = """
from lerobot.utils.import_utils import register_third_party_plugins
register_third_party_plugins()
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from lerobot.policies.factory import get_policy_class
import json, lerobot, pixelds, lerobot_policy_pixelds as plugin
print(json.dumps({"lerobot": lerobot.__version__, "pixelds": pixelds.__file__, "plugin": plugin.__file__,
                  "policy": "pixelds" in PreTrainedConfig.get_known_choices(),
                  "env": "pixelds" in EnvConfig.get_known_choices(),
                  "policy_class": get_policy_class("pixelds").__module__}))
"""


def run(cmd: list[str], cwd: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{cmd[0]} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return time.perf_counter() - t0, out.stdout + out.stderr


def discovery(work: Path) -> dict:
    _, out = run([sys.executable, "-c", DISCOVER], work)
    found = json.loads(out.strip().splitlines()[-1])
    print(
        f"== discovery (lerobot {found['lerobot']}): policy type pixelds {found['policy']}, "
        f"env type pixelds {found['env']}, policy class from {found['policy_class']}"
    )
    print(f"   pixelds from {found['pixelds']}, plugin from {found['plugin']}")  # fmt: skip
    return found


def lerobot_eval(policy: str, task: str, episodes: int, work: Path, batch: int) -> dict:
    out_dir = work / f"lerobot_eval_{task}"
    # Synchronous envs: 0.7 defaults to one process per env of a batch; 50 pybullet workers overrun 24 GB.
    cmd = [str(BIN / "lerobot-eval"), f"--policy.path={policy}", "--env.type=pixelds", f"--env.task={task}",
           f"--eval.n_episodes={episodes}", f"--eval.batch_size={min(batch, episodes)}",
           "--eval.use_async_envs=false", f"--output_dir={out_dir}"]  # fmt: skip
    wall, _ = run(cmd, work)
    info = json.loads((out_dir / "eval_info.json").read_text())
    successes = [bool(s) for s in info["per_task"][0]["metrics"]["successes"]]
    return {"command": " ".join(cmd[:1] + [c for c in cmd[1:] if "output_dir" not in c]),
            "pc_success": info["overall"]["pc_success"], "successes": successes, "wall_s": wall}  # fmt: skip


def pixelds_eval(policy: str, task: str, episodes: int, work: Path) -> dict:
    out = work / f"pixelds_eval_{task}.json"
    cmd = [str(BIN / "pixelds"), "eval", policy, "--task", task, "--episodes", str(episodes),
           "--no-reference", "--out", str(out)]  # fmt: skip
    wall, _ = run(cmd, work)
    info = json.loads(out.read_text())["policy"]
    return {"command": " ".join(cmd[:-2]), "pc_success": info["pc_success"],
            "successes": [bool(e["success"]) for e in info["episodes"]],
            "seeds": [e["seed"] for e in info["episodes"]], "wall_s": wall}  # fmt: skip


def compare(policy: str, task: str, episodes: int, work: Path, batch: int) -> dict:
    le = lerobot_eval(policy, task, episodes, work, batch)
    px = pixelds_eval(policy, task, episodes, work)
    same = sum(a == b for a, b in zip(le["successes"], px["successes"], strict=True))
    from pixelds.learning.plotting import wilson

    k = sum(px["successes"])
    lo, hi = (100 * b for b in wilson(k, episodes))
    print(f"== {task}: {policy}")
    print(f"   lerobot-eval  {le['pc_success']:5.1f}%  {le['wall_s']:6.1f} s  {le['command']}")
    print(f"   pixelds eval  {px['pc_success']:5.1f}%  {px['wall_s']:6.1f} s  {px['command']}")
    print(f"   seeds {px['seeds'][0]}-{px['seeds'][-1]}: {same}/{episodes} episodes agree; "
          f"success {k}/{episodes} (95% CI {lo:.1f}-{hi:.1f}%)")  # fmt: skip
    return {"task": task, "policy": policy, "episodes": episodes, "agree": same, "lerobot_eval": le,
            "pixelds_eval": px, "ci": [lo, hi]}  # fmt: skip


def release_flags() -> list[str]:
    """The lerobot-train flags whose names differ between the installed release and 0.4.4."""
    from dataclasses import fields

    from lerobot.configs.default import DatasetConfig
    from lerobot.configs.train import TrainPipelineConfig

    train = {f.name for f in fields(TrainPipelineConfig)}
    flags = ["--env_eval_freq=0" if "env_eval_freq" in train else "--eval_freq=0"]
    if "wandb" in train:  # 0.7 logs to trackio, off by default
        flags.append("--wandb.enable=false")
    if "depth_output_unit" in {f.name for f in fields(DatasetConfig)}:
        # 0.6+ hands depth maps over in millimetres by default; the policy reads metres (and refuses mm).
        flags.append("--dataset.depth_output_unit=m")
    return flags


def lerobot_train(
    dataset: Path, steps: int, batch_size: int, work: Path, task: str, episodes: int, batch: int
) -> dict:
    out_dir = work / "lerobot_train"
    # The train split, as pixelds' recipes use it (LeRobot trains on every episode unless told).
    split = json.loads((dataset / "meta/pixelds.json").read_text())["split"]["train_episodes"]
    cmd = [str(BIN / "lerobot-train"), "--policy.type=pixelds", f"--dataset.repo_id=local/{dataset.name}",
           f"--dataset.episodes=[{','.join(map(str, split))}]",
           f"--dataset.root={dataset.resolve()}", f"--steps={steps}", f"--batch_size={batch_size}",
           "--policy.push_to_hub=false", f"--save_freq={steps}", f"--log_freq={max(1, steps // 10)}",
           "--num_workers=0", *release_flags(), f"--output_dir={out_dir}"]  # fmt: skip
    wall, _ = run(cmd, work)
    ckpt = out_dir / "checkpoints" / f"{steps:06d}" / "pretrained_model"
    print(
        f"== lerobot-train: {steps} steps of batch {batch_size} on the {len(split)} train-split episodes "
        f"in {wall:.0f} s -> {ckpt}"
    )
    result = {"command": " ".join(c for c in cmd if "output_dir" not in c), "wall_s": wall,
              "checkpoint": str(ckpt)}  # fmt: skip
    result["eval"] = compare(str(ckpt), task, episodes, work, batch)
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", default=[], help="run, policy folder or Hub id (repeatable)")
    ap.add_argument("--task", action="append", default=[], help="task of each --policy, in order")
    ap.add_argument("--episodes", type=int, default=100, help="held-out episodes per evaluation")
    ap.add_argument("--batch", type=int, default=50, help="lerobot-eval's vector env size")
    ap.add_argument("--train-dataset", type=Path, help="a pixelds dataset folder for lerobot-train")
    ap.add_argument("--train-task", help="the dataset's task (default: the first --task)")
    ap.add_argument("--train-steps", type=int, default=20)
    ap.add_argument("--train-batch", type=int, default=16)
    ap.add_argument("--out", type=Path, help="write the results as JSON here")
    args = ap.parse_args()
    if len(args.policy) != len(args.task):
        ap.error("give one --task per --policy")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        report = {"python": sys.version.split()[0], "discovery": discovery(work), "evals": []}
        ok = report["discovery"]["policy"] and report["discovery"]["env"]
        for policy, task in zip(args.policy, args.task, strict=True):
            path = Path(policy)
            report["evals"].append(compare(str(path.resolve()) if path.exists() else policy, task,
                                           args.episodes, work, args.batch))  # fmt: skip
            ok &= report["evals"][-1]["agree"] == args.episodes
        if args.train_dataset:
            task = args.train_task or (args.task[0] if args.task else "block_stacking")
            train = lerobot_train(args.train_dataset, args.train_steps, args.train_batch, work, task,
                                  args.episodes, args.batch)  # fmt: skip
            report["train"] = train
            ok &= report["train"]["eval"]["agree"] == report["train"]["eval"]["episodes"]
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.out}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
