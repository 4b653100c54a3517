"""Gymnasium ids for the five tasks and ``pixelds.make``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from pixelds.tasks.catalog import TASKS

ENTRY_POINT = "pixelds.env.pick_place_env:PickPlaceEnv"

ENV_IDS: dict[str, str] = {
    "block_stacking": "pixelds/BlockStacking-v0",
    "house_building_1": "pixelds/HouseBuilding1-v0",
    "house_building_2": "pixelds/HouseBuilding2-v0",
    "house_building_3": "pixelds/HouseBuilding3-v0",
    "house_building_4": "pixelds/HouseBuilding4-v0",
}
assert set(ENV_IDS) == set(TASKS)


def register_envs() -> None:
    """Register every task with Gymnasium (idempotent)."""
    for task, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            # The env truncates at the task's own step limit, so no TimeLimit wrapper is added.
            gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs={"task": task})


def make(task: str, **config: Any):
    """Create the environment for ``task`` (a task name or its Gymnasium id) with ``config`` options.

    Unknown tasks or config keys raise ``ValueError`` listing the valid ones.
    """
    from pixelds.env.pick_place_env import PickPlaceEnv

    by_id = {v: k for k, v in ENV_IDS.items()}
    name = by_id.get(task, task)
    return PickPlaceEnv(name, **config)
