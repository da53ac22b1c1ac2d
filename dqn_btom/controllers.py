"""Classical controllers: the constant-time-gap ACC, the baseline every learned ACC is compared with."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class ConstantTimeGapController:
    """Constant-time-gap ACC after SUMO's ACC model (Xiao et al.), with a kinematic safety override.

    Gap control: a = k_space (d - d0 - tau_set v) + k_speed (v_lead - v), with SUMO's gains 0.23 and 0.07.
    Closing in too fast on a lead that is nearer than the set gap switches to collision avoidance
    (speed gain 0.8), far away it cruises towards ``cruise_speed``, and whenever the deceleration needed
    to stop short of the lead (at ``safety_margin``) exceeds what the gap law asks for, that is applied.
    """

    gain_space: float = 0.23
    gain_speed: float = 0.07
    avoidance_gain_speed: float = 0.8
    standstill_distance: float = 2.0
    cruise_speed: float = 20.0
    cruise_gain: float = 0.4
    safety_margin: float = 1.0

    def acceleration(self, distance: float, ego_speed: float, lead_speed: float, set_gap: float) -> float:
        """Desired ego acceleration (m/s^2), before the vehicle's own limits."""
        gap_error = distance - self.standstill_distance - set_gap * ego_speed
        closing = lead_speed - ego_speed
        speed_gain = self.avoidance_gain_speed if gap_error < 0 and closing < 0 else self.gain_speed
        accel = self.gain_space * gap_error + speed_gain * closing
        accel = min(accel, self.cruise_gain * (self.cruise_speed - ego_speed))
        if closing < 0:
            room = max(distance - self.safety_margin, 1e-3)
            accel = min(accel, -closing * closing / (2.0 * room))
        return accel


class ClassicalACCPolicy:
    """The constant-time-gap controller acting in the discrete ACC env: the nearest allowed action.

    It reads the true distance and lead speed from ``info`` (it is privileged, unlike the DQN, which
    sees only pixels, speed and set gap).
    """

    def __init__(self, accelerations: Sequence[float], controller: ConstantTimeGapController | None = None):
        self.accelerations = np.asarray(accelerations, dtype=np.float64)
        self.controller = controller or ConstantTimeGapController()

    def act(self, obs: Mapping[str, Any], info: Mapping[str, Any]) -> int:
        desired = self.controller.acceleration(
            info["distance"], float(obs["speed"][0]), info["lead_speed"], float(obs["set_gap"][0])
        )
        return int(np.argmin(np.abs(self.accelerations - desired)))
