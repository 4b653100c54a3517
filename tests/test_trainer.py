"""Trainer: pretrain from a generated dataset and beat a random policy; resume after SIGKILL; bad
configs refused with one clear line."""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from pixelds.errors import PixeldsError
from pixelds.learning.config import TrainConfig
from pixelds.learning.evaluate import Selection
from pixelds.learning.trainer import Trainer, train
from pixelds.typed_config import from_dict


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec

    root = tmp_path_factory.mktemp("train") / "bs3"
    generate(GenerationSpec(task="block_stacking", env={"num_cubes": 3}), 24, root, workers=2, progress=False)
    return root


def _cfg(dataset: Path, **over) -> dict:
    cfg = {
        "name": "test",
        "task": "block_stacking",
        "env": {"num_cubes": 3},
        "network": {"arch": "unet", "unet_channels": 8},  # cheap: most tests check bookkeeping, not learning
        "algo": {"name": "bc", "lr": 1e-3, "batch_size": 16},
        "datasets": [{"path": str(dataset)}],
        "pretrain": {"updates": 150},
        "eval": {"final_episodes": 20},
    }
    for key, value in over.items():
        node = cfg
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return cfg


def test_pretraining_on_expert_episodes_beats_a_random_policy(dataset, tmp_path):
    import pixelds
    from pixelds.learning.evaluate import random_policy_factory, run_episodes

    # 80 updates of the 8-channel unet give 80-100% on 20 test episodes for seeds 0-2 (random: 0%).
    cfg = _cfg(dataset, **{"pretrain.updates": 80, "eval.final_episodes": 6})
    result = train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    env = pixelds.make("block_stacking", num_cubes=3)
    seeds = [ep["seed"] for ep in result["episodes"]]
    random = run_episodes(env, random_policy_factory(0), seeds)
    print(f"held-out success: bc {result['pc_success']:.0f}% vs random {random['pc_success']:.0f}%")
    assert result["n_episodes"] == 6 and min(seeds) >= 1_000_000_000
    assert result["pc_success"] >= random["pc_success"] + 40
    rows = (tmp_path / "run/metrics.csv").read_text().splitlines()
    assert rows[0].startswith("phase,episode,env_steps,updates") and len(rows) > 5
    assert (tmp_path / "run/eval_info.json").is_file()


def test_online_finetuning_logs_every_episode_and_checkpoints(dataset, tmp_path):
    cfg = _cfg(dataset, **{"algo.name": "adet_qstar", "algo.batch_size": 4, "pretrain.updates": 20,
                           "online.episodes": 4, "online.workers": 0, "eval.every": 2, "eval.episodes": 2,
                           "eval.final_episodes": 2, "checkpoint_every": 2,
                           "augment.per_batch": True})  # fmt: skip
    result = train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    assert result["state"]["episode"] == 4 and result["state"]["env_steps"] >= 4
    import csv

    rows = [r for r in csv.DictReader((tmp_path / "run/metrics.csv").open()) if r["phase"] == "online"]
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4]
    assert rows[1]["eval_success"] != "" and rows[0]["eval_success"] == ""
    assert rows[0]["loss_qstar"] != "" and float(rows[0]["eps"]) == 0.5
    ckpts = sorted(p.name for p in (tmp_path / "run/checkpoints").iterdir() if p.name.startswith("ckpt-"))
    assert len(ckpts) == 2  # the last two are kept


def test_per_batch_online_moves_only_the_online_updates(dataset, tmp_path, monkeypatch):
    from pixelds.learning import batches

    calls = []
    real = batches.augment_batch

    def counting(batch, *args, **kwargs):
        calls.append(len(batch.index))
        return real(batch, *args, **kwargs)

    monkeypatch.setattr(batches, "augment_batch", counting)
    cfg = _cfg(dataset, **{"algo.name": "dagger", "pretrain.updates": 5, "pretrain.algo": "bc",
                           "online.episodes": 2, "online.workers": 0, "online.updates_per_step": 0.5,
                           "eval.final_episodes": 1, "augment.per_batch_online": True})  # fmt: skip
    result = train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    online_updates = result["state"]["updates"] - 5
    assert online_updates > 0 and len(calls) == online_updates


