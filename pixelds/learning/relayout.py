"""Label-keeping re-layout: objects that take no part in a transition moved elsewhere on the table.

Behaviour cloning from a few dozen episodes fits the training scenes and not new ones; on
house_building_4 the decision that fails is whether two cubes already stand as a pair, somewhere among
objects whose layout the network has memorised. Moving the objects that no relation and no action
involves gives new scenes with the same abstract state: the same tau*, and an expert action that is
still optimal.

An object is *free* when its component of object pixels is one object lying on the table (no pixel
above ``FREE_HEIGHT``), its footprint keeps the scene generator's distances from every other footprint
(2 cm, and ``CUBE_GAP`` between cube-sized objects or from a stack, farther than any pair of cubes that
stand side by side) and keeps ``CUBE_GAP`` from every action pixel (so it is neither picked, nor placed
on, nor the cube a place stands beside). A free object is rotated by ``k * pi / R`` about its centre
and moved to a random spot where the same rules hold, in the state and the next state alike: the
transition does not touch it, so it is the same pixels in both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from pixelds.learning.augment import MIN_HEIGHT

if TYPE_CHECKING:
    from pixelds.learning.buffer import Batch

FREE_HEIGHT = 0.035  # metres: one object lying on the table is 3 cm tall, anything stacked 6 cm or more
GAP = 0.02  # metres between footprints, as the scene generator spawns them
# Two cubes are a pair at centre distances up to 7.5 cm, footprints 4.5 cm apart; the generator keeps
# spawned cubes 8.5 cm apart (footprints 5.5 cm), so no pair stands at the start.
CUBE_GAP = 0.055
CUBE_AREA = 1.6 * 0.03**2  # square metres: a footprint up to this is treated as a cube (strict rules)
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
    cube_like: bool  # small enough to be a cube, or a stack: keeps CUBE_GAP from cube-like parts
    free: bool


def _parts(depth: np.ndarray, res: float) -> list[_Part]:
    labels, n = ndimage.label(depth > MIN_HEIGHT, structure=_EIGHT)
    masks = [labels == i + 1 for i in range(n)]
    loose = [float(depth[m].max()) <= FREE_HEIGHT for m in masks]
    cube_like = [not lo or m.sum() * res * res <= CUBE_AREA for m, lo in zip(masks, loose, strict=True)]
    return [_Part(m, c, lo) for m, c, lo in zip(masks, cube_like, loose, strict=True)]


def _allowed(
    cube_like: bool,
    others: list[_Part],
    points: np.ndarray,
    next_others: np.ndarray | None,
    shape: tuple[int, int],
    res: float,
) -> np.ndarray:
    """Pixels where an object (cube-like or not) may lie: at the spawn distances from ``others``, the
    action ``points`` and the next state's other objects (``next_others``, a mask). A footprint is clear
    when all its pixels are allowed."""
    ok = np.ones(shape, dtype=bool)

    def keep_away(mask: np.ndarray, gap: float) -> None:
        if mask.any():
            # Distance between pixel centres; footprints one pixel apart touch, hence the + 1.
            ok[ndimage.distance_transform_edt(~mask) < gap / res + 1] = False

    far = np.zeros(shape, dtype=bool)  # to keep CUBE_GAP from
    near = np.zeros(shape, dtype=bool)  # to keep GAP from
    for p in others:
        (far if cube_like and p.cube_like else near)[p.mask] = True
    if next_others is not None:
        near |= next_others
    if len(points):
        far[points[:, 0].astype(np.int64), points[:, 1].astype(np.int64)] = True
    keep_away(far, CUBE_GAP)
    keep_away(near, GAP)
    return ok


def _moved(
    part: np.ndarray, depth: np.ndarray, k: int, num_rotations: int, centre: np.ndarray, margin: int
) -> np.ndarray | None:
    """The part's heights rotated by ``k * pi / R`` about its centroid and centred on ``centre`` (pixel
    coordinates), nearest neighbour, on a zero image of ``depth``'s size; None if any of it would lie
    within ``margin`` pixels of the edge or beyond."""
    size = depth.shape[-1]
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
    inside = (sr >= 0) & (sr < size) & (sc >= 0) & (sc < size)
    hit = np.zeros_like(inside)
    hit[inside] = part[sr[inside], sc[inside]]
    tr, tc = qr[hit].astype(np.int64), qc[hit].astype(np.int64)
    if min(tr.min(), tc.min()) < margin or max(tr.max(), tc.max()) > size - 1 - margin:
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
    max_tries: int = 20,
    margin: int = 3,
) -> tuple[np.ndarray, np.ndarray | None, list[Move]]:
    """``depth`` (and ``next_depth``, None to leave it out) with every free object moved; returns the
    new heightmaps and the moves made. ``actions`` are (3,) or (N, 3) [row, col, rot] arrays,
    rows of -1 ignored; ``res`` is metres per pixel."""
    depth = depth.copy()
    next_depth = None if next_depth is None else next_depth.copy()
    pts = np.concatenate([np.asarray(a, np.int64).reshape(-1, 3) for a in actions])
    pts = pts[(pts >= 0).all(axis=1), :2].astype(np.float64)
    parts = _parts(depth, res)
    size = depth.shape[-1]
    moves: list[Move] = []
    for i in rng.permutation(len(parts)):
        part = parts[i]
        others = [p for j, p in enumerate(parts) if j != i]
        nxt_others = None
        if next_depth is not None:
            # Untouched by the transition: the same pixels in the next state, nothing new around them.
            if not np.array_equal(next_depth[part.mask], depth[part.mask]):
                continue
            nxt_others = (next_depth > MIN_HEIGHT) & ~part.mask
        if not part.free:
            continue
        allowed = _allowed(part.cube_like, others, pts, nxt_others, depth.shape, res)
        if not allowed[part.mask].all():
            continue
        for _ in range(max_tries):
            k = int(rng.integers(0, 2 * num_rotations))
            centre = rng.uniform(margin, size - 1 - margin, size=2)
            img = _moved(part.mask, depth, k, num_rotations, centre, margin)
            if img is None:
                continue
            new = img > MIN_HEIGHT
            if not allowed[new].all():
                continue
            depth[part.mask] = 0.0
            depth[new] = img[new]
            if next_depth is not None:
                next_depth[part.mask] = 0.0
                next_depth[new] = img[new]
            parts[i] = replace(part, mask=new)
            moves.append(Move(part.mask, k, centre))
            break
    return depth, next_depth, moves


def relayout_batch(
    batch: Batch, res: float, num_rotations: int, rng: np.random.Generator, prob: float
) -> tuple[Batch, np.ndarray]:
    """``batch`` with each transition re-laid out with probability ``prob`` (state and next state
    together; a terminal transition's next state, never used, is left as it is). Returns the batch and
    how many objects moved per transition."""
    depth, next_depth = batch.depth.copy(), batch.next_depth.copy()
    moved = np.zeros(len(depth), dtype=np.int64)
    for i in np.nonzero(rng.random(len(depth)) < prob)[0]:
        nxt = None if batch.done[i] else next_depth[i]
        d, n, moves = relayout(
            depth[i], nxt, [batch.action[i], batch.expert_action[i]], res, num_rotations, rng
        )
        depth[i], moved[i] = d, len(moves)
        if n is not None:
            next_depth[i] = n
    return replace(batch, depth=depth, next_depth=next_depth), moved
