"""Orthographic top-down heightmap and in-hand crop.

The heightmap is an exact orthographic z-buffer of the objects' collision geometry at their simulated
poses: for every pixel centre, the highest point of any object above it (0 = bare table). It is what a
true orthographic depth camera looking straight down would measure, without a perspective camera's
distortion, and it is about ten times faster than PyBullet's ray batch at 90 x 90.
"""

from __future__ import annotations

import numpy as np

from pixelds.geometry import Workspace, rotate_image

_EPS = 1e-9


def quat_to_matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    """Rotation matrix of a PyBullet (x, y, z, w) quaternion."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def render_heightmap(
    workspace: Workspace,
    polyhedra: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
) -> np.ndarray:
    """Rasterise convex polyhedra into a (pixels, pixels) float32 heightmap in metres.

    Each polyhedron is ``(normals, offsets, vertices, rotation, translation)`` in its local frame plus its
    world pose. A pixel column (x, y) meets the body on the z-interval bounded above by the upward
    faces and below by the downward faces; vertical faces only say whether (x, y) is inside at all.
    """
    n = workspace.pixels
    hm = np.zeros((n, n), dtype=np.float64)
    xs, ys = workspace.pixel_centers()
    res = workspace.resolution
    for normals, offsets, vertices, rot, trans in polyhedra:
        wn = normals @ rot.T
        wd = offsets + wn @ trans
        wv = vertices @ rot.T + trans
        r0 = max(int(np.floor((wv[:, 0].min() - workspace.x_min) / res)), 0)
        r1 = min(int(np.ceil((wv[:, 0].max() - workspace.x_min) / res)) + 1, n)
        c0 = max(int(np.floor((wv[:, 1].min() - workspace.y_min) / res)), 0)
        c1 = min(int(np.ceil((wv[:, 1].max() - workspace.y_min) / res)) + 1, n)
        if r0 >= r1 or c0 >= c1:
            continue
        px = xs[r0:r1, None]
        py = ys[None, c0:c1]
        top = np.full((r1 - r0, c1 - c0), np.inf)
        bottom = np.full((r1 - r0, c1 - c0), -np.inf)
        inside = np.ones((r1 - r0, c1 - c0), dtype=bool)
        for (nx, ny, nz), d in zip(wn, wd, strict=True):
            rhs = d - nx * px - ny * py
            if nz > _EPS:
                np.minimum(top, rhs / nz, out=top)
            elif nz < -_EPS:
                np.maximum(bottom, rhs / nz, out=bottom)
            else:
                inside &= rhs >= 0
        hit = inside & (top >= bottom) & np.isfinite(top)
        block = hm[r0:r1, c0:c1]
        np.maximum(block, np.where(hit, top, 0.0), out=block)
    return np.clip(hm, 0.0, None).astype(np.float32)


def crop_in_hand(heightmap: np.ndarray, row: int, col: int, theta: float, size: int = 24) -> np.ndarray:
    """``size`` x ``size`` crop of ``heightmap`` centred on pixel (row, col) in the gripper frame.

    The crop is rotated by the gripper yaw ``theta`` (see :mod:`pixelds.geometry`), so in it the jaw axis
    always lies along +row; nearest-neighbour sampling keeps heights exact. An even-sized crop has no
    centre pixel, so it is centred on the corner shared by pixel (row, col) and (row + 1, col + 1): at
    ``theta = 0`` it covers rows ``row - size/2 + 1 .. row + size/2`` exactly, and crops at yaws a quarter
    turn apart are exact quarter turns of each other.
    """
    return rotate_image(heightmap, theta, center=(row + 0.5, col + 0.5), out_shape=(size, size), order=0)
