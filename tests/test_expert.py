"""The expert and tau* in the simulator: successful episodes count down exactly, and tau* on states
reached by random and noisy policies agrees with an independent exhaustive search."""

from __future__ import annotations

import numpy as np
import pytest
from independent_search import ExhaustiveTau, encode

import pixelds
from pixelds.tasks.catalog import TASKS


@pytest.mark.parametrize("task", list(TASKS))
def test_expert_episodes_count_down_exactly(task):
    env = pixelds.make(task)
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        assert info["tau_star"] == env.task.optimal_steps
        taus = [info["tau_star"]]
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(info["expert_action"])
            taus.append(info["tau_star"])
            done = terminated or truncated
        assert info["success"] and reward == 1.0 and terminated and not truncated
        assert taus == list(range(len(taus) - 1, -1, -1)), taus
        assert info["expert_action"].tolist() == [-1, -1, -1]
    env.close()


def _noisy_action(env, info, obs, rng, p_random):
    """A random action with probability ``p_random`` (half of them aimed at an object), else the expert's."""
    if rng.random() >= p_random:
        return info["expert_action"]
    if rng.random() < 0.5:
        return env.action_space.sample()
    states = env.world.object_states()
    st = states[int(rng.integers(len(states)))]
    row, col = env.workspace.world_to_pixel(st.position[0], st.position[1])
    jitter = rng.integers(-3, 4, size=2)
    return np.array(
        [np.clip(row + jitter[0], 0, 89), np.clip(col + jitter[1], 0, 89), rng.integers(8)], dtype=np.int64
    )


def _situation(task: str, s) -> str | None:
    """Name the off-expert situations the public benchmark's hand-written tau* gets wrong."""
    on = {i: x[1] for i, x in enumerate(s.supports) if x[0] == "on"}
    if task == "block_stacking" and len(on) == 2 and not set(on) & set(on.values()):
        return "two stacks of two"
    if task == "house_building_2" and s.supports[2][0] == "on":
        return "roof on a single cube"
    if task == "house_building_1" and 3 in on and s.supports[on[3]] == ("table",) and len(on) == 1:
        return "triangle on a lone cube"
    return None


# States checked per task: enough to pass the diversity and situation checks below with margin (with
# these seeds both are met after about 690, 440, 30, 490 and 60 states), and no more, for the suite's time.
STATES_CHECKED = {"block_stacking": 1000, "house_building_1": 700, "house_building_2": 300,
                  "house_building_3": 750, "house_building_4": 300}  # fmt: skip


# block_stacking and house_building_4 in the default suite, the other three with -m slow (CI runs both).
@pytest.mark.parametrize(
    "task", [pytest.param(t, marks=[] if t in ("block_stacking", "house_building_4") else pytest.mark.slow)
             for t in TASKS],
)  # fmt: skip
def test_tau_matches_exhaustive_search_on_reached_states(task):
    env = pixelds.make(task)
    exhaustive = ExhaustiveTau(env.task.objects, env.task.goal)
    rng = np.random.default_rng(123)
    env.action_space.seed(123)
    checked, distinct, seed, situations = 0, set(), 1000, set()
    while checked < STATES_CHECKED[task]:
        p_random = 1.0 if seed % 2 else 0.3  # a random policy and an expert acting randomly 30% of the time
        obs, info = env.reset(seed=seed)
        seed += 1
        done = False
        while not done:
            s = env.abstract_state()
            if info["invalid"]:
                assert info["tau_star"] == -1
            else:
                assert info["tau_star"] == exhaustive(encode(s)), s.describe()
                assert info["success"] == (info["tau_star"] == 0)
                checked += 1
                distinct.add(s)
                situations.add(_situation(task, s))
            obs, _, terminated, truncated, info = env.step(_noisy_action(env, info, obs, rng, p_random))
            done = terminated or truncated
    env.close()
    # Noise must actually take the scenes off the expert's path, into the tricky situations too.
    assert len(distinct) >= {"house_building_2": 10}.get(task, 25)
    wanted = {
        "block_stacking": "two stacks of two",
        "house_building_2": "roof on a single cube",
        "house_building_1": "triangle on a lone cube",
    }.get(task)
    assert wanted is None or wanted in situations
