"""Add test seeds to a run's held-out curve: a run evaluates every 100 online episodes on the first 50
test seeds; evaluations of its kept checkpoints on the next 50 (`pixelds eval CKPT --seed-start
1000000050 --episodes 50 --out F.json`) go into SEED_DIR/curve_more_seeds.csv, which
`no_expert_table.py --more-seeds` pools with the run's own points into 100-episode ones.

  python scripts/studies/extend_curve.py results/no_expert/house_building_4/demos_10/seed-2 \
      outputs/curve100/d10_s2_ep*.json

The online episode of each evaluation is read from its checkpoint's name (ckpt-<updates>-<episode>).
"""

from __future__ import annotations

import argparse
import csv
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("seed_dir", type=Path, help="a committed run folder (metrics.csv)")
    ap.add_argument("evals", type=Path, nargs="+", help="pixelds eval JSON files of its checkpoints")
    args = ap.parse_args()
    if not (args.seed_dir / "metrics.csv").is_file():
        raise SystemExit(f"{args.seed_dir}: no metrics.csv, not a run folder")
    rows = sorted((row(p) for p in args.evals), key=lambda r: r["episode"])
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
