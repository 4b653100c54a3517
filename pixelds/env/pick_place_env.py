"""The Gymnasium environment shared by every task: pixel-wise pick/place on a top-down heightmap.

State ``s_t = (I_t, H_{t-1}, c_t)`` (thesis 3.1.1) is the observation dict ``depth`` (heights above the
table in metres), ``in_hand`` (crop taken just before the last successful pick, zeros when empty) and
``holding``. An action ``[row, col, rot]`` picks when the hand is empty and places when it holds
something (thesis eq. 3.5). ``info`` carries ``tau_star`` (-1 when the scene is invalid), the expert's
action for the new state, ``success``, ``invalid`` and the episode ``seed``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pixelds.env.config import EnvConfig
from pixelds.env.seeds import EVAL_SEED_START
from pixelds.expert.abstraction import AbstractState, extract
from pixelds.expert.grounding import Grounder, HandState, Scene
from pixelds.expert.planner import Planner, planner_for
from pixelds.expert.policy import Expert
from pixelds.geometry import Workspace, rotation_angle
from pixelds.sim import primitives
from pixelds.sim.bullet import pb
from pixelds.sim.heightmap import crop_in_hand
from pixelds.sim.world import World
from pixelds.tasks.spec import TaskSpec

ROOF_TOPPLE = math.radians(20)
NO_ACTION = np.array([-1, -1, -1], dtype=np.int64)


def check_seed(seed: Any) -> int:
    """The seed as an int, or ValueError when it is not a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


class PickPlaceEnv(gym.Env):
    """One task's pick/place environment (see module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self, task: str | TaskSpec = "block_stacking", render_mode: str | None = None, **config: Any
    ):
        self.config = EnvConfig.from_kwargs(**config)
        if isinstance(task, TaskSpec):
            self.task = task
        else:
            self.task = self.config.task_spec(task)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        cfg = self.config
        self.max_steps = cfg.max_steps or self.task.max_steps
        self.workspace = Workspace(size=cfg.workspace_size, pixels=cfg.pixels)
        self.world = World(self.workspace)
        self.planner: Planner = planner_for(self.task)
        self.expert = Expert(self.planner, Grounder(self.workspace, cfg.num_rotations))
        n, s = cfg.pixels, cfg.in_hand_size
        self.observation_space = spaces.Dict(
            {
                "depth": spaces.Box(0.0, 1.0, (n, n), np.float32),
                "in_hand": spaces.Box(0.0, 1.0, (s, s), np.float32),
                "holding": spaces.Discrete(2),
            }
        )
        self.action_space = spaces.MultiDiscrete([n, n, cfg.num_rotations])
        self._held: int | None = None
        self._in_hand = np.zeros((s, s), np.float32)
        self._heightmap = np.zeros((n, n), np.float32)
        self._steps = 0
        self._seed = -1
        self._done = True
        self._info: dict[str, Any] = {}

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None:
            # Episodes are defined by their seed: draw one from the env's own generator, below the
            # evaluation range so that no unseeded episode can ever be an evaluation episode.
            if self._seed < 0:
                super().reset(seed=None)
            seed = int(self.np_random.integers(0, EVAL_SEED_START))
        else:
            seed = check_seed(seed)
            super().reset(seed=seed)
        self._seed = seed
        rng = np.random.default_rng(seed)
        self.world.reset(list(self.task.objects), rng, random_yaw=self.config.random_yaw)
        self._held = None
        self._in_hand = np.zeros_like(self._in_hand)
        self._steps = 0
        self._done = False
        obs, info = self._observe()
        return obs, info

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        row, col, rot = self.validate_action(action)
        x, y = self.workspace.pixel_to_world(row, col)
        theta = rotation_angle(rot, self.config.num_rotations)
        hm = self._heightmap
        if self._held is None:
            held = primitives.pick(self.world, hm, x, y, theta)
            if held is not None:
                self._in_hand = crop_in_hand(hm, row, col, theta, self.config.in_hand_size)
            self._held = held
        else:
            held = self._held
            primitives.place(self.world, self.world.heightmap(exclude=held), held, x, y, theta)
            self._held = None
            self._in_hand = np.zeros_like(self._in_hand)
        self._steps += 1
        obs, info = self._observe()
        terminated = bool(info["success"] or info["invalid"])
        truncated = bool(not terminated and self._steps >= self.max_steps)
        self._done = terminated or truncated
        reward = 1.0 if info["success"] else 0.0
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.world.render_rgb()
        return None

    def close(self) -> None:
        self.world.close()

    # ----------------------------------------------------------------- helpers
    def validate_action(self, action) -> tuple[int, int, int]:
        """``(row, col, rot)`` from an action, or ValueError saying what is wrong with it."""
        a = np.asarray(action)
        if a.shape != (3,):
            raise ValueError(f"action must have shape (3,) as [row, col, rot], got shape {a.shape}")
        if a.dtype.kind == "f":
            if np.isnan(a).any():
                raise ValueError(f"action contains NaN: {a.tolist()}")
            raise ValueError(f"action must be integers, got dtype {a.dtype}")
        if a.dtype.kind not in "iu":
            raise ValueError(f"action must be integers, got dtype {a.dtype}")
        names = ("row", "col", "rot")
        limits = (self.config.pixels, self.config.pixels, self.config.num_rotations)
        for name, value, limit in zip(names, a.tolist(), limits, strict=True):
            if not 0 <= value < limit:
                raise ValueError(f"action {name}={value} out of range [0, {limit - 1}]")
        return int(a[0]), int(a[1]), int(a[2])

    def abstract_state(self) -> AbstractState:
        return extract(self.world.object_states(), self.world.touching_pairs(), self._held)

    def hand_state(self) -> HandState | None:
        """How the held object sits in the gripper (privileged; used by the expert)."""
        if self._held is None:
            return None
        g = self.world.gripper
        assert g is not None
        tcp, orn = g.pose()
        yaw_g = pb.getEulerFromQuaternion(orn.tolist())[2]
        st = self.world.object_states()[self._held]
        d = st.position[:2] - tcp[:2]
        c, s = math.cos(-yaw_g), math.sin(-yaw_g)
        return HandState(
            index=self._held,
            offset=np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]]),
            yaw=st.yaw - yaw_g,
            opening=g.opening(),
            tip_above_bottom=float(tcp[2] - st.bottom),
        )

    def scene(self) -> Scene:
        """What the expert sees of the current state."""
        return Scene(
            self.world.object_states(),
            self.hand_state(),
            self._heightmap,
            lambda i: self.world.heightmap(exclude=i),
        )

    def _invalid(self) -> bool:
        for st in self.world.object_states():
            if not self.workspace.contains(st.position[0], st.position[1]):
                return True
            if st.shape.prism and st.tilt > ROOF_TOPPLE and self._held is None:
                return True
        return False

    def _observe(self) -> tuple[dict, dict]:
        self._heightmap = self.world.heightmap(exclude=self._held)
        invalid = self._invalid()
        abstract = self.abstract_state()
        if invalid:
            tau, success, expert = -1, False, NO_ACTION.copy()
        else:
            tau = self.planner.tau(abstract)
            success = tau == 0
            action = None if success else self.expert.act(abstract, self.scene())
            expert = NO_ACTION.copy() if action is None else action
        obs = {
            "depth": self._heightmap.copy(),
            "in_hand": self._in_hand.copy(),
            "holding": int(self._held is not None),
        }
        self._info = {
            "tau_star": int(tau),
            "expert_action": expert,
            "success": bool(success),
            "invalid": bool(invalid),
            "seed": self._seed,
            "step": self._steps,
        }
        return obs, dict(self._info)
