"""Re-layout: the objects it moves take part in nothing, so the moved scene, rebuilt in the simulator,
has the same tau*, the stored pick still makes one step of progress, and the next state is what the
simulator shows after it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from scipy import ndimage

import pixelds
from pixelds.expert.abstraction import BLOCK, PAIR_SPACING, PAIR_TOLERANCE
from pixelds.learning.augment import MIN_HEIGHT
from pixelds.learning.relayout import Move, holds_alone, relayout, relayout_batch
from pixelds.sim.gripper import FINGER_HALF
from pixelds.sim.primitives import GRIPPER_REACH

R = 8
RES = 0.3 / 90  # metres per pixel of the default workspace
# What the moves must respect, from the task's own definitions rather than the module's constants:
PAIR_GAP = PAIR_SPACING + PAIR_TOLERANCE - BLOCK  # two cubes' footprints this close can be a pair
SPAWN_GAP = 0.02  # the scene generator's least distance between footprints
# From the pick pixel: the open fingers' sweep (5.9 cm), which also covers the 24-pixel in-hand crop.
REACH = max(math.hypot(GRIPPER_REACH, FINGER_HALF[1]), 12 * math.sqrt(2) * RES)


def _rebuild(env, moves: list[Move]) -> None:
    """Move the simulated objects as ``moves`` moved their pixels, then observe again."""
    ws, world = env.workspace, env.world
    states = world.object_states()
    for mv in moves:
        owners = [
            i
            for i, st in enumerate(states)
            if i != env._held and mv.mask[ws.world_to_pixel(st.position[0], st.position[1])]
        ]
        assert len(owners) == 1, "a moved footprint holds exactly one object"
        st, body = states[owners[0]], world.bodies[owners[0]]
        rows, cols = np.nonzero(mv.mask)
        old = np.array(ws.pixel_to_world(rows.mean(), cols.mean()))
        new = np.array(ws.pixel_to_world(*mv.centre))
        a = mv.k * math.pi / R
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        x, y = new + rot @ (st.position[:2] - old)
        _, q = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
        _, q = pb.multiplyTransforms([0, 0, 0], pb.getQuaternionFromEuler([0, 0, a]), [0, 0, 0], q)
        pb.resetBasePositionAndOrientation(body, [x, y, st.position[2]], q, physicsClientId=world.client)
    env._observe()


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a > MIN_HEIGHT, b > MIN_HEIGHT
    return (a & b).sum() / (a | b).sum()


def _moved_and_replayed(task: str, seeds: tuple[int, ...], picks: bool, seen: dict | None = None):
    """For each expert pick (or place) state of ``seeds`` that re-layout moves: the state and its step
    as recorded, the moved heightmaps, and a second simulator with the moves made, just before the step.
    Place states are tried only where the in-hand image :func:`holds_alone`; ``seen`` counts the
    states of the kind asked (``states``) and those tried (``tried``)."""
    seen = {} if seen is None else seen
    rng = np.random.default_rng(0)
    live, replay = pixelds.make(task), pixelds.make(task)
    for seed in seeds:
        obs, info = live.reset(seed=seed)
        taken: list[np.ndarray] = []
        done = False
        while not done:
            action = info["expert_action"]
            after, _, term, trunc, info_after = live.step(action)
            kind = not obs["holding"] if picks else obs["holding"]
            tried = kind and (picks or holds_alone(obs["in_hand"][None])[0])
            seen["states"] = seen.get("states", 0) + kind
            seen["tried"] = seen.get("tried", 0) + tried
            if tried:
                depth, next_depth, moves = relayout(obs["depth"], after["depth"], [action], RES, R, rng)
                if moves:
                    replay.reset(seed=seed)
                    for a in taken:
                        replay.step(a)
                    _rebuild(replay, moves)
                    yield info, action, after, info_after, depth, next_depth, replay
            taken.append(action)
            obs, info, done = after, info_after, term or trunc


def _check_moved_step(info, action, info_after, depth, next_depth, replay) -> dict:
    """The moved scene renders as the moved heightmap (up to nearest-neighbour edges) with the same
    tau*, and the stored action makes one step of progress onto the moved next state."""
    assert _iou(replay._heightmap, depth) > 0.85
    assert replay.planner.tau(replay.abstract_state()) == info["tau_star"]
    seen, *_, replay_after = replay.step(action)
    assert replay_after["tau_star"] == info_after["tau_star"] == info["tau_star"] - 1
    assert _iou(seen["depth"], next_depth) > 0.85
    return seen


@pytest.mark.parametrize("task", ["house_building_4", "house_building_1"])
def test_moved_pick_states_keep_tau_the_pick_and_the_next_state_in_the_simulator(task):
    moved_states = 0
    for info, action, after, info_after, depth, next_depth, replay in _moved_and_replayed(
        task, (0, 1, 2), picks=True
    ):
        moved_states += 1
        seen = _check_moved_step(info, action, info_after, depth, next_depth, replay)
        # Nothing moved into or out of the crop the pick takes: the same in-hand image.
        np.testing.assert_array_equal(seen["in_hand"], after["in_hand"])
    assert moved_states >= 4  # of 6 (house_building_1) or 15 pick states


def test_moved_place_states_keep_tau_the_place_and_the_next_state_in_the_simulator():
    """With the held object still in the gripper: the same checks as for picks."""
    moved_states, seen = 0, {}
    for info, action, _, info_after, depth, next_depth, replay in _moved_and_replayed(
        "house_building_4", (0, 1, 2, 3), picks=False, seen=seen
    ):
        moved_states += 1
        _check_moved_step(info, action, info_after, depth, next_depth, replay)
    assert seen["states"] == 20 and moved_states >= 4
    assert seen["tried"] < seen["states"]  # some place crops show a neighbour: those stay put


def test_only_an_in_hand_image_of_the_held_object_alone_lets_a_place_move():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 20, 20)
    _cube(depth, 70, 70)
    held = np.zeros((24, 24), np.float32)
    held[8:17, 8:17] = 0.03
    beside = held.copy()
    beside[0:5, 20:24] = 0.03  # a neighbour's corner in the crop
    assert list(holds_alone(np.stack([held, beside, np.zeros_like(held)]))) == [True, False, False]
    batch = replace(
        _batch(depth, holding=[True, True, False], done=[False] * 3, action=(45, 45, 0)),
        in_hand=np.stack([held, beside, held]),
    )
    _, picks_only = relayout_batch(batch, RES, R, np.random.default_rng(0), prob=1.0)
    assert list(picks_only > 0) == [False, False, True]
    _, with_places = relayout_batch(batch, RES, R, np.random.default_rng(0), prob=1.0, places=True)
    assert list(with_places > 0) == [True, False, True]


def _batch(depth: np.ndarray, holding: list[bool], done: list[bool], action: tuple[int, int, int]):
    """A batch of ``len(holding)`` transitions from ``depth`` to itself, all with the same expert
    ``action`` and an empty in-hand image."""
    from pixelds.learning.buffer import Batch

    n = len(holding)
    return Batch(
        depth=np.repeat(depth[None], n, axis=0),
        in_hand=np.zeros((n, 24, 24), np.float32),
        holding=np.array(holding),
        action=np.tile(action, (n, 1)),
        expert_action=np.tile(action, (n, 1)),
        reward=np.zeros(n, np.float32),
        done=np.array(done),
        tau=np.full(n, 3),
        tau_next=np.full(n, 2),
        next_depth=np.repeat(depth[None], n, axis=0),
        next_in_hand=np.zeros((n, 24, 24), np.float32),
        next_holding=~np.array(holding),
        is_expert=np.ones(n, bool),
        weight=np.ones(n, np.float32),
        index=np.arange(n),
    )


def _cube(depth: np.ndarray, row: int, col: int, height: float = 0.03) -> None:
    depth[row - 4 : row + 5, col - 4 : col + 5] = height


def _min_gaps(depth: np.ndarray) -> list[float]:
    """Per part, the least distance in metres from its footprint to any other footprint."""
    labels, count = ndimage.label(depth > MIN_HEIGHT, structure=np.ones((3, 3)))
    masks = [labels == i + 1 for i in range(count)]
    out = []
    for m in masks:
        others = np.logical_or.reduce([o for o in masks if o is not m])
        out.append((ndimage.distance_transform_edt(~others)[m].min() - 1) * RES)
    return out


def test_a_pair_a_stack_and_the_picked_cube_stay_put_and_free_objects_keep_their_gaps():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 20, 20)
    _cube(depth, 20, 38)  # a pair: centres 6 cm apart
    _cube(depth, 70, 20, 0.06)  # a stack of two
    _cube(depth, 70, 70)  # to be picked
    _cube(depth, 20, 72)  # a free cube
    depth[40:49, 60:86] = 0.03  # a free brick, 3 x 8.7 cm
    pick = np.array([70, 70, 0])
    fixed = depth > MIN_HEIGHT
    fixed[:, 50:] = False  # the pair and the stack
    fixed[66:75, 66:75] = True  # the picked cube
    next_depth = depth.copy()
    next_depth[66:75, 66:75] = 0.0
    not_pick = np.ones_like(fixed)
    not_pick[70, 70] = False
    from_pick = (ndimage.distance_transform_edt(not_pick) - 1) * RES

    moved = 0
    for seed in range(100):
        d, n, moves = relayout(depth, next_depth, [pick], RES, R, np.random.default_rng(seed))
        np.testing.assert_array_equal(d[fixed], depth[fixed])
        moved += len(moves)
        # The next state moves with the state; the picked cube is the only difference between them.
        expected_next = d.copy()
        expected_next[66:75, 66:75] = 0.0
        np.testing.assert_array_equal(n, expected_next)
        labels, count = ndimage.label(d > MIN_HEIGHT, structure=np.ones((3, 3)))
        assert count == 6
        masks = [labels == i + 1 for i in range(count)]
        cube = next(m for m in masks if m.sum() < 100 and not (m & fixed).any())
        brick = next(m for m in masks if m.sum() > 150)
        cubes_fixed = np.logical_or.reduce([m for m in masks if (m & fixed).any()])
        gap = ndimage.distance_transform_edt(~cubes_fixed)
        assert (gap[cube].min() - 1) * RES > PAIR_GAP  # no new pair
        assert (
            ndimage.distance_transform_edt(~(d > MIN_HEIGHT) | brick)[brick].min() - 1
        ) * RES >= SPAWN_GAP - 1e-9
        assert from_pick[cube | brick].min() > REACH  # clear of the pick's fingers and crop
    assert moved >= 140  # a free object that stays put is the exception


def test_moved_objects_keep_the_action_gap_from_every_action_pixel():
    depth = np.zeros((90, 90), np.float32)
    depth[8:17, 8:34] = 0.03  # a brick
    points = [np.array([45, 45, 0]), np.array([[20, 70, 3], [-1, -1, -1]])]
    near = np.ones((90, 90), dtype=bool)
    near[45, 45] = near[20, 70] = False
    from_points = (ndimage.distance_transform_edt(near) - 1) * RES
    for seed in range(30):
        d, _, moves = relayout(depth, None, points, RES, R, np.random.default_rng(seed))
        assert len(moves) == 1 and from_points[d > MIN_HEIGHT].min() > REACH


def test_touching_cubes_keep_the_cube_gap_and_edge_or_tiny_parts_stay():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 45, 20)
    depth[41:50, 25:37] = 0.029  # a triangle's footprint touching the cube: one part, not a long roof
    _cube(depth, 20, 70)
    depth[70:79, 40:65] = 0.029  # a long roof's footprint, 3 x 8.3 cm
    _cube(depth, 65, 52)  # touching it from the side: one part, not a long roof
    depth[0:6, 40:49] = 0.03  # a cube partly out of view
    depth[84, 84] = 0.03  # a one-pixel speck
    stay = np.zeros_like(depth, dtype=bool)
    stay[0:6, 40:49] = stay[84, 84] = True
    far_action = [np.array([85, 10, 0])]
    for seed in range(20):
        d, _, moves = relayout(depth, None, far_action, RES, R, np.random.default_rng(seed))
        np.testing.assert_array_equal(d[stay], depth[stay])
        assert len(moves) <= 3
        parts, _ = ndimage.label(d > MIN_HEIGHT, structure=np.ones((3, 3)))
        big = [parts == i for i in np.unique(parts[parts > 0]) if (parts == i).sum() > 60]
        assert len(big) == 3  # the touching objects moved as one, never split
        for m in big:  # every part holds a cube: cube gaps between all of them
            others = np.logical_or.reduce([o for o in big if o is not m])
            assert (ndimage.distance_transform_edt(~others)[m].min() - 1) * RES > PAIR_GAP


def test_moved_objects_keep_the_cube_gap_from_where_the_next_state_has_its_neighbours():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 20, 20)  # free
    _cube(depth, 45, 45)  # nudged by the transition to (60, 60)
    next_depth = depth.copy()
    next_depth[41:50, 41:50] = 0.0
    _cube(next_depth, 60, 60)
    nudged = np.zeros_like(depth, dtype=bool)
    nudged[56:65, 56:65] = True
    far_action = [np.array([85, 5, 0])]
    moved = 0
    for seed in range(40):
        d, n, moves = relayout(depth, next_depth, far_action, RES, R, np.random.default_rng(seed))
        moved += len(moves)
        np.testing.assert_array_equal(d[41:50, 41:50], depth[41:50, 41:50])  # the nudged cube stays
        free_next = (n > MIN_HEIGHT) & ~nudged
        assert (ndimage.distance_transform_edt(~nudged)[free_next].min() - 1) * RES > PAIR_GAP
        before = np.zeros_like(nudged)
        before[41:50, 41:50] = True
        free_now = (d > MIN_HEIGHT) & ~before
        assert (ndimage.distance_transform_edt(~before)[free_now].min() - 1) * RES > PAIR_GAP
    assert moved >= 30


def test_an_object_the_transition_touches_is_not_moved():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 20, 20)
    nudged, stacked, joined = depth.copy(), depth.copy(), depth.copy()
    nudged[16:25, 16:25] = 0.0
    _cube(nudged, 22, 22)  # pushed two pixels
    stacked[16:25, 16:25] = 0.06  # a cube put on it
    _cube(joined, 20, 29)  # a cube put against it, its own pixels unchanged
    far_action = [np.array([80, 80, 0])]
    for next_depth in (nudged, stacked, joined):
        for seed in range(5):
            d, n, moves = relayout(depth, next_depth, far_action, RES, R, np.random.default_rng(seed))
            assert moves == [] and np.array_equal(d, depth) and np.array_equal(n, next_depth)
    d, _, moves = relayout(depth, None, far_action, RES, R, np.random.default_rng(0))
    assert len(moves) == 1 and not np.array_equal(d, depth)  # without the next state it is free


def test_batches_move_pick_transitions_only_and_leave_a_terminal_next_state():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 20, 20)
    _cube(depth, 70, 70)
    n = 6
    batch = _batch(
        depth,
        holding=[False, False, True, True, False, False],
        done=[False, True, False, True, False, True],
        action=(70, 70, 0),
    )
    batch.action[0] = [20, 20, 0]  # an online pick that missed: the taken action differs from the label
    out, moved = relayout_batch(batch, RES, R, np.random.default_rng(0), prob=1.0)
    assert list(moved > 0) == [False, True, False, False, True, True]  # 0: both cubes under an action
    for i in range(n):
        if batch.holding[i]:
            np.testing.assert_array_equal(out.depth[i], depth)
        elif batch.done[i]:
            np.testing.assert_array_equal(out.next_depth[i], depth)  # never used: left as it was
        else:
            np.testing.assert_array_equal(out.next_depth[i], out.depth[i])
        assert min(_min_gaps(out.depth[i])) > PAIR_GAP
    _, none = relayout_batch(batch, RES, R, np.random.default_rng(0), prob=0.0)
    assert not none.any()
    # A larger in-hand crop keeps moved objects farther from the pick: past its corner.
    wide = replace(batch, in_hand=np.zeros((n, 40, 40), np.float32))
    not_pick = np.ones((90, 90), dtype=bool)
    not_pick[70, 70] = False
    from_pick = (ndimage.distance_transform_edt(not_pick) - 1) * RES
    for seed in range(10):
        out, _ = relayout_batch(wide, RES, R, np.random.default_rng(seed), prob=1.0)
        for i in (1, 4, 5):
            moved_cube = (out.depth[i] > MIN_HEIGHT) & (from_pick > 0.03)
            assert from_pick[moved_cube].min() > 20 * math.sqrt(2) * RES
