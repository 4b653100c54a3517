"""Add test seeds to a run's held-out curve: a run evaluates every 100 online episodes on the first 50
test seeds and keeps each network it scored in RUN/curve/; their evaluations on the next 50 go into
SEED_DIR/curve_more_seeds.csv, which `no_expert_table.py --more-seeds` pools with the run's own points
into 100-episode ones.

  python scripts/studies/extend_curve.py results/no_expert/house_building_4/demos_50/seed-0
      # evaluates SEED_DIR/curve/* (or --run RUN's) on test seeds 1000000050-99, one at a time
  python scripts/studies/extend_curve.py SEED_DIR outputs/curve100/d10_s2_ep*.json
      # or records evaluations made elsewhere (`pixelds eval NET --seed-start 1000000050 --episodes 50
      # --no-reference --out F.json`)

The online episode of each evaluation is read from its network's name (ckpt-<updates>-<episode>).
Evaluations are kept beside each curve network (eval_seeds_<first>-<last>.json), so a rerun after a
kill goes on where it stopped.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import re
from pathlib import Path

FIELDS = ["episode", "updates", "seed_start", "eval_episodes", "eval_success", "checkpoint"]


def row(path: Path) -> dict:
    info = json.loads(path.read_text())
    found = re.search(r"ckpt-(\d+)-(\d+)", info["checkpoint"])
    if found is None:
        raise SystemExit(f"{path}: checkpoint {info['checkpoint']!r} has no ckpt-<updates>-<episode> name")
    return {"episode": int(found[2]), "updates": int(found[1]), "seed_start": info["seed_start"],
            "eval_episodes": info["n_episodes"], "eval_success": round(info["pc_success"] / 100, 4),
            "checkpoint": found[0]}  # fmt: skip


def evaluate_curve(run: Path, seed_start: int, episodes: int) -> list[Path]:
    """``pixelds eval`` of every network in RUN/curve/ on the given test seeds (done ones skipped)."""
    from pixelds.cli.main import main as cli_main

    nets = sorted(p for p in (run / "curve").glob("ckpt-*") if (p / "model.safetensors").is_file())
    if not nets:
        raise SystemExit(f"{run}/curve: no curve networks (runs before the trainer kept them have none)")
    out = []
    for i, net in enumerate(nets, 1):
        path = net / f"eval_seeds_{seed_start}-{seed_start + episodes - 1}.json"
        if not path.is_file():  # in this process: torch and the simulator load once for the whole curve
            args = ["eval", str(net), "--episodes", str(episodes), "--seed-start", str(seed_start),
                    "--no-reference", "--out", str(path)]  # fmt: skip
            with contextlib.redirect_stdout(io.StringIO()):
                if cli_main(args) != 0:
                    raise SystemExit(f"{net}: pixelds eval failed (its error is above)")
        print(f"[{i}/{len(nets)}] {net.name}: {json.loads(path.read_text())['pc_success']:.0f}%", flush=True)
        out.append(path)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("seed_dir", type=Path, help="a committed run folder (metrics.csv)")
    ap.add_argument("evals", type=Path, nargs="*", help="pixelds eval JSON files of its curve's networks")
    ap.add_argument("--run", type=Path, help="the run folder holding curve/ (default: SEED_DIR)")
    ap.add_argument("--seed-start", type=int, default=1000000050, help="first test seed (%(default)s)")
    ap.add_argument("--episodes", type=int, default=50, help="test seeds per network (%(default)s)")
    args = ap.parse_args()
    if not (args.seed_dir / "metrics.csv").is_file():
        raise SystemExit(f"{args.seed_dir}: no metrics.csv, not a run folder")
    evals = args.evals or evaluate_curve(args.run or args.seed_dir, args.seed_start, args.episodes)
    rows = sorted((row(p) for p in evals), key=lambda r: r["episode"])
    if len({(r["episode"], r["seed_start"]) for r in rows}) < len(rows):
        raise SystemExit("two evaluations of the same episode on the same seeds")
    out = args.seed_dir / "curve_more_seeds.csv"
    with out.open("w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    print(f"{out}: {len(rows)} evaluations, episodes {', '.join(str(r['episode']) for r in rows)}")


if __name__ == "__main__":
    main()
