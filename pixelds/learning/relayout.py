"""Label-keeping re-layout: objects that take no part in a pick moved elsewhere on the table.

Behaviour cloning from a few dozen episodes fits the training scenes and not new ones; on
house_building_4 the decision that fails is whether two cubes already stand as a pair, somewhere among
objects whose layout the network has memorised. Moving the objects that no relation and no action
involves gives new scenes with the same abstract state: the same tau*, and the stored action still
one step of an optimal plan (though not always the one the expert would pick in the new layout).

An object is *free* when its part (connected object pixels: touching objects move together) lies on
the table (no pixel above ``LOOSE_HEIGHT``) in full view, at least ``GAP`` from every other footprint
and ``CUBE_GAP`` when both are cube-sized (cubes, triangles, stacks, touching objects: farther than any
two cubes that stand as a pair; stricter than the scene generator, which keeps cube centres 8.5 cm
apart), and :func:`action_gap` from every action pixel (neither picked, nor under the fingers, nor
inside the in-hand crop the pick takes). A free object is rotated by ``k * pi / R`` about its centroid
and moved to a random spot where the same rules hold, in the state and the next state alike: the
transition does not touch it, so it is the same pixels in both.

Pick transitions are re-laid out (:func:`relayout_batch`), and on request place transitions whose
in-hand image shows the held object alone: that image was cropped at an earlier pick whose place the
transition does not record, so a neighbour it shows cannot be told from a free object, while one with
no neighbour fits any layout with room around some empty spot for the pick it came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from pixelds.learning.augment import MIN_HEIGHT
from pixelds.sim.gripper import FINGER_HALF
from pixelds.sim.primitives import GRIPPER_REACH

if TYPE_CHECKING:
    from pixelds.learning.buffer import Batch

LOOSE_HEIGHT = 0.035  # metres: one object lying on the table is 3 cm tall, anything stacked 6 cm or more
GAP = 0.02  # metres between footprints, as the scene generator spawns them
# Two cubes are a pair at centre distances up to 7.5 cm, footprints up to 4.5 cm apart.
CUBE_GAP = 0.055
FINGER_REACH = math.hypot(GRIPPER_REACH, FINGER_HALF[1])  # metres: the open fingers' sweep, 5.9 cm
CUBE = 0.03**2  # square metres, a cube's footprint
# A loose part counts as one brick or roof (2 cm rules) only with that area, length and width; anything
# else, touching objects included, keeps the cube rules. Three cubes touching in a row look like a brick.
LONG_AREA = (0.75 * 0.03 * 0.084, 1.3 * 0.03 * 0.09)
LONG_LENGTH = (0.077, 0.095)  # metres along the long axis: a long roof 8.4 cm, a cube touching a triangle 7
LONG_WIDTH = 0.036  # metres across it: a brick or roof 3 cm, a cube beside either 6
MIN_PART = 0.5 * CUBE  # smaller parts (specks) are left where they are
# Metres: the simulator settles untouched objects by far less between two states; a part whose pixels
# change more than this (or that shifts by a pixel, changing edge pixels by its height) was touched.
UNTOUCHED = 0.001
_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class Move:
    """One object moved: its old footprint, then rotated by ``k * pi / R`` about its pixel centroid
    and put with the centroid on ``centre`` (pixel coordinates, row and column)."""

    mask: np.ndarray
    k: int
    centre: np.ndarray


@dataclass(frozen=True)
class _Part:
    mask: np.ndarray  # (H, W) bool
    cube_like: bool  # keeps CUBE_GAP from other cube-like parts
    loose: bool  # one object lying on the table, large enough and in full view: may move


def _long_object(mask: np.ndarray, res: float) -> bool:
    """Whether a loose part has a brick's or a long roof's area, length and width (its extents along
    and across the principal axis of its pixels)."""
    area = mask.sum() * res * res
    if not LONG_AREA[0] <= area <= LONG_AREA[1]:
        return False
    pts = np.argwhere(mask).astype(np.float64)
    pts -= pts.mean(axis=0)
    axes = np.linalg.eigh(pts.T @ pts)[1]
    across, along = (np.ptp(pts @ axes[:, i]) + 1 for i in (0, 1))
    return LONG_LENGTH[0] <= along * res <= LONG_LENGTH[1] and across * res <= LONG_WIDTH


def action_gap(in_hand_size: int, res: float) -> float:
    """Least distance in metres of a moved footprint from an action pixel: past the open fingers'
    sweep and the corner of the in-hand crop a pick takes (``in_hand_size`` pixels square)."""
    return max(FINGER_REACH, (in_hand_size / 2 * math.sqrt(2) + 1) * res)


def _parts(depth: np.ndarray, res: float, margin: int) -> list[_Part]:
    labels, n = ndimage.label(depth > MIN_HEIGHT, structure=_EIGHT)
    inner = np.zeros(depth.shape, dtype=bool)
    inner[margin : depth.shape[0] - margin, margin : depth.shape[1] - margin] = True
    out = []
    for i in range(n):
        m = labels == i + 1
        loose = (
            float(depth[m].max()) <= LOOSE_HEIGHT and m.sum() * res * res >= MIN_PART and bool(inner[m].all())
        )
        out.append(_Part(m, cube_like=not (loose and _long_object(m, res)), loose=loose))
    return out


def _allowed(
    part: _Part,
    others: list[_Part],
    next_others: list[_Part],
    points: np.ndarray,
    from_actions: float,
    shape: tuple[int, int],
    res: float,
) -> np.ndarray:
    """Pixels where ``part`` may lie: at the distances above from ``others`` and ``next_others`` (the
    next state's objects but the part) and ``from_actions`` from the action ``points``. A footprint is
    clear when all its pixels are allowed."""
    ok = np.ones(shape, dtype=bool)

    def keep_away(mask: np.ndarray, gap: float) -> None:
        if mask.any():
            # Distance between pixel centres; footprints one pixel apart touch, hence the + 1.
            ok[ndimage.distance_transform_edt(~mask) < gap / res + 1] = False

    far = np.zeros(shape, dtype=bool)  # parts to keep CUBE_GAP from
    near = np.zeros(shape, dtype=bool)  # parts to keep GAP from
    for p in others + next_others:
        (far if part.cube_like and p.cube_like else near)[p.mask] = True
    keep_away(far, CUBE_GAP)
    keep_away(near, GAP)
    if len(points):
        at = np.zeros(shape, dtype=bool)
        at[points[:, 0], points[:, 1]] = True
        keep_away(at, from_actions)
    return ok


def _moved(
    part: np.ndarray, depth: np.ndarray, k: int, num_rotations: int, centre: np.ndarray, margin: int
) -> np.ndarray | None:
    """The part's heights rotated by ``k * pi / R`` about its centroid and centred on ``centre`` (pixel
    coordinates), nearest neighbour, on a zero image like ``depth``; None if any of it would lie within
    ``margin`` pixels of the edge or beyond."""
    h, w = depth.shape
    rows, cols = np.nonzero(part)
    c0 = np.array([rows.mean(), cols.mean()])
    reach = int(np.ceil(np.hypot(rows - c0[0], cols - c0[1]).max())) + 1
    qr, qc = np.meshgrid(
        np.arange(-reach, reach + 1) + np.rint(centre[0]),
        np.arange(-reach, reach + 1) + np.rint(centre[1]),
        indexing="ij",
    )
    a = k * math.pi / num_rotations
    cos, sin = math.cos(a), math.sin(a)
    dr, dc = qr - centre[0], qc - centre[1]
    sr = np.rint(c0[0] + cos * dr + sin * dc).astype(np.int64)
    sc = np.rint(c0[1] - sin * dr + cos * dc).astype(np.int64)
    inside = (sr >= 0) & (sr < h) & (sc >= 0) & (sc < w)
    hit = np.zeros_like(inside)
    hit[inside] = part[sr[inside], sc[inside]]
    if not hit.any():
        return None
    tr, tc = qr[hit].astype(np.int64), qc[hit].astype(np.int64)
    if min(tr.min(), tc.min()) < margin or tr.max() > h - 1 - margin or tc.max() > w - 1 - margin:
        return None
    out = np.zeros_like(depth)
    out[tr, tc] = depth[sr[hit], sc[hit]]
    return out


def relayout(
    depth: np.ndarray,
    next_depth: np.ndarray | None,
    actions: list[np.ndarray],
    res: float,
    num_rotations: int,
    rng: np.random.Generator,
    gap_from_actions: float | None = None,
    max_tries: int = 20,
    margin: int = 3,
) -> tuple[np.ndarray, np.ndarray | None, list[Move]]:
    """``depth`` (and ``next_depth``, None to leave it out) of a pick transition with every free object
    moved; returns the new heightmaps and the moves made. ``actions`` are (3,) or (N, 3) [row, col, rot]
    arrays, rows of -1 ignored; ``res`` is metres per pixel; ``gap_from_actions`` defaults to
    :func:`action_gap` for the 24-pixel in-hand crop."""
    gap = action_gap(24, res) if gap_from_actions is None else gap_from_actions
    depth = depth.copy()
    next_depth = None if next_depth is None else next_depth.copy()
    pts = np.concatenate([np.asarray(a, np.int64).reshape(-1, 3) for a in actions])
    pts = pts[(pts >= 0).all(axis=1), :2]
    parts = _parts(depth, res, margin)
    next_parts = [] if next_depth is None else _parts(next_depth, res, margin)
    moves: list[Move] = []
    for i in rng.permutation(len(parts)):
        part = parts[i]
        if not part.loose:
            continue
        next_others: list[_Part] = []
        if next_depth is not None:
            # Untouched by the transition: the same part in the next state (nothing pushed against it)
            # with the same heights.
            same = [p for p in next_parts if (p.mask & part.mask).any()]
            if len(same) != 1 or not np.array_equal(same[0].mask, part.mask):
                continue
            if np.abs(next_depth[part.mask] - depth[part.mask]).max() > UNTOUCHED:
                continue
            next_others = [p for p in next_parts if p is not same[0]]
        others = [p for j, p in enumerate(parts) if j != i]
        allowed = _allowed(part, others, next_others, pts, gap, depth.shape, res)
        if not allowed[part.mask].all():
            continue
        for _ in range(max_tries):
            k = int(rng.integers(0, 2 * num_rotations))
            centre = rng.uniform(margin, np.array(depth.shape) - 1 - margin)
            if not allowed[tuple(np.rint(centre).astype(np.int64))]:
                continue  # a quick rejection: the centroid pixel is (nearly always) in the footprint
            img = _moved(part.mask, depth, k, num_rotations, centre, margin)
            if img is None:
                continue
            new = img > MIN_HEIGHT
            if not allowed[new].all():
                continue
            depth[part.mask] = 0.0
            depth[new] = img[new]
            if next_depth is not None:  # the same move, with the next state's own heights
                later = _moved(part.mask, next_depth, k, num_rotations, centre, margin)
                assert later is not None  # the same footprint as ``img``
                next_depth[part.mask] = 0.0
                next_depth[new] = later[new]
                next_parts = [replace(p, mask=new) if (p.mask & part.mask).any() else p for p in next_parts]
            parts[i] = replace(part, mask=new)
            moves.append(Move(part.mask, k, centre))
            break
    return depth, next_depth, moves


def holds_alone(in_hand: np.ndarray) -> np.ndarray:
    """Per (S, S) in-hand image of an (N, S, S) stack, whether it shows one part: the held object with
    no neighbour beside it."""
    return np.array([ndimage.label(im > MIN_HEIGHT, structure=_EIGHT)[1] == 1 for im in in_hand], dtype=bool)


def relayout_batch(
    batch: Batch,
    res: float,
    num_rotations: int,
    rng: np.random.Generator,
    prob: float,
    places: bool = False,
) -> tuple[Batch, np.ndarray]:
    """``batch`` with each pick transition (and with ``places`` each place transition whose in-hand
    image :func:`holds_alone`) re-laid out with probability ``prob`` (state and next state together; a
    terminal transition's next state, never used, is left as it is). Returns the batch and how many
    objects moved per transition."""
    depth, next_depth = batch.depth.copy(), batch.next_depth.copy()
    moved = np.zeros(len(depth), dtype=np.int64)
    gap = action_gap(batch.in_hand.shape[-1], res)
    eligible = ~batch.holding
    if places and batch.holding.any():
        eligible[batch.holding] = holds_alone(batch.in_hand[batch.holding])
    for i in np.nonzero((rng.random(len(depth)) < prob) & eligible)[0]:
        nxt = None if batch.done[i] else next_depth[i]
        acts = [batch.action[i], batch.expert_action[i]]
        d, n, moves = relayout(depth[i], nxt, acts, res, num_rotations, rng, gap)
        depth[i], moved[i] = d, len(moves)
        if n is not None:
            next_depth[i] = n
    return replace(batch, depth=depth, next_depth=next_depth), moved
