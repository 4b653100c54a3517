"""pixelds eval: held-out seeds only, LeRobot-style keys, expert/random references, video, offline mode."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pixelds.cli.main import main


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec
    from pixelds.learning.config import TrainConfig
    from pixelds.learning.trainer import train
    from pixelds.typed_config import from_dict

    base = tmp_path_factory.mktemp("eval")
    data = base / "ds"
    generate(GenerationSpec(task="block_stacking", env={"num_cubes": 2}), 10, data, workers=1, progress=False)
    cfg = {"task": "block_stacking", "env": {"num_cubes": 2}, "network": {"arch": "unet", "unet_channels": 8},
           "algo": {"name": "bc", "lr": 1e-3}, "datasets": [{"path": str(data)}], "pretrain": {"updates": 5},
           "eval": {"final_episodes": 0}}  # fmt: skip
    train(from_dict(TrainConfig, cfg), base / "run", progress=False)
    return base / "run", data


def test_eval_writes_lerobot_style_keys_with_references(trained, tmp_path, capsys):
    run, _ = trained
    out = tmp_path / "eval_info.json"
    assert (
        main(["eval", str(run), "--episodes", "3", "--out", str(out), "--video", str(tmp_path / "v.gif")])
        == 0
    )
    info = json.loads(out.read_text())
    assert {"pc_success", "avg_sum_reward", "n_episodes"} <= set(info) and info["n_episodes"] == 3
    assert info["task"] == "block_stacking" and info["env"]["num_cubes"] == 2  # read from the checkpoint
    eps = info["policy"]["episodes"]
    assert [e["seed"] for e in eps] == [1_000_000_000, 1_000_000_001, 1_000_000_002]
    assert {"seed", "success", "steps", "discounted_return"} <= set(eps[0])
    assert info["expert"]["pc_success"] == 100.0 and info["random"]["n_episodes"] == 3
    assert (tmp_path / "v.gif").stat().st_size > 1000
    assert "success" in capsys.readouterr().out


def test_eval_refuses_dataset_and_training_seeds(trained, tmp_path, capsys):
    run, _ = trained
    assert (
        main(["eval", str(run), "--episodes", "3", "--seed-start", "0", "--out", str(tmp_path / "x.json")])
        == 1
    )
    err = capsys.readouterr().err
    assert "dataset/training seed" in err and err.strip().count("\n") == 0
    assert not (tmp_path / "x.json").exists()


def test_offline_eval_against_the_dataset_split(trained, tmp_path):
    run, data = trained
    out = tmp_path / "off.json"
    assert main(["eval", str(run), "--dataset", str(data), "--split", "train", "--out", str(out)]) == 0
    off = json.loads(out.read_text())["offline"]
    assert off["n_frames"] > 0 and 0.0 <= off["top1_agreement"] <= off["within_one_pixel_and_rotation"] <= 1.0
    assert off["q_expert_mae"] >= 0


def test_offline_eval_of_an_empty_split_says_why(trained, tmp_path, capsys):
    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec

    run, _ = trained
    small = tmp_path / "small"  # seeds 0-2: none is a validation seed (seed % 10 == 9)
    generate(GenerationSpec(task="block_stacking", env={"num_cubes": 2}), 3, small, workers=1, progress=False)
    cmd = ["eval", str(run), "--dataset", str(small), "--split", "valid", "--out", str(tmp_path / "o.json")]
    assert main(cmd) == 1
    err = capsys.readouterr().err
    assert "no labelled frames in the 'valid' split (3 train / 0 valid episodes;" in err
    assert err.count("\n") == 1
    assert not (tmp_path / "o.json").exists()


def test_eval_of_a_missing_checkpoint_is_one_line(tmp_path, capsys):
    assert main(["eval", str(tmp_path), "--task", "block_stacking"]) == 1
    assert "no network checkpoint" in capsys.readouterr().err


def test_eval_without_out_writes_into_the_run_folder_or_here(trained, tmp_path, monkeypatch, capsys):
    import shutil

    src, data = trained
    run = tmp_path / "run"
    shutil.copytree(src, run)  # the shared run folder stays as the other tests found it
    own = (run / "eval_info.json").read_text()
    assert main(["eval", str(run), "--episodes", "1", "--no-reference"]) == 0
    written = run / "eval_block_stacking_seeds_1000000000-1000000000.json"
    assert json.loads(written.read_text())["n_episodes"] == 1
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"wrote {written.resolve()}"
    assert (run / "eval_info.json").read_text() == own  # the training's own evaluation is untouched

    ckpt = next((run / "checkpoints").glob("ckpt-*"))
    assert main(["eval", str(ckpt), "--dataset", str(data), "--split", "train"]) == 0
    assert (run / f"eval_{ckpt.name}_offline_{data.name}_train.json").is_file()

    # A folder outside any run (here a copied network folder): the current folder, named after it.
    here = tmp_path / "here"
    here.mkdir()
    shutil.copytree(ckpt / "network", tmp_path / "net")
    monkeypatch.chdir(here)
    assert main(["eval", str(tmp_path / "net"), "--episodes", "1", "--no-reference"]) == 0
    assert [p.name for p in here.iterdir()] == ["eval_net_block_stacking_seeds_1000000000-1000000000.json"]
    assert (
        "wrote " + str(here / "eval_net_block_stacking_seeds_1000000000-1000000000.json")
        in capsys.readouterr().out
    )

    # --out naming a folder: the default name inside it.
    (tmp_path / "evals").mkdir()
    assert (
        main(["eval", str(run), "--episodes", "1", "--no-reference", "--out", str(tmp_path / "evals")]) == 0
    )
    assert (tmp_path / "evals" / written.name).is_file()


def test_eval_of_a_hub_id_writes_here_by_default(tmp_path, monkeypatch):
    from pixelds.cli.eval import output_path

    monkeypatch.chdir(tmp_path)
    what = "house_building_2_seeds_1000000000-1000000099"
    assert output_path("you/hb2", None, what, None) == tmp_path / f"eval_you--hb2_{what}.json"
    assert output_path("you/hb2", "v1", what, None) == tmp_path / f"eval_you--hb2@v1_{what}.json"
    assert output_path("you/hb2", None, what, "a/b.json") == Path("a/b.json")
    # A folder that does not exist yet, named as one (a trailing slash), gets the default name inside.
    assert output_path("you/hb2", None, what, "new/") == Path("new") / f"eval_you--hb2_{what}.json"
    assert not (tmp_path / "new").exists()  # made only when the result is written
