"""Recipes: every shipped recipe loads; bad keys, types and datasets are one-line errors naming the key;
overrides, variants and seeds resolve; sweep and plot work end to end on a tiny recipe."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pixelds.cli.main import main
from pixelds.learning.recipes import load_recipe, plan_runs, resolve
from pixelds.typed_config import ConfigError

ROOT = Path(__file__).resolve().parents[1] / "recipes"
RECIPES = sorted(ROOT.rglob("*.yaml"))


def test_recipes_are_shipped_for_every_experiment():
    names = {
        p.relative_to(p.parents[1] if p.parent.name != "recipes" else p.parent).as_posix() for p in RECIPES
    }
    assert "quickstart.yaml" in names
    assert {f"finetune/{t}.yaml" for t in ("block_stacking", "house_building_1", "house_building_2",
                                           "house_building_3", "house_building_4")} <= names  # fmt: skip
    assert sum(n.startswith("imitation/") for n in names) == 5
    assert (
        sum(n.startswith("thesis/4.3_") for n in names) == 4
        and sum(n.startswith("thesis/4.4_") for n in names) == 2
    )


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: p.stem)
def test_every_shipped_recipe_resolves(path):
    data = load_recipe(path)
    runs = plan_runs(data, Path("/tmp/never-written"))
    assert runs and all(r.config.task for r in runs)
    if "thesis/4.3" in str(path):
        assert {r.config.algo.name for r in runs} == {"dqn", "dqn_qstar", "dqn_guided", "dqn_qstar_guided",
                                                      "dagger", "adet", "adet_qstar"}  # fmt: skip
        assert runs[0].config.algo.lr == 5e-6 and runs[0].config.algo.gamma == 0.5
    if "imitation/" in str(path):  # demonstrations only: no online phase, no live expert
        cfg = runs[0].config
        assert cfg.online.episodes == 0 and cfg.algo.name == "bc" and cfg.pretrain.updates > 0
        assert cfg.datasets[0].generate.episodes == 50 and cfg.augment.copies >= 9
    if path.name == "house_building_4.yaml" and "imitation/" in str(path):
        # What the demonstrations alone give: the finetune recipe's network and data, with fresh transforms of
        # every batch from the first update (the finetune recipe adds them in its online phase only) and a
        # longer pretraining annealed to a low rate, since no online phase follows it.
        ft = plan_runs(load_recipe(path.parents[1] / "finetune" / path.name), Path("/tmp/never"))[0].config
        assert (cfg.network, cfg.datasets, cfg.augment.copies) == (ft.network, ft.datasets, ft.augment.copies)
        assert cfg.augment.per_batch and ft.augment.per_batch_online and not ft.augment.per_batch
        assert cfg.pretrain.warmup == ft.pretrain.warmup and cfg.pretrain.updates > ft.pretrain.updates
        assert cfg.pretrain.lr_end is not None and cfg.pretrain.lr_end < cfg.algo.lr / 10
    if path.parent.name == "no_expert" or path.stem.endswith("_dagger"):
        # No-expert runs and their DAgger comparison start from the same behaviour cloning.
        assert all(r.config.online.expert_access == (path.parent.name != "no_expert") for r in runs)
        if path.stem.endswith("_dagger"):  # its pretraining is the no-expert recipe's, variant for variant
            no_expert = path.parents[1] / "no_expert" / (path.stem.removesuffix("_dagger") + ".yaml")
            ref = {
                r.config.name.rsplit("-", 1)[-1]: r.config
                for r in plan_runs(load_recipe(no_expert), Path("/tmp/never"))
            }
            assert any(r.config.name.rsplit("-", 1)[-1] in ref for r in runs), (
                f"{path.name} shares no variant"
            )
            for r in runs:
                variant = r.config.name.rsplit("-", 1)[-1]
                d = ref.get(variant, next(iter(ref.values())))  # demos_01: the dataset differs, not the rest
                if variant in ref:
                    assert r.config.datasets == d.datasets
                assert (r.config.network, r.config.augment) == (d.network, d.augment)
                pre, ref_pre = r.config.pretrain, d.pretrain
                assert (pre.algo or r.config.algo.name) == (ref_pre.algo or d.algo.name)
                assert dataclasses.replace(pre, algo=None) == dataclasses.replace(ref_pre, algo=None)
        return
    if path.parent.name == "demos":  # the curve's last point is the imitation recipe itself
        demos_50 = next(r.config for r in runs if r.config.name.endswith("demos_50"))
        imit = plan_runs(load_recipe(path.parents[1] / "imitation" / path.name), Path("/tmp/never"))[0].config
        same = ("task", "env", "init", "algo", "datasets", "buffer", "augment", "pretrain", "online", "eval")
        assert all(getattr(demos_50, k) == getattr(imit, k) for k in same), path
        if path.stem == "block_stacking":  # its curve keeps the slope its first points were measured with
            assert demos_50.network.leak == 0.01 and imit.network.leak != 0.01
            assert demos_50.network == dataclasses.replace(imit.network, leak=0.01)
        else:
            assert demos_50.network == imit.network


def _write(tmp_path, data) -> Path:
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_unknown_key_names_its_path(tmp_path):
    with pytest.raises(ConfigError, match=r"^online\.episods: unknown key; valid keys here: episodes"):
        load_recipe(_write(tmp_path, {"online": {"episods": 3}}))
    with pytest.raises(ConfigError, match=r"^datasets\[0\]\.generate\.episodess: unknown key"):
        load_recipe(_write(tmp_path, {"datasets": [{"path": "x", "generate": {"episodess": 3}}]}))


def test_wrong_type_names_its_path(tmp_path):
    with pytest.raises(ConfigError, match=r"^online\.episodes: expected an integer, got 'many'"):
        load_recipe(_write(tmp_path, {"online": {"episodes": "many"}}))
    with pytest.raises(ConfigError, match=r"^algo\.lr: expected a number"):
        load_recipe(_write(tmp_path, {"algo": {"lr": True}}))
    with pytest.raises(ConfigError, match=r"^network\.arch: unknown architecture"):
        load_recipe(_write(tmp_path, {"network": {"arch": "resnet"}}))


def test_out_of_range_values_are_refused_when_the_recipe_loads():
    # Refused before a run folder, a dataset or an update exists, not at the evaluation hours later.
    for override, message in [
        ("online.episodes=-5", r"^online\.episodes: must be >= 0, got -5$"),
        ("threads=0", r"^threads: must be >= 1, got 0$"),
        ("algo.gamma=2", r"^algo\.gamma: must be >= 0 and <= 1, got 2\.0$"),
        ("algo.lr=0", r"^algo\.lr: must be > 0, got 0\.0$"),
        ("online.ema=1", r"^online\.ema: must be >= 0 and < 1, got 1\.0$"),
        ("eval.seed_start=5", r"^eval\.seed_start: must be >= 1,000,000,000 and < 2,147,483,647, got 5$"),
        ("datasets=[{path: x, max_episodes: 0}]", r"^datasets\[0\]\.max_episodes: must be >= 1, got 0$"),
    ]:
        with pytest.raises(ConfigError, match=message):
            load_recipe(ROOT / "quickstart.yaml", [override])
    # A config built in Python is checked as one read from a file.
    cfg = resolve(load_recipe(ROOT / "quickstart.yaml"))
    with pytest.raises(ConfigError, match=r"^online\.ema: must be >= 0 and < 1, got 1\.0$"):
        dataclasses.replace(cfg, online=dataclasses.replace(cfg.online, ema=1.0))
    # Training seeds move with --seed; only a run with online episodes must keep them off the test seeds.
    assert resolve(load_recipe(ROOT / "quickstart.yaml", ["online.episodes=0"]), seed=600).seed == 600
    with pytest.raises(ConfigError, match=r"^online\.seed_start: .* would reach the held-out seeds"):
        resolve(load_recipe(ROOT / "quickstart.yaml"), seed=600)
    # An optional number left unset is not a bound's business; the edges themselves are allowed.
    cfg = resolve(
        load_recipe(
            ROOT / "quickstart.yaml", ["algo.batch_size=null", "online.eps_start=1", "eval.final_episodes=0"]
        )
    )
    assert cfg.algo.batch_size is None and cfg.online.eps_start == 1.0 and cfg.eval.final_episodes == 0


def test_overrides_variants_and_seeds(tmp_path):
    data = load_recipe(ROOT / "quickstart.yaml", ["algo.lr=1e-4", "online.episodes=7"])
    cfg = resolve(data, seed=2)
    assert cfg.algo.lr == 1e-4 and cfg.online.episodes == 7 and cfg.seed == 2
    # Seeds see different training episodes, and none of them replays a dataset's (those start at 0).
    assert cfg.online.seed_start == 500_000_000 + 2_000_000
    thesis = load_recipe(next(p for p in RECIPES if p.name == "4.3_house_building_1.yaml"))
    assert resolve(thesis, "dagger").algo.name == "dagger"
    with pytest.raises(ConfigError, match="variant 'nope' is not in the recipe"):
        resolve(thesis, "nope")


def test_missing_dataset_without_generate_is_one_line(tmp_path, capsys):
    recipe = _write(tmp_path, {"task": "block_stacking", "datasets": [{"path": str(tmp_path / "none")}],
                               "pretrain": {"updates": 1}, "eval": {"final_episodes": 0}})  # fmt: skip
    assert main(["train", str(recipe), "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "datasets[0].path" in err and "no datasets[0].generate" in err


def test_cli_rejects_bad_override_in_one_line(tmp_path, capsys):
    assert main(["train", str(ROOT / "quickstart.yaml"), "online.episods=3"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "online.episods: unknown key" in err
    # Overrides after a flag are overrides too, not "unrecognized arguments".
    assert main(["train", str(ROOT / "quickstart.yaml"), "--quiet", "online.episods=3"]) == 1
    assert "online.episods: unknown key" in capsys.readouterr().err


@pytest.mark.slow  # the whole sweep CLI over tiny runs: -m slow, which CI runs too
def test_sweep_runs_seeds_in_parallel_and_plot_summarises(tmp_path, capsys):
    recipe = _write(tmp_path, {
        "name": "tiny", "task": "block_stacking", "env": {"num_cubes": 2}, "seeds": [0],
        "network": {"arch": "unet", "unet_channels": 8}, "algo": {"name": "bc", "lr": 1e-3},
        "datasets": [{"path": str(tmp_path / "ds"), "generate": {"episodes": 4, "workers": 1}}],
        "pretrain": {"updates": 3}, "online": {"episodes": 2, "workers": 0},
        "eval": {"every": 1, "episodes": 2, "final_episodes": 2},
        "variants": [{"name": "a"}, {"name": "b", "overrides": ["algo.lr=1e-4", "eval.valid_episodes=1"]}],
    })  # fmt: skip
    out = tmp_path / "sweep"
    assert main(["sweep", str(recipe), "--out", str(out), "--parallel", "2"]) == 0
    infos = sorted(out.rglob("eval_info.json"))
    assert len(infos) == 2 and all(json.loads(p.read_text())["n_episodes"] == 2 for p in infos)
    assert main(["sweep", str(recipe), "--out", str(out)]) == 0  # everything done: nothing rerun
    assert "2 already done" in capsys.readouterr().out
    data = yaml.safe_load(recipe.read_text())
    data["variants"].append({"name": "c"})  # a new arm leaves the finished runs theirs
    recipe.write_text(yaml.safe_dump(data))
    assert main(["sweep", str(recipe), "--out", str(out), "--variants", "a", "b"]) == 0
    assert "2 already done" in capsys.readouterr().out
    data["pretrain"]["updates"] = 4  # a changed recipe: its old results must not pass for the new ones
    recipe.write_text(yaml.safe_dump(data))
    assert main(["sweep", str(recipe), "--out", str(out), "--variants", "a", "b"]) == 1
    err = capsys.readouterr().err
    assert "holds a finished run of another config (and 1 more)" in err and err.count("\n") <= 1
    data["pretrain"]["updates"] = 3
    recipe.write_text(yaml.safe_dump(data))
    png = tmp_path / "curves.png"
    assert main(["plot", str(out), "--out", str(png)]) == 0
    assert png.stat().st_size > 5000
    table = png.with_suffix(".table.md").read_text()
    assert "tiny-a" in table and "tiny-b" in table and "| 1 |" in table
    rows = {line.split("|")[1].strip(): line for line in table.splitlines() if line.startswith("| tiny")}
    assert "(last " in rows["tiny-b"] and "(last " not in rows["tiny-a"]  # b reports its selected network
    # A killed run has a curve but no final evaluation; the table must say so, not print nan.
    for info in out.glob("b/seed-*/eval_info.json"):
        info.unlink()
    assert main(["plot", str(out), "--out", str(png)]) == 0
    table = png.with_suffix(".table.md").read_text()
    assert "| tiny-b | 0 of 1 finished |" in table and "no final evaluation yet" in table
    assert "nan" not in table and "| tiny-a | 1 |" in table
    data["name"] = "tinier"  # a renamed recipe: the same runs, labelled as the recipe is now
    recipe.write_text(yaml.safe_dump(data))
    assert main(["sweep", str(recipe), "--out", str(out), "--variants", "a"]) == 0
    assert "1 finished run takes the recipe's current run names" in capsys.readouterr().out
    assert main(["plot", str(out), "--out", str(png)]) == 0
    table = png.with_suffix(".table.md").read_text()
    assert "| tinier-a | 1 |" in table and "tiny-a" not in table


def test_stopping_a_sweep_stops_its_runs(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from pixelds.learning.run_dir import RunDir

    recipe = _write(tmp_path, {
        "name": "long", "task": "block_stacking", "env": {"num_cubes": 2}, "seeds": [0],
        "network": {"arch": "unet", "unet_channels": 8}, "algo": {"name": "dqn", "lr": 1e-3},
        "online": {"episodes": 10_000, "workers": 0}, "eval": {"final_episodes": 0}, "checkpoint_every": 1,
    })  # fmt: skip
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "pixelds.cli.main", "sweep", str(recipe), "--out", str(out)]
    sweep = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    latest = out / "base/seed-0/checkpoints/LATEST"
    deadline = time.time() + 120
    while not latest.is_file() and time.time() < deadline and sweep.poll() is None:
        time.sleep(0.1)
    assert latest.is_file(), "the run never checkpointed"
    sweep.send_signal(signal.SIGTERM)
    stdout, _ = sweep.communicate(timeout=60)
    assert sweep.returncode == 130 and "stopped: 1 runs interrupted" in stdout
    with RunDir(out / "base/seed-0").lock():  # the run's process is gone with the sweep, not orphaned
        pass


def test_cli_output_into_a_closed_pipe_is_not_an_error():
    # `pixelds recipes | grep -q quickstart` closes the pipe early; that must not fail the pipeline.
    proc = subprocess.Popen(
        [sys.executable, "-m", "pixelds.cli.main", "recipes"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # before the child has imported anything, so its first write hits a closed pipe
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    assert b"Broken pipe" not in err and b"Traceback" not in err


def test_committed_runs_belong_to_their_variant_whatever_it_was_named_then(tmp_path):
    """A sweep skips finished runs: these ran as variants since renamed (demos_50_relayout became the
    recipe's demos_50 when re-layout became its default), and a different config is still refused."""
    import shutil

    from pixelds.learning.run_dir import RunDir

    results = Path(__file__).parents[1] / "results/demos/house_building_4"
    data = load_recipe("demos/house_building_4")
    for variant in ("demos_50", "demos_50_no_relayout"):
        run = RunDir(shutil.copytree(results / variant / "seed-1", tmp_path / variant))
        assert run.belongs_to(resolve(data, variant, 1)), variant
        assert not run.belongs_to(resolve(data, variant, 2))
    assert not RunDir(tmp_path / "demos_50").belongs_to(resolve(data, "demos_50_no_relayout", 1))


def test_a_command_line_key_that_the_variant_sets_again_is_named():
    from pixelds.learning.recipes import load_recipe, resolve, shadowed_overrides

    recipe = ROOT / "demos/house_building_4_dagger.yaml"
    mine = "datasets=[{path: outputs/datasets/mine, max_episodes: 3}]"
    cli = ["online.episodes=1000", mine, "algo.lr=1e-4"]
    data = load_recipe(recipe, cli)

    def keys(variant):
        return [n.split(" sets ")[1].split()[0] for n in shadowed_overrides(data, variant, cli)]

    assert keys("demos_01") == ["online.episodes", "datasets"]
    assert resolve(data, "demos_01", 0).online.episodes == 1500  # the variant's value, as the note says
    assert keys("demos_10") == ["datasets"]
    assert keys(None) == []


def test_sweep_refuses_an_empty_plan_and_names_the_variants(tmp_path, capsys):
    from pixelds.cli.main import main

    for flag in ("--seeds", "--parallel"):
        assert main(["sweep", "quickstart", flag, "0", "--out", str(tmp_path / "s")]) == 1
        assert f"{flag} must be at least 1, got 0" in capsys.readouterr().err
    assert (
        main(["sweep", "no_expert/block_stacking", "--variants", "nope", "--out", str(tmp_path / "s")]) == 1
    )
    assert "unknown variants: nope; the recipe has: demos_10, demos_50" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
