"""Online learning without the live expert: self-imitation stores only successful episodes, labelled
with their own actions; softmax-sampled exploration; every run counts the expert queries it used."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from pixelds.learning.collector import to_episode
from pixelds.learning.config import TrainConfig
from pixelds.learning.networks import build_network
from pixelds.learning.plotting import curve, load_run
from pixelds.learning.policy import _sample_action
from pixelds.learning.trainer import Trainer
from pixelds.typed_config import from_dict


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec

    root = tmp_path_factory.mktemp("no_expert") / "bs3"
    generate(GenerationSpec(task="block_stacking", env={"num_cubes": 3}), 12, root, workers=2, progress=False)
    return root


def _cfg(dataset: Path, **online) -> dict:
    return {
        "name": "test", "task": "block_stacking", "env": {"num_cubes": 3},
        "network": {"arch": "unet", "unet_channels": 8},
        "algo": {"name": "bc", "lr": 1e-3, "batch_size": 8},
        "datasets": [{"path": str(dataset)}],
        "pretrain": {"updates": 60},
        "online": {"episodes": 6, "workers": 0, "updates_per_step": 0.5, **online},
        "eval": {"every": 3, "episodes": 2, "final_episodes": 2},
    }  # fmt: skip


def _episode(success: bool) -> dict:
    obs = {"depth": np.zeros((4, 4), np.float32), "in_hand": np.zeros((2, 2), np.float32), "holding": False}
    info = {"expert_action": np.array([1, 2, 0]), "tau_star": 3, "success": False}
    return {
        "obs": [obs] * 3,
        "info": [info, info, {**info, "success": success}],
        "actions": [np.array([3, 3, 1]), np.array([0, 1, 2])],
        "rewards": [0.0, float(success)],
        "expert": [False, False],
    }


def test_self_imitation_labels_a_success_with_its_own_actions_and_a_failure_with_nothing():
    won = to_episode(_episode(True), terminal=True, expert_access=False, self_imitate=True)
    assert won.expert_action.tolist() == [[3, 3, 1], [0, 1, 2], [-1, -1, -1]]
    assert won.is_expert.all() and (won.tau == -1).all()  # no tau* of online states either
    lost = to_episode(_episode(False), terminal=False, expert_access=False, self_imitate=True)
    assert (lost.expert_action == -1).all() and not lost.is_expert.any()


def test_dagger_keeps_an_optimal_action_as_its_label_and_takes_the_expert_s_elsewhere():
    ep = _episode(False)
    # tau* 3, 2, 2: the first action made a shortest plan's progress, the second did not
    ep["info"] = [{**i, "tau_star": t} for i, t in zip(ep["info"], (3, 2, 2), strict=True)]
    kept = to_episode(ep, terminal=False, expert_access=True, keep_optimal=True)
    assert kept.expert_action.tolist() == [[3, 3, 1], [1, 2, 0], [1, 2, 0]]
    assert to_episode(ep, terminal=False, expert_access=True).expert_action[:2].tolist() == [[1, 2, 0]] * 2
    with pytest.raises(ValueError, match="keep_optimal_actions: needs online.expert_access"):
        from_dict(TrainConfig, _cfg(Path("unused"), expert_access=False, keep_optimal_actions=True))


def test_sampled_exploration_follows_the_softmax_of_the_q_map():
    q = torch.full((2, 3, 4), -50.0)
    q[1, 2, 3], q[0, 0, 1] = 0.0, np.log(3.0)  # probabilities 1/4 and 3/4, the rest ~0
    rng = np.random.default_rng(0)
    draws = [tuple(_sample_action(q, 1.0, rng)) for _ in range(2000)]
    assert set(draws) == {(2, 3, 1), (0, 1, 0)}  # [row, col, rot]
    assert abs(draws.count((0, 1, 0)) / len(draws) - 0.75) < 0.04


def test_no_expert_run_stores_only_its_successes_and_counts_no_online_queries(dataset, tmp_path):
    cfg = from_dict(TrainConfig, _cfg(dataset, expert_access=False, self_imitation=True,
                                      exploration="sample", eps_start=0.5, eps_end=0.5))  # fmt: skip
    trainer = Trainer(cfg, tmp_path / "run", progress=False)
    result = trainer.train()
    rows = list(csv.DictReader((tmp_path / "run/metrics.csv").open()))
    online = [r for r in rows if r["phase"] == "online"]
    demo = result["prefill"]["transitions"]
    assert result["expert_queries"] == {"total": demo, "demonstration_states": demo, "online_states": 0}
    assert {int(r["expert_queries"]) for r in rows} == {demo}
    won = sum(int(r["length"]) for r in online if r["train_success"] == "1")
    # The buffer holds the demonstrations and the successful episodes' transitions, all imitated.
    assert trainer.buf.num_expert() == demo + won and len(trainer.buf) == demo + won
    saved = json.loads((tmp_path / "run/eval_info.json").read_text())
    assert saved["expert_queries"]["online_states"] == 0
    # On the expert-queries axis the whole run stands at its demonstrations: episode 0, 3, 6, final.
    xs, ys = curve([load_run(tmp_path / "run")], "eval", x="expert_queries")
    assert xs.tolist() == [demo] * 4 and ys.shape == (1, 4)


def test_dagger_counts_every_online_state_it_had_labelled(dataset, tmp_path):
    cfg = {**_cfg(dataset, eps_start=0.0, eps_end=0.0, episodes=4),
           "algo": {"name": "dagger", "batch_size": 4}, "pretrain": {"updates": 20},
           "eval": {"every": 2, "episodes": 1, "final_episodes": 0}}  # fmt: skip
    cfg = from_dict(TrainConfig, cfg)  # a short run without a final evaluation: the counts are the point
    result = Trainer(cfg, tmp_path / "run", progress=False).train()
    steps = result["state"]["env_steps"]
    assert result["expert_queries"]["online_states"] == steps > 0
    assert result["expert_queries"]["total"] == result["prefill"]["transitions"] + steps
    xs, _ = curve([load_run(tmp_path / "run")], "eval", x="expert_queries")
    assert xs[0] == result["prefill"]["transitions"] and xs[-1] == result["expert_queries"]["total"]
    assert (np.diff(xs) >= 0).all()


def test_self_imitation_needs_an_imitation_term(dataset):
    from pixelds.errors import PixeldsError

    with pytest.raises(PixeldsError, match="online.self_imitation: algorithm dqn has no imitation term"):
        from_dict(TrainConfig, {**_cfg(dataset, self_imitation=True), "algo": {"name": "dqn"}})


def test_parallel_simulators_start_no_more_episodes_than_asked():
    from pixelds.learning.collector import OnlineCollector

    class OneStepPool:
        n = 2

        def reset(self, indices, seeds):
            return [({}, {"expert_action": None}) for _ in seeds]

        def step(self, indices, actions):
            return [({}, 0.0, True, False, {"success": False}) for _ in indices]

    collector = OnlineCollector(OneStepPool(), seed_start=0, first=0, total=3, expert_access=False)
    seeds = []
    while True:
        stepped, finished = collector.step(lambda obs, experts: (np.zeros((len(obs), 3)), [False] * len(obs)))
        if not stepped:
            break
        seeds += [ep["seed"] for ep, _ in finished]
    assert seeds == [0, 1, 2]


def test_expert_effort_picture_takes_a_literature_anchor_and_rejects_a_bad_one(tmp_path):
    import shutil
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    script = [sys.executable, str(root / "scripts/studies/plot_expert_effort.py")]
    run = tmp_path / "dagger/demos_10/seed-0"  # one committed run, so that later seeds change nothing here
    shutil.copytree(root / "results/no_expert/house_building_4_dagger_picks_only/demos_10/seed-0", run)
    arm = ["--arm", str(tmp_path / "dagger")]
    out = tmp_path / "effort.png"
    ok = subprocess.run([*script, *arm, "--anchor", "ASR", "1000", "2000", "0.91", "--out", str(out)],
                        capture_output=True, text=True)  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    assert out.stat().st_size > 0
    assert "| dagger-house_building_4-picks_only-demos_10 | 1 | 12843 |" in ok.stdout
    assert "| ASR (published) | | 1000-2000 | 91.0% | | |" in ok.stdout
    bad = subprocess.run([*script, *arm, "--anchor", "ASR", "many", "2000", "0.91", "--out", str(out)],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and "--anchor takes LABEL XMIN XMAX SUCCESS" in bad.stderr


def test_expert_effort_picture_styles_an_arm_by_its_name_and_colours_it_by_its_count():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts/studies/plot_expert_effort.py"
    spec = importlib.util.spec_from_file_location("plot_expert_effort", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.label_of("dagger-house_building_4-picks_only-demos_05") == ("dagger picks only", 5)
    assert script.label_of("no_expert-house_building_4-demos_10") == ("no expert", 10)
    assert script.label_of("no_expert-house_building_4-demos_05_long") == ("no expert long", 5)
    assert script.label_of("no_expert-block_stacking-no_ema-demos_50") == ("no expert no ema", 50)
    assert script.label_of("dqn-house_building_2") == ("dqn", None)


def test_the_moving_average_steps_towards_the_trained_weights_and_acts_with_them():
    """online.ema: after an update the average is decay * itself + (1 - decay) * the trained weights, and
    its no-grad forward (with cached expanded filters) computes with the new average, not a stale one."""
    from pixelds.learning.learner import Learner

    small = {"network": {"arch": "equi_unet", "unet_channels": 16}, "env": {"pixels": 32}}
    cfg = from_dict(TrainConfig, {**small, "online": {"ema": 0.75}})
    learner = Learner(cfg, torch.device("cpu"))
    net, ema = learner.net, learner.ema
    assert learner.policy is ema and ema is not net
    depth = torch.zeros(1, 32, 32)
    depth[0, 10:16, 12:18] = 0.03
    in_hand, hold = torch.zeros(1, 24, 24), torch.zeros(1, dtype=torch.long)
    with torch.no_grad():
        before = ema.q_all(depth, in_hand, hold)  # expands and caches the average's filters
        old = {k: v.clone() for k, v in ema.state_dict().items()}
        for p in net.parameters():
            p.add_(0.05 * torch.randn_like(p))  # as an optimizer step would, in place
        learner.update_average()
        after = ema.q_all(depth, in_hand, hold)
    trained = net.state_dict()
    for key, value in ema.state_dict().items():
        assert torch.allclose(value, 0.75 * old[key] + 0.25 * trained[key], atol=1e-6), key
    fresh = build_network(cfg.network).eval()
    fresh.load_state_dict(ema.state_dict())
    with torch.no_grad():
        assert torch.allclose(after, fresh.q_all(depth, in_hand, hold), atol=1e-5)
    assert not torch.allclose(after, before, atol=1e-4)
    learner.start_average()
    assert all(torch.equal(v, trained[k]) for k, v in ema.state_dict().items())


def test_a_run_with_a_moving_average_reports_and_exports_it_and_a_fork_without_one_starts_it(
    dataset, tmp_path, monkeypatch
):
    import yaml

    from pixelds.learning.learner import Learner
    from pixelds.learning.networks import load_network
    from pixelds.learning.run_dir import find_network
    from pixelds.typed_config import to_dict

    plain = _cfg(dataset, expert_access=False, self_imitation=True, exploration="sample", episodes=3)
    plain["eval"] = {"every": 3, "episodes": 1, "final_episodes": 1}
    run = tmp_path / "run"
    Trainer(from_dict(TrainConfig, plain), run, progress=False).train()  # no average
    assert not list(run.glob("checkpoints/*/ema"))
    # Fork it at episode 3 with an average and 3 more episodes: the average starts from the trained
    # weights. The last checkpoint is the episode-3 one of the online phase, but for its phase.
    state = next(run.glob("checkpoints/ckpt-*-0000003/state.json"))
    meta = json.loads(state.read_text())
    state.write_text(json.dumps({**meta, "trainer": {**meta["trainer"], "phase": "online"}}))
    cfg = from_dict(TrainConfig, {**plain, "online": {**plain["online"], "episodes": 6, "ema": 0.9}})
    (run / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    forked = load_network(state.parent / "network").state_dict()
    starts, real = [], Learner.update_average

    def update_average(self):  # the average before its first step is the fork's network
        if not starts:
            starts.append(all(torch.equal(v, forked[k]) for k, v in self.ema.state_dict().items()))
        real(self)

    monkeypatch.setattr(Learner, "update_average", update_average)
    result = Trainer(cfg, run, resume=True, progress=False).train()
    assert starts == [True]
    assert result["state"]["episode"] == 6
    assert result["network"] == "ema" and result["checkpoint"].endswith("/ema")
    reported = find_network(run)
    assert reported.name == "ema" and reported.parent.name == Path(result["checkpoint"]).parent.name
    ema, trained = load_network(reported).state_dict(), load_network(reported.parent / "network").state_dict()
    assert not all(torch.equal(v, trained[k]) for k, v in ema.items())  # updates since episode 3 moved it
    # The run folder's LeRobot policy copy is the average too.
    from safetensors.torch import load_file

    exported = load_file(run / "model.safetensors")
    assert any(k.endswith(next(iter(ema))) for k in exported)
    for key, value in exported.items():
        name = next(k for k in ema if key.endswith(k))
        assert torch.equal(value, ema[name]), key
    # A push stages the average: the network eval_info.json scored.
    from pixelds.policies.publish import stage_policy

    stage_policy(run, tmp_path / "staged", "someone/hb-ema")
    staged = load_file(tmp_path / "staged/model.safetensors")
    assert all(torch.equal(v, exported[k]) for k, v in staged.items())


def test_pretraining_checkpoints_hold_no_average_and_the_first_online_one_holds_the_pretrained_net(
    dataset, tmp_path
):
    from pixelds.learning.networks import load_network
    from pixelds.learning.run_dir import find_network

    cfg = _cfg(dataset, ema=0.9, episodes=0)
    cfg["pretrain"] = {"updates": 40, "checkpoint_every": 20}
    cfg["eval"] = {"final_episodes": 1}
    run = tmp_path / "run"
    Trainer(from_dict(TrainConfig, cfg), run, progress=False).train()
    pretraining, online = sorted(run.glob("checkpoints/ckpt-*"))  # at updates 20 and 40
    assert not (pretraining / "ema").exists() and find_network(pretraining).name == "network"
    ema, net = (load_network(online / part).state_dict() for part in ("ema", "network"))
    assert all(torch.equal(v, net[k]) for k, v in ema.items())  # no online update yet
    assert find_network(run) == online / "ema"


def test_online_ema_must_be_a_decay_below_one():
    from pixelds.errors import PixeldsError

    with pytest.raises(PixeldsError, match=r"^online\.ema: must be >= 0 and < 1, got 1\.0$"):
        from_dict(TrainConfig, {"online": {"ema": 1.0}})


def test_a_curve_pools_its_checkpoints_evaluations_on_more_test_seeds(tmp_path):
    """extend_curve.py records evaluations on further test seeds by the episode in the checkpoint's
    name; no_expert_table.py --more-seeds pools each point with them, refuses an evaluation of a
    checkpoint other than the one the curve evaluated, and leaves a point without one out of the dip."""
    import shutil
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    run = tmp_path / "arm/seed-2"
    run.mkdir(parents=True)
    for name in ("config.yaml", "metrics.csv", "eval_info.json"):  # 78% at episode 0, 66% at 300 (50 seeds)
        shutil.copy(root / "results/no_expert/house_building_4/demos_10/seed-2" / name, run / name)
    evals = []
    for episode, updates, pc in ((0, 4000, 66.0), (300, 4917, 80.0)):
        path = tmp_path / f"e{episode}.json"
        info = {"checkpoint": f"x/ckpt-{updates:09d}-{episode:07d}/network", "seed_start": 1000000050,
                "n_episodes": 50, "pc_success": pc}  # fmt: skip
        path.write_text(json.dumps(info))
        evals.append(str(path))
    extend = [sys.executable, str(root / "scripts/studies/extend_curve.py"), str(run)]
    table = [sys.executable, str(root / "scripts/studies/no_expert_table.py"), str(tmp_path / "arm")]
    assert subprocess.run([*extend, *evals], capture_output=True, text=True).returncode == 0
    out = subprocess.run([*table, "--more-seeds"], capture_output=True, text=True, check=True).stdout
    row = next(line for line in out.splitlines() if line.startswith("| seed-2"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "72%" and cells[4] == "73%"  # (78 + 66) / 2 and (66 + 80) / 2
    assert cells[3] == "68% (50)" and cells[13] == "none"  # 68% at 200 on 50 seeds only is not a dip
    plain = subprocess.run(table, capture_output=True, text=True, check=True).stdout
    assert "| +12 pts |" in plain  # the first 50 seeds alone: 66% at 300 against 78%
    wrong = tmp_path / "e300.json"
    wrong.write_text(wrong.read_text().replace("ckpt-000004917", "ckpt-000004918"))
    assert subprocess.run([*extend, *evals], capture_output=True, text=True).returncode == 0
    bad = subprocess.run([*table, "--more-seeds"], capture_output=True, text=True)
    assert bad.returncode != 0 and "episode 300 was evaluated at 4917 updates" in bad.stderr


def test_each_curve_point_keeps_the_network_it_scored_and_extend_curve_scores_it_again(dataset, tmp_path):
    """RUN/curve/ holds the network behind every test point (checkpoints keep only the last two);
    extend_curve.py evaluates them, and on the curve's own seeds each repeats its point."""
    import subprocess
    import sys

    cfg = _cfg(dataset, expert_access=False, self_imitation=True, exploration="sample", ema=0.9)
    run = tmp_path / "run"
    Trainer(from_dict(TrainConfig, {**cfg, "checkpoint_every": 3}), run, progress=False).train()
    rows = [r for r in csv.DictReader((run / "metrics.csv").open()) if r["eval_success"]]
    kept = sorted(p.name for p in (run / "curve").iterdir())
    assert kept == [f"ckpt-{int(r['updates']):09d}-{int(r['episode']):07d}" for r in rows]  # episodes 0, 3, 6
    from safetensors.torch import load_file

    at_six = run / "checkpoints" / kept[-1]  # the checkpoint of episode 6, written after its evaluation
    scored, ema, trained = (load_file(p / "model.safetensors") for p in
                            (run / "curve" / kept[-1], at_six / "ema", at_six / "network"))  # fmt: skip
    assert all(torch.equal(v, ema[k]) for k, v in scored.items())  # the average acts and is scored
    assert not all(torch.equal(v, trained[k]) for k, v in scored.items())
    root = Path(__file__).resolve().parents[1]
    script = [sys.executable, str(root / "scripts/studies/extend_curve.py"), str(run)]
    from pixelds.env.seeds import EVAL_SEED_START  # the curve's test seeds (eval.seed_start unset)

    seeds = ["--seed-start", str(EVAL_SEED_START), "--episodes", "2"]
    subprocess.run([*script, *seeds], check=True, capture_output=True)
    again = list(csv.DictReader((run / "curve_more_seeds.csv").open()))
    assert [(a["episode"], float(a["eval_success"])) for a in again] == [
        (r["episode"], float(r["eval_success"])) for r in rows
    ]
