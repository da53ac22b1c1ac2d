"""The driver's takeover behaviour: watch, intervene, drive by hand, hand back.

Every ``check_interval`` seconds a driver not in control looks at the time gap and decides (none /
brake / accelerate, :meth:`DriverModel.decide`). An intervention begins after their ``reaction_time``;
in control, the driver closes in on a release gap drawn by eye (:meth:`DriverModel.sample_release_gap`)
and hands back once the gap is within ``release_band`` of it: that gap is their revealed preference.
A driver who has not found it after ``max_intervention`` seconds gives up, revealing nothing. The
observer (the ADAS's inverse planner, eq. 1) sees every check and every release.

It knows nothing of the ACC or of rewards: the env asks :meth:`Takeover.tick` once per physics step
and lets whoever is in control drive. :class:`AtTheWheel` is what the env asks of any driver: this
simulated one, or a person's live inputs (dqn_btom/drivers/person.py), through the same observer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dqn_btom.controllers import ConstantTimeGapController
from dqn_btom.drivers.belief import InversePlanner
from dqn_btom.drivers.model import NONE, DriverModel

TIME_SLACK = 1e-9  # times are sums of physics steps: compare with a little slack


@dataclass(frozen=True)
class Tick:
    """What happened at one physics step: a new intervention's direction, and a hand-back's gap."""

    intervention: int | None = None  # BRAKE or ACCELERATE when the driver decided to intervene now
    revealed_gap: float | None = None  # the gap at which the driver handed back now
    flagged: bool = False  # the observer's change detector flagged a new driver at this step


QUIET = Tick()  # most physics steps: nothing happened (one shared instance on the hot path)
_BY_HAND = ConstantTimeGapController(gain_space=0.4, gain_speed=0.6)  # a human closing in on a gap by hand


class AtTheWheel(Protocol):
    """The driver as the ACCA env sees them: asked once per physics step, driving while in control."""

    in_control: bool
    direction: int | None  # the last intervention's direction (BRAKE or ACCELERATE), None before any

    @property
    def engaged(self) -> bool: ...

    def reset(self, now: float) -> None: ...

    def tick(self, now: float, gap: float, rng: np.random.Generator) -> Tick: ...

    def acceleration(self, distance: float, ego_speed: float, lead_speed: float) -> float: ...


class Takeover:
    """One driver's state across a drive: waiting for the next check, reacting, or in control."""

    def __init__(self, driver: DriverModel, observer: InversePlanner) -> None:
        self.driver, self.observer = driver, observer
        self.direction: int | None = None  # the last intervention's direction (kept across episodes)
        self.reset(0.0)

    def reset(self, now: float) -> None:
        """A new episode at time ``now``: the car drives; the first check is one interval away."""
        self.in_control = False
        self.pending: float | None = None  # when a decided intervention begins
        self.release_at = 0.0  # the gap the driver in control is closing in on
        self.taken_at = 0.0
        self.next_check = now + self.driver.config.check_interval

    @property
    def engaged(self) -> bool:
        """The driver is in control or about to take it."""
        return self.in_control or self.pending is not None

    def tick(self, now: float, gap: float, rng: np.random.Generator) -> Tick:
        """Advance the driver to time ``now`` at time gap ``gap``; the random draws come from ``rng``."""
        config = self.driver.config
        intervention = revealed = None
        flagged = False
        if not self.engaged and now >= self.next_check - TIME_SLACK:
            self.next_check += config.check_interval
            decision = self.driver.decide(gap, rng)
            flagged = self.observer.observe_action(gap, decision)  # a quiet check is evidence too
            if decision != NONE:
                intervention = self.direction = decision
                self.pending = now + config.reaction_time
        if self.pending is not None and now >= self.pending - TIME_SLACK:
            self.pending, self.in_control = None, True
            self.release_at = self.driver.sample_release_gap(rng)
            self.taken_at = now
        if self.in_control:
            if abs(gap - self.release_at) <= config.release_band:
                self.in_control, revealed = False, gap
                flagged |= self.observer.observe_release(gap)
                self.next_check = now + config.check_interval
            elif now - self.taken_at > config.max_intervention:
                self.in_control = False  # gives up without a clear preference: no evidence
                self.next_check = now + config.check_interval
        if intervention is None and revealed is None and not flagged:
            return QUIET
        return Tick(intervention, revealed, flagged)

    def acceleration(self, distance: float, ego_speed: float, lead_speed: float) -> float:
        """The driver in control closes in on their release gap by hand."""
        return _BY_HAND.acceleration(distance, ego_speed, lead_speed, self.release_at)
