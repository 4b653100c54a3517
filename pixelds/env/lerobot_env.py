"""The five tasks as a LeRobot environment type (``--env.type=pixelds --env.task=house_building_4``).

``lerobot-eval`` builds its envs with ``gym.make(cfg.gym_id)`` and hands every observation to
``preprocess_observation``, which keeps only ``pixels`` (uint8), ``environment_state`` and ``agent_pos``.
:class:`LeRobotView` therefore packs the float32 heightmap, in-hand image and holding flag into
``environment_state`` (exact: no uint8 rounding), which the pixelds policy's preprocessor unpacks
(:mod:`pixelds.policies.processor_pixelds`). It also reports ``is_success`` and the step limit the
way LeRobot's rollout reads them. lerobot 0.7 asks more of an env: a 1-D Box action space, RGB
``pixels`` named like the policy's image inputs (it checks the two sets match, and records its videos
from them: grey pictures here, uint8 and lossy, which the exact unpacked images replace), and an env
preprocessor (:meth:`PixeldsEnv.get_env_processors`) whose output features it checks against the
policy's before the first episode.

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
from pixelds.policies.processor_pixelds import ENV_STATE, UnpackEnvState, env_state_size, pack_env_state
from pixelds.tasks.catalog import TASKS

LEROBOT_DEFAULT_SEED = 1000  # lerobot-eval's --seed default
# lerobot 0.7 imports the module named before the gym id's slash to register it (gymnasium allows no dots
# there): the plugin distribution, whose import registers these ids.
GYM_NAMESPACE = "lerobot_policy_pixelds"
PICTURE_TOP_M = 0.2  # heights shown white in the grey pictures (a four-level house stands about 0.15 m)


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
        # pixels: grey pictures of the two images under the policy's camera names, for lerobot 0.7's
        # feature check and videos; the policy reads the exact values from environment_state.
        p, s = cfg.pixels, cfg.in_hand_size
        pictures = {
            "depth": spaces.Box(0, 255, (p, p, 3), np.uint8),
            "in_hand": spaces.Box(0, 255, (s, s, 3), np.uint8),
        }
        self.observation_space = spaces.Dict(
            {
                "environment_state": spaces.Box(-np.inf, np.inf, (n,), np.float32),
                "pixels": spaces.Dict(pictures),
            }
        )
        # lerobot 0.7 accepts only a 1-D Box action space: the (x, y, rotation) indices as floats.
        high = np.array([cfg.pixels - 1, cfg.pixels - 1, cfg.num_rotations - 1], np.float32)
        self.action_space = spaces.Box(np.zeros(3, np.float32), high, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = None if seed is None else int(seed) + self.seed_offset
        obs, info = self.env.reset(seed=seed, options=options)
        return self._view(obs), self._info(info)

    def step(self, action):
        action = np.asarray(action)
        if action.dtype.kind == "f" and np.isfinite(action).all():
            action = np.rint(action).astype(np.int64)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._view(obs), reward, terminated, truncated, self._info(info)

    @staticmethod
    def _view(obs: dict) -> dict:
        state = pack_env_state(obs["depth"], obs["in_hand"], obs["holding"])
        return {
            "environment_state": state,
            "pixels": {"depth": grey(obs["depth"]), "in_hand": grey(obs["in_hand"])},
        }

    @staticmethod
    def _info(info: dict) -> dict:
        # Only flat numbers: the vector env stacks every info key across its envs.
        return {"is_success": bool(info["success"]), "seed": int(info["seed"])}


def grey(heights: np.ndarray) -> np.ndarray:
    """A heightmap as an HWC uint8 picture, 0 to PICTURE_TOP_M metres black to white."""
    level = np.clip(heights * (255.0 / PICTURE_TOP_M), 0.0, 255.0).astype(np.uint8)
    return np.repeat(level[:, :, None], 3, axis=2)


def register_lerobot_envs() -> None:
    """Gymnasium ids ``lerobot_policy_pixelds/<task>`` for :class:`LeRobotView` (idempotent)."""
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
        opts = self._resolved()
        self.features = {
            "environment_state": PolicyFeature(
                type=FeatureType.ENV, shape=(env_state_size(opts.pixels, opts.in_hand_size),)
            ),
            "action": PolicyFeature(type=FeatureType.ACTION, shape=(3,)),
        }

    def get_env_processors(self):
        """lerobot 0.7 checks the policy's input features against the env's after this pipeline, and runs
        it on every observation: unpack the state vector here (the policy's own step then passes)."""
        from lerobot.processor import PolicyProcessorPipeline

        opts = self._resolved()
        unpack = UnpackEnvState(pixels=opts.pixels, in_hand_size=opts.in_hand_size)
        return PolicyProcessorPipeline(steps=[unpack]), PolicyProcessorPipeline(steps=[])

    def _options(self) -> dict:
        return {} if self.num_cubes is None else {"num_cubes": self.num_cubes}

    def _resolved(self) -> PixeldsEnvOptions:
        return PixeldsEnvOptions.from_kwargs(**self._options())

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
