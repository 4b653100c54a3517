"""Record what a set of short training runs computes, to show that a refactor changed nothing.

Runs the quickstart recipe (seed 0, its 50-episode dataset generated afresh) and one short run per
algorithm family (bc with SE(2) copies, re-layout, per-batch transforms and the stage head; dagger;
adet_qstar with selection; dqn; sdqfd) on a small block_stacking dataset, and writes every dataset's
content digest and every run's held-out episode outcomes (seed, success, steps, return) to one JSON file.
Run it on two commits and compare:

    python scripts/check/same_outcomes.py --out before.json          # on the old commit
    python scripts/check/same_outcomes.py --out after.json           # on the new one
    python scripts/check/same_outcomes.py --compare before.json after.json

About 8 minutes alone on a 2-core CPU (the quickstart is most of it); ``--skip-quickstart`` leaves it out.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

# One torch thread: outcomes must not depend on how many threads a reduction was split over.
SHORT = {
    "task": "block_stacking",
    "env": {"num_cubes": 3},
    "threads": 1,
    "network": {"arch": "unet", "unet_channels": 8},
    "algo": {"lr": 1e-3},
    "pretrain": {"updates": 40, "checkpoint_every": 20},
    "online": {"episodes": 6, "workers": 1, "eps_episodes": 6, "updates_per_step": 0.5},
    "eval": {"every": 3, "episodes": 3, "final_episodes": 10},
    "checkpoint_every": 3,
}
FAMILIES = {
    "bc": {
        "network": {"arch": "equi_unet", "unet_channels": 16, "unet_depth": 2, "stage_head": True},
        "algo": {"name": "bc", "lr": 1e-3, "stage_weight": 0.1},
        "augment": {"copies": 2, "per_batch": True, "relayout": 0.5},
        "online": {"episodes": 0},
        "eval": {"every": 0, "final_episodes": 10},
    },
    "dagger": {"algo": {"name": "dagger", "lr": 1e-3}, "pretrain": {"algo": "bc"}},
    "adet_qstar": {
        "algo": {"name": "adet_qstar", "lr": 1e-3},
        "online": {"eps_start": 0.3},
        "eval": {"valid_episodes": 3},
    },
    "dqn": {"algo": {"name": "dqn", "lr": 1e-3}, "online": {"expert_access": False, "exploration": "noise"}},
    "sdqfd": {"algo": {"name": "sdqfd", "lr": 1e-3}, "online": {"expert_access": False}},
}


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _digest(dataset: Path) -> str:
    return json.loads((dataset / "meta/pixelds.json").read_text())["digest"]["value"]


def _outcomes(result: dict) -> dict:
    keep = ("seed", "success", "steps", "return", "discounted_return")
    episodes = [{k: ep[k] for k in keep if k in ep} for ep in result["episodes"]]
    return {"pc_success": result["pc_success"], "episodes": episodes, "selection": result.get("selection")}


def _comparable(run: dict) -> dict:
    """A run's record without where it happened to be written (a temporary folder)."""
    selection = dict(run.get("selection") or {})
    if "last_checkpoint" in selection:
        selection["last_checkpoint"] = Path(selection["last_checkpoint"]).name
    return {**run, "selection": selection or None}


def record(out: Path, skip_quickstart: bool) -> None:
    import yaml

    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec
    from pixelds.learning.config import TrainConfig
    from pixelds.learning.trainer import train
    from pixelds.typed_config import from_dict

    report: dict = {"datasets": {}, "runs": {}, "seconds": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        small = tmp / "bs3"
        generate(
            GenerationSpec(task="block_stacking", env={"num_cubes": 3}), 8, small, workers=1, progress=False
        )
        report["datasets"]["block_stacking_3cubes_8"] = _digest(small)
        for name, over in FAMILIES.items():
            cfg = _merge(_merge(SHORT, {"name": name, "datasets": [{"path": str(small)}]}), over)
            t0 = time.perf_counter()
            result = train(from_dict(TrainConfig, cfg), tmp / name, progress=False)
            report["seconds"][name] = round(time.perf_counter() - t0, 1)
            report["runs"][name] = _outcomes(result)
            print(f"{name}: {result['pc_success']:.0f}% in {report['seconds'][name]} s", flush=True)
        if not skip_quickstart:
            root = Path(__file__).resolve().parents[2]
            cfg = yaml.safe_load((root / "recipes/quickstart.yaml").read_text())
            cfg["datasets"][0]["path"] = str(tmp / "quickstart_data")
            cfg["threads"] = 1
            t0 = time.perf_counter()
            result = train(from_dict(TrainConfig, cfg), tmp / "quickstart", progress=False)
            report["seconds"]["quickstart"] = round(time.perf_counter() - t0, 1)
            report["datasets"]["quickstart_block_stacking"] = _digest(tmp / "quickstart_data")
            report["runs"]["quickstart"] = _outcomes(result)
            print(
                f"quickstart: {result['pc_success']:.0f}% in {report['seconds']['quickstart']} s", flush=True
            )
    out.write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {out}")


def compare(a: Path, b: Path) -> int:
    before, after = json.loads(a.read_text()), json.loads(b.read_text())
    same = True
    for kind in ("datasets", "runs"):
        for name in sorted(set(before[kind]) | set(after[kind])):
            x, y = before[kind].get(name), after[kind].get(name)
            if x is None or y is None:
                same = False
                print(f"DIFF  {kind[:-1]} {name}: only in {'AFTER' if x is None else 'BEFORE'}")
                continue
            if kind == "runs":
                x, y = _comparable(x), _comparable(y)
                n = len(x["episodes"])
                agree = sum(e == f for e, f in zip(x["episodes"], y["episodes"], strict=False))
                ok = x == y
                line = f"{x['pc_success']:.0f}% / {y['pc_success']:.0f}%, {agree} of {n} episodes identical"
            else:
                ok = x == y
                line = f"digest {x}" if ok else f"digest {x} != {y}"
            same &= ok
            print(f"{'SAME' if ok else 'DIFF'}  {kind[:-1]} {name}: {line}")
    print("identical" if same else "NOT identical")
    return 0 if same else 1


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, help="write the record here")
    p.add_argument("--skip-quickstart", action="store_true", help="only the short runs (about 2 minutes)")
    p.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"), help="compare two records")
    args = p.parse_args()
    if args.compare:
        return compare(*args.compare)
    if not args.out:
        p.error("--out or --compare is required")
    record(args.out, args.skip_quickstart)
    return 0


if __name__ == "__main__":
    sys.exit(main())
