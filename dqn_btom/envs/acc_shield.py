"""A safety layer for a learned ACC, on what the ACC perceives (no true state).

The learned ACC decides once per decision period from one frame. :class:`PerceivedDistanceShield` reads
what a perception of the frame gives it — the distance to the lead and whether its brake lights are lit
(the shield's own perception, dqn_btom/envs/shield_perception.py, or the ACC's auxiliary head,
dqn_btom/dqn/networks.py) — and the ego's speed, and nothing else. At each check (``check_every``: twice
a decision period by default, once for an ACC that stacks frames) it keeps the Q-network's action (the
one held, between its decisions) if that is safe in the sense of Responsibility-Sensitive Safety's
longitudinal rule (Shalev-Shwartz et al., 2017): holding it until the next check and then braking at
the ego's limit keeps the ego ``margin`` behind a lead that brakes at ``lead_brake`` from now, all the
way to a stop ``standstill`` behind it. Otherwise it takes the safe action the Q-network ranks highest
(the shield of shielded reinforcement learning, Alshiekh et al. 2018), or the hardest brake.

What the rule needs from perception, and why. The distance it trusts is the perceived one less
``distance_error``. The lead's speed now is the rate at which the lead's position (perceived distance
plus the ego's odometry) moved: over the last two periods while no frame showed brake lights (a lead that
is not braking changes speed slowly), over the last period otherwise; that rate is the mean over the
window, so behind a lead that brakes, or may have (an ACC without the brake-light affordance), its speed
now is taken ``lead_brake`` times half the period lower. A perceived distance that opened faster than a
lead can pull away is no measurement (the regressed distance of a lead filling the frame, say): it is
capped there. The guarantee, its assumptions and how often they fail: docs/reference/shield.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import numpy as np

MAX_FRAMES = 4  # the most frames a shield's reading averages: its perception's bound is measured up to it


@dataclass(frozen=True)
class ShieldConfig:
    """The shield's assumptions (docs/reference/shield.md): the lead brakes no harder than ``lead_brake``,
    no harder than ``dark_decel`` without lighting its brake lights (the world's threshold), and speeds up
    no faster than ``lead_accel`` (m/s^2); each perceived distance reads the lead at most
    ``distance_error`` (m) off, and beyond ``error_from`` m ``error_growth`` more per m, so the lead's
    speed read from two of them a span apart is at most their errors over the span off. ``brake``: the
    deceleration (m/s^2) the ego brakes at after the next hold (its hardest action). ``margin``: m kept
    at the worst case's closest approach; ``standstill``: m kept where both have stopped, behind a lead
    seen braking or slower than ``crawl`` (m/s) — one the ego is about to stop behind, at a distance the
    ACC reads well. An ego that stopped within ``standstill + resume`` of the lead waits until it sees
    the lead that far again, driving away, its brake lights dark — or, where the frame cannot tell its
    lights (a far lead in the wet), until it reads the lead ``resume_unsure`` m away and pulling away at
    ``crawl`` or faster over each of the last two periods (without it a wet ACC stood still for good
    behind a lead that drove off: docs/notebook/learned_acc.md, "Moving leads"). ``check_every`` (s,
    dividing the ACC's decision period): how often the shield reads a new frame and checks the action
    held — the Q-network still decides once per period, but a hold the shield may cut short commits the
    ego for ``check_every`` only, the rule's reaction time. None (the default): twice a period, or once
    for an ACC that stacks frames (they are a period apart); docs/notebook/learned_acc.md, "Twice a
    period on the shield's own perception". ``frames``: the dashcam frames each check's distance is read
    from, the newest and those of the physics steps just before it, each moved to the newest one's
    instant by the ego's odometry and averaged, which takes most of one frame's sensor noise off
    (docs/reference/shield.md, A2); the perception's bound is the one measured for that many frames."""

    enabled: bool = True
    lead_brake: float = 3.0
    lead_accel: float = 2.0
    dark_decel: float = 0.5
    distance_error: float = 0.3
    error_from: float = 15.0
    error_growth: float = 0.2
    brake: float = 3.5
    margin: float = 0.5
    standstill: float = 6.0
    crawl: float = 3.0
    resume: float = 3.0
    resume_unsure: float = 25.0
    check_every: float | None = None
    frames: int = 1

    def error(self, distance: float) -> float:
        """The most a perceived ``distance`` may be off (m): ``distance_error``, and beyond ``error_from``
        m ``error_growth`` more per m (a far lead is a few pixels)."""
        return self.distance_error + self.error_growth * max(distance - self.error_from, 0.0)

    def __post_init__(self) -> None:
        for key in [f.name for f in fields(self) if f.name not in ("enabled", "frames")]:
            value = getattr(self, key)
            if value is None and key == "check_every":
                continue  # twice a decision period, or once (envs/shield_clock.py, checks)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"acc shield {key} must be a finite number > 0, got {value}")
        frames, most = self.frames, MAX_FRAMES
        if isinstance(frames, bool) or not isinstance(frames, int) or not 1 <= frames <= most:
            raise ValueError(f"acc shield frames must be a finite integer in [1, {most}], got {frames!r}")


_HORIZON_STEP = 0.05  # s between the instants the worst case's gap is checked at


def _travel(speed: float, accel: float, duration: float) -> tuple[float, float]:
    """Distance and end speed over ``duration`` at constant ``accel``, stopping at zero speed."""
    if accel < 0 and speed + accel * duration < 0:
        return speed * speed / (-2 * accel), 0.0
    return speed * duration + accel * duration**2 / 2, speed + accel * duration


def worst_case_gaps(
    distance: float,
    speed: float,
    accelerations: np.ndarray,
    lead_speed: float,
    config: ShieldConfig,
    period: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per action: the smallest gap (m) while the ego holds it for ``period`` and then brakes at
    ``config.brake`` to a stop, behind a lead that brakes from ``lead_speed`` at ``config.lead_brake``
    from now on; and the gap once both stand still."""
    c = config
    stop = period + (speed + max(accelerations.max(), 0.0) * period) / c.brake
    t = np.arange(0.0, max(stop, lead_speed / c.lead_brake) + _HORIZON_STEP, _HORIZON_STEP)[None, :]
    a = accelerations[:, None]
    # the ego: constant ``a`` (stopping at zero speed) for the hold, then ``brake`` to a stop
    hold_stop = np.where(a < 0, np.minimum(period, speed / np.maximum(-a, 1e-9)), period)
    th = np.minimum(t, hold_stop)
    x_hold = speed * th + a * th**2 / 2
    v_hold = np.maximum(speed + a * hold_stop, 0.0)
    x_end = speed * hold_stop + a * hold_stop**2 / 2
    tb = np.clip(t - period, 0.0, v_hold / c.brake)
    ego = np.where(t <= period, x_hold, x_end + v_hold * tb - c.brake * tb**2 / 2)
    tl = np.minimum(t, lead_speed / c.lead_brake)
    lead = lead_speed * tl - c.lead_brake * tl**2 / 2
    gaps = distance + lead - ego
    return gaps.min(axis=1), gaps[:, -1]


class PerceivedDistanceShield:
    """Keeps, one decision ahead, room to stop behind the lead as the ACC perceives it."""

    def __init__(
        self,
        accelerations: Sequence[float],
        period: float,
        config: ShieldConfig,
        check: float | None = None,
        error: Callable[[float], float] | None = None,
        lag: float = 0.0,
    ) -> None:
        """``period``: the ACC's decision period, which the lead's speed is measured over; ``check``: the
        time between the frames it is given and the hold it checks (the period by default); ``error``: the
        most a perceived distance may be off, by distance (``config.error`` by default); ``lag`` (s): how
        long before each check the lead stood where it is read (a reading averaged over frames before
        the check places the lead where it was at their middle instant)."""
        self.lag = float(lag)
        self.accelerations = np.asarray(accelerations, dtype=np.float64)
        self.period, self.config = float(period), config
        self.error = config.error if error is None else error
        self.check = self.period if check is None else float(check)
        self.ticks = round(self.period / self.check)  # frames per period
        self._keep = 2 * self.ticks + 1  # the frames two periods span
        self.interventions = 0
        self.reset()

    def reset(self) -> None:
        self._positions: list[float] = []  # the lead's perceived position (ego odometry + distance)
        self._dark: list[bool] = []  # whether each of those frames surely showed no brake lights
        self._lit: list[bool] = []  # whether each surely showed them lit
        self._errors: list[float] = []  # the most each of those perceived distances may be off
        self._raw: list[float] = []  # the last perceived distances as read
        self._odometry = 0.0
        self._speed: float | None = None  # the ego's speed at the last decision
        self._lead_speed = 0.0  # the lead's mean speed over the last window
        self._bound = 0.0  # the lower bound on its speed at the last decision
        self._stopped = False
        self._time: float | None = None
        self._gaps: tuple[np.ndarray, np.ndarray, float] | None = None  # per action, at the last check

    def choose(
        self,
        q_values: np.ndarray,
        distance: float,
        speed: float,
        time: float | None = None,
        brake_lights: bool | None = None,
    ) -> int:
        """The greedy action if it is safe, else the best-ranked safe one, else the hardest brake:
        :meth:`observe` this check, then :meth:`pick`."""
        self.observe(distance, speed, time, brake_lights)
        return self.pick(q_values)

    def observe(
        self, distance: float, speed: float, time: float | None = None, brake_lights: bool | None = None
    ) -> None:
        """Take in a check's perception: the distance and brake lights read (``brake_lights``: lit, dark, or
        None where it cannot tell: the lead may be braking, but no braking onset is inferred from it) and
        the ego's speed. ``time`` (s, the world's clock): a check that is not one check after the last
        starts the estimate afresh — a new episode, or a driver who drove in between."""
        if time is not None:
            if self._time is not None and abs(time - self._time - self.check) > 1e-6:
                self.reset()
            self._time = time
        trusted, lead_speed = self.estimate(distance, speed, brake_lights)
        c = self.config
        # a stopped ego drives on once it sees the lead far enough and driving away (``_resumes``): the
        # image of a lead close in reads it far (the distance standing still as the ego rolls on), and its
        # lights as neither lit nor dark. Checked more often than once a period, one hard brake no longer
        # stops an ego slower than ``crawl``: within ``standstill + resume`` of a lead slower still it
        # stops all the same (one hard brake for a period stops it from there)
        shorter = self.check < self.period
        crawling = speed < 0.5 or (shorter and speed < c.crawl and lead_speed < c.crawl)
        if crawling and trusted < c.standstill + c.resume:
            self._stopped = True
        elif self._stopped and self._resumes(trusted, brake_lights):
            self._stopped = False
        self._gaps = None
        if not self._stopped:
            closest, final = worst_case_gaps(trusted, speed, self.accelerations, lead_speed, c, self.check)
            self._gaps = closest, final, c.standstill if lead_speed < c.crawl or self._lit[-1] else c.margin

    def keeps(self, action: int) -> bool:
        """Whether ``action`` is safe at the check last observed (never while the ego is held stopped)."""
        if self._gaps is None:
            return False
        closest, final, keep = self._gaps
        return bool(closest[action] >= self.config.margin and final[action] >= keep)

    def pick(self, q_values: np.ndarray) -> int:
        """The action for the check last observed: the best-ranked safe one, else the hardest brake."""
        ranked = [int(a) for a in np.argsort(-np.asarray(q_values, dtype=np.float64), kind="stable")]
        for action in ranked:
            if self.keeps(action):
                self.interventions += action != ranked[0]
                return action
        hardest = int(np.argmin(self.accelerations))
        self.interventions += ranked[0] != hardest
        return hardest

    def _resumes(self, trusted: float, brake_lights: bool | None) -> bool:
        """Whether a stopped ego may drive on: the lead seen ``standstill + resume`` away and driving away,
        its lights surely dark; or, where the image cannot tell its lights (a far lead in the wet), read
        ``resume_unsure`` away and pulling away at ``crawl`` or faster over each of the last two periods."""
        c = self.config
        if brake_lights is False:
            return trusted >= c.standstill + c.resume and self._away()
        if brake_lights is None:
            return trusted >= c.resume_unsure and self._away(by=c.crawl * self.period)
        return False

    def _away(self, by: float = 0.0) -> bool:
        """Whether the perceived distance grew by more than ``by`` (m) over each of the last two periods: a
        lead driving away, not one misread far once or read at one wrong distance while both stand."""
        r, t = self._raw, self.ticks
        return len(r) == self._keep and r[0] + by < r[t] and r[t] + by < r[-1]

    def _capped(self, perceived: float, brake_lights: bool | None) -> float:
        """The lead's position read now, no farther than it could have got: a lead speeding up from its
        last estimate at ``lead_accel`` gets no farther in a period, and one that shows brake lights does
        not speed up, so one frame read far is not a lead driving off (capped against the frame a period
        back, so a misread creeps no faster per second however often the frames come)."""
        c, t = self.config, self.ticks
        back = min(t, len(self._positions))
        span = back * self.check
        speeding = 0.0 if brake_lights else c.lead_accel * span**2 / 2
        farthest = self._positions[-back] + self._lead_speed * span + speeding
        slack = 2 * self.error(farthest - self._odometry)  # the error where the lead can be, not where read
        return min(self._odometry + perceived, farthest + slack)

    def estimate(self, perceived: float, speed: float, brake_lights: bool | None) -> tuple[float, float]:
        """The distance trusted (perceived less its error, and no farther than a lead could have pulled
        away) and the lower bound on the lead's speed now. ``brake_lights`` None: the frame may show
        them lit."""
        c, period, check, t, keep = self.config, self.period, self.check, self.ticks, self._keep
        dark, lit = brake_lights is False, brake_lights is True
        self._raw = [*self._raw, perceived][-keep:]
        if self._speed is None:  # the first frame: steady following is a guess, not a measurement
            self._speed, self._positions, self._dark, self._lit = speed, [perceived], [dark], [lit]
            self._errors = [self.error(perceived)]
            self._lead_speed, self._bound = speed, speed
            return max(perceived - self._errors[0], 0.0) + self._since(speed), speed
        self._odometry += (self._speed + speed) / 2 * check
        self._speed = speed
        position = self._capped(perceived, brake_lights)
        error = self.error(position - self._odometry)
        self._positions = [*self._positions, position][-keep:]
        self._errors, self._dark = [*self._errors, error][-keep:], [*self._dark, dark][-keep:]
        self._lit = [*self._lit, lit][-keep:]
        p, errors = self._positions, self._errors
        # the lead's mean speed over a window is its speed at the window's middle; since then it may have
        # slowed at ``dark_decel`` (no frame in the window may show brake lights) or at ``lead_brake``; the
        # window's ends are each read at most their error off; the windows span one and two periods
        spans = [k for k in (1, 2) if len(p) > k * t]
        if not spans:  # less than a period of frames: the shortest window there is
            spans, unit = [1], (len(p) - 1) * check
        else:
            unit = period
        ends = [min(k * t, len(p) - 1) for k in spans]
        rates = [(p[-1] - p[-1 - e]) / (k * unit) for k, e in zip(spans, ends, strict=True)]
        self._lead_speed = max(rates[-1], 0.0)
        recent = slice(-min(t + 1, len(p)), None)  # the frames of the last period
        braking = any(self._lit[recent])
        unsure = not braking and not all(self._dark[recent])
        slowing = c.lead_brake if braking or unsure else c.dark_decel
        # two frames a period apart react to a lead that began to brake; three, two periods apart, are
        # not fooled by one frame read far: behind a lead that may brake the bound is the lower of both
        bounds = [
            rate - (errors[-1] + errors[-1 - e]) / (k * unit) - slowing * (k * unit / 2 + self.lag)
            for rate, k, e in zip(rates, spans, ends, strict=True)
        ]
        bound = min(bounds) if braking else bounds[0] if unsure else bounds[-1]
        trusted = position - self._odometry - error
        first_lit = self._lit[-1] and not any(self._lit[-min(t + 1, len(p)) : -1])
        if first_lit:  # the first frame that shows the lights: no more than braking from the last bound
            # (a reading ``lag`` before its check: the lead may have sped up to the last bound since)
            earlier = max(self._bound - c.lead_accel * self.lag, 0.0)
            travel, _ = _travel(earlier, -c.lead_brake, check)  # allows since the last frame
            reckoned = p[-2] - errors[-2] + travel - self._odometry
            bound, trusted = min(bound, self._bound - c.lead_brake * check), min(trusted, reckoned)
        elif braking:  # while it brakes it slows no more than ``lead_brake`` from the last bound
            bound = max(bound, self._bound - c.lead_brake * check)
        self._bound = max(bound, 0.0)
        return max(trusted, 0.0) + self._since(self._bound), self._bound

    def _since(self, bound: float) -> float:
        """How far a lead read ``lag`` s before the check has driven on since, at least: no slower than
        its speed's lower bound now less ``lead_accel`` over the lag (it may have sped up to it)."""
        return max(bound - self.config.lead_accel * self.lag, 0.0) * self.lag
