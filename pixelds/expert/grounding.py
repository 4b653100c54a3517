"""Turn a symbolic intent into a pixel action ``(row, col, rot)`` and say how risky it is.

The expert is privileged: it reads true object poses and how the held object sits in the hand, so a
place puts the object's centre (not the gripper's) where the intent wants it and turns the object into
line with what it lands on. Each grounding comes with a cost in metres: how far it falls short of room
(a finger landing on a neighbour, a spot too close to another object). The expert prefers the optimal
intent whose grounding costs least.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pixelds.expert.abstraction import PAIR_SPACING
from pixelds.geometry import Workspace, rotation_angle
from pixelds.sim.gripper import FINGER_HALF
from pixelds.sim.primitives import RELEASE_WIDENING, grasp_height, local_max, pregrasp_opening
from pixelds.sim.shapes import SHAPES, Kind
from pixelds.sim.world import ObjectState

FINGER_ROOM = 0.018  # finger pad plus pre-grasp margin beyond an object's side
ALIGN_WEIGHT = 0.01  # metres of cost per radian of misalignment: a tie-breaker, not a veto
_STRIP = np.linspace(0.0, 1.0, 7)
_PAD_ALONG = np.linspace(0.0, 1.0, 5)  # sample points across a finger pad's sweep ...
_PAD_ACROSS = np.linspace(-FINGER_HALF[1], FINGER_HALF[1], 5)  # ... and across its width


@dataclass(frozen=True)
class HandState:
    """Where the held object sits in the gripper frame (jaw axis = local x)."""

    index: int
    offset: np.ndarray  # (2,) object centre minus TCP, in the gripper frame
    yaw: float  # object footprint heading minus gripper yaw
    opening: float  # distance between the finger faces
    tip_above_bottom: float  # finger tips' height above the object's lowest point


@dataclass
class Scene:
    """What the expert may look at: true poses, the hand, and heightmaps."""

    states: list[ObjectState]
    hand: HandState | None
    heightmap: np.ndarray  # without the held object
    heightmap_without: Callable[[int], np.ndarray]  # heightmap with one more object removed


def _symmetry(kind: Kind) -> float:
    """Yaw period of an object's footprint: a cube looks the same every quarter turn."""
    return math.pi / 2 if kind == Kind.CUBE else math.pi


def _angle_error(a: float, b: float, period: float) -> float:
    d = (a - b) % period
    return min(d, period - d)


def _extent_along_jaw(kind: Kind, rel_yaw: float) -> float:
    w, length, _ = SHAPES[kind].size
    return w * abs(math.sin(rel_yaw)) + length * abs(math.cos(rel_yaw))


