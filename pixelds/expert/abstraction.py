"""The symbolic scene: what rests on what, read from the simulator's true poses and contacts.

An :class:`AbstractState` says, for every object, where it rests, plus which cube pairs stand side by
side ready to carry a span. It is hashable so the planner can search and cache over it.

Supports (one per object):

* ``HELD``                       in the gripper
* ``TABLE``                      touching the table
* ``("on", j, slot)``            resting on object j alone; ``slot`` is ``CENTRED`` when it sits within
                                  half a block of j's centre (along a brick's length), ``END`` when a
                                  cube sits towards one end of a brick, ``OFF`` otherwise
* ``("span", j, k, centred)``    resting on both j and k (j < k); ``centred`` when its centre is within
                                  one block width of the midpoint of j and k
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pixelds.sim.shapes import Kind

if TYPE_CHECKING:
    from pixelds.sim.world import ObjectState

HELD = ("held",)
TABLE = ("table",)
CENTRED, END, OFF = "centred", "end", "off"

BLOCK = 0.03
PAIR_SPACING = 0.06  # centre distance of two cubes that a brick or long roof spans
PAIR_TOLERANCE = 0.015  # to count as a pair that a span can be put on
SPANNED_PAIR_TOLERANCE = 0.025  # to stay a pair under a span that rests on both


@dataclass(frozen=True)
class AbstractState:
    kinds: tuple[Kind, ...]
    supports: tuple[tuple, ...]
    pairs: frozenset[tuple[int, int]]

    @property
    def held(self) -> int | None:
        for i, s in enumerate(self.supports):
            if s == HELD:
                return i
        return None

    def supporters(self, i: int) -> tuple[int, ...]:
        s = self.supports[i]
        if s[0] == "on":
            return (s[1],)
        if s[0] == "span":
            return (s[1], s[2])
        return ()

    def is_clear(self, i: int) -> bool:
        """Nothing rests on object i."""
        return all(i not in self.supporters(j) for j in range(len(self.kinds)))

    def describe(self) -> str:
        """Human-readable summary, e.g. ``cube0 on cube1; roof3 spans cube0+cube2``."""
        names = [f"{k.value}{i}" for i, k in enumerate(self.kinds)]
        parts = []
        for i, s in enumerate(self.supports):
            if s == HELD:
                parts.append(f"{names[i]} held")
            elif s == TABLE:
                parts.append(f"{names[i]} on table")
            elif s[0] == "on":
                parts.append(f"{names[i]} on {names[s[1]]} ({s[2]})")
            else:
                parts.append(
                    f"{names[i]} spans {names[s[1]]}+{names[s[2]]}" + ("" if s[3] else " (off-centre)")
                )
        parts += [f"{names[a]}|{names[b]} side by side" for a, b in sorted(self.pairs)]
        return "; ".join(parts)


def _slot(upper: ObjectState, lower: ObjectState) -> str:
    d = upper.position[:2] - lower.position[:2]
    if lower.kind == Kind.BRICK:
        axis = lower.rotation[:2, 1]
        along = abs(float(d @ axis)) / max(float(np.linalg.norm(axis)), 1e-9)
        across = math.sqrt(max(float(d @ d) - along * along, 0.0))
        if across > BLOCK / 2:
            return OFF
        if along < BLOCK / 2:
            return CENTRED
        return END if upper.kind == Kind.CUBE and along < BLOCK * 1.5 else OFF
    return CENTRED if float(np.linalg.norm(d)) < BLOCK / 2 else OFF


def extract(states: list[ObjectState], touching: set[tuple[int, int]], held: int | None) -> AbstractState:
    """Abstract the scene from object poses, contact pairs ((i, j) or (i, -1) for the table) and the hold."""
    n = len(states)
    contacts: list[set[int]] = [set() for _ in range(n)]
    on_table = [False] * n
    for a, b in touching:
        if b == -1:
            on_table[a] = True
        else:
            contacts[a].add(b)
            contacts[b].add(a)
    supports: list[tuple] = []
    for i, st in enumerate(states):
        if i == held:
            supports.append(HELD)
            continue
        if on_table[i]:
            supports.append(TABLE)
            continue
        below = sorted(
            (j for j in contacts[i] if j != held and states[j].position[2] < st.position[2] - 0.008),
            key=lambda j: float(np.linalg.norm(states[j].position[:2] - st.position[:2])),
        )
        if not below:
            supports.append(TABLE)  # wedged or mid-fall; the settled scene never leaves it here
        elif len(below) == 1:
            supports.append(("on", below[0], _slot(st, states[below[0]])))
        else:
            j, k = sorted(below[:2])
            mid = (states[j].position[:2] + states[k].position[:2]) / 2
            centred = float(np.linalg.norm(st.position[:2] - mid)) < BLOCK
            supports.append(("span", j, k, centred))
    # A span already resting on two cubes holds them as a pair even if the load nudged them a little.
    spanned = {(s[1], s[2]) for s in supports if s[0] == "span" and s[3]}
    pairs = set()
    for i in range(n):
        for j in range(i + 1, n):
            if states[i].kind != Kind.CUBE or states[j].kind != Kind.CUBE:
                continue
            if supports[i] in (HELD,) or supports[i][:2] != supports[j][:2] or supports[i][0] == "span":
                continue
            if not (states[i].flat and states[j].flat):
                continue
            if abs(states[i].position[2] - states[j].position[2]) > 0.01:
                continue
            d = float(np.linalg.norm(states[i].position[:2] - states[j].position[:2]))
            if abs(d - PAIR_SPACING) <= (SPANNED_PAIR_TOLERANCE if (i, j) in spanned else PAIR_TOLERANCE):
                pairs.add((i, j))
    return AbstractState(tuple(s.kind for s in states), tuple(supports), frozenset(pairs))
