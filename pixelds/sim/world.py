"""One PyBullet world: a table, the task's objects and a gripper, in its own DIRECT client.

Every environment owns one ``World``; nothing here is global, so several worlds in one process never
share state. ``reset`` wipes the simulation and rebuilds it, which is what makes episodes bit-for-bit
reproducible from their seed (PyBullet keeps contact caches between steps; a fresh world has none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pixelds.geometry import Workspace
from pixelds.sim.bullet import pb
from pixelds.sim.gripper import Gripper
from pixelds.sim.heightmap import quat_to_matrix, render_heightmap
from pixelds.sim.physics import PhysicsConfig
from pixelds.sim.shapes import COLORS, SHAPES, Kind, Shape


@dataclass
class ObjectState:
    """Pose and velocity of one object, read from the simulator."""

    kind: Kind
    position: np.ndarray  # (3,) world metres, bounding-box centre
    rotation: np.ndarray  # (3, 3)

    @property
    def shape(self) -> Shape:
        return SHAPES[self.kind]

    @cached_property
    def up_axis(self) -> int:
        """Local axis (0 x, 1 y, 2 z) closest to world up or down."""
        return int(np.argmax(np.abs(self.rotation[2, :])))

    @cached_property
    def yaw(self) -> float:
        """Heading of the object's long axis (local +y), radians; of local +x if +y points up.

        A cube or brick lying on another face still has a well-defined footprint heading this way.
        """
        axis = 0 if self.up_axis == 1 else 1
        return math.atan2(self.rotation[1, axis], self.rotation[0, axis])

    @property
    def tilt(self) -> float:
        """Angle between the object's local +z axis and world up, radians."""
        return math.acos(float(np.clip(self.rotation[2, 2], -1.0, 1.0)))

    @property
    def flat(self) -> bool:
        """Resting squarely on a face: a box on any face (within 12 degrees), a prism on its base."""
        if self.shape.prism:
            return self.tilt < math.radians(12)
        return float(np.max(np.abs(self.rotation[2, :]))) > math.cos(math.radians(12))

    @property
    def bottom(self) -> float:
        """Lowest z of the object's vertices."""
        return float((self.shape.vertices() @ self.rotation.T + self.position)[:, 2].min())


def _spawn_distance(a: Kind, b: Kind, touching: float) -> float:
    """Least centre distance between two spawned objects: 2 cm between footprints, and cubes never so
    close that they already stand side by side as a pair (the start must need the full plan)."""
    if a == b == Kind.CUBE:
        return max(touching + 0.02, 0.085)
    return touching + 0.02


