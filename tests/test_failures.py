"""Failure classification of held-out episodes (``pixelds eval --failures``)."""

from __future__ import annotations

import numpy as np

import pixelds
from pixelds.learning.evaluate import FAILURE_MODES, classify_failures, expert_policy, run_episodes

R = 8


def step(holding, action, expert, tau, tau_next, height=0.03, holding_next=None, invalid=False):
    return {
        "holding": holding,
        "action": list(action),
        "expert": list(expert),
        "height": height,
        "tau": tau,
        "tau_next": tau_next,
        "holding_next": (1 - holding) if holding_next is None else holding_next,
        "invalid_next": invalid,
    }


def record(steps, success=False, invalid=False):
    return {"success": success, "invalid": invalid, "trace": steps}


def test_each_mode_is_recognised_by_the_first_step_without_progress():
    ok_pick = step(0, (10, 10, 0), (10, 10, 0), 4, 3)
    cases = {
        "pick_empty": [step(0, (0, 0, 0), (10, 10, 0), 4, 4, height=0.0, holding_next=0)],
        "pick_missed": [step(0, (10, 12, 3), (10, 10, 0), 4, 4, holding_next=0)],
        "pick_wrong_object": [step(0, (40, 40, 0), (10, 10, 0), 4, 5)],
        "place_rotation": [ok_pick, step(1, (30, 31, 4), (30, 30, 0), 3, 4)],
        "place_offset": [ok_pick, step(1, (32, 30, 1), (30, 30, 0), 3, 4)],
        "place_elsewhere": [ok_pick, step(1, (60, 60, 0), (30, 30, 0), 3, 4)],
        "invalid": [ok_pick, step(1, (30, 30, 0), (30, 30, 0), 3, -1, invalid=True)],
    }
    assert set(cases) == set(FAILURE_MODES)
    for mode, steps in cases.items():
        report = classify_failures([record(steps, invalid=mode == "invalid")], R)
        assert report["modes"][mode] == 1 and sum(report["modes"].values()) == 1, mode
    # Yaw 7 against 0 is one step apart modulo R: an offset, not a rotation failure.
    report = classify_failures([record([ok_pick, step(1, (30, 30, 7), (30, 30, 0), 3, 4)])], R)
    assert report["modes"]["place_offset"] == 1 and report["at_tau"] == {"place_offset": {3: 1}}
    # Where each failure happened: two wrong first picks (tau* 4) and one after a good pick and place.
    ok_place = step(1, (30, 30, 0), (30, 30, 0), 3, 2)
    wrong = [record([step(0, (40, 40, 0), (10, 10, 0), 4, 5)]) for _ in range(2)]
    wrong.append(record([ok_pick, ok_place, step(0, (40, 40, 0), (10, 10, 0), 2, 3)]))
    assert list(classify_failures(wrong, R)["at_tau"]["pick_wrong_object"].items()) == [(4, 2), (2, 1)]
    assert classify_failures([record([ok_pick], success=True)], R)["failed"] == 0


def test_put_back_loops_are_counted_in_a_real_episode():
    # Pick what the expert picks, put it back where it was, forever: the scene returns to its tau*.
    env = pixelds.make("house_building_2")
    last_pick = {}

    def put_back(obs, info, env):
        if not obs["holding"]:
            last_pick["a"] = np.asarray(info["expert_action"]).copy()
            return last_pick["a"]
        return last_pick["a"]

    res = run_episodes(env, put_back, [1_000_000_000, 1_000_000_001], trace=True)
    expert = run_episodes(env, expert_policy, [1_000_000_000], trace=True)
    env.close()
    report = classify_failures(res["episodes"], R)
    assert report["failed"] == 2 and report["loops"] == 2
    assert sum(report["modes"].values()) == 2
    assert report["modes"]["place_elsewhere"] + report["modes"]["place_offset"] == 2
    steps = res["episodes"][0]["trace"]
    assert len(steps) == 10 and steps[0]["tau_next"] == steps[0]["tau"] - 1
    assert classify_failures(expert["episodes"], R)["failed"] == 0
