"""A safety override for a learned ACC, on what the ACC itself perceives (no true state).

The learned ACC decides once per decision period from one frame, and one frame shows no relative speed;
trained behind the paper's constant lead it has never seen a lead brake (docs/notebook/learned_acc.md).
Production ACCs carry a separate collision-avoidance layer for this; ours,
:class:`PerceivedDistanceShield`, reads the distance the ACC's own auxiliary head perceives in each frame
(dqn_btom/dqn/networks.py), the ego's speed and nothing else, and estimates the lead's speed and braking
from how that perceived distance changed between decisions. It keeps the learned action whenever that
action leaves room to stop behind the lead, and otherwise takes the action the Q-network ranks highest
among those that do (the shield of shielded reinforcement learning, Alshiekh et al. 2018), or the hardest
brake.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class ShieldConfig:
    """``standstill``: the perceived distance (m) the shield keeps to a stopped lead. The paper grid's 40°
    dashcam at the bumper loses the lead's lower edge closer than about 6 m and its sides closer than
    2.5 m; the ACC, trained behind the paper's lead, perceives a lead at 3-5 m about 1 m too far and one
    closer than 2.5 m as no distance at all, so the shield stops the ego while it still sees the lead.
    ``brake``: the deceleration (m/s^2) the ego is assumed able to brake at after the next hold.
    A perceived distance that opened faster than a lead can pull away is capped there: at close range
    the regressed distance of a lead filling the frame is no measurement, and always too long. Closer
    than ``blind``, or behind a lead slower than ``crawl``, the distance is dead-reckoned, and an ego that
    stopped within ``standstill + resume`` stays stopped (a production stop-and-go ACC, too, waits for
    the driver to resume). The lead's braking is read as the drop between its mean speeds over the last
    two periods: the braking itself while it goes on, half of it where the lead began to brake at the
    last decision; the shield assumes ``onset`` times it (1.5: 2, that worst case, held the ACC back at
    short gaps in the wet perception's noise; docs/notebook/learned_acc.md), and, once that exceeds
    ``lead_brake``, no less while the lead's speed still falls, nor after one rise that leaves it more than
    ``lead_brake`` times the period below its speed before the braking (in the wet one misread frame
    reads a lead braking hard as speeding up)."""

    enabled: bool = True
    standstill: float = 5.0
    margin: float = 2.0  # m kept to a lead that drives on, where perception is what the ACC trained on
    lead_brake: float = 1.5  # m/s^2 a lead driving on may start braking at before the next decision
    brake: float = 3.5
    lead_accel: float = 1.0  # m/s^2: how fast the shield lets its estimate of the lead's speed rise
    slack: float = 0.5  # m: perception noise allowed above the distance the last estimate predicts
    resume: float = 4.0  # m beyond ``standstill`` the lead must be seen before a stopped ego drives on
    crawl: float = 3.0  # m/s: a lead slower than this is one the ego may have to stop behind
    blind: float = 6.5  # m: closer than this (the ACC trained from 0.8 s at 8 m/s) it is dead-reckoned
    reckon: float = 5.0  # s of dead reckoning at most, unless the ego stopped
    onset: float = 1.5  # the measured braking times this is what the shield assumes

    def __post_init__(self) -> None:
        for key in [f.name for f in fields(self) if f.name != "enabled"]:
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"acc shield {key} must be a finite number > 0, got {value}")


def _travel(speed: float, accel: float, duration: float) -> tuple[float, float]:
    """Distance and end speed over ``duration`` at constant ``accel``, stopping at zero speed."""
    if accel < 0 and speed + accel * duration < 0:
        stop = speed / -accel
        return speed * stop / 2, 0.0
    return speed * duration + accel * duration**2 / 2, speed + accel * duration


def _stopping(speed: float, decel: float) -> float:
    return speed * speed / (2 * decel) if decel > 0 else math.inf


class PerceivedDistanceShield:
    """Keeps, one decision ahead, room to stop behind the lead as the ACC perceives it."""

    def __init__(self, accelerations: Sequence[float], period: float, config: ShieldConfig) -> None:
        self.accelerations = tuple(float(a) for a in accelerations)
        self.period, self.config = float(period), config
        self.interventions = 0
        self.reset()

    def reset(self) -> None:
        self._previous: tuple[float, float] | None = None  # (trusted distance, ego speed)
        self._lead_speed: float | None = None
        self._lead_decel = 0.0
        self._assumed = 0.0  # the braking assumed at the last decision
        self._braking_from = 0.0  # the lead's speed before it was last seen braking harder than lead_brake
        self._rises = 0  # decisions in a row its speed rose since then
        self._reckoned = 0.0  # s of dead reckoning in a row
        self._stopped = False
        self._measured = False  # whether the lead's speed estimate came from two frames, not a guess
        self._time: float | None = None

    def safe(self, action: int, distance: float, speed: float, lead_speed: float, lead_decel: float) -> bool:
        """Whether, after holding ``action`` one period behind a lead that brakes to a stop at
        ``lead_decel`` or at ``lead_brake`` (it may start braking now; the ACC sees it one decision
        late), the ego is still ``margin`` behind it and can still stop ``keep`` metres behind it:
        ``standstill`` behind a lead seen braking harder than ``lead_brake`` or slow, where the ACC will
        see it close, else ``margin``."""
        c = self.config
        decel = max(lead_decel, c.lead_brake)
        ego_travel, ego_speed = _travel(speed, self.accelerations[action], self.period)
        lead_travel, lead_end = _travel(lead_speed, -decel, self.period)
        gap = distance + lead_travel - ego_travel
        room = gap + _stopping(lead_end, decel) - _stopping(ego_speed, c.brake)
        keep = c.standstill if lead_decel > c.lead_brake or lead_speed < c.crawl else c.margin
        return gap >= c.margin and room >= keep

    def choose(self, q_values: np.ndarray, distance: float, speed: float, time: float | None = None) -> int:
        """The greedy action if it is safe, else the best-ranked safe one, else the hardest brake.
        ``time`` (s, the world's clock): a decision that is not one period after the last starts the
        estimate afresh — a new episode, or a driver who drove in between, however briefly (the ego's
        speed then says nothing of the lead's)."""
        if time is not None:
            if self._time is not None and abs(time - self._time - self.period) > 1e-6:
                self.reset()
            self._time = time
        distance, lead_speed, lead_decel = self._estimate(distance, speed)
        hardest = int(np.argmin(self.accelerations))
        c = self.config
        if speed < 0.5 and distance < c.standstill + c.resume:
            self._stopped = True
        if self._stopped:
            if distance < c.standstill + c.resume:
                self.interventions += 1
                return hardest
            self._stopped = False
        ranked = [int(a) for a in np.argsort(-np.asarray(q_values, dtype=np.float64), kind="stable")]
        for action in ranked:
            if self.safe(action, distance, speed, lead_speed, lead_decel):
                if action != ranked[0]:
                    self.interventions += 1
                return action
        self.interventions += 1
        return hardest

    def _estimate(self, perceived: float, speed: float) -> tuple[float, float, float]:
        """The distance trusted, the lead's speed now and its braking. The lead's mean speed over the last
        period is the mean ego speed plus the rate at which the trusted distance opened; its braking, how
        that mean fell. Quick to believe the lead brakes, slow to believe it pulls away: the estimate may
        rise by ``lead_accel`` times the period at most, and the distance only as far as that allows. Closer
        than ``blind``, or behind a lead slower than ``crawl``, the lead is taken to go on braking as it was
        (dead reckoning) for up to ``reckon`` seconds, and for good once the ego stopped there."""
        if self._previous is None:  # the first frame: assume steady following, a guess, not a measurement
            self._previous, self._lead_speed = (perceived, speed), speed
            return perceived, speed, 0.0
        c, period = self.config, self.period
        (last_distance, last_speed), before = self._previous, self._lead_speed
        mean_ego = (speed + last_speed) / 2
        # dead reckoning where the image is no measurement: closer than the ACC ever learnt to read a
        # distance, or behind a lead slow enough to stop behind (the ego is about to come close), for at
        # most ``reckon`` seconds unless the ego stopped there
        near = last_distance < c.blind or before < c.crawl
        self._reckoned = self._reckoned + period if near else 0.0
        near = near and (self._reckoned <= c.reckon or self._stopped)
        # a lead seen braking goes on braking; out there, it may pull away ``lead_accel`` fast
        ceiling = max(before - self._lead_decel * period, 0.0) if near else before + c.lead_accel * period
        distance = min(perceived, last_distance + (ceiling - mean_ego) * period + (0.0 if near else c.slack))
        lead_speed = min(max(mean_ego + (distance - last_distance) / period, 0.0), ceiling)
        # braking is a change between two measured speeds: after a hand-back the ego may still be closing
        # in, and the first frame's guess (steady following) would read as a lead braking
        lead_decel = max((before - lead_speed) / period, 0.0) if lead_speed > 0 and self._measured else 0.0
        self._previous, self._lead_speed, self._lead_decel = (distance, speed), lead_speed, lead_decel
        self._measured = True
        # a drop between two mean speeds is the braking itself once it goes on, but half of it where the
        # lead began braking at the last decision (its mean then falls by half the braking): the shield
        # takes ``onset`` times it, the lead's speed now that much lower
        assumed = c.onset * lead_decel
        # a lead seen braking harder than ``lead_brake`` is taken to go on braking so while its speed
        # still falls, and after a rise too until its speed has come back to within ``lead_brake`` times
        # the period of where the braking began (a misread frame) or rose at two decisions in a row (a lead
        # driving on): one noisy frame that reads it slower or faster does not let the ACC accelerate
        if self._assumed > c.lead_brake:
            rising = lead_speed >= before
            self._rises = self._rises + 1 if rising else 0
            recovered = lead_speed >= self._braking_from - c.lead_brake * period
            if not rising or (not recovered and self._rises < 2):
                assumed = max(assumed, self._assumed)
        elif assumed > c.lead_brake:
            self._braking_from, self._rises = before, 0
        self._assumed = assumed
        return distance, max(lead_speed - assumed * period / 2, 0.0), assumed
