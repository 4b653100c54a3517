"""The five tasks of pixelds, each a short declaration over :class:`~pixelds.tasks.spec.TaskSpec`."""

from __future__ import annotations

from pixelds.sim.shapes import Kind
from pixelds.tasks.spec import Role, TaskSpec

CUBE, BRICK, TRIANGLE, ROOF = Kind.CUBE, Kind.BRICK, Kind.TRIANGLE, Kind.ROOF


def block_stacking(num_cubes: int = 4) -> TaskSpec:
    if not isinstance(num_cubes, int) or isinstance(num_cubes, bool) or not 2 <= num_cubes <= 6:
        raise ValueError(f"block_stacking: num_cubes must be an int from 2 to 6, got {num_cubes!r}")
    names = [f"c{i}" for i in range(num_cubes)]
    goal = [Role(names[0], CUBE)] + [
        Role(n, CUBE, on=below) for below, n in zip(names, names[1:], strict=False)
    ]
    return TaskSpec(
        name="block_stacking",
        env_id="pixelds/BlockStacking-v0",
        description=f"Stack all {num_cubes} cubes into one tower.",
        objects=(CUBE,) * num_cubes,
        goal=tuple(goal),
        max_steps=10 if num_cubes <= 4 else 2 * (2 * num_cubes - 2),
        optimal_steps=2 * (num_cubes - 1),
        options=(("num_cubes", num_cubes),),
    )


def house_building_1() -> TaskSpec:
    return TaskSpec(
        name="house_building_1",
        env_id="pixelds/HouseBuilding1-v0",
        description="Stack three cubes and put the triangle roof upright on top.",
        objects=(CUBE, CUBE, CUBE, TRIANGLE),
        goal=(
            Role("c0", CUBE),
            Role("c1", CUBE, on="c0"),
            Role("c2", CUBE, on="c1"),
            Role("roof", TRIANGLE, on="c2"),
        ),
        max_steps=10,
        optimal_steps=6,
    )


def house_building_2() -> TaskSpec:
    return TaskSpec(
        name="house_building_2",
        env_id="pixelds/HouseBuilding2-v0",
        description="Put two cubes side by side on the table and rest the long roof on both.",
        objects=(CUBE, CUBE, ROOF),
        goal=(Role("a", CUBE), Role("b", CUBE, beside="a"), Role("roof", ROOF, on=("a", "b"))),
        max_steps=10,
        optimal_steps=4,
    )


def house_building_3() -> TaskSpec:
    return TaskSpec(
        name="house_building_3",
        env_id="pixelds/HouseBuilding3-v0",
        description="Two cubes side by side, a brick resting on both, the long roof on the brick.",
        objects=(CUBE, CUBE, BRICK, ROOF),
        goal=(
            Role("a", CUBE),
            Role("b", CUBE, beside="a"),
            Role("brick", BRICK, on=("a", "b")),
            Role("roof", ROOF, on="brick"),
        ),
        max_steps=10,
        optimal_steps=6,
    )


def house_building_4() -> TaskSpec:
    return TaskSpec(
        name="house_building_4",
        env_id="pixelds/HouseBuilding4-v0",
        description="Two cubes, a brick on both, two cubes side by side on the brick, the long roof on top.",
        objects=(CUBE, CUBE, CUBE, CUBE, BRICK, ROOF),
        goal=(
            Role("a", CUBE),
            Role("b", CUBE, beside="a"),
            Role("brick", BRICK, on=("a", "b")),
            Role("c", CUBE, on="brick"),
            Role("d", CUBE, on="brick", beside="c"),
            Role("roof", ROOF, on=("c", "d")),
        ),
        max_steps=20,
        optimal_steps=10,
    )


TASKS = {
    "block_stacking": block_stacking,
    "house_building_1": house_building_1,
    "house_building_2": house_building_2,
    "house_building_3": house_building_3,
    "house_building_4": house_building_4,
}


def get_task(name: str, **options) -> TaskSpec:
    """The task called ``name``; ``options`` are task-specific (only ``num_cubes`` for block_stacking)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(TASKS)}")
    factory = TASKS[name]
    import inspect

    valid = list(inspect.signature(factory).parameters)
    unknown = [k for k in options if k not in valid]
    if unknown:
        raise ValueError(
            f"unknown option {unknown[0]!r} for task {name}; valid options: {', '.join(valid) or 'none'}"
        )
    return factory(**options)
