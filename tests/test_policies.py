"""Trained policies outside their run: publish a run as a Hub model repo (the Hub mocked), load it back
by id with pixelds and with LeRobot's own loader, act with it, evaluate it and start a recipe from it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from fakehub import SECRET

import pixelds
from pixelds.cli.main import main
from pixelds.errors import PixeldsError
from pixelds.learning.config import TrainConfig
from pixelds.learning.networks import load_network, read_checkpoint_config
from pixelds.learning.run_dir import find_network
from pixelds.learning.trainer import train
from pixelds.policies.publish import push_policy, stage_policy
from pixelds.typed_config import from_dict

TARGET = "alice/bs2-policy"
ENV = {"num_cubes": 2}


def _tiny_config(**over) -> dict:
    cfg = {
        "name": "policy-test",
        "task": "block_stacking",
        "env": ENV,
        "network": {"arch": "unet", "unet_channels": 8},
        "algo": {"name": "dqn", "lr": 1e-3, "batch_size": 4},
        "online": {"episodes": 2, "workers": 0, "updates_per_step": 1.0},
        "eval": {"every": 1, "episodes": 1, "final_episodes": 3, "valid_episodes": 1},
    }
    cfg.update(over)
    return cfg


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("policy") / "run"
    train(from_dict(TrainConfig, _tiny_config()), root, progress=False)
    return root


def _states(n: int = 3) -> list[dict]:
    env = pixelds.make("block_stacking", **ENV)
    states = []
    for seed in range(n):
        obs, info = env.reset(seed=1_000_000_000 + seed)
        states.append(obs)
        obs, *_ = env.step(info["expert_action"])
        states.append(obs)  # holding the first cube
    env.close()
    return states


def _run_actions(run: Path, states: list[dict]) -> np.ndarray:
    from pixelds.learning.policy import states_to_tensors

    net = load_network(find_network(run)).eval()
    with torch.no_grad():
        acts, _ = net.greedy(*states_to_tensors(states, torch.device("cpu")))
    return acts.numpy()


def test_staged_repo_is_a_lerobot_policy_and_a_pixelds_network(run, tmp_path):
    from lerobot.configs.policies import PreTrainedConfig

    from pixelds.policies import PixeldsConfig

    files = stage_policy(run, tmp_path, TARGET)
    assert files == ["README.md", "config.json", "eval_info.json", "learning_curve.png", "metrics.csv",
                     "model.safetensors", "policy_postprocessor.json", "policy_preprocessor.json",
                     "train_config.yaml"]  # fmt: skip
    meta = json.loads((tmp_path / "config.json").read_text())
    space = {"pixels": 90, "num_rotations": 8, "in_hand_size": 24}
    assert meta["type"] == "pixelds" and meta["task"] == "block_stacking" and meta["env"] == {**ENV, **space}
    lerobot_cfg = PreTrainedConfig.from_pretrained(tmp_path)
    assert isinstance(lerobot_cfg, PixeldsConfig)
    assert lerobot_cfg.input_features["observation.images.depth"].shape == (1, 90, 90)
    assert read_checkpoint_config(tmp_path) == load_network(find_network(run)).config


def test_card_states_the_held_out_result_with_front_matter(run, tmp_path):
    stage_policy(run, tmp_path, TARGET, dataset_repo_id=None)
    text = (tmp_path / "README.md").read_text()
    info = json.loads((run / "eval_info.json").read_text())
    assert text.startswith("---\n")
    front = yaml.safe_load(text.split("---\n")[1])
    assert front["library_name"] == "pixelds" and "lerobot" in front["tags"]
    metric = front["model-index"][0]["results"][0]["metrics"][0]
    assert metric["type"] == "success_rate" and metric["value"] == pytest.approx(
        info["pc_success"], abs=0.005
    )
    assert f"**{info['pc_success']:.1f}%**" in text and f"| {info['n_episodes']} |" in text
    assert "pixelds.load_policy" in text and f"pixelds eval {TARGET}" in text
    assert "no demonstrations" in text  # the run learned online from scratch
    assert "![learning curve](learning_curve.png)" in text
    assert "{{" not in text and "None" not in text and "nan" not in text.lower().split()  # every value filled


def test_push_then_load_by_id_gives_the_same_actions(run, hub, token, capfd):
    assert main(["push", str(run), "--repo-id", TARGET]) == 0
    out, err = capfd.readouterr()
    assert "pushed the policy" in out and SECRET not in out + err
    assert not any(SECRET.encode() in content for content in hub.uploaded.values())
    up = hub.kwargs("upload_folder")
    assert up["repo_type"] == "model" and up["repo_id"] == TARGET
    assert hub.kwargs("create_repo")["repo_type"] == "model"
    assert {"config.json", "model.safetensors", "README.md"} <= set(hub.uploaded)

    states = _states()
    want = _run_actions(run, states)
    policy = pixelds.load_policy(TARGET)
    assert policy.task == "block_stacking" and policy.env_config["num_cubes"] == 2
    # The run reports its best network on the selection seeds, and that is the one published.
    assert find_network(run).name == "best" and pixelds.load_policy(run).folder.name == "best"
    np.testing.assert_array_equal(policy.act_batch(states), want)
    np.testing.assert_array_equal(policy.act(states[0]), want[0])
    assert policy.q_values(states[0]).shape == (8, 90, 90)

    from pixelds.policies import PixeldsPolicy

    lerobot_policy = PixeldsPolicy.from_pretrained(TARGET)  # LeRobot's loader, through the mocked Hub
    batch = {
        "observation.images.depth": torch.as_tensor(np.stack([s["depth"] for s in states]))[:, None],
        "observation.images.in_hand": torch.as_tensor(np.stack([s["in_hand"] for s in states]))[:, None],
        "observation.state": torch.as_tensor([[float(s["holding"])] for s in states]),
    }
    np.testing.assert_array_equal(lerobot_policy.select_action(batch).numpy(), want)
    from lerobot.policies.factory import get_policy_class

    assert get_policy_class("pixelds") is PixeldsPolicy


def test_loaded_policy_drives_its_environment(run):
    policy = pixelds.load_policy(run)
    env = policy.make_env()
    obs, info = env.reset(seed=1_000_000_000)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            break
    assert env.unwrapped.config.num_cubes == 2
    env.close()


def test_eval_and_recipe_init_accept_a_hub_id(run, hub, token, tmp_path, capsys):
    push_policy(run, TARGET, log=lambda _: None)
    out = tmp_path / "eval.json"
    reported = json.loads((run / "eval_info.json").read_text())
    n = reported["n_episodes"]
    assert main(["eval", TARGET, "--episodes", str(n), "--no-reference", "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["task"] == "block_stacking" and res["n_episodes"] == n and res["env"]["num_cubes"] == 2
    # the same held-out seeds give the run's own result, episode by episode
    assert res["pc_success"] == reported["pc_success"]
    assert [(e["seed"], e["success"], e["steps"]) for e in res["policy"]["episodes"]] == [
        (e["seed"], e["success"], e["steps"]) for e in reported["episodes"]
    ]

    cfg = _tiny_config(init=TARGET, online={"episodes": 0}, eval={"final_episodes": 0})
    train(from_dict(TrainConfig, cfg), tmp_path / "from_hub", progress=False)
    started = load_network(find_network(tmp_path / "from_hub")).state_dict()
    published = load_network(find_network(run)).state_dict()
    assert all(torch.equal(started[k], published[k]) for k in published)


def test_lerobot_forward_is_the_behaviour_cloning_loss_on_labelled_frames(run, tmp_path):
    from pixelds.learning.losses import cross_entropy
    from pixelds.policies import PixeldsPolicy

    stage_policy(run, tmp_path, TARGET)
    policy = PixeldsPolicy.from_pretrained(tmp_path)
    states = _states(2)
    labels = torch.as_tensor(_run_actions(run, states))
    labels[1] = -1  # a frame without an expert label (the goal, an episode's last frame)
    batch = {
        "observation.images.depth": torch.as_tensor(np.stack([s["depth"] for s in states]))[:, None],
        "observation.images.in_hand": torch.as_tensor(np.stack([s["in_hand"] for s in states]))[:, None],
        "observation.state": torch.as_tensor([[float(s["holding"])] for s in states]),
        "action": torch.full_like(labels, -1),
        "action_expert": labels,
    }
    policy.train()
    loss, info = policy.forward(batch)
    loss.backward()
    keep = [0, 2, 3]
    with torch.no_grad():
        q = policy.network.q_all(*policy._inputs({k: v[keep] for k, v in batch.items()}))
        want = cross_entropy(q, labels[keep]).mean()
    assert info["labelled"] == 3 and float(loss.detach()) == pytest.approx(float(want), rel=1e-5)
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in policy.get_optim_params())
    # the pictures are read from the depth-map image keys only, as (B, 1, H, W)
    arrays = {k.replace("images.", ""): v[:, 0] if "images." in k else v for k, v in batch.items()}
    with pytest.raises(KeyError, match="no 'observation.images.depth'"):
        policy.forward(arrays)
    flat = {**batch, "observation.images.depth": batch["observation.images.depth"][:, 0]}
    with pytest.raises(ValueError, match=r"shape \(4, 90, 90\), want \(B, 1, H, W\)"):
        policy.forward(flat)


def test_lerobot_dataloader_batches_go_straight_into_the_policy(run, tmp_path):
    """A batch from LeRobot's own DataLoader over a pixelds dataset (depth-map images) is what
    PixeldsPolicy reads: the same actions as the run's network, and a finite training loss."""
    from pixelds.data.generate import generate
    from pixelds.data.lerobot_compat import open_lerobot_dataset
    from pixelds.data.spec import GenerationSpec
    from pixelds.policies import PixeldsPolicy

    generate(GenerationSpec(task="block_stacking", env=ENV), 2, tmp_path / "ds", workers=1, progress=False)
    stage_policy(run, tmp_path / "repo", TARGET)
    policy = PixeldsPolicy.from_pretrained(tmp_path / "repo")
    # depth_output_unit="m" on lerobot 0.6+, which otherwise converts depth maps to millimetres
    loader = torch.utils.data.DataLoader(open_lerobot_dataset("local/bs2", tmp_path / "ds"), batch_size=4)
    batch = next(iter(loader))
    assert tuple(batch["observation.images.depth"].shape) == (4, 1, 90, 90)
    states = [
        {"depth": d[0].numpy(), "in_hand": h[0].numpy(), "holding": bool(c > 0.5)}
        for d, h, c in zip(batch["observation.images.depth"], batch["observation.images.in_hand"],
                           batch["observation.state"].reshape(-1), strict=True)
    ]  # fmt: skip
    np.testing.assert_array_equal(policy.select_action(batch).numpy(), _run_actions(run, states))
    loss, _ = policy.forward(batch)
    assert torch.isfinite(loss)
    # heights in millimetres (lerobot 0.6+ without depth_output_unit="m") are refused, not acted on
    in_mm = {**batch, "observation.images.depth": batch["observation.images.depth"] * 1000}
    with pytest.raises(ValueError, match="depth_output_unit='m'"):
        policy.select_action(in_mm)