class World:
    """A PyBullet DIRECT client with a table plane, objects and a parallel-jaw gripper."""

    def __init__(self, workspace: Workspace | None = None, physics: PhysicsConfig | None = None):
        self.workspace = workspace or Workspace()
        self.physics = physics or PhysicsConfig()
        self.client = pb.connect(pb.DIRECT)
        self.kinds: list[Kind] = []
        self.bodies: list[int] = []
        self.table = -1
        self.gripper: Gripper | None = None
        self._shape_cache: dict[Kind, tuple[np.ndarray, np.ndarray, np.ndarray]] = {
            k: (*s.halfspaces(), s.vertices()) for k, s in SHAPES.items()
        }

    # ----------------------------------------------------------------- lifecycle
    def close(self) -> None:
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __del__(self) -> None:  # pragma: no cover - best effort, also at interpreter exit
        try:  # noqa: SIM105 - contextlib may already be torn down at interpreter exit
            self.close()
        except Exception:
            pass

    def reset(self, kinds: list[Kind], rng: np.random.Generator, random_yaw: bool = True) -> None:
        """Rebuild the world with ``kinds`` at random non-overlapping poses, then let them settle."""
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.8, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self.physics.time_step,
            numSolverIterations=self.physics.solver_iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        plane_vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[0.5, 0.5, 0.0005], rgbaColor=[0.8, 0.8, 0.78, 1], physicsClientId=c
        )
        self.table = pb.createMultiBody(0, plane, plane_vis, physicsClientId=c)
        pb.changeDynamics(self.table, -1, lateralFriction=self.physics.object_friction, physicsClientId=c)
        self.kinds = list(kinds)
        self.bodies = []
        for kind, (x, y, yaw) in zip(kinds, self._sample_layout(kinds, rng, random_yaw), strict=True):
            self.bodies.append(self._create_object(kind, (x, y, SHAPES[kind].height / 2 + 0.0005), yaw))
        self.gripper = Gripper(c, self.physics)
        self.settle()

    def _sample_layout(
        self, kinds: list[Kind], rng: np.random.Generator, random_yaw: bool
    ) -> list[tuple[float, float, float]]:
        """Random (x, y, yaw) per object, footprints at least 2 cm apart and inside the workspace."""
        ws = self.workspace
        for _ in range(1000):
            placed: list[tuple[float, float, float]] = []
            for kind in kinds:
                r = SHAPES[kind].footprint_radius()
                for _ in range(200):
                    x = rng.uniform(ws.x_min + r + 0.01, ws.x_min + ws.size - r - 0.01)
                    y = rng.uniform(ws.y_min + r + 0.01, ws.y_min + ws.size - r - 0.01)
                    ok = all(
                        math.hypot(x - px, y - py)
                        >= _spawn_distance(kind, k, r + SHAPES[k].footprint_radius())
                        for (px, py, _), k in zip(placed, kinds, strict=False)
                    )
                    if ok:
                        yaw = float(rng.uniform(0, math.pi)) if random_yaw else 0.0
                        placed.append((float(x), float(y), yaw))
                        break
                else:
                    break
            if len(placed) == len(kinds):
                return placed
        raise RuntimeError("could not place the objects without overlap; the workspace is too small")

    def _create_object(self, kind: Kind, position: tuple[float, float, float], yaw: float) -> int:
        c = self.client
        shape = SHAPES[kind]
        if shape.prism:
            verts = shape.vertices().tolist()
            col = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, physicsClientId=c)
            # Triangles of the prism, for the visual mesh only (collision uses the convex hull).
            idx = [0, 2, 1, 1, 2, 3, 0, 1, 4, 1, 5, 4, 2, 4, 3, 3, 4, 5, 0, 4, 2, 1, 3, 5]
            vis = pb.createVisualShape(
                pb.GEOM_MESH, vertices=verts, indices=idx, rgbaColor=COLORS[kind], physicsClientId=c
            )
        else:
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=shape.half.tolist(), physicsClientId=c)
            vis = pb.createVisualShape(
                pb.GEOM_BOX, halfExtents=shape.half.tolist(), rgbaColor=COLORS[kind], physicsClientId=c
            )
        body = pb.createMultiBody(
            shape.mass,
            col,
            vis,
            basePosition=position,
            baseOrientation=pb.getQuaternionFromEuler([0, 0, yaw]),
            baseInertialFramePosition=shape.com_offset(),
            physicsClientId=c,
        )
        pb.changeDynamics(
            body,
            -1,
            lateralFriction=self.physics.object_friction,
            rollingFriction=0.0,
            spinningFriction=0.001,
            restitution=0.0,
            physicsClientId=c,
        )
        return body

    # ----------------------------------------------------------------- physics
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)

    def settle(self, max_steps: int | None = None, lin_tol: float = 0.005, ang_tol: float = 0.05) -> int:
        """Step until every object is at rest (checked every 4 steps); returns the steps taken."""
        max_steps = self.physics.settle_max_steps if max_steps is None else max_steps
        steps = 0
        while steps < max_steps:
            self.step(4)
            steps += 4
            if all(
                np.linalg.norm(v) < lin_tol and np.linalg.norm(w) < ang_tol
                for v, w in (pb.getBaseVelocity(b, physicsClientId=self.client) for b in self.bodies)
            ):
                break
        return steps

    # ----------------------------------------------------------------- observation
    def object_states(self) -> list[ObjectState]:
        out = []
        for kind, body in zip(self.kinds, self.bodies, strict=True):
            pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
            out.append(ObjectState(kind, np.asarray(pos), quat_to_matrix(orn)))
        return out

    def heightmap(self, exclude: int | None = None) -> np.ndarray:
        """Orthographic heightmap of all objects (optionally without object index ``exclude``)."""
        polys = []
        for i, st in enumerate(self.object_states()):
            if i == exclude:
                continue
            normals, offsets, verts = self._shape_cache[st.kind]
            polys.append((normals, offsets, verts, st.rotation, st.position))
        return render_heightmap(self.workspace, polys)

    def touching_pairs(self) -> set[tuple[int, int]]:
        """Object index pairs (i < j) in contact, plus (i, -1) for objects touching the table."""
        index = {b: i for i, b in enumerate(self.bodies)}
        pairs: set[tuple[int, int]] = set()
        for pt in pb.getContactPoints(physicsClientId=self.client):
            a, b = pt[1], pt[2]
            if a == self.table and b in index:
                pairs.add((index[b], -1))
            elif b == self.table and a in index:
                pairs.add((index[a], -1))
            elif a in index and b in index:
                i, j = sorted((index[a], index[b]))
                pairs.add((i, j))
        return pairs

    def render_rgb(self, width: int = 320, height: int = 240) -> np.ndarray:
        """A perspective colour view of the scene for people (not part of the state)."""
        c = self.client
        cx, cy = self.workspace.center
        view = pb.computeViewMatrix([cx - 0.32, cy - 0.0, 0.38], [cx, cy, 0.02], [0, 0, 1], physicsClientId=c)
        proj = pb.computeProjectionMatrixFOV(45, width / height, 0.05, 2.0, physicsClientId=c)
        _, _, rgba, _, _ = pb.getCameraImage(
            width,
            height,
            view,
            proj,
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=c,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
