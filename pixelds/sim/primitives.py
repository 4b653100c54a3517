"""Pick and place motion primitives, simulated step by step.

The heights come from the heightmap around the action pixel (thesis 3.1.2: "the z position in all
actions are decided by heuristics"): a pick closes the fingers ``GRASP_DEPTH`` below the highest point
near the pixel; a place lowers the held object from just above the local heights until it touches
something (a guarded move, as a force-sensing arm would), then opens.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pixelds.geometry import Workspace
from pixelds.sim.bullet import pb
from pixelds.sim.gripper import MAX_OPENING

if TYPE_CHECKING:
    from pixelds.sim.world import World

GRASP_DEPTH = 0.018  # finger tips this far below the local top surface
MIN_TIP_HEIGHT = 0.003  # never drive the finger tips into the table
APPROACH_CLEARANCE = 0.006
LIFT_HEIGHT = 0.03
PICK_WINDOW = 0.007  # radius (m) of the patch whose highest point sets the grasp height
GRIPPER_REACH = 0.058  # radius (m) the open fingers sweep around the TCP
PREGRASP_MARGIN = 0.016  # the open fingers clear the object by this much in total
PREGRASP_MIN = 0.03
RELEASE_WIDENING = 0.024  # how much wider than the held object the fingers open to let go


def local_max(ws: Workspace, heightmap: np.ndarray, x: float, y: float, radius: float) -> float:
    """Highest heightmap value within ``radius`` metres of (x, y)."""
    xs, ys = ws.pixel_centers()
    rows = np.nonzero(np.abs(xs - x) <= radius)[0]
    cols = np.nonzero(np.abs(ys - y) <= radius)[0]
    if rows.size == 0 or cols.size == 0:
        return 0.0
    patch = heightmap[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    d2 = (xs[rows, None] - x) ** 2 + (ys[None, cols] - y) ** 2
    vals = patch[d2 <= radius * radius]
    return float(vals.max()) if vals.size else 0.0


def grasp_height(ws: Workspace, heightmap: np.ndarray, x: float, y: float) -> float:
    """TCP height for a pick at (x, y)."""
    top = local_max(ws, heightmap, x, y, PICK_WINDOW)
    return max(top - GRASP_DEPTH, MIN_TIP_HEIGHT)


def pregrasp_opening(
    ws: Workspace, heightmap: np.ndarray, x: float, y: float, yaw: float, tip_z: float
) -> float:
    """Finger opening for a pick, read off the heightmap like a depth-camera width estimate.

    Along the jaw axis through (x, y), whatever stands above the finger tips around the centre is what
    the fingers must straddle; they open that wide plus a margin, so they do not come down on the
    neighbours of a small object.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    half = MAX_OPENING / 2
    t = np.arange(-half, half + 1e-9, ws.resolution / 2)
    rows = np.floor((x + t * c - ws.x_min) / ws.resolution).astype(np.int64)
    cols = np.floor((y + t * s - ws.y_min) / ws.resolution).astype(np.int64)
    inside = (rows >= 0) & (rows < ws.pixels) & (cols >= 0) & (cols < ws.pixels)
    tall = np.zeros(t.shape, dtype=bool)
    tall[inside] = heightmap[rows[inside], cols[inside]] > tip_z + 0.002
    mid = len(t) // 2
    if not tall[mid]:
        return PREGRASP_MIN
    lo = mid
    while lo > 0 and tall[lo - 1]:
        lo -= 1
    hi = mid
    while hi < len(t) - 1 and tall[hi + 1]:
        hi += 1
    reach = max(abs(t[lo]), abs(t[hi])) + ws.resolution / 2
    return float(np.clip(2 * reach + PREGRASP_MARGIN, PREGRASP_MIN, MAX_OPENING))


def pick(world: World, heightmap: np.ndarray, x: float, y: float, yaw: float) -> int | None:
    """Try to grasp at (x, y) with jaw yaw ``yaw``; returns the index of the held object or None."""
    g = world.gripper
    assert g is not None
    ws = world.workspace
    z = grasp_height(ws, heightmap, x, y)
    opening = pregrasp_opening(ws, heightmap, x, y, yaw, z)
    z_start = max(local_max(ws, heightmap, x, y, opening / 2 + 0.008) + APPROACH_CLEARANCE, z)
    g.set_opening(opening, instant=True)
    g.teleport(np.array([x, y, z_start]), yaw)
    for _ in g.move_towards(np.array([x, y, z]), speed=0.5, max_force=15.0):
        world.step()
    g.set_opening(0.0)
    for k in range(40):
        world.step()
        if k >= 4 and g.finger_speed() < 0.03:
            break
    for _ in g.move_towards(np.array([x, y, z + LIFT_HEIGHT]), speed=0.6):
        world.step()
    world.step(4)
    held = None
    for i, body in enumerate(world.bodies):
        left, right = g.touches(body)
        if left and right:
            held = i
            break
    if held is None:
        release(world)
    return held


def release(world: World) -> None:
    """Open the fingers, back off upwards, park the gripper and let the scene settle."""
    g = world.gripper
    assert g is not None
    # Open just enough to let go: swinging the fingers wide would shove neighbouring objects.
    target = min(g.opening() + RELEASE_WIDENING, MAX_OPENING)
    g.set_opening(target)
    for k in range(30):
        world.step()
        if k >= 4 and g.opening() > target - 0.004:
            break
    up = g.target_pos + np.array([0.0, 0.0, 0.02])
    for _ in g.move_towards(up, speed=0.6):
        world.step()
    g.park()
    world.settle()


def place(world: World, heightmap: np.ndarray, held: int, x: float, y: float, yaw: float) -> None:
    """Carry object ``held`` to above (x, y) with jaw yaw ``yaw``, lower it until contact, release."""
    g = world.gripper
    assert g is not None
    c = world.client
    body = world.bodies[held]
    tcp_pos, tcp_orn = g.pose()
    obj_pos, obj_orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
    inv_pos, inv_orn = pb.invertTransform(tcp_pos.tolist(), tcp_orn.tolist())
    rel_pos, rel_orn = pb.multiplyTransforms(inv_pos, inv_orn, obj_pos, obj_orn)
    # Lowest point of the held object relative to the TCP, from its pose in the hand.
    st = world.object_states()[held]
    drop = float(tcp_pos[2] - st.bottom)
    reach = max(GRIPPER_REACH, world.object_states()[held].shape.footprint_radius() + 0.01)
    local_top = local_max(world.workspace, heightmap, x, y, reach)
    z_start = local_top + drop + APPROACH_CLEARANCE
    g.teleport(np.array([x, y, z_start]), yaw)
    new_tcp_pos, new_tcp_orn = g.pose()
    o_pos, o_orn = pb.multiplyTransforms(new_tcp_pos.tolist(), new_tcp_orn.tolist(), rel_pos, rel_orn)
    pb.resetBasePositionAndOrientation(body, o_pos, o_orn, physicsClientId=c)
    pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
    g.set_opening(0.0)
    others = {world.table, *[b for b in world.bodies if b != body]}
    floor = max(drop + MIN_TIP_HEIGHT, 0.0)
    target = np.array([x, y, max(z_start - 0.25, floor)])
    for _ in g.move_towards(target, speed=0.3, max_force=20.0):
        world.step()
        if _touches_any(c, body, others) or g.touches_anything_but({body}):
            break
    release(world)


def _touches_any(client: int, body: int, others: set[int]) -> bool:
    return any(pt[2] in others for pt in pb.getContactPoints(bodyA=body, physicsClientId=client))
