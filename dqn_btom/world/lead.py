"""Lead-vehicle speed profiles, each a YAML preset in ``conf/lead/``.

A profile is a target-speed schedule (a step function of time, optionally repeating) plus an optional
sinusoid; the lead tracks it with a proportional speed controller inside its own acceleration limits.
That one mechanism covers constant cruising, FollowLeadingVehicle's stop, a hard braking event,
stop-and-go and sinusoidal speed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from dqn_btom import presets

_SETTLE_BAND = 0.05  # m/s


@dataclass(frozen=True)
class LeadProfile:
    """How the lead vehicle drives. Times in s, speeds in m/s, accelerations in m/s^2."""

    name: str
    initial_speed: float
    initial_distance: float
    schedule: tuple[tuple[float, float], ...] = ()
    repeat_every: float | None = None
    sinusoid_amplitude: float = 0.0
    sinusoid_period: float = 20.0
    max_accel: float = 2.0
    max_decel: float = 6.0
    speed_gain: float = 2.0

    def __post_init__(self) -> None:
        where = f"lead profile {self.name!r}"
        if self.initial_distance <= 0:
            raise ValueError(f"{where}: initial_distance must be positive, got {self.initial_distance}")
        if self.initial_speed < 0:
            raise ValueError(f"{where}: initial_speed must be >= 0, got {self.initial_speed}")
        if self.max_accel <= 0 or self.max_decel <= 0 or self.speed_gain <= 0:
            raise ValueError(f"{where}: max_accel, max_decel and speed_gain must be positive")
        times = [t for t, _ in self.schedule]
        if times != sorted(times) or any(t < 0 for t in times):
            raise ValueError(f"{where}: schedule times must be >= 0 and increasing, got {times}")
        if any(v < 0 for _, v in self.schedule):
            raise ValueError(f"{where}: schedule speeds must be >= 0")
        if self.repeat_every is not None and (not times or self.repeat_every <= times[-1]):
            raise ValueError(f"{where}: repeat_every must exceed the last schedule time")
        if self.sinusoid_period <= 0:
            raise ValueError(f"{where}: sinusoid_period must be positive, got {self.sinusoid_period}")

    def target_speed(self, t: float) -> float:
        """The speed the lead aims for at time ``t`` (s since the episode began)."""
        if self.repeat_every is not None:
            t = math.fmod(t, self.repeat_every)
        speed = self.initial_speed
        for start, value in self.schedule:
            if t < start:
                break
            speed = value
        if self.sinusoid_amplitude:
            speed += self.sinusoid_amplitude * math.sin(2.0 * math.pi * t / self.sinusoid_period)
        return max(speed, 0.0)

    def acceleration(self, t: float, speed: float, dt: float) -> float:
        """The lead's acceleration at ``t`` given its current ``speed``, inside its limits.

        Within ``_SETTLE_BAND`` of the target it lands on it in one step of ``dt`` instead of creeping
        towards it for ever, so a lead that stops really stands still.
        """
        target = self.target_speed(t)
        error = target - speed
        accel = error / dt if abs(error) < _SETTLE_BAND else self.speed_gain * error
        if self.sinusoid_amplitude:
            # Feed-forward of the sinusoid's slope, so the lead follows it without lag.
            omega = 2.0 * math.pi / self.sinusoid_period
            accel += self.sinusoid_amplitude * omega * math.cos(omega * t)
        return min(max(accel, -self.max_decel), self.max_accel)


def load_lead_profile(spec: str | Mapping[str, Any] | LeadProfile) -> LeadProfile:
    """A lead profile from a preset name, a YAML path, a mapping, or an existing profile."""
    return presets.load(LeadProfile, "lead", spec)
