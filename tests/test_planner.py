"""tau* and plans on the symbolic abstraction, checked against hand counts and an independent BFS."""

from __future__ import annotations

import random
from collections import deque

import pytest
from independent_search import ExhaustiveTau, encode

from pixelds.expert.abstraction import CENTRED, END, HELD, TABLE, AbstractState
from pixelds.expert.planner import Planner, apply, heuristic, intents, is_goal
from pixelds.sim.shapes import Kind
from pixelds.tasks.catalog import TASKS, get_task

C, B, T, R = Kind.CUBE, Kind.BRICK, Kind.TRIANGLE, Kind.ROOF


def start_state(task) -> AbstractState:
    return AbstractState(task.objects, tuple([TABLE] * len(task.objects)), frozenset())


@pytest.mark.parametrize(
    "name,expected",
    [
        ("block_stacking", 6),
        ("house_building_1", 6),
        ("house_building_2", 4),
        ("house_building_3", 6),
        ("house_building_4", 10),
    ],
)
def test_tau_from_start_matches_spec_table(name, expected):
    task = get_task(name)
    planner = Planner(task)
    s = start_state(task)
    assert planner.tau(s) == expected == task.optimal_steps
    plan = planner.plan(s)
    assert len(plan) == expected
    for step in plan:
        s = apply(s, step)
    assert is_goal(s, task)


def test_two_stacks_of_two_need_four_actions():
    # The public benchmark's "count the stacks" rule says 2; the truth is 4 (move one stack's 2 cubes).
    task = get_task("block_stacking")
    s = AbstractState((C,) * 4, (TABLE, ("on", 0, CENTRED), TABLE, ("on", 2, CENTRED)), frozenset())
    assert Planner(task).tau(s) == 4


def test_hand_counted_states():
    hb2 = get_task("house_building_2")
    # Roof balanced on one cube, other cube apart: put the free cube next to the loaded one (2), then
    # move the roof across both (2).
    s = AbstractState((C, C, R), (TABLE, TABLE, ("on", 0, CENTRED)), frozenset())
    assert Planner(hb2).tau(s) == 4
    # Holding the roof with the pair already standing: one place.
    s = AbstractState((C, C, R), (TABLE, TABLE, HELD), frozenset({(0, 1)}))
    assert Planner(hb2).tau(s) == 1
    hb1 = get_task("house_building_1")
    # Triangle on a lone cube: it must come off and be put down (2) before that cube can join or carry
    # the stack (4), then go back on top (2).
    s = AbstractState((C, C, C, T), (TABLE, TABLE, TABLE, ("on", 0, CENTRED)), frozenset())
    assert Planner(hb1).tau(s) == 8
    hb4 = get_task("house_building_4")
    # Everything built but the top cubes are on the brick without forming a pair (one centred).
    s = AbstractState(
        (C, C, C, C, B, R),
        (TABLE, TABLE, ("on", 4, CENTRED), TABLE, ("span", 0, 1, True), TABLE),
        frozenset({(0, 1)}),
    )
    # Move cube 2 to an end (2), cube 3 beside it (2), roof across them (2).
    assert Planner(hb4).tau(s) == 6
    s2 = AbstractState(s.kinds, s.supports[:2] + (("on", 4, END),) + s.supports[3:], s.pairs)
    assert Planner(hb4).tau(s2) == 4


def _closure(s0: AbstractState, limit: int = 20000) -> list[AbstractState]:
    seen = {s0}
    queue = deque([s0])
    while queue and len(seen) < limit:
        s = queue.popleft()
        for i in intents(s):
            nxt = apply(s, i)
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    return list(seen)


@pytest.mark.parametrize("name", list(TASKS))
def test_tau_agrees_with_independent_bfs_on_the_whole_abstraction(name):
    task = get_task(name)
    planner = Planner(task)
    exhaustive = ExhaustiveTau(task.objects, task.goal)
    states = _closure(start_state(task))
    random.Random(0).shuffle(states)
    for s in states[:1500]:
        assert planner.tau(s) == exhaustive(encode(s)), s.describe()


@pytest.mark.parametrize("name", list(TASKS))
def test_heuristic_is_admissible_and_consistent(name):
    task = get_task(name)
    planner = Planner(task)
    for s in _closure(start_state(task))[:1500]:
        h, tau = heuristic(s, task), planner.tau(s)
        assert h <= tau
        for i in intents(s):
            assert h <= 1 + heuristic(apply(s, i), task)


def test_plan_first_steps_are_optimal():
    task = get_task("house_building_3")
    planner = Planner(task)
    for s in _closure(start_state(task))[:200]:
        for intent in planner.optimal_intents(s):
            assert planner.tau(apply(s, intent)) == planner.tau(s) - 1
