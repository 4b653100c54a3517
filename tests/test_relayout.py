"""Re-layout: the objects it moves take part in nothing, so the moved scene, rebuilt in the simulator,
has the same tau* and the expert's action is still a step of an optimal plan."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from scipy import ndimage

import pixelds
from pixelds.learning.augment import MIN_HEIGHT
from pixelds.learning.relayout import CUBE_GAP, Move, relayout

R = 8
RES = 0.3 / 90  # metres per pixel of the default workspace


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


@pytest.mark.parametrize("task", ["house_building_4", "house_building_1"])
def test_moved_scenes_keep_tau_and_the_expert_action_in_the_simulator(task):
    rng = np.random.default_rng(0)
    live, replay = pixelds.make(task), pixelds.make(task)
    moved_states = 0
    for seed in (0, 1):
        obs, info = live.reset(seed=seed)
        taken: list[np.ndarray] = []
        done = False
        while not done:
            action = info["expert_action"]
            depth, _, moves = relayout(obs["depth"], None, [action], RES, R, rng)
            if moves:
                moved_states += 1
                replay.reset(seed=seed)
                for a in taken:
                    replay.step(a)
                _rebuild(replay, moves)
                # The rendered moved scene is the re-laid-out heightmap, up to nearest-neighbour edges.
                seen, made = replay._heightmap > MIN_HEIGHT, depth > MIN_HEIGHT
                assert (seen & made).sum() / (seen | made).sum() > 0.85
                assert replay.planner.tau(replay.abstract_state()) == info["tau_star"]
                *_, after = replay.step(action)
                assert after["tau_star"] == info["tau_star"] - 1, "the expert action is still optimal"
            taken.append(action)
            obs, _, term, trunc, info = live.step(action)
            done = term or trunc
    assert moved_states >= 5


def _cube(depth: np.ndarray, row: int, col: int, height: float = 0.03) -> None:
    depth[row - 4 : row + 5, col - 4 : col + 5] = height


def test_a_pair_a_stack_and_the_picked_cube_stay_put_and_free_cubes_keep_the_spawn_gap():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 20, 20)
    _cube(depth, 20, 38)  # a pair: centres 6 cm apart
    _cube(depth, 70, 20, 0.06)  # a stack of two
    _cube(depth, 70, 70)  # to be picked
    _cube(depth, 20, 72)  # free
    pick = np.array([70, 70, 0])
    fixed = np.zeros_like(depth, dtype=bool)
    fixed[10:30, 10:48] = fixed[60:80, 10:30] = fixed[60:80, 60:80] = True
    next_depth = depth.copy()
    next_depth[66:75, 66:75] = 0.0  # picked up

    moved = 0
    for seed in range(20):
        d, n, moves = relayout(depth, next_depth, [pick], RES, R, np.random.default_rng(seed))
        np.testing.assert_array_equal(d[fixed], depth[fixed])
        assert len(moves) <= 1
        moved += len(moves)
        # The next state moves with the state; the picked cube is the only difference between them.
        np.testing.assert_array_equal(n, np.where(fixed & (next_depth == 0), 0.0, d))
        labels, count = ndimage.label(d > MIN_HEIGHT, structure=np.ones((3, 3)))
        assert count == 5
        gap_px = CUBE_GAP / RES + 1
        masks = [labels == i + 1 for i in range(count)]
        for m in masks:
            others = np.logical_or.reduce([o for o in masks if o is not m])
            dist = ndimage.distance_transform_edt(~others)[m].min()
            # The pair's cubes stand 9 pixels apart; every other footprint keeps the spawn gap.
            assert dist >= gap_px or m[20, 20] or m[20, 38]
    assert moved >= 15  # a free cube that stays put is the exception


def test_an_object_the_transition_changes_is_not_moved():
    depth = np.zeros((90, 90), np.float32)
    _cube(depth, 20, 20)
    next_depth = depth.copy()
    next_depth[16:25, 16:25] = 0.0
    _cube(next_depth, 22, 22)  # nudged by the action's physics
    far_action = [np.array([80, 80, 0])]
    for seed in range(5):
        d, n, moves = relayout(depth, next_depth, far_action, RES, R, np.random.default_rng(seed))
        assert moves == [] and np.array_equal(d, depth) and np.array_equal(n, next_depth)
    d, _, moves = relayout(depth, None, far_action, RES, R, np.random.default_rng(0))
    assert len(moves) == 1 and not np.array_equal(d, depth)  # without the next state it is free
