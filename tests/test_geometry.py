"""Pixel/world mapping and the one rotation convention shared by env, expert, datasets and networks."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pixelds
from pixelds.geometry import Workspace, nearest_rotation_index, rotate_image, rotation_angle
from pixelds.sim.heightmap import crop_in_hand, quat_to_matrix, render_heightmap
from pixelds.sim.shapes import SHAPES, Kind


def test_pixel_world_round_trip():
    ws = Workspace()
    assert ws.resolution == pytest.approx(0.3 / 90)
    for row, col in [(0, 0), (45, 12), (89, 89)]:
        assert ws.world_to_pixel(*ws.pixel_to_world(row, col)) == (row, col)
    # Rows run along +x, columns along +y.
    x0, y0 = ws.pixel_to_world(10, 10)
    x1, y1 = ws.pixel_to_world(11, 10)
    assert x1 > x0 and y1 == y0


def test_rotate_image_identity_and_quarter_turn():
    img = np.random.default_rng(0).random((17, 17))
    assert np.allclose(rotate_image(img, 0.0), img)
    assert np.array_equal(rotate_image(img, math.pi / 2, order=0), np.rot90(img, -1))
    # Rotating a smooth image by theta then by -theta gives it back in the interior.
    r, c = np.meshgrid(np.arange(17.0), np.arange(17.0), indexing="ij")
    smooth = np.sin(0.3 * r) + np.cos(0.2 * c)
    back = rotate_image(rotate_image(smooth, 0.4), -0.4)
    assert np.abs(back[5:12, 5:12] - smooth[5:12, 5:12]).max() < 0.05


def test_rotation_indices():
    assert rotation_angle(4, 8) == pytest.approx(math.pi / 2)
    assert nearest_rotation_index(math.pi + 0.05, 8) == 0
    assert nearest_rotation_index(-math.pi / 8, 8) == 7


def test_heightmap_rasterises_a_rotated_brick_exactly():
    ws = Workspace()
    shape = SHAPES[Kind.BRICK]
    yaw = 0.3
    quat = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    hm = render_heightmap(
        ws, [(*shape.halfspaces(), shape.vertices(), quat_to_matrix(quat), np.array([0.01, -0.02, 0.015]))]
    )
    assert hm.max() == pytest.approx(0.03, abs=1e-6)
    area = (hm > 0).sum() * ws.resolution**2
    assert area == pytest.approx(0.03 * 0.09, rel=0.08)
    row, col = ws.world_to_pixel(0.01, -0.02)
    assert hm[row, col] == pytest.approx(0.03, abs=1e-6)


def test_in_hand_crop_puts_the_jaw_axis_along_rows():
    hm = np.zeros((90, 90), np.float32)
    # A bar 20 px long along the direction at angle phi, 3 px wide.
    phi = math.radians(30)
    for t in np.linspace(-10, 10, 200):
        for w in np.linspace(-1, 1, 5):
            r = 45 + t * math.cos(phi) - w * math.sin(phi)
            c = 45 + t * math.sin(phi) + w * math.cos(phi)
            hm[int(round(r)), int(round(c))] = 0.03
    along = crop_in_hand(hm, 45, 45, phi, 24)  # jaw axis along the bar: the bar lies along rows
    across = crop_in_hand(hm, 45, 45, phi + math.pi / 2, 24)  # jaws across it: the bar lies along cols
    rows_a, cols_a = np.nonzero(along)
    rows_b, cols_b = np.nonzero(across)
    assert np.ptp(rows_a) > 15 and np.ptp(cols_a) < 6
    assert np.ptp(cols_b) > 15 and np.ptp(rows_b) < 6


@pytest.mark.parametrize("kind,long_along", [(Kind.BRICK, "cols"), (Kind.ROOF, "rows")])
def test_env_expert_and_in_hand_image_share_the_convention(kind, long_along):
    """A brick is squeezed across its width, a roof by its two ends: in the in-hand image (a dataset
    feature, and the networks' input) the jaw axis is +row, so the long axis shows accordingly."""
    env = pixelds.make("house_building_3")
    target = env.task.objects.index(kind)
    for seed in range(30):
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(info["expert_action"])
            done = term or trunc
            if obs["holding"] and env._held == target:
                rows, cols = np.nonzero(obs["in_hand"] > 0.01)
                extent = {"rows": np.ptp(rows), "cols": np.ptp(cols)}
                other = "rows" if long_along == "cols" else "cols"
                assert extent[long_along] >= 20 and extent[other] <= 12, extent
                env.close()
                return
    pytest.fail(f"expert never picked the {kind.value}")
