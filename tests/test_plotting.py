"""pixelds plot on hand-written run folders: which curve each kind of run gets, and what the table says."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from pixelds.cli.main import main
from pixelds.learning.plotting import curve, default_metric, group_runs, legend_labels, load_run

COLUMNS = ["phase", "episode", "env_steps", "updates", "train_success", "loss", "eval_success"]
COLUMNS += ["valid_success", "wall_s"]


def _run(root, name, seed, rows, successes):
    root.mkdir(parents=True)
    (root / "config.yaml").write_text(yaml.safe_dump({"name": name, "seed": seed}))
    with (root / "metrics.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in COLUMNS})
    episodes = [{"success": bool(s)} for s in successes]
    info = {"n_episodes": len(episodes), "pc_success": 100 * float(np.mean(successes)), "episodes": episodes}
    (root / "eval_info.json").write_text(json.dumps(info))
    return root


def _imitation(tmp_path, seed, losses, updates, successes):
    rows = [{"phase": "pretrain", "episode": 0, "updates": u, "loss": v}
            for u, v in zip(updates, losses, strict=True)]  # fmt: skip
    return _run(tmp_path / f"bc/seed-{seed}", "imitation-x", seed, rows, successes)


def test_pure_imitation_runs_plot_their_loss_and_eval_refuses_them(tmp_path, capsys):
    _imitation(tmp_path, 0, [4.0, 2.0, 1.0], [10, 20, 30], [1, 1, 0, 1])
    _imitation(tmp_path, 1, [8.0, 4.0, 2.0, 1.5], [10, 20, 30, 40], [1, 0, 0, 1])
    groups = group_runs([load_run(p) for p in sorted(tmp_path.glob("bc/seed-*"))])
    assert default_metric(groups) == "loss" and curve(groups["imitation-x"], "eval") is None
    xs, ys = curve(groups["imitation-x"], "loss")
    assert xs.tolist() == [10, 20, 30]  # up to the shorter seed
    assert ys.tolist() == [[4.0, 2.0, 1.0], [8.0, 4.0, 2.0]]

    png = tmp_path / "bc.png"
    assert main(["plot", str(tmp_path / "bc"), "--out", str(png)]) == 0
    out = capsys.readouterr().out
    assert "drawing the training loss" in out and png.stat().st_size > 5000
    assert "| imitation-x | 2 | 0 | 62.5% (8 episodes) |" in png.with_suffix(".table.md").read_text()

    assert main(["plot", str(tmp_path / "bc"), "--metric", "eval", "--out", str(tmp_path / "e.png")]) == 1
    err = capsys.readouterr().err.strip()
    assert "nothing to draw for --metric eval" in err and "--metric loss" in err and "\n" not in err
    assert not (tmp_path / "e.png").exists()
    assert curve(groups["imitation-x"], "select") is None  # no selection seeds scored


def test_selection_scores_plot_against_updates(tmp_path):
    rows = [{"phase": "pretrain", "episode": 0, "updates": u, "loss": 1.0} for u in (10, 20, 30)]
    scores = ((10, 0.5), (30, 0.9))
    rows += [{"phase": "eval", "episode": 0, "updates": u, "valid_success": v} for u, v in scores]
    groups = group_runs([load_run(_run(tmp_path / "s/seed-0", "sel", 0, rows, [1]))])
    xs, ys = curve(groups["sel"], "select")
    assert xs.tolist() == [10, 30] and ys.tolist() == [[0.5, 0.9]]
    png = tmp_path / "s.png"
    assert main(["plot", str(tmp_path / "s"), "--metric", "select", "--out", str(png)]) == 0
    assert png.stat().st_size > 5000


def test_online_runs_keep_the_held_out_curve(tmp_path):
    rows = [{"phase": "pretrain", "episode": 0, "updates": 5, "loss": 3.0, "eval_success": 0.25}]
    rows += [{"phase": "online", "episode": e, "updates": 5 + e, "train_success": e % 2, "loss": 1.0}
             for e in range(1, 5)]  # fmt: skip
    rows += [{"phase": "online", "episode": 4, "updates": 9, "eval_success": 0.75}]
    groups = group_runs([load_run(_run(tmp_path / "ft/seed-0", "ft", 0, rows, [1, 1]))])
    assert default_metric(groups) == "eval"
    xs, ys = curve(groups["ft"], "eval")
    assert xs.tolist() == [0, 4] and ys.tolist() == [[0.25, 0.75]]
    xs, ys = curve(groups["ft"], "train", window=2)
    assert xs.tolist() == [1, 2, 3, 4] and ys.tolist() == [[1.0, 0.5, 0.5, 0.5]]
    with pytest.raises(ValueError, match="unknown metric"):
        curve(groups["ft"], "reward")


def test_expert_queries_axis_puts_imitation_at_its_demonstrations_and_draws_every_seed(tmp_path):
    """Two seeds of pure imitation from 100 demonstration states (runs written before expert-query
    counts: the pre-fill says how many) are one point there; --per-seed draws them too."""
    for seed, succ in ((0, [1, 0]), (1, [1, 1])):
        root = _imitation(tmp_path, seed, [2.0, 1.0], [1, 2], succ)
        info = json.loads((root / "eval_info.json").read_text())
        info.update(prefill={"transitions": 100}, state={"episode": 0})
        (root / "eval_info.json").write_text(json.dumps(info))
    groups = group_runs([load_run(tmp_path / f"bc/seed-{s}") for s in (0, 1)])
    xs, ys = curve(groups["imitation-x"], "eval", x="expert_queries")
    assert xs.tolist() == [100] and ys.tolist() == [[0.5], [1.0]]
    with pytest.raises(ValueError, match="--metric eval"):
        curve(groups["imitation-x"], "loss", x="expert_queries")
    png = tmp_path / "q.png"
    assert main(["plot", str(tmp_path / "bc"), "--x", "expert_queries", "--per-seed", "--out", str(png)]) == 0
    assert png.stat().st_size > 0


def test_legend_drops_the_recipe_prefix_all_arms_share():
    arms = ["thesis_cpu-4.3-block_stacking-dqn", "thesis_cpu-4.3-block_stacking-dqn_qstar",
            "thesis_cpu-4.3-block_stacking-adet_qstar"]  # fmt: skip
    assert list(legend_labels(arms).values()) == ["dqn", "dqn_qstar", "adet_qstar"]
    # The shared prefix is cut at a '-', never inside a word ("dqn" and "dqn_qstar" share "dqn").
    assert legend_labels(["a-dqn", "a-dqn_qstar"]) == {"a-dqn": "dqn", "a-dqn_qstar": "dqn_qstar"}
    assert legend_labels(["dqn", "dqn_qstar"]) == {"dqn": "dqn", "dqn_qstar": "dqn_qstar"}
    # One arm, or an arm that is the prefix itself, keeps its full name.
    assert legend_labels(["t-x"]) == {"t-x": "t-x"}
    assert legend_labels(["t-", "t-x"]) == {"t-": "t-", "t-x": "t-x"}


def test_every_folder_given_must_hold_a_run(tmp_path, capsys):
    _imitation(tmp_path, 0, [4.0, 2.0], [10, 20], [1, 1])
    (tmp_path / "empty").mkdir()
    for given, message in [("empty", "no run folders (with metrics.csv) under"), ("nope", "is not a folder")]:
        assert (
            main(["plot", str(tmp_path / "bc"), str(tmp_path / given), "--out", str(tmp_path / "p.png")]) == 1
        )
        assert message in capsys.readouterr().err  # not silently drawn without it
    assert not (tmp_path / "p.png").exists()
    assert main(["plot", str(tmp_path / "bc"), "--metric", "select", "--out", str(tmp_path / "p.png")]) == 1
    assert "need eval.valid_episodes" in capsys.readouterr().err