def test_dry_run_prints_the_card_and_needs_no_token(run, hub, monkeypatch, tmp_path, capsys):
    import huggingface_hub.constants as constants

    monkeypatch.delenv("HF_TOKEN", raising=False)
    monkeypatch.delenv("HUGGING_FACE_HUB_TOKEN", raising=False)
    monkeypatch.setattr(constants, "HF_TOKEN_PATH", str(tmp_path / "no-token-file"))
    assert main(["push", str(run), "--repo-id", TARGET, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "model-index" in out and "would upload 9 files" in out
    assert hub.calls == []


def test_unfinished_run_and_unknown_repo_are_one_line_errors(run, hub, token, tmp_path, capsys):
    unfinished = tmp_path / "unfinished"
    shutil.copytree(run, unfinished)
    (unfinished / "eval_info.json").unlink()
    assert main(["push", str(unfinished), "--repo-id", TARGET]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no eval_info.json" in err
    assert "upload_folder" not in hub.names()

    assert main(["eval", "bob/nothing-here", "--episodes", "1"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no such model on the Hub" in err
    with pytest.raises(ValueError, match="not a Hub model id"):
        pixelds.load_policy(tmp_path / "missing" / "folder")


def test_push_refuses_a_run_trained_past_its_evaluation_and_a_dataset_it_did_not_use(
    run, hub, token, tmp_path, capsys
):
    moved = tmp_path / "moved"
    shutil.copytree(run, moved)
    ckpts = moved / "checkpoints"
    latest = (ckpts / "LATEST").read_text().strip()
    newer = "ckpt-999999999-9999999"
    shutil.copytree(ckpts / latest, ckpts / newer)
    (ckpts / "LATEST").write_text(newer + "\n")
    assert main(["push", str(moved), "--repo-id", TARGET]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not the network eval_info.json reports" in err
    assert main(["push", str(run), "--repo-id", TARGET, "--dataset", "alice/demos"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "trained from 0 datasets" in err
    assert "upload_folder" not in hub.names()


def test_foreign_and_unreachable_repos_are_one_line_errors(hub, tmp_path, capsys):
    from huggingface_hub.errors import LocalEntryNotFoundError

    hub.repos.add("bob/act-policy")  # a LeRobot policy of another kind
    hub.uploaded["config.json"] = json.dumps({"type": "act", "chunk_size": 100}).encode()
    assert main(["eval", "bob/act-policy", "--episodes", "1"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a pixelds policy repo" in err
    assert [k["filename"] for n, k in hub.calls if n == "hf_hub_download"] == ["config.json"]  # no weights

    hub.fail["hf_hub_download"] = LocalEntryNotFoundError("offline")
    with pytest.raises(PixeldsError, match="not in the Hugging Face cache and the Hub cannot be reached"):
        pixelds.load_policy("bob/act-policy")


def test_card_says_which_demonstration_episodes_were_used():
    from pixelds.policies.card import CardFacts, dataset_facts, render_card

    def line(dataset: dict) -> str:
        facts = CardFacts(repo_id=TARGET, task="block_stacking", arch="unet", num_parameters=1, algo="bc",
                          success=90.0, episodes=10, seed_start=1_000_000_000, expert_success=None,
                          selection=None, datasets=dataset_facts({"datasets": [dataset]}), online_episodes=0,
                          updates=1, wall_s=None, recipe_name="r", license="mit")  # fmt: skip
        text = render_card(facts, {"datasets": [dataset]}, None)
        return next(t for t in text.splitlines() if t.startswith("- demonstrations:"))

    assert line({"path": "x", "max_episodes": 5}).endswith("(at most 5 train-split episodes used)")
    assert line({"path": "x", "max_episodes": 5, "split": "all"}).endswith("(at most 5 episodes used)")
    assert line({"path": "x", "split": "all"}).endswith("(all episodes used, valid split included)")
    assert line({"path": "x"}).endswith("machine)")  # the train split: nothing to add