def test_online_copies_prioritized_replay_and_a_saved_buffer_that_a_resume_restores(
    dataset, tmp_path, monkeypatch
):
    import numpy as np

    from pixelds.learning.batches import Augmenter

    made = []
    real = Augmenter.copies

    def counting(self, episode):
        out = real(self, episode)
        made.append(
            ("online" if len(episode.action) and not episode.is_expert.all() else "pretrain", len(out))
        )
        return out

    monkeypatch.setattr(Augmenter, "copies", counting)
    cfg = from_dict(TrainConfig, _cfg(dataset, **{
        "algo.name": "dqn_qstar", "pretrain.updates": 2, "online.episodes": 2, "online.workers": 0,
        "online.updates_per_step": 0.3,
        "eval.final_episodes": 1, "checkpoint_every": 1, "augment.copies": 2, "augment.online": True,
        "buffer.prioritized": True, "buffer.capacity": 2000}))  # fmt: skip
    first = Trainer(cfg, tmp_path / "run", progress=False)
    first.train()
    online = [n for phase, n in made if phase == "online"]
    assert len(online) == 2 and sum(online) > 0  # every online episode was offered for copies
    saved = first.buf.state_dict()
    pri = first.buf.priority[: len(first.buf)]
    assert len(np.unique(pri)) > 2  # TD errors set the sampled transitions' priorities

    ckpt = first.run.latest_checkpoint()
    assert (ckpt / "buffer.npz").is_file()  # by default: a resume must not drop online transitions
    again = Trainer(cfg, tmp_path / "run", resume=True, progress=False)
    again.train()  # rebuilds the pre-fill from the datasets, then restores the saved buffer over it
    assert len(again.buf) == len(first.buf) > 0
    restored = again.buf.state_dict()
    assert all(np.array_equal(restored[k], saved[k]) for k in saved)


def test_a_resume_without_a_saved_buffer_says_the_online_transitions_are_lost(dataset, tmp_path, capsys):
    cfg = from_dict(TrainConfig, _cfg(dataset, **{
        "algo.name": "dqn_qstar", "pretrain.updates": 2, "online.episodes": 2, "online.workers": 0,
        "eval.final_episodes": 1, "checkpoint_every": 1, "save_buffer": False}))  # fmt: skip
    first = Trainer(cfg, tmp_path / "run", progress=False)
    first.train()
    assert not (first.run.latest_checkpoint() / "buffer.npz").exists()
    capsys.readouterr()
    # Today's default on the same run: its checkpoints from here on hold the buffer.
    again = Trainer(dataclasses.replace(cfg, save_buffer=True), tmp_path / "run", resume=True, progress=False)
    again.train()
    assert "resuming at online episode 2 without a saved buffer" in capsys.readouterr().err
    assert len(again.buf) < len(first.buf)  # only the pre-fill came back
    assert yaml.safe_load((tmp_path / "run/config.yaml").read_text())["save_buffer"] is True


def test_relayout_moves_objects_in_every_update_and_rejects_a_bad_probability(dataset, tmp_path, monkeypatch):
    from pixelds.learning import batches
    from pixelds.typed_config import ConfigError

    made, used = [], []
    real_relayout, real_tensors = batches.relayout_batch, batches.TensorBatch.from_numpy

    def relayout(batch, *args, **kwargs):
        out, count = real_relayout(batch, *args, **kwargs)
        made.append((out.depth, int(count.sum())))
        return out, count

    def tensors(batch, device):
        used.append(batch.depth)
        return real_tensors(batch, device)

    monkeypatch.setattr(batches, "relayout_batch", relayout)
    monkeypatch.setattr(batches.TensorBatch, "from_numpy", staticmethod(tensors))
    cfg = _cfg(dataset, **{"pretrain.updates": 6, "eval.final_episodes": 1, "augment.relayout": 1.0})
    train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    assert len(made) == 6 and sum(n for _, n in made) > 0  # three loose cubes: most pick states have one free
    assert all(u is m for u, (m, _) in zip(used, made, strict=True))  # the loss sees the moved batch
    with pytest.raises(ConfigError, match="augment.relayout"):
        from_dict(TrainConfig, _cfg(dataset, **{"augment.relayout": 1.5}))


