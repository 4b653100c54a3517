"""Pixel <-> world mapping and the rotation convention shared by env, expert, datasets and networks.

Conventions (everything in pixelds follows these; `tests/test_geometry.py` ties them together):

* A heightmap is an array ``hm[row, col]``. The row index runs along world +x, the column index along
  world +y, so ``(row, col)`` is a right-handed frame of the table plane seen from above.
* Pixel ``(row, col)`` covers the square whose centre is
  ``x = x_min + (row + 0.5) * res``, ``y = y_min + (col + 0.5) * res``.
* Angles are measured in that plane from +x (+row) towards +y (+col).
* A gripper yaw ``theta`` means the jaw (finger closing) axis points along ``(cos theta, sin theta)``.
  Rotation index ``i`` in ``0..R-1`` means ``theta = i * pi / R``; yaws ``theta`` and ``theta + pi`` are
  the same grasp for a symmetric parallel-jaw gripper.
* ``rotate_image(img, theta)`` expresses an image in the frame of a gripper with yaw ``theta``:
  ``out[q] = img[c + R(theta) (q - c)]`` with ``c`` the image centre. In ``out`` the jaw axis lies along
  +row whatever ``theta`` was. The in-hand crop and the networks' rotated inputs both use this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Workspace:
    """The square patch of table seen by the top-down camera."""

    size: float = 0.3  # metres, edge of the square
    pixels: int = 90  # heightmap is pixels x pixels
    center: tuple[float, float] = (0.0, 0.0)  # world (x, y) of the workspace centre

    @property
    def resolution(self) -> float:
        """Metres per pixel."""
        return self.size / self.pixels

    @property
    def x_min(self) -> float:
        return self.center[0] - self.size / 2

    @property
    def y_min(self) -> float:
        return self.center[1] - self.size / 2

    def pixel_to_world(self, row: float, col: float) -> tuple[float, float]:
        """World (x, y) of a pixel centre (fractional pixels allowed)."""
        return (self.x_min + (row + 0.5) * self.resolution, self.y_min + (col + 0.5) * self.resolution)

    def world_to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """Pixel containing world point (x, y), clipped to the heightmap."""
        row = int(math.floor((x - self.x_min) / self.resolution))
        col = int(math.floor((y - self.y_min) / self.resolution))
        last = self.pixels - 1
        return (min(max(row, 0), last), min(max(col, 0), last))

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies inside the workspace shrunk by ``margin`` on every side."""
        return (
            self.x_min + margin <= x <= self.x_min + self.size - margin
            and self.y_min + margin <= y <= self.y_min + self.size - margin
        )

    def pixel_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """1-D arrays of the world x of every row and world y of every column."""
        idx = np.arange(self.pixels, dtype=np.float64) + 0.5
        return self.x_min + idx * self.resolution, self.y_min + idx * self.resolution


def rotation_angle(index: int, num_rotations: int) -> float:
    """Gripper yaw in radians of rotation index ``index`` (``theta = i * pi / R``)."""
    return index * math.pi / num_rotations


def nearest_rotation_index(yaw: float, num_rotations: int) -> int:
    """Rotation index whose yaw is closest to ``yaw`` modulo pi."""
    step = math.pi / num_rotations
    return int(round((yaw % math.pi) / step)) % num_rotations


def rotate_image(
    img: np.ndarray,
    theta: float,
    center: tuple[float, float] | None = None,
    out_shape: tuple[int, int] | None = None,
    order: int = 1,
) -> np.ndarray:
    """Sample ``img`` in a frame rotated by ``theta`` (see module docstring), zero outside.

    ``center`` is the (row, col) point of ``img`` that maps to the centre of the output (default: the
    centre of ``img``); ``out_shape`` defaults to ``img.shape``. ``order`` 0 is nearest neighbour, 1 is
    bilinear. Coordinates are pixel centres, so a rotation by 0 about the image centre is the identity.
    """
    img = np.asarray(img)
    h, w = img.shape
    oh, ow = out_shape if out_shape is not None else (h, w)
    cr, cc = center if center is not None else ((h - 1) / 2.0, (w - 1) / 2.0)
    qr, qc = np.meshgrid(
        np.arange(oh, dtype=np.float64) - (oh - 1) / 2.0,
        np.arange(ow, dtype=np.float64) - (ow - 1) / 2.0,
        indexing="ij",
    )
    c, s = math.cos(theta), math.sin(theta)
    src_r = cr + c * qr - s * qc
    src_c = cc + s * qr + c * qc
    if order == 0:
        ri = np.rint(src_r).astype(np.int64)
        ci = np.rint(src_c).astype(np.int64)
        ok = (ri >= 0) & (ri < h) & (ci >= 0) & (ci < w)
        out = np.zeros((oh, ow), dtype=img.dtype)
        out[ok] = img[ri[ok], ci[ok]]
        return out
    r0 = np.floor(src_r).astype(np.int64)
    c0 = np.floor(src_c).astype(np.int64)
    fr = src_r - r0
    fc = src_c - c0
    out = np.zeros((oh, ow), dtype=np.float64)
    for dr, dc, wgt in (
        (0, 0, (1 - fr) * (1 - fc)),
        (1, 0, fr * (1 - fc)),
        (0, 1, (1 - fr) * fc),
        (1, 1, fr * fc),
    ):
        rr, cc_ = r0 + dr, c0 + dc
        ok = (rr >= 0) & (rr < h) & (cc_ >= 0) & (cc_ < w)
        out[ok] += wgt[ok] * img[rr[ok], cc_[ok]]
    return out.astype(img.dtype if np.issubdtype(img.dtype, np.floating) else np.float64)
