"""How often DAgger's labels swap a working action for another: from a checkpoint's replay buffer.

    python scripts/studies/dagger_label_conflicts.py RUN [--checkpoint ckpt-...-0000600]

Reads the online states of ``buffer.npz`` (the network's own steps, with the expert's label and tau*
before and after) and prints, for picks and places, the share of steps that lowered tau* by one (the
network's action was optimal) and, of those, the share whose stored label lies more than ``--px``
pixels from the action taken: a label that teaches another optimal action in place of one that worked.
With ``online.keep_optimal_actions`` such labels are the action itself, so the share reads 0.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def conflicts(buffer: Path, px: int) -> dict[str, tuple[int, float, float]]:
    """Per kind of step (all, pick, place): (online steps, share optimal, share of optimal relabelled)."""
    z = np.load(buffer)
    online = ~z["is_expert"] & z["has_transition"]
    tau, tau_next = z["tau"].astype(int), z["tau_next"].astype(int)
    optimal = online & (tau_next == tau - 1)
    far = np.abs(z["action"][:, :2].astype(int) - z["expert_action"][:, :2].astype(int)).max(axis=1) > px
    out = {}
    for name, kind in (("all", np.ones_like(online)), ("pick", ~z["holding"]), ("place", z["holding"])):
        steps, opt = online & kind, optimal & kind
        out[name] = (int(steps.sum()), opt.sum() / max(steps.sum(), 1), (opt & far).sum() / max(opt.sum(), 1))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path, help="a run folder")
    parser.add_argument("--checkpoint", help="a folder under RUN/checkpoints (default: the latest)")
    parser.add_argument("--px", type=int, default=3, help="a label farther than this is another action")
    args = parser.parse_args()
    from pixelds.errors import PixeldsError
    from pixelds.learning.run_dir import RunDir

    run = RunDir(args.run)
    try:  # the newest intact checkpoint, as a resume would take it
        folder = run.checkpoints / args.checkpoint if args.checkpoint else run.latest_checkpoint(require=())
    except PixeldsError as e:
        raise SystemExit(f"error: {e}") from None
    if folder is None or not (folder / "buffer.npz").is_file():
        raise SystemExit(f"error: no checkpoint buffer in {folder or run.checkpoints} (kept since 64a662e)")
    buffer = folder / "buffer.npz"
    print(folder)
    print(f"{'steps':>6} {'online':>7} {'optimal':>8} {'optimal, label elsewhere':>25}")
    for name, (n, opt, far) in conflicts(buffer, args.px).items():
        print(f"{name:>6} {n:>7} {opt:>8.1%} {far:>25.1%}")


if __name__ == "__main__":
    main()
