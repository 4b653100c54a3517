"""Simulation constants shared by the world and the gripper (one module, so neither imports the other)."""

from __future__ import annotations

from dataclasses import dataclass

TIME_STEP = 1.0 / 240.0


@dataclass(frozen=True)
class PhysicsConfig:
    """Simulation constants; the defaults are what the tests and benchmarks use."""

    time_step: float = TIME_STEP
    solver_iterations: int = 20
    object_friction: float = 0.6
    finger_friction: float = 1.2
    settle_max_steps: int = 150
