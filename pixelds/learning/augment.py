"""SE(2) augmentation of episodes: the scene rotated by a multiple of pi / R and shifted, actions with it.

Rotating and shifting the table scene is a symmetry of every pixelds task: the same objects in the same
relations, so the same steps-to-go. One copy applies one planar transform ``g`` (rotation by
``k * pi / R`` about the heightmap centre, k in 0..2R-1, then an integer pixel shift) to a whole episode:

* every heightmap is resampled (nearest neighbour, so heights stay exact and edges stay sharp, as a
  rendered heightmap of the moved scene would be; exact for multiples of 90 degrees);
* every action and expert action pixel moves with the scene, ``p' = c + R(k pi / R) (p - c) + t``, and
  its rotation index shifts by ``k`` modulo R (yaw theta and theta + pi are the same grasp);
* the in-hand image is unchanged (it is taken in the gripper frame, which turns with the scene);
* rewards, tau*, holding flags and the expert flag are unchanged.

Transforming the whole episode with one ``g`` keeps each transition's next state consistent with it,
so copies are valid for TD and Q* targets alike. A transform is rejected when it would move any object
pixel of any state (a height above ``min_height``) or any action pixel out of the heightmap; another
is drawn instead (up to ``max_tries`` per copy), so an episode near the edge may get fewer copies.
:func:`augment_batch` does the same per sampled transition (a fresh ``g`` for each, state and next
state together), so every update sees new copies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from pixelds.env.action_space import ActionSpace

if TYPE_CHECKING:
    from pixelds.learning.buffer import Batch

MIN_HEIGHT = 0.002  # metres: a pixel higher than this belongs to an object and must stay in view


@dataclass(frozen=True)
class Episode:
    """The arrays of one episode as :meth:`ReplayBuffer.add_episode` takes them."""

    depth: np.ndarray  # (T + 1, H, W)
    in_hand: np.ndarray  # (T + 1, s, s)
    holding: np.ndarray  # (T + 1,)
    action: np.ndarray  # (T, 3)
    expert_action: np.ndarray  # (T + 1, 3), -1 rows where unknown
    reward: np.ndarray  # (T,)
    tau: np.ndarray  # (T + 1,)
    terminal: bool
    is_expert: np.ndarray  # (T,)


@dataclass(frozen=True)
class Transform:
    """Rotation by ``k * pi / R`` about the heightmap centre, then a shift of ``shift`` pixels."""

    k: int
    num_rotations: int
    shift: tuple[int, int] = (0, 0)

    @property
    def angle(self) -> float:
        return self.k * math.pi / self.num_rotations

    def map_points(self, rows: np.ndarray, cols: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
        """Forward map of pixel coordinates (arrays), rounded to the nearest pixel."""
        c = (size - 1) / 2.0
        cos, sin = math.cos(self.angle), math.sin(self.angle)
        dr, dc = np.asarray(rows, np.float64) - c, np.asarray(cols, np.float64) - c
        r = c + cos * dr - sin * dc + self.shift[0]
        q = c + sin * dr + cos * dc + self.shift[1]
        return np.rint(r).astype(np.int64), np.rint(q).astype(np.int64)

    def map_image(self, img: np.ndarray) -> np.ndarray:
        """``out[p'] = img[g^-1 p']`` by nearest neighbour, zero where the source is outside."""
        h, w = img.shape[-2:]
        c = (h - 1) / 2.0
        cos, sin = math.cos(self.angle), math.sin(self.angle)
        qr, qc = np.meshgrid(
            np.arange(h) - c - self.shift[0], np.arange(w) - c - self.shift[1], indexing="ij"
        )
        src_r = np.rint(c + cos * qr + sin * qc).astype(np.int64)
        src_c = np.rint(c - sin * qr + cos * qc).astype(np.int64)
        ok = (src_r >= 0) & (src_r < h) & (src_c >= 0) & (src_c < w)
        out = np.zeros_like(img)
        out[..., ok] = img[..., src_r[ok], src_c[ok]]
        return out

    def map_actions(self, actions: np.ndarray, size: int) -> np.ndarray:
        """Actions (N, 3) [row, col, rot] moved with the scene; rows of -1 (no action) stay -1."""
        out = np.array(actions, dtype=np.int64, copy=True)
        known = (out >= 0).all(axis=1)
        r, c = self.map_points(out[known, 0], out[known, 1], size)
        out[known, 0], out[known, 1] = r, c
        out[known, 2] = (out[known, 2] + self.k) % self.num_rotations
        return out

    def keeps_in_view(self, episode: Episode, min_height: float = MIN_HEIGHT) -> bool:
        """Whether every object pixel of every state and every action pixel stays inside the heightmap."""
        return self.keeps_arrays_in_view(episode.depth, [episode.action, episode.expert_action], min_height)

    def keeps_arrays_in_view(
        self, depth: np.ndarray, actions: list[np.ndarray], min_height: float = MIN_HEIGHT
    ) -> bool:
        """The same test for heightmaps (..., H, W) and action arrays (N, 3) given directly."""
        size = depth.shape[-1]
        hit = np.nonzero(depth > min_height)
        rows, cols = hit[-2], hit[-1]
        acts = np.concatenate([np.asarray(a, np.int64).reshape(-1, 3) for a in actions])
        acts = acts[(acts >= 0).all(axis=1)]
        r, c = self.map_points(np.concatenate([rows, acts[:, 0]]), np.concatenate([cols, acts[:, 1]]), size)
        return bool(((r >= 0) & (r < size) & (c >= 0) & (c < size)).all())

    def apply(self, episode: Episode) -> Episode:
        size = episode.depth.shape[-1]
        return replace(
            episode,
            depth=self.map_image(episode.depth),
            action=self.map_actions(episode.action, size),
            expert_action=self.map_actions(episode.expert_action, size),
        )


def random_transform(
    depth: np.ndarray,
    actions: list[np.ndarray],
    num_rotations: int,
    rng: np.random.Generator,
    max_shift: int = 10,
    max_tries: int = 10,
) -> Transform | None:
    """A random non-identity transform that keeps ``depth``'s objects and ``actions`` in view, or None."""
    for _ in range(max_tries):
        k = int(rng.integers(0, 2 * num_rotations))
        shift = tuple(int(s) for s in rng.integers(-max_shift, max_shift + 1, size=2))
        if k == 0 and shift == (0, 0):
            continue
        g = Transform(k, num_rotations, shift)
        if g.keeps_arrays_in_view(depth, actions):
            return g
    return None


