"""Learning curves and result tables from run folders (like thesis Fig. 4.2).

Runs are grouped by their config ``name`` (a sweep names them ``recipe-variant``), so seeds of one
arm average together. Curves show success against episodes: the training success in a moving window,
or the held-out evaluations (``--metric eval``), as the mean over seeds with a band of one standard
error; the expert's held-out level is a dashed line. Runs without an online phase (pure imitation) have
no such curve; ``--metric loss`` draws their training loss against updates instead, and ``--metric
select`` the success on the selection seeds (``eval.valid_episodes``) against updates. The table gives each
arm's final held-out success with a 95% Wilson interval over all its evaluation episodes.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml


@dataclass
class RunResult:
    root: Path
    name: str
    seed: int
    episodes: np.ndarray  # online episode index per row
    train_success: np.ndarray
    eval_points: list[tuple[int, float]] = field(default_factory=list)
    pretrain_eval: float | None = None
    final: dict | None = None  # eval_info.json
    loss_updates: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    loss: np.ndarray = field(default_factory=lambda: np.zeros(0))  # training loss logged at those updates
    select_points: list[tuple[int, float]] = field(default_factory=list)  # (updates, selection-seed success)
    eval_queries: dict[int, int] = field(default_factory=dict)  # online episode -> expert queries by then

    def query_points(self) -> list[tuple[int, float]]:
        """(expert queries, held-out success) at each evaluation during training, then at the final one."""
        points = [(self.eval_queries[e], s) for e, s in self.eval_points if e in self.eval_queries]
        queries = (self.final or {}).get("expert_queries", {}).get("total")
        if queries is None and self.final and not (self.final.get("state") or {}).get("episode"):
            queries = (self.final.get("prefill") or {}).get("transitions")  # no online phase: the demos
        if queries is not None and self.final.get("n_episodes"):
            points.append((int(queries), self.final["pc_success"] / 100))
        return points


def find_runs(paths: list[str | Path]) -> list[Path]:
    """The run folders (those with a ``metrics.csv``) that ``paths`` are or hold; every path must give one."""
    out = []
    for p in map(Path, paths):
        if not p.is_dir():
            raise ValueError(f"{p} is not a folder")
        found = [p] if (p / "metrics.csv").is_file() else sorted(q.parent for q in p.rglob("metrics.csv"))
        if not found:
            # A run that ends with neither updates nor online episodes logs no metrics row.
            raise ValueError(f"no run folders (with metrics.csv) under {p}")
        out += found
    return out


def load_run(root: Path) -> RunResult:
    cfg = yaml.safe_load((root / "config.yaml").read_text()) if (root / "config.yaml").is_file() else {}
    rows = list(csv.DictReader((root / "metrics.csv").open()))
    online = [r for r in rows if r["phase"] == "online"]
    eps = np.array([int(r["episode"]) for r in online], dtype=np.int64)
    succ = np.array([float(r["train_success"] or 0) for r in online])
    evals = [(int(r["episode"]), float(r["eval_success"])) for r in rows if r.get("eval_success")]
    queries = {int(r["episode"]): int(r["expert_queries"]) for r in rows
               if r.get("eval_success") and r.get("expert_queries")}  # fmt: skip
    final = json.loads((root / "eval_info.json").read_text()) if (root / "eval_info.json").is_file() else None
    logged = [r for r in rows if r.get("loss")]
    scored = [r for r in rows if r.get("valid_success")]
    return RunResult(
        root, cfg.get("name", root.name), int(cfg.get("seed", 0)), eps, succ, evals, None, final,
        loss_updates=np.array([int(r["updates"]) for r in logged], dtype=np.int64),
        loss=np.array([float(r["loss"]) for r in logged]),
        select_points=[(int(r["updates"]), float(r["valid_success"])) for r in scored],
        eval_queries=queries,
    )  # fmt: skip


METRICS = ("eval", "train", "loss", "select")
X_AXES = ("episodes", "expert_queries")


def query_curve(runs: list[RunResult]) -> tuple[np.ndarray, np.ndarray] | None:
    """Held-out success against the expert queries used: the k-th evaluation of every seed (same
    schedule) at the seeds' mean query count, the final evaluation last; a pure-imitation run is one
    point, its demonstration states."""
    points = [r.query_points() for r in runs]
    k = min(len(p) for p in points)
    if k == 0:
        return None
    xs = np.array([np.mean([p[i][0] for p in points]) for i in range(k)])
    return xs, np.array([[p[i][1] for i in range(k)] for p in points], dtype=float)


def curve(
    runs: list[RunResult], metric: str, window: int = 100, x: str = "episodes"
) -> tuple[np.ndarray, np.ndarray] | None:
    """One arm's curve: x values and a (seeds, x) array of y values (NaN where a seed has none), or None.

    eval: held-out success at each evaluation point; train: training success in a moving window over
    online episodes, up to the shortest seed; loss: training loss against updates, each seed
    interpolated onto the first seed's logged updates, up to the shortest seed; select: selection-seed
    success at each scored network's updates. ``x="expert_queries"`` puts held-out success against the
    expert queries used instead (:func:`query_curve`).
    """
    if x == "expert_queries":
        if metric != "eval":
            raise ValueError("the expert-queries axis is for held-out evaluations (--metric eval)")
        return query_curve(runs)
    if metric in ("eval", "select"):
        points = [r.eval_points if metric == "eval" else r.select_points for r in runs]
        xs = sorted({x for p in points for x, _ in p})
        if not xs:
            return None
        ys = [[dict(p).get(x, np.nan) for x in xs] for p in points]
        return np.array(xs), np.array(ys, dtype=float)
    if metric == "train":
        horizon = min(int(r.episodes.max(initial=0)) for r in runs)
        if horizon == 0:
            return None
        ys = np.array([moving_average(r.train_success, window)[:horizon] for r in runs])
        return np.arange(1, horizon + 1), ys
    if metric == "loss":
        if any(len(r.loss) == 0 for r in runs):
            return None
        horizon = min(int(r.loss_updates[-1]) for r in runs)
        xs = runs[0].loss_updates[runs[0].loss_updates <= horizon]
        return xs, np.array([np.interp(xs, r.loss_updates, r.loss) for r in runs])
    raise ValueError(f"unknown metric {metric!r}; one of {', '.join(METRICS)}")


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    if len(x) == 0:
        return x
    c = np.cumsum(np.insert(x.astype(np.float64), 0, 0.0))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return (0.0, 0.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def group_runs(runs: list[RunResult]) -> dict[str, list[RunResult]]:
    groups: dict[str, list[RunResult]] = {}
    for r in runs:
        groups.setdefault(r.name, []).append(r)
    return groups


def results_table(groups: dict[str, list[RunResult]]) -> list[dict]:
    table = []
    for name, runs in groups.items():
        finals = [r.final for r in runs if r.final and r.final.get("n_episodes")]
        n = sum(f["n_episodes"] for f in finals)
        k = sum(sum(e["success"] for e in f["episodes"]) for f in finals)
        lo, hi = wilson(k, n)
        per_seed = [f["pc_success"] for f in finals]
        # Runs that report their best network on the selection seeds also give the last one's score.
        last = [f["selection"]["last_pc_success"] if f.get("selection") else None for f in finals]
        expert = [f["expert"]["pc_success"] for f in finals if isinstance(f.get("expert"), dict)]
        table.append({
            "name": name, "seeds": len(runs), "finished": len(finals), "episodes": n,
            "success": k / n if n else float("nan"),
            "ci95": (lo, hi), "per_seed": per_seed, "last_per_seed": last,
            "online_episodes": max(int(r.episodes.max(initial=0)) for r in runs),
            "expert": float(np.mean(expert)) / 100 if expert else None,
        })  # fmt: skip
    return table


def format_table(table: list[dict]) -> str:
    lines = [
        "| run | seeds | online episodes | held-out success | 95% CI | per seed | expert |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in table:
        last = t.get("last_per_seed") or [None] * len(t["per_seed"])
        per = ", ".join(
            f"{p:.0f}%" + ("" if q is None else f" (last {q:.0f}%)")
            for p, q in zip(t["per_seed"], last, strict=True)
        )
        exp = f"{t['expert']:.0%}" if t["expert"] is not None else "-"
        # Unfinished runs (killed, still going) have curves but no final evaluation: say so.
        seeds = str(t["seeds"])
        if t["finished"] != t["seeds"]:
            seeds = f"{t['finished']} of {t['seeds']} finished"
        if t["episodes"]:
            success = f"{t['success']:.1%} ({t['episodes']} episodes)"
            ci = f"{t['ci95'][0]:.1%}-{t['ci95'][1]:.1%}"
        else:
            success, ci = "- (no final evaluation yet)", "-"
        lines.append(f"| {t['name']} | {seeds} | {t['online_episodes']} | {success} | {ci} | {per} | {exp} |")
    return "\n".join(lines)


def default_metric(groups: dict[str, list[RunResult]]) -> str:
    """``eval`` where any arm has held-out evaluation points, else ``loss`` (pure imitation runs)."""
    return "eval" if any(curve(runs, "eval") is not None for runs in groups.values()) else "loss"


def legend_labels(names: list[str]) -> dict[str, str]:
    """Arm names without the ``recipe-`` prefix they all share (a sweep's ``thesis_cpu-4.3-task-dqn``
    becomes ``dqn``), so a seven-arm legend stays readable; the full names stay in the table."""
    if len(names) < 2:
        return {n: n for n in names}
    prefix = os.path.commonprefix(names)
    prefix = prefix[: prefix.rfind("-") + 1]  # cut at a name boundary, never inside a word
    if not prefix or any(n == prefix for n in names):
        return {n: n for n in names}
    return {n: n[len(prefix) :] for n in names}


def plot_curves(
    groups: dict[str, list[RunResult]],
    out: Path,
    metric: str = "eval",
    window: int = 100,
    title: str = "",
    x: str = "episodes",
    per_seed: bool = False,
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    labels = legend_labels(list(groups))
    expert_levels = []
    drawn = 0
    for name, runs in groups.items():
        c = curve(runs, metric, window, x)
        if c is None:
            continue
        xs, ys = c
        drawn += 1
        mean = np.nanmean(ys, axis=0)
        n = np.sum(~np.isnan(ys), axis=0)
        se = (
            np.nanstd(ys, axis=0, ddof=1) / np.sqrt(np.maximum(n, 1))
            if len(runs) > 1
            else np.zeros_like(mean)
        )
        line = ax.plot(
            xs,
            mean,
            label=f"{labels[name]} ({len(runs)} seed{'s' if len(runs) > 1 else ''})",
            marker="o" if metric in ("eval", "select") else None,
            ms=3,
        )[0]
        ax.fill_between(xs, mean - se, mean + se, color=line.get_color(), alpha=0.2, lw=0)
        if per_seed and len(runs) > 1:
            for y in ys:
                ax.plot(xs, y, color=line.get_color(), lw=0.7, ls=":", alpha=0.8)
        expert_levels += [r.final["expert"]["pc_success"] / 100 for r in runs
                          if r.final and isinstance(r.final.get("expert"), dict)]  # fmt: skip
    if not drawn:
        plt.close(fig)
        hint = (
            " (selection scores need eval.valid_episodes > 0)"
            if metric == "select"
            else " (pure imitation has no online phase: try --metric loss)"
            if metric != "loss"
            else ""
        )
        raise ValueError(f"nothing to draw for --metric {metric} in these runs{hint}")
    if metric == "loss":
        ax.set_xlabel("updates")
        ax.set_ylabel("training loss")
        ax.set_yscale("log")
    elif metric == "select":
        ax.set_xlabel("updates")
        ax.set_ylabel("success on the selection seeds")
        ax.set_ylim(-0.02, 1.02)
    else:
        if expert_levels:
            ax.axhline(float(np.mean(expert_levels)), color="k", ls="--", lw=1, label="expert")
        ax.set_xlabel("online episodes")
        if x == "expert_queries":
            ax.set_xlabel("expert queries (states whose expert action or tau* training used)")
            ax.set_xscale("log")
        train_label = f"training success ({window}-episode window)"
        ax.set_ylabel("held-out success" if metric == "eval" else train_label)
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if drawn > 4:  # many arms (thesis Fig. 4.2 has seven): beside the axes, where no curve runs
        fig.set_size_inches(8.6, 4.2)  # the axes keep their width
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    else:
        ax.legend(fontsize=8, loc="upper right" if metric == "loss" else "lower right")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out