class Grounder:
    """Pixel actions for intents, for one workspace and rotation count."""

    def __init__(self, workspace: Workspace, num_rotations: int):
        self.ws = workspace
        self.R = num_rotations

    # ------------------------------------------------------------------ geometry helpers
    def _finger_obstruction(
        self, hm: np.ndarray, x: float, y: float, theta: float, inner: float, outer: float, tip_z: float
    ) -> float:
        """How far (m) anything under the finger pads rises above the tips, for pads whose inner
        faces sweep from ``inner`` to ``outer`` away from the TCP along the jaw axis."""
        c, s = math.cos(theta), math.sin(theta)
        a, b = np.meshgrid(
            _PAD_ALONG * (outer + 2 * FINGER_HALF[0] - inner) + inner, _PAD_ACROSS, indexing="ij"
        )
        a = np.concatenate([a.ravel(), -a.ravel()])
        b = np.concatenate([b.ravel(), b.ravel()])
        px = x + a * c - b * s
        py = y + a * s + b * c
        ws = self.ws
        rows = np.floor((px - ws.x_min) / ws.resolution).astype(np.int64)
        cols = np.floor((py - ws.y_min) / ws.resolution).astype(np.int64)
        ok = (rows >= 0) & (rows < ws.pixels) & (cols >= 0) & (cols < ws.pixels)
        if not ok.any():
            return 0.0
        return max(0.0, float(hm[rows[ok], cols[ok]].max()) - tip_z - 0.002)

    # ------------------------------------------------------------------ picks
    def ground_pick(self, index: int, scene: Scene) -> tuple[np.ndarray, float, HandState]:
        """Best pick of object ``index``, its cost, and the hand state a clean grasp would give."""
        st = scene.states[index]
        shape = SHAPES[st.kind]
        if st.kind == Kind.CUBE:
            jaw_dirs = (st.yaw, st.yaw - math.pi / 2)
        elif shape.grasp_axis == "y":
            jaw_dirs = (st.yaw,)
        else:
            jaw_dirs = (st.yaw - math.pi / 2,)
        x, y = float(st.position[0]), float(st.position[1])
        row, col = self.ws.world_to_pixel(x, y)
        px, py = self.ws.pixel_to_world(row, col)
        tip_z = grasp_height(self.ws, scene.heightmap, px, py)
        best = None
        for rot in range(self.R):
            theta = rotation_angle(rot, self.R)
            err = min(_angle_error(theta, d, math.pi) for d in jaw_dirs)
            if err > math.pi / self.R / 2 + 1e-6 + (math.pi / 8 if st.kind == Kind.CUBE else 0.0):
                continue
            half = pregrasp_opening(self.ws, scene.heightmap, px, py, theta, tip_z) / 2
            cost = ALIGN_WEIGHT * err + self._finger_obstruction(
                scene.heightmap, px, py, theta, half, half, tip_z
            )
            if best is None or cost < best[1] - 1e-9:
                best = (rot, cost)
        assert best is not None
        rot, cost = best
        theta = rotation_angle(rot, self.R)
        rel = st.yaw - theta
        hand = HandState(
            index=index,
            offset=np.zeros(2),
            yaw=rel,
            opening=_extent_along_jaw(st.kind, rel),
            tip_above_bottom=tip_z - st.bottom,
        )
        return np.array([row, col, rot], dtype=np.int64), cost, hand

    # ------------------------------------------------------------------ places
    def _place(
        self,
        scene: Scene,
        hand: HandState,
        target_xy: np.ndarray,
        target_yaw: float | None,
        support_radius: float,
    ) -> tuple[np.ndarray, float]:
        """Rotation and TCP pixel that put the held object's centre on ``target_xy``, lined up with
        ``target_yaw``, and the cost of that place."""
        kind = scene.states[hand.index].kind
        period = _symmetry(kind)
        hm = scene.heightmap
        support_top = local_max(self.ws, hm, target_xy[0], target_xy[1], support_radius)
        tip_z = support_top + hand.tip_above_bottom
        best = None
        for rot in range(self.R):
            theta = rotation_angle(rot, self.R)
            err = 0.0 if target_yaw is None else _angle_error(theta + hand.yaw, target_yaw, period)
            if target_yaw is not None and err > math.pi / self.R / 2 + 1e-6:
                continue
            c, s = math.cos(theta), math.sin(theta)
            off = np.array([c * hand.offset[0] - s * hand.offset[1], s * hand.offset[0] + c * hand.offset[1]])
            tcp = np.asarray(target_xy) - off
            row, col = self.ws.world_to_pixel(tcp[0], tcp[1])
            px, py = self.ws.pixel_to_world(row, col)
            cost = ALIGN_WEIGHT * err + self._finger_obstruction(
                hm, px, py, theta, hand.opening / 2, hand.opening / 2 + RELEASE_WIDENING / 2, tip_z
            )
            if best is None or cost < best[1] - 1e-9:
                best = (np.array([row, col, rot], dtype=np.int64), cost)
        assert best is not None
        return best

    def _free_spot(self, states: list[ObjectState], held: int) -> tuple[np.ndarray, float]:
        """The table point farthest from every other object's footprint (ties: nearest the centre)."""
        ws = self.ws
        r_held = SHAPES[states[held].kind].footprint_radius()
        margin = r_held + 0.012
        gx = np.linspace(ws.x_min + margin, ws.x_min + ws.size - margin, 15)
        gy = np.linspace(ws.y_min + margin, ws.y_min + ws.size - margin, 15)
        px, py = np.meshgrid(gx, gy, indexing="ij")
        clearance = np.full(px.shape, 1.0)
        for i, st in enumerate(states):
            if i != held:
                clearance = np.minimum(
                    clearance, _keep_out_distance(st, np.stack([px, py], axis=-1)) - r_held
                )
        centre_dist = np.hypot(px - ws.center[0], py - ws.center[1])
        score = np.minimum(clearance, 0.08) - 1e-3 * centre_dist
        k = int(np.argmax(score))
        need = 0.03  # leave room so the new spot does not already pair with a cube
        return np.array([px.flat[k], py.flat[k]]), max(0.0, need - float(clearance.flat[k]))

    def _beside_spots(
        self, states: list[ObjectState], held: int, j: int
    ) -> list[tuple[np.ndarray, float, float]]:
        """Candidate (spot, pair-axis heading, room cost) for a cube to stand next to cube j."""
        anchor = states[j]
        below = _resting_on(states, j)
        if below is not None and states[below].kind == Kind.BRICK:
            spot = 2 * states[below].position[:2] - anchor.position[:2]
            d = spot - anchor.position[:2]
            return [(spot, math.atan2(d[1], d[0]), 0.0)]
        r = SHAPES[Kind.CUBE].footprint_radius()
        headings = anchor.yaw + np.arange(16) * (math.pi / 8)
        u = np.stack([np.cos(headings), np.sin(headings)], axis=1)  # (16, 2)
        spots = anchor.position[:2] + PAIR_SPACING * u
        # The pair and whatever will span it cover the strip from the anchor's far side to the new
        # cube's far side: keep all of it clear of the other objects' keep-out zones.
        strips = anchor.position[:2] + (_STRIP[None, :, None] * (PAIR_SPACING + 0.03) - 0.015) * u[:, None, :]
        clearance = np.full(strips.shape[:2], 1.0)
        for i, st in enumerate(states):
            if i not in (held, j):
                clearance = np.minimum(clearance, _keep_out_distance(st, strips))
        room = clearance.min(axis=1) - r
        out = []
        for k in range(16):
            if self.ws.contains(spots[k, 0], spots[k, 1], margin=0.032):
                out.append((spots[k], float(headings[k]), max(0.0, 0.01 - float(room[k]))))
        # Only the roomiest few are worth grounding in full (finger checks per rotation).
        out.sort(key=lambda c: c[2])
        out = out[:4]
        return out or [(anchor.position[:2] + PAIR_SPACING * np.array([1.0, 0.0]), 0.0, 1.0)]

    def ground_place(self, intent: tuple, scene: Scene, hand: HandState) -> tuple[np.ndarray, float]:
        states = scene.states
        held_kind = states[hand.index].kind
        small = min(SHAPES[held_kind].size[:2]) / 2
        where = intent[1]
        if where == "table":
            spot, room = self._free_spot(states, hand.index)
            action, cost = self._place(scene, hand, spot, None, small)
            return action, cost + room
        if where == "on":
            base = states[intent[2]]
            target = base.position[:2].copy()
            if base.kind == Kind.BRICK and held_kind == Kind.CUBE:
                target = target + np.array([math.cos(base.yaw), math.sin(base.yaw)]) * (PAIR_SPACING / 2)
            return self._place(scene, hand, target, base.yaw, small)
        if where == "beside":
            best = None
            for spot, heading, room in self._beside_spots(states, hand.index, intent[2]):
                action, cost = self._place(scene, hand, spot, heading, small)
                if best is None or cost + room < best[1] - 1e-9:
                    best = (action, cost + room)
            assert best is not None
            return best
        if where == "span":
            a, b = states[intent[2]], states[intent[3]]
            d = b.position[:2] - a.position[:2]
            mid = (a.position[:2] + b.position[:2]) / 2
            return self._place(scene, hand, mid, math.atan2(d[1], d[0]), SHAPES[held_kind].length / 2)
        raise ValueError(f"cannot ground intent {intent!r}")


