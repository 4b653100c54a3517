"""Online training throughput: env steps/s and updates/s with 1 and 2 simulator processes, and the
replay buffer's memory per transition.

    python scripts/bench/bench_train.py                       # block_stacking, unet, ~3 minutes
    python scripts/bench/bench_train.py --arch fcn_dynamic_pyramid --episodes 10

Each configuration runs the real trainer (pre-fill from a small generated dataset, then online
episodes) and reads the rates off metrics.csv between the first and the last online episode, so
start-up and the final evaluation are not counted. ``updates_per_step=0`` measures collection alone.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import tempfile
from pathlib import Path

from pixelds.data.generate import generate
from pixelds.data.spec import GenerationSpec
from pixelds.learning.buffer import ReplayBuffer
from pixelds.learning.config import TrainConfig
from pixelds.learning.trainer import train
from pixelds.typed_config import from_dict


def rates(run: Path) -> tuple[float, float]:
    rows = [r for r in csv.DictReader((run / "metrics.csv").open()) if r["phase"] == "online"]
    a, b = rows[0], rows[-1]
    dt = float(b["wall_s"]) - float(a["wall_s"])
    return (int(b["env_steps"]) - int(a["env_steps"])) / dt, (int(b["updates"]) - int(a["updates"])) / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="block_stacking")
    ap.add_argument("--arch", default="unet")
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--algo", default="adet_qstar")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="pixelds-bench-train-"))
    data = tmp / "data"
    generate(GenerationSpec(task=args.task), 20, data, workers=2, progress=False)
    print(f"{args.task}, {args.arch}, {args.algo}, {args.episodes} online episodes per row")
    print(f"{'workers':>7} {'updates/step':>12} {'env steps/s':>11} {'updates/s':>9}")
    for workers, ups in ((1, 0.0), (2, 0.0), (1, 1.0), (2, 1.0)):
        cfg = from_dict(
            TrainConfig,
            {
                "name": "bench",
                "task": args.task,
                "network": {"arch": args.arch},
                "algo": {"name": args.algo},
                "datasets": [{"path": str(data)}],
                "online": {"episodes": args.episodes, "workers": workers, "updates_per_step": ups},
                "eval": {"final_episodes": 0},
                "checkpoint_every": 0,
            },
        )
        run = tmp / f"run-{workers}-{ups}"
        train(cfg, run, progress=False)
        steps, updates = rates(run)
        print(f"{workers:7d} {ups:12.1f} {steps:11.1f} {updates:9.1f}", flush=True)
        shutil.rmtree(run, ignore_errors=True)
    buf = ReplayBuffer(capacity=100_000)
    print(
        f"replay buffer: {buf.bytes_per_transition():.0f} bytes per transition at 90 x 90, "
        f"{buf.nbytes / 2**30:.2f} GiB for 100k transitions"
    )
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
