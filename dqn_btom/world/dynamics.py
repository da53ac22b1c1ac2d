"""Longitudinal point-mass dynamics of the ego and the lead vehicle (docs/guide/tasks.md)."""

from __future__ import annotations

from dataclasses import dataclass

from dqn_btom import presets


@dataclass(frozen=True)
class DynamicsConfig:
    """Physics step and the ego's acceleration limits.

    The limits -3.5 ... +2.0 m/s^2 are ISO 15622's for ACC, as openpilot cites them; 0.05 s is CARLA's
    usual synchronous step. ``speed_floor`` keeps the time gap defined when the ego stands still.
    """

    dt: float = 0.05
    accel_min: float = -3.5
    accel_max: float = 2.0
    speed_floor: float = 0.5
    max_speed: float = 40.0

    def __post_init__(self) -> None:
        presets.require_finite(self, "dynamics")
        if self.dt <= 0:
            raise ValueError(f"dynamics.dt must be positive, got {self.dt}")
        if not self.accel_min < 0.0 < self.accel_max:
            raise ValueError(
                f"acceleration limits out of order: need accel_min < 0 < accel_max, got "
                f"accel_min={self.accel_min}, accel_max={self.accel_max}"
            )
        if self.speed_floor <= 0:
            raise ValueError(f"dynamics.speed_floor must be positive, got {self.speed_floor}")
        if self.max_speed <= 0:
            raise ValueError(f"dynamics.max_speed must be positive, got {self.max_speed}")


def integrate(
    position: float, speed: float, accel: float, dt: float, max_speed: float
) -> tuple[float, float]:
    """One exact constant-acceleration step of a point mass that cannot reverse.

    Returns the new position and speed. A vehicle braking to a standstill inside the step stops there
    instead of rolling backwards.
    """
    new_speed = speed + accel * dt
    if new_speed < 0.0:
        # Stops within the step: travel speed^2 / (2 |a|), then stands still.
        return position + speed * speed / (-2.0 * accel), 0.0
    if new_speed > max_speed:
        new_speed = max_speed
    return position + 0.5 * (speed + new_speed) * dt, new_speed


def time_gap(distance: float, speed: float, speed_floor: float) -> float:
    """Time gap (s) to the lead: bumper-to-bumper distance over ego speed, the speed floored."""
    return distance / (speed if speed > speed_floor else speed_floor)