def _resting_on(states: list[ObjectState], j: int) -> int | None:
    """Index of the object directly under j's centre, if any (j not on the table)."""
    me = states[j]
    if me.bottom < 0.005:
        return None
    best = None
    for i, st in enumerate(states):
        if i == j or st.position[2] >= me.position[2] - 0.008:
            continue
        near = np.linalg.norm(st.position[:2] - me.position[:2]) < SHAPES[st.kind].length / 2 + 0.015
        if near and (best is None or st.position[2] > states[best].position[2]):
            best = i
    return best


def _keep_out_distance(st: ObjectState, point: np.ndarray) -> np.ndarray | float:
    """Distance from ``point`` (..., 2) to an object's footprint grown by where fingers go to pick it.

    A roof is picked by its two ends, so its keep-out reaches further along its length; the rest are
    squeezed across their width.
    """
    shape = SHAPES[st.kind]
    hx, hy = shape.size[0] / 2, shape.size[1] / 2
    if shape.grasp_axis == "y":
        hy += FINGER_ROOM
    else:
        hx += FINGER_ROOM
    c, s = math.cos(st.yaw), math.sin(st.yaw)
    d = np.asarray(point, dtype=np.float64) - st.position[:2]
    # Local frame: +y along the heading (st.yaw), +x to its right-hand side.
    ly = d[..., 0] * c + d[..., 1] * s
    lx = d[..., 0] * s - d[..., 1] * c
    ex = np.maximum(np.abs(lx) - hx, 0.0)
    ey = np.maximum(np.abs(ly) - hy, 0.0)
    return np.hypot(ex, ey)
