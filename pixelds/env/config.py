"""Environment configuration: a typed dataclass that rejects unknown keys."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True)
class EnvConfig:
    """Options shared by every task (``num_cubes`` only applies to block_stacking)."""

    pixels: int = 90  # heightmap is pixels x pixels
    workspace_size: float = 0.3  # metres
    num_rotations: int = 8  # R: gripper yaws i * pi / R
    in_hand_size: int = 24
    random_yaw: bool = True  # spawn objects at random yaw
    max_steps: int | None = None  # default: the task's own limit
    num_cubes: int | None = None  # block_stacking only (default 4)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and "None" in str(f.type):
                continue
            want = {"int": int, "float": (int, float), "bool": bool}[str(f.type).split(" ")[0]]
            if isinstance(value, bool) and want is not bool or not isinstance(value, want):
                raise ValueError(f"config key {f.name!r} must be {str(f.type)}, got {value!r}")
        if self.pixels < 16 or self.in_hand_size < 4 or self.in_hand_size > self.pixels:
            raise ValueError("config: pixels must be >= 16 and 4 <= in_hand_size <= pixels")
        if self.num_rotations < 1:
            raise ValueError("config key 'num_rotations' must be >= 1")
        if self.workspace_size <= 0.1:
            raise ValueError("config key 'workspace_size' must be > 0.1 m")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError("config key 'max_steps' must be >= 1")

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_kwargs(cls, **kwargs) -> EnvConfig:
        unknown = [k for k in kwargs if k not in cls.field_names()]
        if unknown:
            raise ValueError(f"unknown config key {unknown[0]!r}; valid keys: {', '.join(cls.field_names())}")
        return cls(**kwargs)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def parse_overrides(items: list[str]) -> dict:
    """``["num_cubes=3", "random_yaw=false"]`` -> ``{"num_cubes": 3, "random_yaw": False}``.

    Values are parsed as int, float, bool or null; keys are checked by :class:`EnvConfig`.
    """
    out: dict = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"expected KEY=VALUE, got {item!r}")
        key, raw = item.split("=", 1)
        low = raw.strip().lower()
        value: object
        if low in ("true", "false"):
            value = low == "true"
        elif low in ("none", "null"):
            value = None
        else:
            try:
                value = int(raw)
            except ValueError:
                try:
                    value = float(raw)
                except ValueError:
                    value = raw
        out[key.strip()] = value
    return out
