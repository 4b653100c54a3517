"""The dataset schema: one frame per decision step, plus the state after the last action.

Each episode holds ``T + 1`` frames for ``T`` actions. Frame ``t < T`` is ``(s_t, a_t, r_{t+1}, done)``;
the last frame (``is_last``) is the state after the final action, with no action (-1s). So the next
state of every action frame is simply the next frame, also for truncated episodes.

Heights are stored as float32 metres rounded to 0.1 mm: the round trip through a dataset is exact to
0.1 mm and the rounding makes the mostly flat heightmaps compress several times better.

:func:`feature_table` is the schema as pixelds holds it in memory (``EpisodeRecord.frames``, digests,
HDF5). On disk the two pictures are LeRobot depth-map image features: the heightmap
``observation.depth`` is stored as ``observation.images.depth`` and the in-hand crop as
``observation.images.in_hand``, each an (H, W, 1) float32 TIFF in metres, so LeRobot's viewers and
checkers see them as pictures (2-D arrays would look like long state vectors to them). The digest is
over the in-memory frames, so it names the content, not the way it is stored.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

HEIGHT_QUANTUM = 1e-4  # metres: stored heights are multiples of 0.1 mm
NO_ACTION = (-1, -1, -1)
FPS = 10  # nominal: one decision step per 0.1 s of dataset time


def quantize_heights(h: np.ndarray) -> np.ndarray:
    """Round heights to the stored 0.1 mm grid (float32 metres)."""
    return (np.rint(np.asarray(h, dtype=np.float64) / HEIGHT_QUANTUM) * HEIGHT_QUANTUM).astype(np.float32)


DEPTH_MAPS = {  # in-memory name -> the stored depth-map image feature
    "observation.depth": "observation.images.depth",
    "observation.in_hand": "observation.images.in_hand",
}
HELD_AS = {v: k for k, v in DEPTH_MAPS.items()}  # stored depth-map image -> the in-memory feature


def stored_name(name: str) -> str:
    """The info.json feature (parquet column) that holds the in-memory feature ``name``."""
    return DEPTH_MAPS.get(name, name)


def lerobot_features(pixels: int, in_hand: int) -> dict[str, dict]:
    """LeRobot feature specs as written to info.json (the README's schema table comes from the same
    descriptions)."""
    out: dict[str, dict] = {}
    for name, (d, s, n, _) in feature_table(pixels, in_hand).items():
        if name in DEPTH_MAPS:
            out[DEPTH_MAPS[name]] = {
                "dtype": "image",
                "shape": (*s, 1),
                "names": ["height", "width", "channels"],
                "info": {"is_depth_map": True, "depth_unit": "m"},
            }
        else:
            out[name] = {"dtype": d, "shape": s, "names": n}
    return out


def feature_table(pixels: int, in_hand: int) -> dict[str, tuple[str, tuple, list | None, str]]:
    """name -> (dtype, shape, names, description)."""
    return {
        "observation.depth": (
            "float32",
            (pixels, pixels),
            ["row", "col"],
            "top-down heightmap I_t, metres above the table (0.1 mm steps); rows run along +x, cols along +y",
        ),
        "observation.in_hand": (
            "float32",
            (in_hand, in_hand),
            ["row", "col"],
            "H_{t-1}: crop at the last successful pick, in the gripper frame (jaw axis = +row); 0 if empty",
        ),
        "observation.state": ("float32", (1,), ["holding"], "c_t: 1 when the gripper holds an object"),
        "action": (
            "int64",
            (3,),
            ["row", "col", "rot"],
            "executed action; rot i means yaw i*pi/R; -1s on is_last",
        ),
        "action_expert": (
            "int64",
            (3,),
            ["row", "col", "rot"],
            "the expert's action in this state; -1s at the goal",
        ),
        "tau_star": ("int64", (1,), None, "optimal steps-to-go from this state; -1 for an invalid scene"),
        "next.reward": ("float32", (1,), None, "reward after the action (1 on reaching the goal)"),
        "next.done": ("bool", (1,), None, "the episode ends after this frame's action (and on is_last)"),
        "next.success": ("bool", (1,), None, "the state after the action satisfies the goal"),
        "is_expert": ("bool", (1,), None, "the executed action is the expert's"),
        "is_last": (
            "bool",
            (1,),
            None,
            "state after the episode's last action; its action fields are unused",
        ),
        "is_terminal": ("bool", (1,), None, "on is_last: the episode ended by success or an invalid scene"),
        "episode_seed": ("int64", (1,), None, "the seed that defines the episode (env.reset(seed=...))"),
    }


@dataclass
class EpisodeRecord:
    """One rolled-out episode as arrays, frame-major (``T + 1`` frames)."""

    seed: int
    success: bool
    invalid: bool
    frames: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T + 1, *shape)

    @property
    def num_frames(self) -> int:
        return int(len(self.frames["tau_star"]))

    def digest(self) -> str:
        return episode_digest(self.frames)


def episode_digest(frames: dict[str, np.ndarray]) -> str:
    """SHA-256 of an episode's frame content (feature names, dtypes, shapes and bytes), name-sorted."""
    h = hashlib.sha256()
    for name in sorted(frames):
        a = np.ascontiguousarray(frames[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def build_episode(
    seed: int,
    observations: list[dict],
    infos: list[dict],
    actions: list[np.ndarray],
    rewards: list[float],
    terminated: bool,
    expert_actions_executed: list[bool],
) -> EpisodeRecord:
    """Pack an episode's ``T + 1`` observations/infos and ``T`` actions into frame arrays."""
    n = len(observations)
    assert len(infos) == n and len(actions) == n - 1 == len(rewards) == len(expert_actions_executed)
    no_action = np.asarray(NO_ACTION, dtype=np.int64)
    success = [bool(i["success"]) for i in infos]
    frames = {
        "observation.depth": np.stack([quantize_heights(o["depth"]) for o in observations]),
        "observation.in_hand": np.stack([quantize_heights(o["in_hand"]) for o in observations]),
        "observation.state": np.array([[float(o["holding"])] for o in observations], dtype=np.float32),
        "action": np.stack([np.asarray(a, dtype=np.int64) for a in actions] + [no_action]),
        "action_expert": np.stack([np.asarray(i["expert_action"], dtype=np.int64) for i in infos]),
        "tau_star": np.array([[i["tau_star"]] for i in infos], dtype=np.int64),
        "next.reward": np.array([[r] for r in rewards] + [[0.0]], dtype=np.float32),
        "next.done": np.array([[t == n - 2] for t in range(n - 1)] + [[True]], dtype=bool),
        "next.success": np.array([[success[t + 1]] for t in range(n - 1)] + [[success[-1]]], dtype=bool),
        "is_expert": np.array([[e] for e in expert_actions_executed] + [[False]], dtype=bool),
        "is_last": np.array([[t == n - 1] for t in range(n)], dtype=bool),
        "is_terminal": np.array([[t == n - 1 and terminated] for t in range(n)], dtype=bool),
        "episode_seed": np.full((n, 1), seed, dtype=np.int64),
    }
    return EpisodeRecord(seed=seed, success=success[-1], invalid=bool(infos[-1]["invalid"]), frames=frames)


def rollout_expert(env, seed: int) -> EpisodeRecord:
    """Follow the expert from ``reset(seed)`` to the end of the episode."""
    obs, info = env.reset(seed=seed)
    observations, infos, actions, rewards = [obs], [info], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action = info["expert_action"]
        obs, reward, terminated, truncated, info = env.step(action)
        actions.append(action)
        rewards.append(float(reward))
        observations.append(obs)
        infos.append(info)
    return build_episode(seed, observations, infos, actions, rewards, terminated, [True] * len(actions))
