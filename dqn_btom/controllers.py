"""Classical controllers: the constant-time-gap ACC, the baseline every learned ACC is compared with."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dqn_btom import presets


@dataclass(frozen=True)
class ConstantTimeGapController:
    """Constant-time-gap ACC after SUMO's ACC model (Xiao et al.), with a kinematic safety override.

    Gap control: a = k_space (d - d*) + k_speed (v_lead - v), with SUMO's gains 0.23 and 0.07 and the
    desired distance d* = tau_set v + d0 exp(-v / margin_speed): the ego stops ``standstill_distance``
    behind a standing lead, and at speed the time gap in steady following is the set gap itself.
    Closing in too fast on a lead that is nearer than the set gap switches to collision avoidance
    (speed gain 0.8), far away it cruises towards ``cruise_speed``, and whenever the deceleration needed
    to stop closing in short of the lead (at ``safety_margin``) exceeds ``avoidance_threshold`` and what
    the gap law asks for, that is applied.
    """

    gain_space: float = 0.23
    gain_speed: float = 0.07
    avoidance_gain_speed: float = 0.8
    standstill_distance: float = 2.0
    margin_speed: float = 3.0
    cruise_speed: float = 20.0
    cruise_gain: float = 0.4
    safety_margin: float = 1.0
    avoidance_threshold: float = 1.0  # m/s^2 of needed braking above which the override takes over

    def __post_init__(self) -> None:
        presets.require_finite(self, "classical ACC")

    def acceleration(self, distance: float, ego_speed: float, lead_speed: float, set_gap: float) -> float:
        """Desired ego acceleration (m/s^2), before the vehicle's own limits."""
        margin = self.standstill_distance * math.exp(-ego_speed / self.margin_speed)
        gap_error = distance - set_gap * ego_speed - margin
        closing = lead_speed - ego_speed
        speed_gain = self.avoidance_gain_speed if gap_error < 0 and closing < 0 else self.gain_speed
        accel = self.gain_space * gap_error + speed_gain * closing
        accel = min(accel, self.cruise_gain * (self.cruise_speed - ego_speed))
        if closing < 0:  # collision avoidance: the deceleration that stops the closing in before the margin
            room = max(distance - self.safety_margin, 1e-3)
            needed = closing * closing / (2.0 * room)
            if needed > self.avoidance_threshold:
                accel = min(accel, -needed)
        return accel


class DiscreteClassicalACC:
    """The constant-time-gap controller acting in the discrete ACC env: the nearest allowed action, or
    when braking the gentlest one that brakes at least as hard as asked.

    It reads the true distance and lead speed from ``info`` (it is privileged, unlike the DQN, which
    sees only pixels, speed and set gap).
    """

    def __init__(
        self,
        accelerations: Sequence[float],
        controller: ConstantTimeGapController | None = None,
        period: float = 1.0,
    ):
        self.accelerations = np.asarray(accelerations, dtype=np.float64)
        self.controller = controller or ConstantTimeGapController()
        self.period = period  # s each action is held (the env's decision_period)

    def act(self, obs: Mapping[str, Any], info: Mapping[str, Any]) -> int:
        speed, set_gap = float(obs["speed"][0]), float(obs["set_gap"][0])
        desired = self.controller.acceleration(info["distance"], speed, info["lead_speed"], set_gap)
        # the action is held for a whole decision period: also ask what the lead's speed will be by then
        # if it keeps braking, so a braking lead is answered now rather than one period too late
        lead_accel = min(float(info.get("lead_accel", 0.0)), 0.0)
        if lead_accel < 0:
            ahead = max(info["lead_speed"] + lead_accel * self.period, 0.0)
            desired = min(desired, self.controller.acceleration(info["distance"], speed, ahead, set_gap))
        if desired < 0:  # braking: never less than the controller asks, so rounding cannot cause a collision
            at_least = np.flatnonzero(self.accelerations <= desired)
            if at_least.size:
                return int(at_least[np.argmax(self.accelerations[at_least])])
        return int(np.argmin(np.abs(self.accelerations - desired)))


# ------------------------------------------------------------------------------ baseline assistants
# The actions of dqn_btom/ACCA-v0, defined here, upstream of the env, so that the env and the baselines
# read one copy: +gap_step, -gap_step and keep are the paper's three suggestions; SET (with
# ``acca.set_to``) goes at once to the legal gap nearest the belief's mean (or, oracle only, the truth).
INCREASE, DECREASE, KEEP, SET = 0, 1, 2, 3


def step_towards(
    set_gap: float, target: float, floor: float, ceiling: float, step: float, can_set: bool = False
) -> int:
    """The ACCA action that moves ``set_gap`` towards the legal gap nearest ``target``: a step, or with
    ``can_set`` the set action, which goes there at once (the env's own target must be ``target``).

    It moves only when the target is more than 0.6 steps away: a target halfway between two settings
    does not make the gap flap between them.
    """
    goal = min(max(target, floor), ceiling)
    if abs(goal - set_gap) > 0.6 * step and can_set:
        return SET
    if goal > set_gap + 0.6 * step:
        return INCREASE
    if goal < set_gap - 0.6 * step:
        return DECREASE
    return KEEP


class FixedGapAssistant:
    """Never changes the set gap (the paper's starting point: 5 s)."""

    def act(self, obs: Mapping[str, Any], info: Mapping[str, Any]) -> int:
        return KEEP


class OracleAssistant:
    """Knows the driver's true preferred gap and steps to the nearest legal gap: the upper bound. With
    ``can_set`` it sets the gap there at once (on an env with ``acca.set_to=truth``)."""

    target = "preferred_gap"  # the info key it moves towards

    def __init__(self, floor: float, ceiling: float, step: float, can_set: bool = False) -> None:
        self.floor, self.ceiling, self.step, self.can_set = floor, ceiling, step, can_set

    def act(self, obs: Mapping[str, Any], info: Mapping[str, Any]) -> int:
        goal = info[self.target]
        return step_towards(info["set_gap"], goal, self.floor, self.ceiling, self.step, self.can_set)


class BeliefGreedyAssistant(OracleAssistant):
    """Moves towards the posterior mean of the driver's preferred gap (no learning, just the belief);
    with ``can_set`` at once (on an env with ``acca.set_to=belief``)."""

    target = "belief_mean"


BASELINES = ("fixed", "oracle", "belief_greedy")


def baseline_assistants(floor: float, ceiling: float, step: float) -> dict[str, Any]:
    """The assistants a learned one is compared with, by name (``BASELINES``)."""
    return {
        "fixed": FixedGapAssistant(),
        "oracle": OracleAssistant(floor, ceiling, step),
        "belief_greedy": BeliefGreedyAssistant(floor, ceiling, step),
    }
