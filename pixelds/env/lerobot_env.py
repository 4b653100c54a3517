"""The five tasks as a LeRobot environment type (``--env.type=pixelds --env.task=house_building_4``).

``lerobot-eval`` builds its envs with ``gym.make(cfg.gym_id)`` and hands every observation to
``preprocess_observation``, which keeps only ``pixels`` (uint8), ``environment_state`` and ``agent_pos``.
:class:`LeRobotView` therefore packs the float32 heightmap, in-hand image and holding flag into
``environment_state`` (exact: no uint8 rounding), which the pixelds policy's preprocessor unpacks
(:mod:`pixelds.policies.processor_pixelds`). It also reports ``is_success`` and the step limit the
way LeRobot's rollout reads them.

Seeds: ``lerobot-eval`` seeds episode ``i`` with ``--seed + i`` (1000 by default); the env plays the
pixelds seed ``seed_offset`` above it, so the default run plays the held-out test seeds
1,000,000,000 onward, the episodes ``pixelds eval`` plays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from pixelds.env.config import EnvConfig as PixeldsEnvOptions
from pixelds.env.seeds import EVAL_SEED_START
from pixelds.policies.processor_pixelds import ENV_STATE, env_state_size, pack_env_state
from pixelds.tasks.catalog import TASKS

LEROBOT_DEFAULT_SEED = 1000  # lerobot-eval's --seed default
GYM_NAMESPACE = "pixelds_lerobot"


class LeRobotView(gym.Wrapper):
    """A pixelds env seen as LeRobot's rollout expects: ``{"environment_state": float32 vector}``
    observations, ``info["is_success"]``, ``_max_episode_steps`` and a task description."""

    def __init__(self, task: str, seed_offset: int = EVAL_SEED_START - LEROBOT_DEFAULT_SEED, **options: Any):
        import pixelds

        # rgb_array: lerobot-eval records videos of the first episodes from env.render().
        super().__init__(pixelds.make(task, render_mode="rgb_array", **options))
        inner = self.env.unwrapped
        cfg = inner.config
        self.seed_offset = seed_offset
        self.task = task
        self.task_description = inner.task.description if hasattr(inner.task, "description") else task
        self._max_episode_steps = inner.max_steps
        n = env_state_size(cfg.pixels, cfg.in_hand_size)
        self.observation_space = spaces.Dict(
            {"environment_state": spaces.Box(-np.inf, np.inf, (n,), np.float32)}
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = None if seed is None else int(seed) + self.seed_offset
        obs, info = self.env.reset(seed=seed, options=options)
        return self._view(obs), self._info(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action, dtype=np.int64))
        return self._view(obs), reward, terminated, truncated, self._info(info)

    @staticmethod
    def _view(obs: dict) -> dict:
        return {"environment_state": pack_env_state(obs["depth"], obs["in_hand"], obs["holding"])}

    @staticmethod
    def _info(info: dict) -> dict:
        # Only flat numbers: the vector env stacks every info key across its envs.
        return {"is_success": bool(info["success"]), "seed": int(info["seed"])}


def register_lerobot_envs() -> None:
    """Gymnasium ids ``pixelds_lerobot/<task>`` for :class:`LeRobotView` (idempotent)."""
    for task in TASKS:
        env_id = f"{GYM_NAMESPACE}/{task}"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=LeRobotView, kwargs={"task": task})


@EnvConfig.register_subclass("pixelds")
@dataclass
class PixeldsEnv(EnvConfig):
    """A pixelds task for LeRobot's commands. ``num_cubes`` applies to block_stacking only; the other
    env options keep pixelds' defaults (the ones every published policy was trained with)."""

    task: str | None = "block_stacking"
    fps: int = 2
    seed_offset: int = EVAL_SEED_START - LEROBOT_DEFAULT_SEED
    num_cubes: int | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(
        default_factory=lambda: {"environment_state": ENV_STATE, "action": "action"}
    )

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"env.task: unknown pixelds task {self.task!r}; valid: {', '.join(TASKS)}")
        opts = PixeldsEnvOptions.from_kwargs(**self._options())
        self.features = {
            "environment_state": PolicyFeature(
                type=FeatureType.ENV, shape=(env_state_size(opts.pixels, opts.in_hand_size),)
            ),
            "action": PolicyFeature(type=FeatureType.ACTION, shape=(3,)),
        }

    def _options(self) -> dict:
        return {} if self.num_cubes is None else {"num_cubes": self.num_cubes}

    @property
    def package_name(self) -> str:
        return "pixelds.env.lerobot_env"  # importing it registers the gym ids

    @property
    def gym_id(self) -> str:
        return f"{GYM_NAMESPACE}/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {"seed_offset": self.seed_offset, **self._options()}


register_lerobot_envs()
