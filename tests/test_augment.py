"""SE(2) augmentation: transformed copies of real expert episodes stay true to the moved scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pixelds
from pixelds.env.action_space import ActionSpace
from pixelds.learning.augment import MIN_HEIGHT, Episode, Transform, se2_copies
from pixelds.sim.heightmap import render_heightmap

R = 8
SPACE = ActionSpace(num_rotations=R)


def expert_episode(task: str, seed: int):
    """An expert episode as augmentation takes it, plus the object poses of every state."""
    env = pixelds.make(task)
    obs, info = env.reset(seed=seed)
    states, infos, actions = [obs], [info], []
    poses = [(env.world.object_states(), env._held)]
    done = False
    while not done:
        actions.append(info["expert_action"])
        obs, _, term, trunc, info = env.step(info["expert_action"])
        states.append(obs)
        poses.append((env.world.object_states(), env._held))
        infos.append(info)
        done = term or trunc
    episode = Episode(
        depth=np.stack([o["depth"] for o in states]),
        in_hand=np.stack([o["in_hand"] for o in states]),
        holding=np.array([o["holding"] for o in states], dtype=bool),
        action=np.stack(actions),
        expert_action=np.stack([i["expert_action"] for i in infos]),
        reward=np.zeros(len(actions), np.float32),
        tau=np.array([i["tau_star"] for i in infos]),
        terminal=bool(term),
        is_expert=np.ones(len(actions), bool),
    )
    shapes = env.world._shape_cache
    workspace = env.workspace
    env.close()
    return episode, poses, shapes, workspace


def object_maps(scene, shapes, workspace, g: Transform | None = None):
    """Per-object heightmaps (n_objects, H, W) of a scene, optionally moved by ``g`` in the world.

    The held object is left out (zeros), as the observed heightmap leaves it out.
    """
    poses, held = scene
    maps = []
    for i, st in enumerate(poses):
        pos, rot = st.position.copy(), st.rotation
        if g is not None:
            cx, cy = workspace.center
            c, s = math.cos(g.angle), math.sin(g.angle)
            turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            dx, dy = pos[0] - cx, pos[1] - cy
            res = workspace.resolution
            pos = np.array(
                [cx + c * dx - s * dy + g.shift[0] * res, cy + s * dx + c * dy + g.shift[1] * res, pos[2]]
            )
            rot = turn @ rot
        normals, offsets, verts = shapes[st.kind]
        hm = render_heightmap(workspace, [(normals, offsets, verts, rot, pos)])
        maps.append(np.zeros_like(hm) if i == held else hm)
    return np.stack(maps)


def top_object(maps: np.ndarray, row: int, col: int) -> int:
    column = maps[:, row, col]
    return int(np.argmax(column)) if column.max() > MIN_HEIGHT else -1


@pytest.fixture(scope="module")
def hb3():
    return expert_episode("house_building_3", seed=11)


SHIFTS = ((4, -3), (0, 0), (-6, 6), (6, -6), (-6, -6), (6, 6))


def transform_in_view(episode: Episode, k: int) -> Transform:
    """Rotation k with the first shift of SHIFTS that keeps the episode in view (a shift for k = 0)."""
    for shift in SHIFTS:
        g = Transform(k, R, shift)
        if g.keeps_in_view(episode):
            return g
    raise AssertionError(f"no shift keeps the episode in view at k = {k}")


@pytest.mark.parametrize("k", range(2 * R))
def test_picks_land_on_the_same_object_in_the_moved_scene(hb3, k):
    episode, poses, shapes, ws = hb3
    g = transform_in_view(episode, k)
    copy = g.apply(episode)
    picks = [t for t in range(len(episode.action)) if not episode.holding[t]]
    assert picks
    for t in picks:
        original = object_maps(poses[t], shapes, ws)
        moved = object_maps(poses[t], shapes, ws, g=g)
        r, c, rot = episode.action[t]
        r2, c2, rot2 = copy.action[t]
        target = top_object(original, r, c)
        assert target >= 0
        assert top_object(moved, r2, c2) == target, (t, g)
        assert rot2 == (rot + g.k) % R
        if g.k % (R // 2) == 0:
            # Quarter turns and integer shifts map pixel centres onto pixel centres: the copy's heightmap is
            # the heightmap of the moved scene (to the edge pixels whose centre lies on a face).
            rendered = moved.max(axis=0)
            assert np.mean(np.abs(copy.depth[t] - rendered) < 1e-3) > 0.995


def test_places_keep_their_target_under_the_moved_pixel(hb3):
    # A place pixel is above the object(s) it builds on, or on free table for the first cube of a pair;
    # whatever lies under it must lie under the moved pixel in the moved scene too.
    episode, poses, shapes, ws = hb3
    for k in range(2 * R):
        g = transform_in_view(episode, k)
        copy = g.apply(episode)
        for t in np.flatnonzero(episode.holding[:-1]):
            original = object_maps(poses[t], shapes, ws)
            moved = object_maps(poses[t], shapes, ws, g=g)
            (r, c, _), (r2, c2, _) = episode.action[t], copy.action[t]
            assert top_object(moved, r2, c2) == top_object(original, r, c)


def test_copies_keep_in_hand_tau_and_flags_and_leave_unknown_actions_unknown(hb3):
    episode = hb3[0]
    copies = se2_copies(episode, 9, SPACE, np.random.default_rng(0))
    assert len(copies) == 9
    for copy in copies:
        assert copy.depth.shape == episode.depth.shape
        np.testing.assert_array_equal(copy.in_hand, episode.in_hand)
        np.testing.assert_array_equal(copy.tau, episode.tau)
        np.testing.assert_array_equal(copy.holding, episode.holding)
        assert copy.terminal == episode.terminal
        unknown = (episode.expert_action < 0).all(axis=1)
        assert unknown[-1]  # the goal state has no expert action
        assert (copy.expert_action[unknown] == -1).all()
        assert not np.array_equal(copy.depth, episode.depth)


def test_per_batch_transforms_move_each_transition_like_a_copy_and_keep_it_in_view(hb3):
    from dataclasses import asdict

    from pixelds.learning.augment import augment_batch
    from pixelds.learning.buffer import ReplayBuffer

    episode, poses, shapes, ws = hb3
    buf = ReplayBuffer(capacity=100, seed=0)
    buf.add_episode(**asdict(episode))
    batch = buf.sample(32)
    moved, chosen = augment_batch(batch, SPACE, np.random.default_rng(3))
    assert sum(g is not None for g in chosen) >= 28  # a handful may find no transform in view
    assert len({(g.k, g.shift) for g in chosen if g is not None}) > 10  # fresh transforms, not one
    for i, g in enumerate(chosen):
        for key in ("in_hand", "holding", "next_in_hand", "reward", "done", "tau", "tau_next", "index"):
            np.testing.assert_array_equal(getattr(moved, key)[i], getattr(batch, key)[i])
        if g is None:
            np.testing.assert_array_equal(moved.depth[i], batch.depth[i])
            continue
        # The same as moving the whole episode by g: state, next state and both actions together.
        np.testing.assert_array_equal(moved.depth[i], g.map_image(batch.depth[i]))
        np.testing.assert_array_equal(moved.next_depth[i], g.map_image(batch.next_depth[i]))
        np.testing.assert_array_equal(moved.action[i], g.map_actions(batch.action[i : i + 1], 90)[0])
        assert g.keeps_arrays_in_view(np.stack([batch.depth[i], batch.next_depth[i]]), [batch.action[i]])
        # The moved pick lands on the object the original one did (the object maps moved by g in the world).
        t = int(batch.index[i])  # one episode from slot 0: slot = step
        if not episode.holding[t]:
            r, c, _ = batch.action[i]
            r2, c2, _ = moved.action[i]
            assert top_object(object_maps(poses[t], shapes, ws), r, c) == top_object(
                object_maps(poses[t], shapes, ws, g), r2, c2
            )


def test_rejected_copies_never_leave_the_workspace():
    # One cube pressed against the last rows: every transform that would push it out is refused.
    depth = np.zeros((2, 90, 90), np.float32)
    depth[:, 80:90, 40:50] = 0.03
    action = np.array([[85, 45, 0]])
    episode = Episode(
        depth=depth,
        in_hand=np.zeros((2, 24, 24), np.float32),
        holding=np.array([False, True]),
        action=action,
        expert_action=np.array([[85, 45, 0], [-1, -1, -1]]),
        reward=np.zeros(1, np.float32),
        tau=np.array([1, 0]),
        terminal=True,
        is_expert=np.ones(1, bool),
    )
    assert not Transform(0, R, (3, 0)).keeps_in_view(episode)
    assert Transform(0, R, (-3, 0)).keeps_in_view(episode)
    assert Transform(R, R, (0, 0)).keeps_in_view(episode)  # half turn: to the first rows, still in view
    rng = np.random.default_rng(1)
    copies = se2_copies(episode, 50, SPACE, rng, max_shift=10)
    assert copies
    pixels = int((depth[0] > MIN_HEIGHT).sum())
    for copy in copies:
        kept = (copy.depth > MIN_HEIGHT).sum(axis=(1, 2))
        # Nothing cut off at the border (rotations by other angles than quarter turns resample the square,
        # so its pixel count may change a little, but never by a strip lost at the edge).
        assert (np.abs(kept - pixels) <= 0.15 * pixels).all()
        acts = copy.action
        assert ((acts[:, :2] >= 0) & (acts[:, :2] < 90)).all()


def test_quarter_turn_equals_numpy_rot90_and_actions_follow():
    rng = np.random.default_rng(3)
    img = rng.random((90, 90)).astype(np.float32)
    g = Transform(R // 2, R)
    np.testing.assert_array_equal(g.map_image(img), np.rot90(img, 1))
    hot = np.zeros((90, 90), np.float32)
    hot[16:19, 61:64] = 1.0  # a 3 x 3 patch: nearest resampling at odd angles may skip a lone pixel
    for k in range(2 * R):
        for shift in ((0, 0), (5, -7)):
            t = Transform(k, R, shift)
            moved = t.map_image(hot)
            (r,), (c,) = t.map_points(np.array([17]), np.array([62]), 90)
            assert moved[r, c] == 1.0, (k, shift)  # the forward map and the resampled image agree


def moved_env(task: str, seed: int, g: Transform):
    """The env at ``reset(seed)`` with every object moved by ``g`` (rotation about the workspace centre)."""
    import pybullet as pb

    env = pixelds.make(task)
    env.reset(seed=seed)
    world, ws = env.world, env.workspace
    turn = pb.getQuaternionFromEuler([0.0, 0.0, g.angle])
    c, s = math.cos(g.angle), math.sin(g.angle)
    for body in world.bodies:
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
        dx, dy = pos[0] - ws.center[0], pos[1] - ws.center[1]
        new_pos = (
            ws.center[0] + c * dx - s * dy + g.shift[0] * ws.resolution,
            ws.center[1] + s * dx + c * dy + g.shift[1] * ws.resolution,
            pos[2],
        )
        _, new_orn = pb.multiplyTransforms((0, 0, 0), turn, (0, 0, 0), orn)
        pb.resetBasePositionAndOrientation(body, new_pos, new_orn, physicsClientId=world.client)
    obs, info = env._observe()
    return env, obs, info


@pytest.mark.parametrize("k", [1, 3, 4, 6, 10, 13])
def test_a_copy_replayed_in_the_moved_scene_builds_the_house(hb3, k):
    # The strongest check: the simulator, not our own mapping, decides. Objects are moved by g in
    # PyBullet, and the copy's actions (pixels and yaws mapped by g) are executed open loop.
    episode = hb3[0]
    g = transform_in_view(episode, k)
    copy = g.apply(episode)
    env, obs, info = moved_env("house_building_3", 11, g)
    try:
        assert info["tau_star"] == episode.tau[0]
        for t, action in enumerate(copy.action):
            obs, _, term, trunc, info = env.step(action)
            assert info["tau_star"] == episode.tau[t + 1], (k, t)
        assert info["success"]
    finally:
        env.close()
