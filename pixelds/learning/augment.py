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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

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
        size = episode.depth.shape[-1]
        _, rows, cols = np.nonzero(episode.depth > min_height)
        acts = np.concatenate([episode.action, episode.expert_action])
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


def se2_copies(
    episode: Episode,
    copies: int,
    num_rotations: int,
    rng: np.random.Generator,
    max_shift: int = 10,
    max_tries: int = 10,
) -> list[Episode]:
    """Up to ``copies`` transformed copies of ``episode`` (never the identity), each kept in view."""
    out = []
    for _ in range(copies):
        for _ in range(max_tries):
            k = int(rng.integers(0, 2 * num_rotations))
            shift = tuple(int(s) for s in rng.integers(-max_shift, max_shift + 1, size=2))
            if k == 0 and shift == (0, 0):
                continue
            g = Transform(k, num_rotations, shift)
            if g.keeps_in_view(episode):
                out.append(g.apply(episode))
                break
    return out
