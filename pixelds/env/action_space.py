"""The pixel-wise action space, one object for everything that depends on it.

An action is ``(row, col, rot)`` on a ``pixels x pixels`` heightmap, gripper yaw ``rot * pi / R``
(thesis 3.1.2); the in-hand image is an ``in_hand_size`` square crop. The env config owns these three
numbers; the networks, the replay buffer, augmentation and the dataset checks take this object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ActionSpace:
    pixels: int = 90
    num_rotations: int = 8  # R
    in_hand_size: int = 24

    def __post_init__(self) -> None:
        if self.pixels < 16 or not 4 <= self.in_hand_size <= self.pixels:
            raise ValueError("action space: pixels must be >= 16 and 4 <= in_hand_size <= pixels")
        if self.num_rotations < 1:
            raise ValueError("action space: num_rotations must be >= 1")

    @property
    def size(self) -> int:
        """Number of actions, R * H * W (the uniform map's cross-entropy is its log)."""
        return self.num_rotations * self.pixels * self.pixels

    def yaw(self, rot: int) -> float:
        return rot * math.pi / self.num_rotations

    def as_dict(self) -> dict[str, int]:
        return {"pixels": self.pixels, "num_rotations": self.num_rotations, "in_hand_size": self.in_hand_size}

    def differences(self, other: dict) -> list[str]:
        """``key value (run: value)`` for each number ``other`` (a dataset's env config) has otherwise."""
        return [f"{k} {other.get(k)!r} (run: {v!r})" for k, v in self.as_dict().items() if other.get(k) != v]
