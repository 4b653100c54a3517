"""A task is a declaration: which objects, what structure they must form, how many steps are allowed.

Goals are written as roles, bottom-up. Each role names the kind of object that fills it and where that
object must rest::

    Role("a", CUBE)                      # on the table
    Role("b", CUBE, beside="a")          # on the table next to a, the pair a roof or brick can span
    Role("r", ROOF, on=("a", "b"))       # resting on both a and b

The planner (:mod:`pixelds.expert.planner`) searches over these relations, so a new task needs no new
planning code.
"""

from __future__ import annotations

from dataclasses import dataclass

from pixelds.sim.shapes import Kind


@dataclass(frozen=True)
class Role:
    """One slot of the goal structure."""

    name: str
    kind: Kind
    on: str | tuple[str, str] | None = None  # None: the table; "a": on role a; ("a", "b"): spans a and b
    beside: str | None = None  # rests on the same support as that role, side by side with it

    @property
    def supports(self) -> tuple[str, ...]:
        if self.on is None:
            return ()
        return (self.on,) if isinstance(self.on, str) else tuple(self.on)


@dataclass(frozen=True)
class TaskSpec:
    """Everything that defines a task; environments and the planner read only this."""

    name: str
    env_id: str
    description: str
    objects: tuple[Kind, ...]
    goal: tuple[Role, ...]
    max_steps: int
    optimal_steps: int  # tau* from a typical start (all objects apart on the table)
    options: tuple[tuple[str, object], ...] = ()  # the task options it was built with

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for role in self.goal:
            for ref in (*role.supports, *((role.beside,) if role.beside else ())):
                if ref not in seen:
                    raise ValueError(
                        f"task {self.name}: role {role.name!r} refers to {ref!r} before it is defined"
                    )
            seen.add(role.name)
        if sorted(r.kind for r in self.goal) != sorted(self.objects):
            raise ValueError(f"task {self.name}: goal roles must use exactly the task's objects")
