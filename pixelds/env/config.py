"""Environment configuration: a typed dataclass that rejects unknown keys."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pixelds.env.action_space import ActionSpace

if TYPE_CHECKING:
    from pixelds.tasks.spec import TaskSpec


@dataclass(frozen=True)
class EnvConfig:
    """Options shared by every task (``num_cubes`` only applies to block_stacking).

    ``pixels``, ``num_rotations`` and ``in_hand_size`` are the action space: the networks, the buffer
    and the dataset checks take them from here.
    """

    pixels: int = 90  # heightmap is pixels x pixels
    workspace_size: float = 0.3  # metres
    num_rotations: int = 8  # R: gripper yaws i * pi / R
    in_hand_size: int = 24
    random_yaw: bool = True  # spawn objects at random yaw
    max_steps: int | None = None  # default: the task's own limit
    num_cubes: int | None = None  # block_stacking only (default 4)

    def __post_init__(self) -> None:
        self.action_space  # noqa: B018 - validates pixels, num_rotations, in_hand_size
        if self.workspace_size <= 0.1:
            raise ValueError("config key 'workspace_size' must be > 0.1 m")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError("config key 'max_steps' must be >= 1")

    @property
    def action_space(self) -> ActionSpace:
        return ActionSpace(self.pixels, self.num_rotations, self.in_hand_size)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Typed and checked like every config (an unknown key or a wrong type is a ValueError)."""
        from pixelds.typed_config import from_dict

        return from_dict(cls, kwargs, "env")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def task_spec(self, task: str) -> TaskSpec:
        """The task called ``task`` with this config's options; a ValueError for a bad one."""
        from pixelds.tasks.catalog import get_task

        if self.num_cubes is None:
            return get_task(task)
        if task != "block_stacking":
            raise ValueError(f"config key 'num_cubes' only applies to block_stacking, not {task}")
        return get_task(task, num_cubes=self.num_cubes)

    def overrides(self) -> dict:
        """The options that differ from the defaults (what a dataset's generation spec records)."""
        default = EnvConfig()
        return {k: v for k, v in self.to_dict().items() if v != getattr(default, k)}


def parse_overrides(items: list[str]) -> dict:
    """``["num_cubes=3", "random_yaw=false"]`` -> ``{"num_cubes": 3, "random_yaw": False}``.

    Values are parsed as YAML (the recipes' override syntax); keys are checked by :class:`EnvConfig`.
    """
    from pixelds.typed_config import apply_overrides

    return apply_overrides({}, items)