def _kill_when(cmd: list[str], run: Path, ready, what: str) -> str:
    """Start ``cmd``, SIGKILL it once ``ready(LATEST checkpoint name)``; the checkpoint it died after."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    latest = run / "checkpoints/LATEST"
    deadline = time.time() + 240
    try:
        while time.time() < deadline:
            if latest.is_file() and ready(latest.read_text().strip()):
                break
            if proc.poll() is not None:
                pytest.fail(f"the run ended before {what}")
            time.sleep(0.05)
        else:
            pytest.fail(f"no checkpoint {what} within 240 s")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    return latest.read_text().strip()


def test_sigkill_in_pretraining_and_online_resumes_counting_each_update_and_episode_once(dataset, tmp_path):
    import csv
    import json

    recipe = tmp_path / "recipe.yaml"
    cfg = _cfg(dataset, **{"algo.name": "dqn_qstar_guided", "algo.batch_size": 4, "pretrain.updates": 20,
                           "pretrain.checkpoint_every": 5, "online.episodes": 6, "online.workers": 0,
                           "eval.final_episodes": 2, "checkpoint_every": 2})  # fmt: skip
    recipe.write_text(yaml.safe_dump(cfg))
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "pixelds.cli.main", "train", str(recipe), "--out", str(run), "--quiet"]
    # ckpt-UPDATES-EPISODE: killed after a mid-pretraining checkpoint, then after online episode 4.
    mid_pretraining = lambda n: n.endswith("-0000000") and int(n.split("-")[1]) >= 10  # noqa: E731
    died = _kill_when(cmd, run, mid_pretraining, "in pretraining")
    assert 10 <= int(died.split("-")[1]) < 20, died
    pretrain_rows = [r for r in csv.DictReader((run / "metrics.csv").open()) if r["phase"] == "pretrain"]
    assert pretrain_rows and int(pretrain_rows[-1]["updates"]) < 20  # it really died mid-pretraining
    died = _kill_when(cmd + ["--resume"], run, lambda n: n.endswith("0000004"), "after online episode 4")
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]

    rows = list(csv.DictReader((run / "metrics.csv").open()))
    pretrain = [int(x["updates"]) for x in rows if x["phase"] == "pretrain"]
    assert pretrain == list(range(1, 21))  # logged every update (20 / 20), each once
    online = [int(x["episode"]) for x in rows if x["phase"] == "online"]
    assert online == list(range(1, 7)), died
    walls = [float(x["wall_s"]) for x in rows]
    assert walls == sorted(walls) and walls[0] > 0  # the clock counts on across both resumes
    info = json.loads((run / "eval_info.json").read_text())
    state = info["state"]
    assert info["resumed"] is True and state["episode"] == 6 and state["pretrain_updates"] == 20
    online_updates = [int(x["updates"]) for x in rows if x["phase"] == "online"]
    assert online_updates == sorted(online_updates) and online_updates[0] >= 20
    assert state["updates"] >= online_updates[-1] and info["wall_s"] >= walls[-1]


@pytest.mark.parametrize(
    ("fault", "says"),
    [
        ("worker_start:1:raise", "worker 0 could not start: InjectedFault"),
        ("worker_start:1", "died (exit code -9)"),
    ],
    ids=["start-up-error", "killed-at-start"],
)
def test_online_workers_that_cannot_start_end_the_run_with_one_line(
    dataset, tmp_path, monkeypatch, fault, says
):
    cfg = _cfg(dataset, **{"algo.name": "dagger", "pretrain.updates": 0, "online.episodes": 2,
                           "online.workers": 1, "eval.final_episodes": 0})  # fmt: skip
    monkeypatch.setenv("PIXELDS_FAULT", fault)  # the spawned simulator inherits it, this process ignores it
    with pytest.raises(PixeldsError, match=re.escape(says)) as err:
        train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    assert "\n" not in str(err.value)
    if fault.endswith("raise"):
        return
    monkeypatch.delenv("PIXELDS_FAULT")  # and without the fault the same run goes through its worker
    result = train(from_dict(TrainConfig, cfg), tmp_path / "ok", progress=False)
    assert result["state"]["episode"] == 2 and result["state"]["env_steps"] >= 2


def test_bad_configs_are_refused_with_the_key_named(dataset, tmp_path):
    with pytest.raises(PixeldsError, match="online.expert_access is false"):
        Trainer(
            from_dict(
                TrainConfig,
                _cfg(dataset, **{"algo.name": "dagger", "online.episodes": 5, "online.expert_access": False}),
            ),
            tmp_path / "a",
        )
    with pytest.raises(PixeldsError, match="tau\\* of the visited states"):
        Trainer(
            from_dict(
                TrainConfig,
                _cfg(
                    dataset, **{"algo.name": "dqn_qstar", "online.episodes": 5, "online.expert_access": False}
                ),
            ),
            tmp_path / "b",
        )
    # ADET without a live expert works from the pre-filled demonstrations if exploration is noise.
    no_expert = {"algo.name": "adet", "online.episodes": 5, "online.expert_access": False,
                 "online.exploration": "noise"}  # fmt: skip
    Trainer(from_dict(TrainConfig, _cfg(dataset, **no_expert)), tmp_path / "c")
    import torch

    if not torch.cuda.is_available():
        with pytest.raises(PixeldsError, match="no CUDA device"):
            Trainer(from_dict(TrainConfig, _cfg(dataset, device="cuda")), tmp_path / "d")
    with pytest.raises(PixeldsError, match="another setup"):
        train(
            from_dict(TrainConfig, _cfg(dataset, task="house_building_1", env={})),
            tmp_path / "e",
            progress=False,
        )
    with pytest.raises(PixeldsError, match="no datasets\\[0\\].generate|does not exist"):
        train(from_dict(TrainConfig, _cfg(Path("/no/such/ds"))), tmp_path / "f", progress=False)


def test_run_folder_of_another_config_is_refused(dataset, tmp_path):
    cfg = _cfg(dataset, **{"pretrain.updates": 2, "eval.final_episodes": 0})
    train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    with pytest.raises(PixeldsError, match="already exists"):
        train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    # threads only says how the run executes: a resume with another value is the same run.
    threads = _cfg(dataset, **{"pretrain.updates": 2, "eval.final_episodes": 0, "threads": 1})
    train(from_dict(TrainConfig, threads), tmp_path / "run", resume=True, progress=False)
    # A run folder written before an option existed (here: eval.valid_episodes) still resumes.
    stored = yaml.safe_load((tmp_path / "run/config.yaml").read_text())
    del stored["eval"]["valid_episodes"]
    (tmp_path / "run/config.yaml").write_text(yaml.safe_dump(stored, sort_keys=False))
    train(from_dict(TrainConfig, threads), tmp_path / "run", resume=True, progress=False)
    # Killed before its first checkpoint: a resume starts over, without the old attempt's rows.
    import shutil

    shutil.rmtree(tmp_path / "run/checkpoints")
    metrics = tmp_path / "run/metrics.csv"
    metrics.write_text(metrics.read_text() + "pretrain,0,0,999" + "," * 16 + "\n")
    train(from_dict(TrainConfig, threads), tmp_path / "run", resume=True, progress=False)
    assert ",999," not in metrics.read_text() and metrics.read_text().count("phase,") == 1
    other = _cfg(dataset, **{"pretrain.updates": 3, "eval.final_episodes": 0})
    with pytest.raises(PixeldsError, match="belongs to another config"):
        train(from_dict(TrainConfig, other), tmp_path / "run", resume=True, progress=False)


def test_a_second_trainer_in_a_run_folder_is_refused_and_a_refused_new_folder_is_removed(dataset, tmp_path):
    import os

    from pixelds.learning.run_dir import RunDir

    cfg = from_dict(TrainConfig, _cfg(dataset, **{"pretrain.updates": 2, "eval.final_episodes": 0}))
    run = tmp_path / "run"
    held = f"another pixelds process \\(pid {os.getpid()}\\) is training"
    # As a sweep's orphaned run would hold it (flock locks per open file, so this process conflicts too).
    with RunDir(run).lock(), pytest.raises(PixeldsError, match=held):
        train(cfg, run, resume=True, progress=False)
    train(cfg, run, progress=False)  # free again
    assert (run / "eval_info.json").is_file()
    bad = from_dict(TrainConfig, _cfg(Path("/no/such/ds"), **{"eval.final_episodes": 0}))
    with pytest.raises(PixeldsError):
        train(bad, tmp_path / "new", progress=False)
    assert not (tmp_path / "new").exists()


def test_selection_reports_the_best_network_on_selection_seeds(dataset, tmp_path, monkeypatch):
    import json

    import torch

    from pixelds.learning.networks import load_network
    from pixelds.learning.run_dir import find_network
    from pixelds.typed_config import ConfigError

    cfg = from_dict(
        TrainConfig,
        _cfg(dataset, **{"algo.name": "adet_qstar", "algo.batch_size": 4, "pretrain.updates": 5,
                         "online.episodes": 4, "online.workers": 0, "eval.every": 2, "eval.episodes": 1,
                         "eval.final_episodes": 2, "eval.valid_episodes": 1, "checkpoint_every": 2}),
    )  # fmt: skip
    # Scripted selection scores (after pretraining, episodes 2 and 4, and the final network, which had
    # updates after the episode-4 evaluation) make the choice known; test-seed evaluations stay real.
    # The final network ties with episode 2 and wins the tie as the later one.
    scores, scored = iter([50.0, 100.0, 50.0, 100.0]), []
    real = Selection.consider

    def consider(self, net, state):
        if self.scored_updates != state.updates:
            scored.append((state.episode, state.updates, {k: v.clone() for k, v in net.state_dict().items()}))
        return real(self, net, state)

    monkeypatch.setattr(Selection, "consider", consider)
    _script_selection_scores(monkeypatch, cfg, scores)
    run = tmp_path / "run"
    result = train(cfg, run, progress=False)
    sel = result["selection"]
    assert [e for e, _, _ in scored] == [0, 2, 4, 4] and scored[3][1] > scored[2][1]
    assert (sel["episode"], sel["updates"], sel["valid_success"]) == (4, scored[3][1], 1.0)
    assert result["checkpoint"].endswith("/best") and sel["last_pc_success"] == result["pc_success"]
    best = load_network(find_network(run)).state_dict()
    assert all(torch.equal(best[k], v) for k, v in scored[3][2].items())
    assert not all(torch.equal(best[k], v) for k, v in scored[1][2].items())  # episode 2's network
    import csv

    rows = [r for r in csv.DictReader((run / "metrics.csv").open()) if r["valid_success"] != ""]
    assert [float(r["valid_success"]) for r in rows] == [0.5, 1.0, 0.5, 1.0]
    # A resumed (finished) run reports the same selected network.
    again = Trainer(cfg, run, resume=True, progress=False).train()
    assert again["selection"]["updates"] == sel["updates"]
    assert json.loads((run / "eval_info.json").read_text())["resumed"]

    with pytest.raises(ConfigError, match="eval.every > 0"):
        from_dict(TrainConfig, _cfg(dataset, **{"eval.valid_episodes": 5}))
    selecting = {"eval.every": 5, "eval.valid_episodes": 5, "online.episodes": 5}
    with pytest.raises(ConfigError, match="apart from the test seeds"):
        from_dict(TrainConfig, _cfg(dataset, **selecting, **{"eval.valid_seed_start": 1_000_000_010}))
    with pytest.raises(ConfigError, match="held-out seeds"):
        from_dict(TrainConfig, _cfg(dataset, **selecting, **{"eval.valid_seed_start": 999_999_000}))


def test_pretraining_selects_on_selection_seeds_and_split_all_adds_valid(dataset, tmp_path, monkeypatch):
    import torch

    from pixelds.learning.networks import load_network
    from pixelds.learning.prefill import build_buffer
    from pixelds.learning.run_dir import find_network
    from pixelds.typed_config import ConfigError

    cfg = from_dict(
        TrainConfig,
        _cfg(dataset, **{"pretrain.updates": 6, "pretrain.select_every": 2, "eval.valid_episodes": 1,
                         "eval.final_episodes": 2, "datasets": [{"path": str(dataset), "split": "all"}]}),
    )  # fmt: skip
    # Scripted selection scores after updates 2, 4 and 6 make update 4's network the one reported.
    scores, scored = iter([50.0, 100.0, 50.0]), []
    real = Selection.consider

    def consider(self, net, state):
        if self.scored_updates != state.updates:
            scored.append((state.updates, {k: v.clone() for k, v in net.state_dict().items()}))
        return real(self, net, state)

    monkeypatch.setattr(Selection, "consider", consider)
    _script_selection_scores(monkeypatch, cfg, scores)
    result = train(cfg, tmp_path / "run", progress=False)
    assert [u for u, _ in scored] == [2, 4, 6]
    assert (result["selection"]["updates"], result["selection"]["valid_success"]) == (4, 1.0)
    best = load_network(find_network(tmp_path / "run")).state_dict()
    assert all(torch.equal(best[k], v) for k, v in scored[1][1].items())
    # split: all takes the valid split's episodes too (24 generated, the train split holds fewer).
    assert result["prefill"]["episodes"] == 24
    _, train_only = build_buffer(from_dict(TrainConfig, _cfg(dataset)), [str(dataset)], lambda ep: [])
    assert train_only["episodes"] < 24

    with pytest.raises(ConfigError, match="needs eval.valid_episodes"):
        from_dict(TrainConfig, _cfg(dataset, **{"pretrain.select_every": 2}))
    with pytest.raises(ConfigError, match="must be train or all"):
        from_dict(TrainConfig, _cfg(dataset, datasets=[{"path": str(dataset), "split": "valid"}]))


def test_init_starts_from_another_runs_network_and_augmentation_fills_the_buffer(dataset, tmp_path):
    from pixelds.learning.networks import load_network
    from pixelds.learning.run_dir import find_network

    first = tmp_path / "first"
    train(from_dict(TrainConfig, _cfg(dataset, **{"pretrain.updates": 5, "eval.final_episodes": 0})), first,
          progress=False)  # fmt: skip
    cfg = _cfg(dataset, **{"pretrain.updates": 0, "eval.final_episodes": 0, "init": str(first),
                           "augment.copies": 3})  # fmt: skip
    result = train(from_dict(TrainConfig, cfg), tmp_path / "second", progress=False)
    a = load_network(find_network(first)).state_dict()
    b = load_network(find_network(tmp_path / "second")).state_dict()
    assert a.keys() == b.keys() and all(a[k].equal(b[k]) for k in a)
    pre = result["prefill"]
    # Three copies per episode, fewer only for an episode whose copies kept leaving the workspace.
    assert 2 * pre["transitions"] < pre["copy_transitions"] <= 3 * pre["transitions"]
    bad = _cfg(dataset, **{"init": str(first), "network.arch": "equi_unet", "network.unet_channels": 16})
    with pytest.raises(PixeldsError, match="init: .*architecture 'unet'"):
        train(from_dict(TrainConfig, bad), tmp_path / "third", progress=False)


def _script_selection_scores(monkeypatch, cfg: TrainConfig, scores) -> None:
    """Selection-seed evaluations return the next of ``scores``; test-seed ones stay real."""
    from pixelds.learning.evaluate import Evaluator

    real = Evaluator.run

    def run(self, policy, seed_start, episodes, **options):
        if seed_start == cfg.eval.valid_seed_start:
            return {"pc_success": next(scores), "n_episodes": episodes}
        return real(self, policy, seed_start, episodes, **options)

    monkeypatch.setattr(Evaluator, "run", run)


def _record_lrs(monkeypatch) -> list[tuple[bool, int, float]]:
    """(online, episodes finished, learning rate) of every update, in order, as the trainer sets it."""
    seen: list[tuple[bool, int, float]] = []
    real = Trainer._update

    def update(self, settings, online):
        seen.append((online, self.state.episode, self.learner.opt.param_groups[0]["lr"]))
        return real(self, settings, online)

    monkeypatch.setattr(Trainer, "_update", update)
    return seen


def test_pretraining_warms_the_learning_rate_up_from_the_update_counter(dataset, tmp_path, monkeypatch):
    from pixelds.learning.schedules import warmup_factor
    from pixelds.typed_config import ConfigError

    assert [warmup_factor(k, 4) for k in range(6)] == [0.25, 0.5, 0.75, 1.0, 1.0, 1.0]
    assert warmup_factor(0, 0) == 1.0
    seen = _record_lrs(monkeypatch)
    cfg = _cfg(dataset, **{"pretrain.updates": 6, "pretrain.warmup": 4, "pretrain.lr": 2e-3,
                           "eval.final_episodes": 0})  # fmt: skip
    train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    assert [lr for _, _, lr in seen] == pytest.approx([5e-4, 1e-3, 1.5e-3, 2e-3, 2e-3, 2e-3])
    with pytest.raises(ConfigError, match="pretrain.warmup"):
        from_dict(TrainConfig, _cfg(dataset, **{"pretrain.warmup": -1}))


def test_pretraining_anneals_the_learning_rate_to_lr_end_after_the_warm_up(dataset, tmp_path, monkeypatch):
    from pixelds.typed_config import ConfigError

    seen = _record_lrs(monkeypatch)
    cfg = _cfg(dataset, **{"pretrain.updates": 6, "pretrain.warmup": 2, "pretrain.lr": 2e-3,
                           "pretrain.lr_end": 0.0, "eval.final_episodes": 0})  # fmt: skip
    train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    assert [lr for _, _, lr in seen] == pytest.approx([1e-3, 2e-3, 2e-3, 1.5e-3, 1e-3, 5e-4])
    with pytest.raises(ConfigError, match="pretrain.lr_end"):
        from_dict(TrainConfig, _cfg(dataset, **{"pretrain.lr_end": -1e-4}))
    with pytest.raises(ConfigError, match="pretrain.lr_end: needs"):
        from_dict(
            TrainConfig,
            _cfg(dataset, **{"pretrain.updates": 4, "pretrain.warmup": 4, "pretrain.lr_end": 0.0}),
        )


def test_online_learning_rate_anneals_to_lr_end_over_the_online_episodes(dataset, tmp_path, monkeypatch):
    from pixelds.typed_config import ConfigError

    recorded = _record_lrs(monkeypatch)
    cfg = _cfg(dataset, **{"pretrain.updates": 2, "pretrain.lr": 5e-3, "algo.name": "dagger",
                           "algo.batch_size": 4, "online.episodes": 4, "online.updates_per_step": 1.0,
                           "online.lr_end": 0.0, "eval.final_episodes": 0})  # fmt: skip
    train(from_dict(TrainConfig, cfg), tmp_path / "run", progress=False)
    seen = [(episode, lr) for online, episode, lr in recorded if online]
    lrs = [lr for _, lr in seen]
    assert lrs == sorted(lrs, reverse=True)  # never back up
    for episode, lr in seen:  # episode = online episodes finished before the update
        assert lr == pytest.approx(1e-3 * (1 - episode / 4))
    assert {e for e, _ in seen} >= {0, 1, 2, 3}
    with pytest.raises(ConfigError, match="online.lr_end"):
        from_dict(TrainConfig, _cfg(dataset, **{"online.lr_end": -1e-4}))


def _damaged_cfg(dataset: Path) -> TrainConfig:
    return from_dict(TrainConfig, _cfg(dataset, **{
        "algo.name": "dqn_guided", "pretrain.updates": 4, "online.episodes": 3, "online.workers": 0,
        "eval.final_episodes": 1, "checkpoint_every": 1}))  # fmt: skip


@pytest.fixture(scope="module")
def killed_after_episode_2(dataset, tmp_path_factory) -> Path:
    """A run killed right after its checkpoint at online episode 2 (the one before: episode 1)."""
    from pixelds.learning.run_dir import RunDir

    run = tmp_path_factory.mktemp("killed") / "run"
    real_save = RunDir.save_checkpoint

    def save_then_die(self, name, write):
        folder = real_save(self, name, write)
        if name.endswith("-0000002"):
            raise KeyboardInterrupt
        return folder

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(RunDir, "save_checkpoint", save_then_die)
        with pytest.raises(KeyboardInterrupt):
            train(_damaged_cfg(dataset), run, progress=False)
    return run


@pytest.mark.parametrize(
    ("damage", "says"),
    [
        ("network/model.safetensors:truncate", "network: "),
        ("optim.pt:truncate", "optim.pt: "),
        ("target/config.json:delete", "target/config.json is missing"),
    ],
    ids=["truncated-weights", "truncated-optimiser", "missing-file"],
)
def test_a_damaged_latest_checkpoint_is_passed_over_and_the_run_resumes_and_finishes(
    dataset, killed_after_episode_2, tmp_path, capsys, damage, says
):
    import csv

    run = tmp_path / "run"
    shutil.copytree(killed_after_episode_2, run)
    latest = run / "checkpoints" / (run / "checkpoints/LATEST").read_text().strip()
    assert latest.name.endswith("-0000002")
    where, how = damage.split(":")
    if how == "truncate":
        data = (latest / where).read_bytes()
        (latest / where).write_bytes(data[: len(data) // 2])
    else:
        (latest / where).unlink()
    capsys.readouterr()

    result = train(_damaged_cfg(dataset), run, resume=True, progress=False)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"checkpoint {latest.name} is damaged ({says}" in err[0], err
    assert err[0].endswith("-0000001")  # resumed from the checkpoint after episode 1
    assert result["resumed"] is True and result["state"]["episode"] == 3
    rows = csv.DictReader((run / "metrics.csv").open())
    assert [int(r["episode"]) for r in rows if r["phase"] == "online"] == [1, 2, 3]  # 2 again, once
    assert (run / "checkpoints/damaged" / latest.name).is_dir()  # set aside, not deleted


def test_eval_falls_back_past_a_damaged_checkpoint_and_refuses_when_none_is_intact(dataset, tmp_path, capsys):
    from pixelds.learning.run_dir import find_network

    cfg = from_dict(TrainConfig, _cfg(dataset, **{
        "algo.name": "dagger", "pretrain.updates": 2, "online.episodes": 2, "online.workers": 0,
        "eval.final_episodes": 1, "checkpoint_every": 1}))  # fmt: skip
    run = tmp_path / "run"
    train(cfg, run, progress=False)
    ckpts = sorted((run / "checkpoints").glob("ckpt-*"))
    assert len(ckpts) == 2
    # Killed after the newest was renamed into place but before LATEST moved on: the newest still counts.
    (run / "checkpoints/LATEST").write_text(ckpts[0].name + "\n")
    assert find_network(run) == ckpts[1] / "network"
    (ckpts[1] / "network/model.safetensors").write_bytes(b"")
    capsys.readouterr()
    assert find_network(run) == ckpts[0] / "network"
    err = capsys.readouterr().err
    assert "is damaged" in err and "is not the checkpoint eval_info.json scored" in err
    (ckpts[0] / "optim.pt").unlink()
    with pytest.raises(PixeldsError, match="no intact checkpoint"):
        find_network(run)
