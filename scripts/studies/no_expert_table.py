"""Per-seed held-out curves of online runs as a markdown table: success after pretraining (episode 0),
at every evaluation, and at the final 100-episode test, with the largest dip below episode 0 after a
given episode, the expert queries and the wall clock split into pretraining and online.

  python scripts/studies/no_expert_table.py results/no_expert/house_building_4/demos_10 [--after 200]

With --more-seeds, each point is pooled with the same checkpoint's evaluation on further test seeds
(SEED_DIR/curve_more_seeds.csv, written by extend_curve.py); a point with none is marked "(50)" and
left out of the dip.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path


def pooled(run: Path, evals: dict[int, float], counts: dict[int, int], updates: dict[int, int]) -> set[int]:
    """Pool each point with its checkpoint's evaluations on more test seeds, in place; returns the
    episodes pooled."""
    path = run / "curve_more_seeds.csv"
    done = set()
    for r in csv.DictReader(path.open()) if path.is_file() else []:
        e, n = int(r["episode"]), int(r["eval_episodes"])
        if e not in evals:
            continue
        if int(r["updates"]) != updates[e]:
            raise SystemExit(f"{path}: episode {e} was evaluated at {updates[e]} updates, "
                             f"its checkpoint there at {r['updates']}")  # fmt: skip
        evals[e] = (evals[e] * counts[e] + float(r["eval_success"]) * n) / (counts[e] + n)
        counts[e] += n
        done.add(e)
    return done


def seed_row(run: Path, after: int, more_seeds: bool = False) -> tuple[list[int], dict]:
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    scored = [r for r in rows if r.get("eval_success")]
    evals = {int(r["episode"]): float(r["eval_success"]) for r in scored}
    counts = {int(r["episode"]): int(r["eval_episodes"] or 0) for r in scored}
    updates = {int(r["episode"]): int(r["updates"]) for r in scored}
    info = json.loads((run / "eval_info.json").read_text()) if (run / "eval_info.json").is_file() else {}
    kept = pooled(run, evals, counts, updates) if more_seeds else set(evals)
    start = evals.get(0) if 0 in kept else None
    late = [v for e, v in evals.items() if e >= after and e in kept]
    pretrain_s = next(
        (float(r["wall_s"]) for r in rows if r["phase"] == "eval" and r["episode"] == "0"), None
    )
    last = float(rows[-1]["wall_s"]) if rows else None
    return sorted(evals), {
        "seed": run.name, "evals": evals, "counts": counts, "kept": kept, "final": info.get("pc_success"),
        "dip": None if start is None or not late else round(100 * (start - min(late)), 1),
        "queries": (info.get("expert_queries") or {}).get("total") or (rows[-1].get("expert_queries")
                                                                       if rows else None),
        "pretrain_min": None if pretrain_s is None else pretrain_s / 60,
        "total_min": (info.get("wall_s") or last or 0) / 60, "episodes": max(evals, default=0),
    }  # fmt: skip


def point(d: dict, episode: int) -> str:
    if episode not in d["evals"]:
        return "-"
    text = f"{100 * d['evals'][episode]:.0f}%"
    return text if episode in d["kept"] else f"{text} ({d['counts'][episode]})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("arm", type=Path, help="a sweep arm folder holding seed-N run folders")
    ap.add_argument("--after", type=int, default=200, help="dips counted from this online episode on")
    ap.add_argument(
        "--more-seeds",
        action="store_true",
        help="pool each point with the checkpoint's evaluations in curve_more_seeds.csv",
    )
    args = ap.parse_args()
    seeds = sorted(p for p in args.arm.glob("seed-*") if (p / "metrics.csv").is_file())
    data = [seed_row(p, args.after, args.more_seeds) for p in seeds]
    episodes = sorted({e for cols, _ in data for e in cols})
    head = ["seed", *[f"ep {e}" for e in episodes], "final (100)", f"max dip after {args.after}",
            "expert queries", "pretrain min", "total min"]  # fmt: skip
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for _, d in data:
        cells = [d["seed"], *[point(d, e) for e in episodes]]
        cells += [f"{d['final']:.0f}%" if d["final"] is not None else "running",
                  "-" if d["dip"] is None else f"{d['dip']:+.0f} pts" if d["dip"] > 0 else "none",
                  str(d["queries"]), f"{d['pretrain_min']:.0f}" if d["pretrain_min"] else "-",
                  f"{d['total_min']:.0f}"]  # fmt: skip
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
