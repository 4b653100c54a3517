"""Optimal steps-to-go ``tau*`` and shortest plans by search over the symbolic scene.

``tau*(s)`` is the length of a shortest sequence of pick/place intents that turns ``s`` into a state
that satisfies the task's goal roles, assuming each intent does what it says. Intents:

* ``("pick", i)``                 object i is clear and the hand is empty
* ``("place", "table")``          anywhere free on the table
* ``("place", "on", j)``          on top of a flat-topped, clear object j (a cube goes to a free end of a
                                  brick; anything else is centred)
* ``("place", "beside", j)``      a cube next to cube j, on j's support, forming a pair that can be
                                  spanned (j on the table, or alone at one end of a brick)
* ``("place", "span", j, k)``     a brick or long roof across the clear pair (j, k)

The search is A* with an admissible, consistent heuristic: every object that is not already part of a
correctly built sub-structure (under the best matching of objects to goal roles) must be picked and
placed at least once. Results are cached per task, and every state on a found optimal path gets its
exact ``tau*`` and next action cached too, so following the expert costs one search per episode.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Iterator
from functools import lru_cache

from pixelds.expert.abstraction import CENTRED, END, HELD, TABLE, AbstractState
from pixelds.sim.shapes import SHAPES, Kind
from pixelds.tasks.spec import Role, TaskSpec

Intent = tuple


class NoPlanError(RuntimeError):
    pass


# ----------------------------------------------------------------------------- transitions
def intents(s: AbstractState) -> Iterator[Intent]:
    """Every intent available in ``s``, in a fixed order (ties in the plan break by this order)."""
    n = len(s.kinds)
    held = s.held
    if held is None:
        for i in range(n):
            if s.is_clear(i):
                yield ("pick", i)
        return
    kind = s.kinds[held]
    yield ("place", "table")
    for j in range(n):
        if j != held and SHAPES[s.kinds[j]].can_support and s.is_clear(j):
            yield ("place", "on", j)
    if kind == Kind.CUBE:
        for j in range(n):
            if j != held and s.kinds[j] == Kind.CUBE and _can_host_neighbour(s, j):
                yield ("place", "beside", j)
    if SHAPES[kind].can_span:
        for j, k in sorted(s.pairs):
            if held not in (j, k) and s.is_clear(j) and s.is_clear(k):
                yield ("place", "span", j, k)


def _can_host_neighbour(s: AbstractState, j: int) -> bool:
    sup = s.supports[j]
    if sup == TABLE:
        return True
    if sup[0] == "on" and sup[2] == END and s.kinds[sup[1]] == Kind.BRICK:
        brick = sup[1]
        return sum(1 for i in range(len(s.kinds)) if brick in s.supporters(i)) == 1
    return False


def apply(s: AbstractState, intent: Intent) -> AbstractState:
    """The state an intent leads to when it does what it intends."""
    supports = list(s.supports)
    pairs = set(s.pairs)
    if intent[0] == "pick":
        i = intent[1]
        supports[i] = HELD
        pairs = {p for p in pairs if i not in p}
        return AbstractState(s.kinds, tuple(supports), frozenset(pairs))
    held = s.held
    assert held is not None
    where = intent[1]
    if where == "table":
        supports[held] = TABLE
    elif where == "on":
        j = intent[2]
        slot = END if s.kinds[held] == Kind.CUBE and s.kinds[j] == Kind.BRICK else CENTRED
        supports[held] = ("on", j, slot)
    elif where == "beside":
        j = intent[2]
        supports[held] = s.supports[j]
        pairs.add((min(held, j), max(held, j)))
    elif where == "span":
        supports[held] = ("span", intent[2], intent[3], True)
    else:  # pragma: no cover - intents() never yields anything else
        raise ValueError(f"unknown intent {intent!r}")
    return AbstractState(s.kinds, tuple(supports), frozenset(pairs))


# ----------------------------------------------------------------------------- goal matching
def _role_ok(s: AbstractState, role: Role, obj: int, assign: dict[str, int]) -> bool:
    """Whether object ``obj`` rests the way ``role`` asks, given the objects of the roles below it."""
    sup = s.supports[obj]
    if role.on is None:
        return sup == TABLE
    if isinstance(role.on, str):
        below = assign[role.on]
        if sup[0] != "on" or sup[1] != below:
            return False
        # A cube at the end of a brick is fine (pairs on bricks); everything else must be centred.
        return sup[2] == CENTRED or (sup[2] == END and s.kinds[obj] == Kind.CUBE)
    a, b = sorted((assign[role.on[0]], assign[role.on[1]]))
    return sup == ("span", a, b, True) and (a, b) in s.pairs


def _best_correct(s: AbstractState, goal: tuple[Role, ...], require_beside: bool) -> int:
    """Largest number of roles filled by correctly resting objects, over injective matchings.

    A role counts only if the roles it rests on count too. With ``require_beside`` a ``beside`` role
    also needs its pair to exist (the exact goal test); without it the count stays a lower bound on
    the objects that never have to move (the partner may still be moved next to it).
    """
    best = 0

    def dfs(r: int, assign: dict[str, int], used: frozenset[int], count: int) -> None:
        nonlocal best
        if count + (len(goal) - r) <= best:
            return
        if r == len(goal):
            best = max(best, count)
            return
        role = goal[r]
        if all(ref in assign for ref in role.supports):
            for obj in range(len(s.kinds)):
                if obj in used or s.kinds[obj] != role.kind or not _role_ok(s, role, obj, assign):
                    continue
                if role.beside is not None and require_beside:
                    partner = assign.get(role.beside)
                    if partner is None or (min(obj, partner), max(obj, partner)) not in s.pairs:
                        continue
                assign[role.name] = obj
                dfs(r + 1, assign, used | {obj}, count + 1)
                del assign[role.name]
        dfs(r + 1, assign, used, count)

    dfs(0, {}, frozenset(), 0)
    return best


def is_goal(s: AbstractState, task: TaskSpec) -> bool:
    return s.held is None and _best_correct(s, task.goal, require_beside=True) == len(task.goal)


def heuristic(s: AbstractState, task: TaskSpec) -> int:
    """Admissible and consistent lower bound on ``tau*``."""
    wrong = len(task.goal) - _best_correct(s, task.goal, require_beside=False)
    return 2 * wrong - (1 if s.held is not None else 0)


# ----------------------------------------------------------------------------- search
class Planner:
    """Exact ``tau*`` and shortest plans for one task, with a cache shared by all its queries."""

    def __init__(self, task: TaskSpec, max_expansions: int = 200_000):
        self.task = task
        self.max_expansions = max_expansions
        self._tau: dict[AbstractState, int] = {}
        self._next: dict[AbstractState, Intent | None] = {}
        self._h: dict[AbstractState, int] = {}  # heuristic, 0 exactly at goal states

    def tau(self, s: AbstractState) -> int:
        if s not in self._tau:
            self._search(s)
        return self._tau[s]

    def next_intent(self, s: AbstractState) -> Intent | None:
        """First intent of a shortest plan (None at the goal)."""
        if s not in self._next:
            self._search(s)
        return self._next[s]

    def optimal_intents(self, s: AbstractState) -> list[Intent]:
        """Every intent that starts some shortest plan from ``s`` (empty at the goal)."""
        tau = self.tau(s)
        if tau == 0:
            return []
        return [i for i in intents(s) if self.tau(apply(s, i)) == tau - 1]

    def plan(self, s: AbstractState) -> list[Intent]:
        out = []
        while (step := self.next_intent(s)) is not None:
            out.append(step)
            s = apply(s, step)
        return out

    def _search(self, start: AbstractState) -> None:
        task = self.task
        h_cache = self._h

        def h(state: AbstractState) -> int:
            if state in self._tau:
                return self._tau[state]
            if state not in h_cache:
                h_cache[state] = 0 if is_goal(state, task) else max(heuristic(state, task), 1)
            return h_cache[state]

        counter = itertools.count()
        g_best = {start: 0}
        parent: dict[AbstractState, tuple[AbstractState, Intent] | None] = {start: None}
        frontier = [(h(start), 0, next(counter), start)]
        expansions = 0
        while frontier:
            f, neg_g, _, state = heapq.heappop(frontier)
            g = -neg_g
            if g > g_best.get(state, 1 << 30):
                continue
            if state in self._tau or h(state) == 0:
                # f = g + exact remaining cost is a realised plan length and no open node can beat it.
                self._record(state, parent, g)
                return
            expansions += 1
            if expansions > self.max_expansions:
                raise NoPlanError(f"{task.name}: search gave up after {expansions} expansions")
            for intent in intents(state):
                nxt = apply(state, intent)
                ng = g + 1
                if ng < g_best.get(nxt, 1 << 30):
                    g_best[nxt] = ng
                    parent[nxt] = (state, intent)
                    heapq.heappush(frontier, (ng + h(nxt), -ng, next(counter), nxt))
        raise NoPlanError(f"{task.name}: no plan reaches the goal from {start.describe()}")

    def _record(self, end: AbstractState, parent: dict, g_end: int) -> None:
        if end not in self._tau:
            self._tau[end] = 0
            self._next[end] = None
        remaining = self._tau[end]
        node, g = end, g_end
        while parent[node] is not None:
            prev, intent = parent[node]
            g -= 1
            remaining += 1
            if prev not in self._tau or self._tau[prev] > remaining:
                self._tau[prev] = remaining
                self._next[prev] = intent
            node = prev


@lru_cache(maxsize=32)
def planner_for(task: TaskSpec) -> Planner:
    """One shared planner (and cache) per task spec in this process."""
    return Planner(task)