def augment_batch(
    batch: Batch, space: ActionSpace, rng: np.random.Generator, max_shift: int = 10
) -> tuple[Batch, list[Transform | None]]:
    """``batch`` with each transition moved by its own random transform (None: left as it was, when
    no transform kept it in view). State and next state move together; in-hand images, tau*, rewards
    and flags are unchanged, as for episode copies."""
    depth, next_depth = batch.depth.copy(), batch.next_depth.copy()
    action, expert = batch.action.copy(), batch.expert_action.copy()
    size = depth.shape[-1]
    chosen: list[Transform | None] = []
    for i in range(len(depth)):
        # A terminal transition's next state is an arbitrary slot, never used: it need not stay in view.
        states = depth[i] if batch.done[i] else np.stack([depth[i], next_depth[i]])
        g = random_transform(states, [action[i], expert[i]], space.num_rotations, rng, max_shift)
        chosen.append(g)
        if g is None:
            continue
        depth[i], next_depth[i] = g.map_image(depth[i]), g.map_image(next_depth[i])
        action[i] = g.map_actions(action[i : i + 1], size)[0]
        expert[i] = g.map_actions(expert[i : i + 1], size)[0]
    return replace(batch, depth=depth, next_depth=next_depth, action=action, expert_action=expert), chosen


def se2_copies(
    episode: Episode,
    copies: int,
    space: ActionSpace,
    rng: np.random.Generator,
    max_shift: int = 10,
    max_tries: int = 10,
) -> list[Episode]:
    """Up to ``copies`` transformed copies of ``episode`` (never the identity), each kept in view."""
    out = []
    for _ in range(copies):
        g = random_transform(
            episode.depth,
            [episode.action, episode.expert_action],
            space.num_rotations,
            rng,
            max_shift,
            max_tries,
        )
        if g is not None:
            out.append(g.apply(episode))
    return out
