"""An independent, brute-force model of the task abstraction, for checking the planner's tau*.

Written separately from ``pixelds.expert.planner`` on purpose: its own state encoding (dicts), its own
successor rules (from the planner's documented intents), its own goal test (all permutations of
objects over roles) and plain breadth-first search with no heuristic. Tests compare the two on every
state they can reach.
"""

from __future__ import annotations

import itertools
from collections import deque

from pixelds.expert.abstraction import AbstractState
from pixelds.sim.shapes import Kind

FLAT_TOP = {Kind.CUBE, Kind.BRICK}
LONG = {Kind.BRICK, Kind.ROOF}


def encode(s: AbstractState) -> tuple:
    """Our own hashable encoding: ((support per object as strings/ints), sorted pairs)."""
    sup = []
    for x in s.supports:
        if x[0] == "held":
            sup.append(("H",))
        elif x[0] == "table":
            sup.append(("T",))
        elif x[0] == "on":
            sup.append(("O", x[1], x[2]))
        else:
            sup.append(("S", x[1], x[2], bool(x[3])))
    return (tuple(sup), tuple(sorted(s.pairs)))


def _below(sup: tuple) -> tuple[int, ...]:
    if sup[0] == "O":
        return (sup[1],)
    if sup[0] == "S":
        return (sup[1], sup[2])
    return ()


def successors(kinds: tuple[Kind, ...], state: tuple) -> list[tuple]:
    sups, pairs = list(state[0]), set(state[1])
    n = len(kinds)
    loaded = {j for s in sups for j in _below(s)}
    holding = [i for i in range(n) if sups[i] == ("H",)]
    out = []
    if not holding:
        for i in range(n):
            if i in loaded:
                continue
            new = list(sups)
            new[i] = ("H",)
            out.append((tuple(new), tuple(sorted(p for p in pairs if i not in p))))
        return out
    (h,) = holding

    def put(sup: tuple, extra_pair: tuple | None = None) -> None:
        new = list(sups)
        new[h] = sup
        ps = set(pairs)
        if extra_pair:
            ps.add(tuple(sorted(extra_pair)))
        out.append((tuple(new), tuple(sorted(ps))))

    put(("T",))
    for j in range(n):
        if j != h and kinds[j] in FLAT_TOP and j not in loaded:
            slot = "end" if kinds[h] == Kind.CUBE and kinds[j] == Kind.BRICK else "centred"
            put(("O", j, slot))
    if kinds[h] == Kind.CUBE:
        for j in range(n):
            if j == h or kinds[j] != Kind.CUBE:
                continue
            sj = sups[j]
            ok = sj == ("T",)
            if sj[0] == "O" and sj[2] == "end" and kinds[sj[1]] == Kind.BRICK:
                ok = sum(1 for s in sups if sj[1] in _below(s)) == 1
            if ok:
                put(sj, (h, j))
    if kinds[h] in LONG:
        for a, b in pairs:
            if h not in (a, b) and a not in loaded and b not in loaded:
                put(("S", a, b, True))
    return out


def is_goal(kinds: tuple[Kind, ...], goal, state: tuple) -> bool:
    """Brute force over every assignment of objects to roles of the same kind."""
    sups, pairs = state[0], set(state[1])
    if any(s == ("H",) for s in sups):
        return False
    by_kind: dict[Kind, list[int]] = {}
    for i, k in enumerate(kinds):
        by_kind.setdefault(k, []).append(i)
    role_groups = {k: [r for r in goal if r.kind == k] for k in by_kind}
    choices = [list(itertools.permutations(by_kind[k])) for k in by_kind]
    for combo in itertools.product(*choices):
        obj = {}
        for k, perm in zip(by_kind, combo, strict=True):
            for role, o in zip(role_groups[k], perm, strict=True):
                obj[role.name] = o
        if all(_role_holds(kinds, sups, pairs, role, obj) for role in goal):
            return True
    return False


def _role_holds(kinds, sups, pairs, role, obj) -> bool:
    o = obj[role.name]
    if kinds[o] != role.kind:
        return False
    s = sups[o]
    if role.on is None:
        ok = s == ("T",)
    elif isinstance(role.on, str):
        ok = (
            s[0] == "O"
            and s[1] == obj[role.on]
            and (s[2] == "centred" or (s[2] == "end" and kinds[o] == Kind.CUBE))
        )
    else:
        a, b = sorted((obj[role.on[0]], obj[role.on[1]]))
        ok = s == ("S", a, b, True) and (a, b) in pairs
    if ok and role.beside is not None:
        ok = tuple(sorted((o, obj[role.beside]))) in pairs
    return ok


class ExhaustiveTau:
    """Exact distances to the goal for every state reachable from the queried ones.

    The whole reachable graph is built with :func:`successors`, goal states are found by brute force,
    and distances come from one breadth-first search backwards from all goals at once.
    """

    def __init__(self, kinds: tuple[Kind, ...], goal):
        self.kinds, self.goal = kinds, goal
        self.edges: dict[tuple, list[tuple]] = {}
        self.dist: dict[tuple, int] = {}

    def _grow(self, start: tuple) -> None:
        queue = deque([start])
        self.edges.setdefault(start, [])
        new = [start]
        while queue:
            s = queue.popleft()
            self.edges[s] = successors(self.kinds, s)
            for nxt in self.edges[s]:
                if nxt not in self.edges:
                    self.edges[nxt] = []
                    new.append(nxt)
                    queue.append(nxt)
        reverse: dict[tuple, list[tuple]] = {s: [] for s in self.edges}
        for s, outs in self.edges.items():
            for t in outs:
                reverse[t].append(s)
        self.dist = {s: 0 for s in self.edges if is_goal(self.kinds, self.goal, s)}
        queue = deque(self.dist)
        while queue:
            t = queue.popleft()
            for s in reverse[t]:
                if s not in self.dist:
                    self.dist[s] = self.dist[t] + 1
                    queue.append(s)

    def __call__(self, state: tuple) -> int:
        if state not in self.edges:
            self._grow(state)
        return self.dist[state]
