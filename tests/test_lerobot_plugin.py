"""LeRobot's own commands reach pixelds: plugin discovery registers the policy and env types, the LeRobot
env view carries observations exactly, a run folder is a LeRobot policy folder whose processors give the
run's own actions, and a fresh policy (what lerobot-train builds) saves a checkpoint pixelds loads.
scripts/check_wheel.sh runs lerobot-eval and lerobot-train themselves on the installed wheels."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

import pixelds
from pixelds.learning.config import TrainConfig
from pixelds.learning.networks import load_network
from pixelds.learning.run_dir import find_network
from pixelds.learning.trainer import train
from pixelds.typed_config import from_dict

ENV = {"num_cubes": 2}


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    cfg = {
        "name": "plugin-test", "task": "block_stacking", "env": ENV,
        "network": {"arch": "unet", "unet_channels": 8},
        "algo": {"name": "bc", "lr": 1e-3, "batch_size": 4},
        "datasets": [{"path": str(tmp_path_factory.mktemp("ds") / "bs2"), "generate": {"episodes": 2,
                                                                                     "workers": 1}}],
        "pretrain": {"updates": 3}, "eval": {"final_episodes": 1},
    }  # fmt: skip
    root = tmp_path_factory.mktemp("plugin") / "run"
    train(from_dict(TrainConfig, cfg), root, progress=False)
    return root


def test_plugin_discovery_registers_the_policy_and_env_types():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins as r; r()\n"
        "from lerobot.configs.policies import PreTrainedConfig as P\n"
        "from lerobot.envs.configs import EnvConfig as E\n"
        "from lerobot.policies.factory import get_policy_class as g\n"
        "print('pixelds' in P.get_known_choices(), 'pixelds' in E.get_known_choices(), g('pixelds').__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "True", "PixeldsPolicy"], out.stderr[-2000:]


def test_env_view_plays_the_held_out_seed_and_packs_the_observation_exactly():
    from pixelds.env.lerobot_env import LeRobotView, PixeldsEnv
    from pixelds.policies.configuration_pixelds import DEPTH, IN_HAND, STATE
    from pixelds.policies.processor_pixelds import ENV_STATE, UnpackEnvState

    view = LeRobotView("block_stacking", **ENV)
    obs, info = view.reset(seed=1000)  # lerobot-eval's first seed by default
    assert info["seed"] == 1_000_000_000 and view.observation_space.contains(obs)
    direct, _ = pixelds.make("block_stacking", **ENV).reset(seed=1_000_000_000)
    step = UnpackEnvState(pixels=90, in_hand_size=24)
    # preprocess_observation turns the vector into a float tensor and the grey uint8 pictures into images
    # of the policy's names; the step replaces those with the exact ones.
    picture = torch.from_numpy(obs["pixels"]["depth"]).permute(2, 0, 1)[None].float() / 255
    assert obs["pixels"]["in_hand"].shape == (24, 24, 3) and picture.shape == (1, 3, 90, 90)
    out = step.observation({ENV_STATE: torch.from_numpy(obs["environment_state"])[None], DEPTH: picture})
    assert torch.equal(out[DEPTH][0, 0], torch.from_numpy(direct["depth"]))
    assert torch.equal(out[IN_HAND][0, 0], torch.from_numpy(direct["in_hand"]))
    assert out[STATE].tolist() == [[0.0]]
    # lerobot 0.7 wants a 1-D Box of actions; the policy's float indices step the env as the integers do.
    assert view.action_space.shape == (3,) and view.action_space.contains(np.array([89, 89, 7], np.float32))
    _, reward, terminated, _, info = view.step(np.array([0.0, 0.0, 0.0], np.float32))
    assert set(info) == {"is_success", "seed"} and not info["is_success"]
    assert PixeldsEnv(task="house_building_4").features["environment_state"].shape == (90 * 90 + 24 * 24 + 1,)
    with pytest.raises(ValueError, match="unknown pixelds task"):
        PixeldsEnv(task="tower")
    with pytest.raises(ValueError, match="network wants 8677"):
        step.observation({ENV_STATE: torch.zeros(1, 10)})


def test_run_folder_is_a_lerobot_policy_whose_processors_give_the_runs_actions(run):
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.utils import preprocess_observation
    from lerobot.policies.factory import make_pre_post_processors

    from pixelds.env.lerobot_env import LeRobotView
    from pixelds.learning.policy import states_to_tensors
    from pixelds.policies import PixeldsPolicy

    assert find_network(run).parent.parent.name == "checkpoints"  # pixelds still reads its checkpoint
    cfg = PreTrainedConfig.from_pretrained(run)
    policy = PixeldsPolicy.from_pretrained(run).eval()
    pre, post = make_pre_post_processors(cfg, pretrained_path=str(run))
    view, env = LeRobotView("block_stacking", **ENV), pixelds.make("block_stacking", **ENV)
    seeds = [1000, 1001, 1002]
    obs = [view.reset(seed=s)[0] for s in seeds]
    batch = preprocess_observation({
        "environment_state": np.stack([o["environment_state"] for o in obs]),
        "pixels": {k: np.stack([o["pixels"][k] for o in obs]) for k in ("depth", "in_hand")},
    })  # fmt: skip
    actions = post(policy.select_action(pre(batch)))
    states = [env.reset(seed=1_000_000_000 + i)[0] for i in range(3)]
    net = load_network(find_network(run)).eval()
    with torch.no_grad():
        want, _ = net.greedy(*states_to_tensors(states, torch.device("cpu")))
    assert torch.equal(actions, want)


def test_a_fresh_policy_takes_its_size_and_task_from_the_dataset_and_saves_what_pixelds_loads(tmp_path):
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.optim.optimizers import save_optimizer_state

    from pixelds.policies import PixeldsConfig, PixeldsPolicy

    root = tmp_path / "ds"
    (root / "meta").mkdir(parents=True)
    facts = {"generation": {"task": "house_building_1"}, "env_config": {"pixels": 64, "in_hand_size": 20}}
    (root / "meta/pixelds.json").write_text(json.dumps(facts))
    cfg = PixeldsConfig(arch="unet", input_features={
        "observation.images.depth": PolicyFeature(type=FeatureType.VISUAL, shape=(1, 64, 64)),
        "observation.images.in_hand": PolicyFeature(type=FeatureType.VISUAL, shape=(1, 20, 20)),
        "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(1,)),
    })  # fmt: skip
    policy = PixeldsPolicy(cfg, dataset_meta=SimpleNamespace(root=root))
    assert cfg.task == "house_building_1" and cfg.env["pixels"] == 64 and cfg.config["in_hand_size"] == 20
    opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-3)
    batch = {
        "observation.images.depth": torch.zeros(2, 1, 64, 64),
        "observation.images.in_hand": torch.zeros(2, 1, 20, 20),
        "observation.state": torch.zeros(2, 1),
        "action": torch.tensor([[3, 4, 0], [-1, -1, -1]]),
    }
    loss, _ = policy.forward(batch)
    loss.backward()
    opt.step()
    (tmp_path / "state").mkdir()
    save_optimizer_state(opt, tmp_path / "state")  # safetensors: no channels-last moments
    policy.save_pretrained(tmp_path / "policy")
    saved = {p.name for p in (tmp_path / "policy").iterdir()}
    want = {"config.json", "model.safetensors", "policy_preprocessor.json",
            "policy_postprocessor.json"}  # fmt: skip
    assert saved >= want
    net = load_network(tmp_path / "policy")
    for a, b in zip(net.parameters(), policy.network.parameters(), strict=True):
        assert torch.equal(a, b)
