"""The rewards of the two tasks as named, weighted terms: eq. (3) for the ACC, eq. (4) for the ACCA.

Each term is computed on its own and reported in ``info["reward_terms"]``; the reward is their sum. The
weights are non-negative (the signs live in the terms), so a config cannot turn a penalty into a bonus.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from dqn_btom import presets
from dqn_btom.world import Zone


def _check_weights(weights: object, where: str) -> None:
    """Every weight finite and >= 0: the signs are in the terms."""
    presets.require_finite(weights, where)
    for f in fields(weights):
        if getattr(weights, f.name) < 0:
            raise ValueError(f"{where}.{f.name} must be >= 0, got {getattr(weights, f.name)}")


@dataclass(frozen=True)
class ACCReward:
    """Weights of eq. (3)'s named terms, plus our gap-tracking term and an overall scale.

    r = scale * (collision * r_coll + green * r_green + yellow * r_yellow + red * r_red + speed * v^2
    + alive + gap_tracking * (gap_error_cap - min(|tau - tau_set|, gap_error_cap)) - comfort * |a|
    - steady * [a != 0]),
    r_coll = -1 on collision, r_green = r_yellow = +1 and r_red = -1 while the lead is in that zone.
    ``gap_tracking = 0`` gives eq. (3) as printed. The tracking term is a bonus that falls off linearly
    with the gap error, never a penalty: a penalty per step would make ending the episode by a collision
    pay. ``comfort`` (per m/s² of the acceleration the decision held; 0 in the paper) prices every change
    of speed, so that an ACC whose reading of a far lead is noisy holds its speed rather than chase the
    noise (docs/notebook/learned_acc.md, "The conservative driver in the wet"). ``steady`` (0 in the
    paper) prices a decision that changes speed at all, by the same amount however hard: it makes holding
    pay against a noisy reading as ``comfort`` does, without making a large correction dearer than a small
    one (docs/notebook/learned_acc.md, "A price on changing speed at all").
    """

    collision: float = 200.0
    green: float = 10.0
    yellow: float = 1.0
    red: float = 10.0
    speed: float = 0.2
    alive: float = 0.1
    gap_tracking: float = 0.0
    gap_error_cap: float = 2.0
    comfort: float = 0.0
    steady: float = 0.0
    scale: float = 1.0

    def __post_init__(self) -> None:
        _check_weights(self, "reward")

    def terms(
        self, zone: Zone, collided: bool, speed: float, gap: float, set_gap: float, accel: float = 0.0
    ) -> dict[str, float]:
        """Each weighted, scaled term of the reward; their sum is the reward."""
        terms = self.batch_terms(zone, collided, speed, gap, set_gap, accel)
        return {name: float(value) for name, value in terms.items()}

    def batch_terms(
        self,
        zone: np.ndarray | int,
        collided: np.ndarray | bool,
        speed: np.ndarray | float,
        gap: np.ndarray | float,
        set_gap: np.ndarray | float,
        accel: np.ndarray | float = 0.0,
    ) -> dict[str, np.ndarray]:
        """:meth:`terms` for arrays of steps (zones as ``Zone`` integers): what replaying a step under
        another set gap recomputes."""
        zone, collided, speed = np.asarray(zone), np.asarray(collided, bool), np.asarray(speed, np.float64)
        gap_error = np.minimum(np.abs(np.asarray(gap, np.float64) - set_gap), self.gap_error_cap)
        accel = np.asarray(accel, np.float64) + np.zeros(np.shape(gap_error))
        raw = {
            "collision": np.where(collided, -self.collision, 0.0),
            "green": np.where(zone == Zone.GREEN, self.green, 0.0),
            "yellow": np.where(zone == Zone.YELLOW, self.yellow, 0.0),
            "red": np.where(zone == Zone.RED, -self.red, 0.0),
            "speed": self.speed * speed * speed,
            "alive": np.full(np.shape(gap_error), self.alive),
            "gap_tracking": self.gap_tracking * (self.gap_error_cap - gap_error),
            "comfort": -self.comfort * np.abs(accel),
            "steady": np.where(accel != 0.0, -self.steady, 0.0),
        }
        return {name: self.scale * value for name, value in raw.items()}


@dataclass(frozen=True)
class ACCAReward:
    """Our reading of eq. (4), by named terms (docs/guide/tasks.md, "Drivers, the belief and the ACCA task").

    r = scale * (-collision [on collision] - disagreement * |tau_set - tau_revealed| [the driver
    drove the ego with the lead in the yellow or green zone] + accepted [no intervention: eq. 4's
    r_diff = 10 for "no difference"] + speed * v_mean + alive)
    """

    collision: float = 200.0
    disagreement: float = 1.0
    accepted: float = 10.0
    speed: float = 0.2
    alive: float = 0.1
    scale: float = 1.0

    def __post_init__(self) -> None:
        _check_weights(self, "acca.reward")

    def terms(
        self,
        *,
        intervened: bool,
        driver_zones: Collection[Zone],
        revealed_gap: float | None,
        collided: bool,
        mean_speed: float,
        set_gap: float,
        gap_now: float,
    ) -> dict[str, float]:
        """The terms of one decision interval. ``driver_zones`` are the zones the ego passed with the
        driver in control; ``revealed_gap`` is where they handed back (None if they did not, and then
        ``gap_now``, the gap at the interval's end, stands in for it)."""
        disagreement = 0.0
        # eq. (4): r_colorzone * r_driver = 1 when the driver drove the ego in the yellow or green zone
        if intervened and (Zone.YELLOW in driver_zones or Zone.GREEN in driver_zones):
            reference = gap_now if revealed_gap is None else revealed_gap
            disagreement = -self.disagreement * abs(set_gap - reference)
        raw = {
            "collision": -self.collision if collided else 0.0,
            "disagreement": disagreement,
            "accepted": 0.0 if intervened else self.accepted,
            "speed": self.speed * mean_speed,
            "alive": self.alive,
        }
        return {name: self.scale * value for name, value in raw.items()}

    def interval_terms(self, outcome: Mapping[str, Any], set_gap: float, gap_now: float) -> dict[str, float]:
        """:meth:`terms` of an interval outcome as :class:`~dqn_btom.envs.acca.ACCAEnv` reports it."""
        return self.terms(
            intervened=outcome["intervened"],
            driver_zones=outcome["driver_zones"],
            revealed_gap=outcome["revealed_gap"],
            collided=outcome["collision"],
            mean_speed=outcome["mean_speed"],
            set_gap=set_gap,
            gap_now=gap_now,
        )
