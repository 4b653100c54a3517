"""Object kinds as convex polyhedra: one description feeds PyBullet, the heightmap and the expert.

Every object is described by its half-spaces ``n . p <= d`` in its own frame (origin at the centre of its
bounding box, long axis along local +y). PyBullet gets the vertices; the orthographic heightmap
rasteriser gets the planes, so both always see exactly the same geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np


class Kind(StrEnum):
    CUBE = "cube"
    BRICK = "brick"
    TRIANGLE = "triangle"  # short triangular-prism roof (House Building 1)
    ROOF = "roof"  # long triangular-prism roof (House Building 2-4)


@dataclass(frozen=True)
class Shape:
    """Geometry and grasp facts of one object kind."""

    kind: Kind
    size: tuple[float, float, float]  # bounding box (x width, y length, z height), metres
    prism: bool  # triangular cross-section in the local x-z plane, extruded along y
    mass: float
    # Which local axis the gripper's jaws close along: "x" squeezes the width (cubes, bricks),
    # "y" squeezes the two vertical triangular end faces of a roof.
    grasp_axis: str

    @property
    def half(self) -> np.ndarray:
        return np.asarray(self.size) / 2.0

    @property
    def height(self) -> float:
        return self.size[2]

    @property
    def length(self) -> float:
        return self.size[1]

    @property
    def can_support(self) -> bool:
        """Flat top: something can be placed on it."""
        return not self.prism

    @property
    def can_span(self) -> bool:
        """Long enough to rest on two side-by-side cubes."""
        return self.size[1] >= 0.075

    def vertices(self) -> np.ndarray:
        """Vertices in the local frame, shape (V, 3)."""
        hx, hy, hz = self.half
        if not self.prism:
            return np.array(
                [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
            )
        return np.array(
            [[sx * hx, sy * hy, -hz] for sx in (-1, 1) for sy in (-1, 1)]
            + [[0.0, sy * hy, hz] for sy in (-1, 1)]
        )

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """Outward unit normals (F, 3) and offsets (F,) with ``n . p <= d`` inside."""
        hx, hy, hz = self.half
        normals = [(0, 1, 0), (0, -1, 0), (0, 0, -1)]
        offsets = [hy, hy, hz]
        if not self.prism:
            normals += [(1, 0, 0), (-1, 0, 0), (0, 0, 1)]
            offsets += [hx, hx, hz]
        else:
            # Sloped faces through (+-hx, -hz) and the ridge (0, +hz).
            for sx in (1, -1):
                n = np.array([sx * 2 * hz, 0.0, hx])
                n /= np.linalg.norm(n)
                normals.append(tuple(n))
                offsets.append(float(n @ np.array([sx * hx, 0.0, -hz])))
        return np.asarray(normals, dtype=np.float64), np.asarray(offsets, dtype=np.float64)

    def com_offset(self) -> tuple[float, float, float]:
        """Centre of mass relative to the bounding-box centre (a prism's is a third up from its base)."""
        return (0.0, 0.0, -self.size[2] / 6.0) if self.prism else (0.0, 0.0, 0.0)

    def footprint_radius(self) -> float:
        """Radius of the circle that contains the footprint at any yaw."""
        return math.hypot(self.size[0], self.size[1]) / 2.0


# Sizes that behave well in PyBullet (SPEC section 3).
SHAPES: dict[Kind, Shape] = {
    Kind.CUBE: Shape(Kind.CUBE, (0.03, 0.03, 0.03), prism=False, mass=0.05, grasp_axis="x"),
    Kind.BRICK: Shape(Kind.BRICK, (0.03, 0.09, 0.03), prism=False, mass=0.12, grasp_axis="x"),
    Kind.TRIANGLE: Shape(Kind.TRIANGLE, (0.03, 0.039, 0.029), prism=True, mass=0.04, grasp_axis="y"),
    Kind.ROOF: Shape(Kind.ROOF, (0.03, 0.084, 0.029), prism=True, mass=0.08, grasp_axis="y"),
}

COLORS: dict[Kind, tuple[float, float, float, float]] = {
    Kind.CUBE: (0.85, 0.35, 0.2, 1.0),
    Kind.BRICK: (0.2, 0.5, 0.85, 1.0),
    Kind.TRIANGLE: (0.25, 0.7, 0.3, 1.0),
    Kind.ROOF: (0.25, 0.7, 0.3, 1.0),
}
