"""The Gymnasium environment: API, bad input, determinism and real physics."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pixelds
from pixelds.expert.abstraction import CENTRED
from pixelds.sim.shapes import Kind


@pytest.fixture(scope="module")
def env():
    e = pixelds.make("block_stacking")
    yield e
    e.close()


@pytest.mark.parametrize("env_id", list(pixelds.ENV_IDS.values()))
def test_registered_ids_pass_gymnasium_checker(env_id):
    e = gym.make(env_id)
    check_env(e.unwrapped, skip_render_check=True)
    obs, info = e.reset(seed=3)
    assert set(obs) == {"depth", "in_hand", "holding"}
    assert obs["depth"].shape == (90, 90) and obs["depth"].dtype == np.float32
    assert obs["in_hand"].shape == (24, 24)
    assert {"tau_star", "expert_action", "success", "invalid", "seed"} <= set(info)
    assert e.action_space.nvec.tolist() == [90, 90, 8]
    e.close()


def test_heightmap_is_orthographic_and_metric(env):
    obs, _ = env.reset(seed=0)
    depth = obs["depth"]
    # Cubes are 3 cm tall and 3 cm wide: heights in metres, footprints about 9 x 9 pixels.
    assert abs(float(depth.max()) - 0.03) < 1e-4
    total_area = (depth > 0.015).sum() * env.workspace.resolution**2
    assert abs(total_area - 4 * 0.03**2) < 0.4 * 0.03**2


@pytest.mark.parametrize(
    "action,match",
    [
        (np.array([1, 2]), "shape"),
        (np.array([[1, 2, 3]]), "shape"),
        (np.array([1.0, 2.0, 3.0]), "integers"),
        (np.array([np.nan, 2.0, 3.0]), "NaN"),
        (np.array([90, 2, 3]), "row=90 out of range"),
        (np.array([0, -1, 3]), "col=-1 out of range"),
        (np.array([0, 1, 8]), "rot=8 out of range"),
        (np.array(["a", "b", "c"]), "integers"),
    ],
)
def test_bad_actions_raise_value_error(env, action, match):
    env.reset(seed=1)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("seed", [-1, 1.5, "7", True])
def test_bad_seeds_raise(env, seed):
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        env.reset(seed=seed)


def test_unknown_task_and_config_keys_list_valid_ones():
    with pytest.raises(ValueError, match="valid tasks: block_stacking, house_building_1"):
        pixelds.make("tower_of_hanoi")
    with pytest.raises(ValueError, match="valid keys here: pixels, workspace_size"):
        pixelds.make("block_stacking", pixel=64)
    with pytest.raises(ValueError, match="num_cubes"):
        pixelds.make("house_building_1", num_cubes=3)
    with pytest.raises(ValueError, match="pixels"):
        pixelds.make("block_stacking", pixels="big")


def test_configurable_size_and_cubes():
    e = pixelds.make("block_stacking", pixels=64, num_cubes=3, num_rotations=4)
    obs, info = e.reset(seed=5)
    assert obs["depth"].shape == (64, 64)
    assert info["tau_star"] == 4
    assert e.action_space.nvec.tolist() == [64, 64, 4]
    e.close()


def _rollout_digest(task: str, seed: int) -> str:
    e = pixelds.make(task)
    obs, info = e.reset(seed=seed)
    h = hashlib.sha256()
    done = False
    while not done:
        for k in ("depth", "in_hand"):
            h.update(obs[k].tobytes())
        h.update(bytes([obs["holding"]]))
        obs, _, term, trunc, info = e.step(info["expert_action"])
        done = term or trunc
    h.update(obs["depth"].tobytes())
    e.close()
    return h.hexdigest()


def test_same_seed_same_actions_bit_identical_in_process_and_across_processes():
    a = _rollout_digest("house_building_3", 11)
    b = _rollout_digest("house_building_3", 11)
    assert a == b
    code = (
        "import sys; sys.path.insert(0, 'tests'); from test_env import _rollout_digest; "
        "print(_rollout_digest('house_building_3', 11))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == a
    assert _rollout_digest("house_building_3", 12) != a


def test_reset_after_other_episodes_is_unchanged(env):
    first, _ = env.reset(seed=21)
    env.reset(seed=22)
    env.step(env.action_space.sample())
    again, _ = env.reset(seed=21)
    assert np.array_equal(first["depth"], again["depth"])


def test_grasp_at_empty_table_fails(env):
    obs, info = env.reset(seed=2)
    depth = obs["depth"]
    # The emptiest pixel: farthest from anything taller than 1 mm.
    occupied = np.argwhere(depth > 0.001)
    grid = np.argwhere(np.ones_like(depth, dtype=bool))
    d = np.min(np.linalg.norm(grid[:, None, :] - occupied[None, :, :], axis=-1), axis=1)
    row, col = grid[int(np.argmax(d))]
    obs2, reward, term, trunc, info2 = env.step(np.array([row, col, 0]))
    assert obs2["holding"] == 0 and not obs2["in_hand"].any()
    assert info2["tau_star"] == info["tau_star"] and reward == 0.0
    assert np.abs(obs2["depth"] - depth).max() < 1e-3


def test_place_half_a_block_off_the_stack_misplaces_it():
    e = pixelds.make("block_stacking", num_cubes=2)
    outcomes = []
    for seed in range(6):
        obs, info = e.reset(seed=seed)
        obs, _, _, _, info = e.step(info["expert_action"])  # pick one cube
        assert obs["holding"] == 1
        good = info["expert_action"].copy()  # the expert's place, centred on the other cube
        # Shift by just over half a block (5 px of 3.33 mm) along the jaw-perpendicular axis.
        theta = good[2] * np.pi / 8
        shift = np.rint(5.2 * np.array([-np.sin(theta), np.cos(theta)])).astype(np.int64)
        bad = good.copy()
        bad[:2] += shift
        obs, _, _, _, info = e.step(bad)
        s = e.abstract_state()
        held_was = [i for i in range(2) if s.supports[i][0] != "table"]
        stacked = any(s.supports[i] == ("on", 1 - i, CENTRED) for i in range(2))
        outcomes.append((stacked, info["success"], held_was))
    e.close()
    assert not any(success for _, success, _ in outcomes)
    assert sum(not stacked for stacked, _, _ in outcomes) >= 4, outcomes


def test_in_hand_image_is_a_rotated_crop_of_the_last_heightmap(env):
    obs, info = env.reset(seed=4)
    before = obs["depth"]
    action = info["expert_action"]
    obs2, *_ = env.step(action)
    assert obs2["holding"] == 1
    from pixelds.sim.heightmap import crop_in_hand

    expected = crop_in_hand(before, int(action[0]), int(action[1]), action[2] * np.pi / 8, 24)
    assert np.array_equal(obs2["in_hand"], expected)
    # The grasped cube shows up in the middle of the crop at its full height.
    assert abs(float(obs2["in_hand"][10:14, 10:14].mean()) - 0.03) < 2e-3
    kinds = [st.kind for st in env.world.object_states()]
    assert kinds.count(Kind.CUBE) == 4


def test_a_command_error_is_one_line_on_stderr(tmp_path):
    # pybullet's C code writes a build-time banner to stderr on import; the error must stay alone.
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "pixelds.cli.main", "train", "quickstart", "env.num_cubes=9"]
    res = subprocess.run([*cmd, "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr == "pixelds train: error: block_stacking: num_cubes must be an int from 2 to 6, got 9\n"
