"""Run a recipe over seeds and over its listed variants, locally (K runs at a time) or on Ray. Each run
goes to OUT/VARIANT/seed-N; finished runs are skipped, killed ones resumed. Then: pixelds plot OUT."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from pixelds.errors import PixeldsError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("recipe", help="YAML recipe file, or a packaged recipe's name (pixelds recipes)")
    p.add_argument(
        "overrides", nargs="*", metavar="KEY.PATH=VALUE", help="recipe overrides, applied to every run"
    )
    p.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: the recipe's seeds)")
    p.add_argument("--variants", nargs="*", default=None, help="only these variants")
    p.add_argument("--parallel", type=int, default=1, help="runs at a time on this machine (default: 1)")
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local: --parallel training processes here; ray: one Ray task per run (default: %(default)s)",
    )
    p.add_argument("--address", default=None, help="Ray cluster address (run folders on a shared filesystem)")
    p.add_argument("--out", default=None, help="sweep folder (default: runs/RECIPE_NAME)")


def _status(out: Path) -> str:
    if (out / "eval_info.json").is_file():
        return "done"
    return "partial" if (out / "config.yaml").is_file() else "new"


def _log_path(out_root: Path, run) -> Path:
    """Each run's output, beside (not inside) its run folder."""
    return out_root / "logs" / f"{run.variant}-seed-{run.seed}.log"


def _train_cmd(args, run) -> list[str]:
    cmd = [sys.executable, "-m", "pixelds.cli.main", "train", args.recipe, *args.overrides, "--seed",
           str(run.seed), "--out", str(run.out), "--quiet"]  # fmt: skip
    if run.variant != "base":
        cmd += ["--variant", run.variant]
    if _status(run.out) == "partial":
        cmd.append("--resume")
    return cmd


def _ray_train(recipe: str, overrides: list[str], variant: str | None, seed: int, out: str) -> dict:
    from pixelds.learning.recipes import load_recipe, resolve
    from pixelds.learning.trainer import train

    cfg = resolve(load_recipe(recipe, overrides), variant, seed)
    res = train(cfg, out, resume=(Path(out) / "config.yaml").is_file(), progress=False)
    return {"pc_success": res.get("pc_success")}


def run(args: argparse.Namespace) -> int:
    from pixelds.learning.recipes import load_recipe, plan_runs, shadowed_overrides

    for flag, value in (("--seeds", args.seeds), ("--parallel", args.parallel)):
        if value is not None and value < 1:
            raise ValueError(f"{flag} must be at least 1, got {value}")
    data = load_recipe(args.recipe, args.overrides)
    out_root = Path(args.out or Path("runs") / data.get("name", Path(args.recipe).stem))
    seeds = list(range(args.seeds)) if args.seeds is not None else None
    runs = plan_runs(data, out_root, seeds)
    if args.variants is not None:
        unknown = set(args.variants) - {r.variant for r in runs}
        if unknown:
            known = ", ".join(sorted({r.variant for r in runs if r.variant})) or "none"
            raise ValueError(f"unknown variants: {', '.join(sorted(unknown))}; the recipe has: {known}")
        runs = [r for r in runs if r.variant in args.variants]
    for variant in sorted({r.variant for r in runs}):
        for note in shadowed_overrides(data, variant, args.overrides):
            print(note, file=sys.stderr)
    # Seed-major: every variant's seed 0 before any seed 1, so a sweep stopped early still compares them all.
    runs.sort(key=lambda r: r.seed)
    # A finished folder made by another config (the recipe changed since) must not pass for this one's result.
    from pixelds.learning.run_dir import RunDir

    stale = [r for r in runs if _status(r.out) == "done" and not RunDir(r.out).belongs_to(r.config)]
    if stale:
        raise PixeldsError(
            f"{stale[0].out} holds a finished run of another config"
            + (f" (and {len(stale) - 1} more)" if len(stale) > 1 else "")
            + "; choose another --out or move them away"
        )
    relabelled = sum(RunDir(r.out).relabel(r.config.name) for r in runs if _status(r.out) == "done")
    if relabelled:
        these = "1 finished run takes" if relabelled == 1 else f"{relabelled} finished runs take"
        print(f"{these} the recipe's current run names")
    todo = [r for r in runs if _status(r.out) != "done"]
    print(f"{len(runs)} runs ({len(runs) - len(todo)} already done) -> {out_root}")
    # Datasets shared by several runs are made once, here, rather than raced for by the runs.
    from pixelds.learning.datasets import prepare_datasets

    made: set[tuple] = set()
    for r in todo:
        key = tuple(d.path for d in r.config.datasets)
        if key not in made:
            prepare_datasets(r.config)
            made.add(key)
    failed = []
    if args.backend == "ray":
        import ray

        if not ray.is_initialized():
            ray.init(address=args.address, ignore_reinit_error=True, log_to_driver=False)
        task = ray.remote(num_cpus=1)(_ray_train)
        refs = {task.remote(args.recipe, args.overrides, None if r.variant == "base" else r.variant, r.seed,
                            str(r.out)): r for r in todo}  # fmt: skip
        for ref, r in refs.items():
            try:
                ray.get(ref)
                print(f"  done  {r.variant} seed {r.seed}")
            except Exception as exc:  # noqa: BLE001 - report every failed run, keep the others
                failed.append(r)
                print(f"  FAIL  {r.variant} seed {r.seed}: {exc}")
    else:
        env = dict(os.environ)
        threads = max(1, (os.cpu_count() or 1) // max(1, args.parallel))
        env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
        pending = list(todo)
        active: list[tuple[subprocess.Popen, object, object]] = []
        previous = signal.signal(signal.SIGTERM, _interrupt)
        try:
            _run_local(args, out_root, env, pending, active, failed)
        except KeyboardInterrupt:
            # Stopping the sweep stops its runs (each resumes from its last checkpoint on the next sweep)
            # rather than leaving them to run on beside a restarted sweep.
            for proc, _, _ in active:
                proc.terminate()
            for proc, _, log in active:
                proc.wait()
                log.close()
            print(f"stopped: {len(active)} runs interrupted; rerun the same command to resume them")
            return 130
        finally:
            signal.signal(signal.SIGTERM, previous)  # a caller's own handler (main() called in-process)
    print(f"finished: {len(todo) - len(failed)} ok, {len(failed)} failed; plot with: pixelds plot {out_root}")
    return 1 if failed else 0


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _run_local(args, out_root: Path, env: dict, pending: list, active: list, failed: list) -> None:
    """Start runs as slots free up until every run has ended; failed ones are appended to ``failed``."""
    while pending or active:
        while pending and len(active) < max(1, args.parallel):
            r = pending.pop(0)
            log_path = _log_path(out_root, r)
            log_path.parent.mkdir(parents=True, exist_ok=True)
            log = open(log_path, "a")  # noqa: SIM115 - closed when the run ends
            active.append((subprocess.Popen(_train_cmd(args, r), env=env, stdout=log, stderr=log), r, log))
        time.sleep(1.0)
        for item in list(active):
            proc, r, log = item
            if proc.poll() is not None:
                log.close()
                active.remove(item)
                ok = proc.returncode == 0
                if not ok:
                    failed.append(r)
                print(f"  {'done' if ok else 'FAIL'}  {r.variant} seed {r.seed}"
                      + ("" if ok else f" (see {_log_path(out_root, r)})"))  # fmt: skip
