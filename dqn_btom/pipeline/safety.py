"""Counting collisions: many drives of one ACC behind one lead, side by side, each physics step watched.

"No collision" is a claim about a rate, so it is counted over many drives and stated with its one-sided
95% upper confidence bound (Clopper-Pearson: 0 of 1,000 drives bounds the rate at 0.3%). A drive starts
from a random set gap (the 1.2 s floor, where aggressive drivers put it, half the time), a random time
gap and ego speed, at the start of the lead's profile, and lasts the ACC's ``time_limit``. The learned
ACC drives as inside the ACCA (a frame at every check of its shield, dqn_btom/envs/acc_policies.py), a
batch's drives read in one forward pass; beside it the true-state classical controller on the same
discrete actions and period. Per drive: whether it collided, the closest approach (distance, and time
to collision while closing in), the hardest braking, the comfort (mean |jerk|), the shield's
interventions, and the error of the distance the ACC perceives against the true one at every decision.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from dqn_btom.controllers import DiscreteClassicalACC
from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc_policies import ShieldedACC
from dqn_btom.envs.acc_shield import ShieldConfig, worst_case_gaps
from dqn_btom.envs.shield_clock import checks
from dqn_btom.envs.shield_perception import with_view
from dqn_btom.world import LeadProfile, World

FLOOR_SHARE = 0.5  # drives at the set gap's floor
SPEED_SPREAD = (0.9, 1.1)  # the ego starts at this times the lead's speed: closing in or falling back
START_MARGIN = 2.0  # m: an admissible start leaves this much room in the worst case (``admissible``)
CLOSING = 0.05  # m/s: slower than this the ego is not closing in (no time to collision)
# drives side by side: a campaign cell's share of a lead (333 of 1,000 over three seeds) in one batch, so
# the networks' forward passes and the renders' per-call costs are paid once a check for all of them
BATCH = 512


@dataclass(frozen=True)
class DriveStart:
    """Where one drive starts: the set gap, the time gap and ego speed, the lead's profile time."""

    set_gap: float
    gap: float
    ego_speed: float
    start_time: float
    seed: int


def admissible(
    distance: float, ego_speed: float, lead_speed: float, lead: LeadProfile, config: ACCConfig
) -> bool:
    """Whether a drive may start here: the ego, holding its speed for one decision period and then
    braking at its limit, stops ``START_MARGIN`` behind where the lead stops braking at its hardest from
    now (the lead profile's ``max_decel``). A start closer than that collides whatever drives the ego."""
    brake = -config.world.dynamics.accel_min
    ego_stop = ego_speed * config.decision_period + ego_speed**2 / (2 * brake)
    lead_stop = lead_speed**2 / (2 * lead.max_decel)
    return distance + lead_stop - ego_stop >= START_MARGIN


def draw_starts(config: ACCConfig, lead: LeadProfile, count: int, seed: int) -> list[DriveStart]:
    """``count`` starts from ``seed``, each at the start of the lead's profile (every preset cruises for
    8 s or more before its first event, so the drive settles into following first): set gaps at the floor
    ``FLOOR_SHARE`` of the time, else uniform over the ACC's range; the ego at about the lead's speed at a
    time gap uniform over that range, drawn again until the start is ``admissible``."""
    rng = np.random.default_rng(seed)
    low, high = config.set_gap_range
    starts = []
    for k in range(count):
        set_gap = low if rng.random() < FLOOR_SHARE else float(rng.uniform(low, high))
        lead_speed = lead.initial_speed
        speed = min(lead_speed * float(rng.uniform(*SPEED_SPREAD)), config.world.dynamics.max_speed)
        draws = [float(g) for g in rng.uniform(low, high, 100)]
        fits = [g for g in draws if admissible(initial_distance(g, speed), speed, lead_speed, lead, config)]
        gap = fits[0] if fits else high  # the longest gap where a hundred draws were not admissible
        starts.append(DriveStart(set_gap, gap, speed, 0.0, seed * 100_003 + k))
    return starts


def initial_distance(gap: float, ego_speed: float) -> float:
    """The distance a start's time gap puts the lead at (4 m at least: a stopped ego waits behind it)."""
    return max(gap * ego_speed, 4.0)


@dataclass
class DriveRecord:
    """What one drive did; ``trace`` (one row per decision) only when asked for."""

    start: DriveStart
    collided: bool = False
    min_distance: float = math.inf
    min_ttc: float = math.inf
    hardest_braking: float = 0.0  # the most negative speed change per second
    jerk: float = 0.0  # sum of |change of acceleration| per physics step, then per second of driving
    accel: float = 0.0  # the last physics step's acceleration (from the speed change), for the jerk
    interventions: int = 0
    unsafe_by_bound: int = 0  # decisions whose action the shield's rule, on the true state, calls unsafe
    perception_errors: list[float] = field(default_factory=list)  # perceived minus true distance (m)
    true_distances: list[float] = field(default_factory=list)  # the true distance at each of them (m)
    assumed_errors: list[float] = field(default_factory=list)  # the most the shield took each to be off
    braking_frames: int = 0  # decisions at which the frame showed the lead braking
    lights_missed: int = 0  # of those, the ones the ACC did not see lit (dark or unsure)
    lights_read_dark: int = 0  # of those, the ones read surely dark (what the shield's A3 rules out)
    lights_false: int = 0  # decisions at which it saw lights the frame did not show
    lights_unsure: int = 0  # decisions at which it could not tell
    trace: list[dict[str, float]] | None = None


class Driver(Protocol):
    """Chooses the next action of every live drive at a decision."""

    looks: bool  # whether it reads the dashcam (else no frame is rendered for it)
    frames: int  # the frames of the physics steps up to each decision it reads (1, or absent: the newest)
    period: float  # s between its decisions

    def reset(self, count: int) -> None: ...

    def decide(
        self, envs: Sequence[ACCEnv], slots: Sequence[int], records: Sequence[DriveRecord]
    ) -> list[int]: ...


class ShieldedLearnedACC:
    """A learned ACC's greedy Q-values, for all live drives in one batch, each through its own shield;
    asked at every check of the shield (twice a decision period by default: :class:`ShieldedACC`)."""

    looks = True

    def __init__(
        self,
        agent: Any,
        config: ACCConfig,
        shield: ShieldConfig | None = None,
        error: Callable[[float], float] | None = None,
    ) -> None:
        """``agent``: what the shield reads through (a ``LearnedACC``'s ``sees``), ``error`` the measured
        bound of its perception (its ``error_bound``)."""
        self.agent, self.config, self.shield = agent, config, shield or ShieldConfig()
        self.error = error
        (self.period, _), self.frames = checks(config, self.shield), self.shield.frames
        self._shields: list[ShieldedACC] = []

    @classmethod
    def of(cls, acc: Any, config: ACCConfig, shield: ShieldConfig | None = None) -> ShieldedLearnedACC:
        """The campaign's driver of a ``LearnedACC``: what its shield reads, with that perception's bound."""
        return cls(acc.sees, config, shield, acc.error_bound)

    def reset(self, count: int) -> None:
        self._shields = [ShieldedACC(self.agent, self.config, self.shield, self.error) for _ in range(count)]

    def decide(
        self, envs: Sequence[ACCEnv], slots: Sequence[int], records: Sequence[DriveRecord]
    ) -> list[int]:
        observations = [with_view(envs[i].observation(), envs[i], self.frames) for i in slots]
        before = [self._shields[i].shield.interventions for i in slots]
        readings, actions = self._check(envs, slots, observations)
        for i, count, (perceived, seen) in zip(slots, before, readings, strict=True):
            world, record = envs[i].world, records[i]
            record.interventions += self._shields[i].shield.interventions - count
            truth = _read_truth(world, self.frames)
            record.perception_errors.append(perceived - truth)
            record.true_distances.append(truth)
            record.assumed_errors.append(self._shields[i].shield.error(perceived))
            # ``seen``: the lights as read; the drives render them as the lead brakes
            record.braking_frames += world.lead_braking
            record.lights_missed += world.lead_braking and seen is not True
            record.lights_read_dark += world.lead_braking and seen is False
            record.lights_false += seen is True and not world.lead_braking
            record.lights_unsure += seen is None
        return actions

    def _check(
        self, envs: Sequence[ACCEnv], slots: Sequence[int], observations: list[dict[str, Any]]
    ) -> tuple[list[tuple[float, bool | None]], list[int]]:
        """Each live drive's reading (the distance and brake lights) and shielded action. Through a
        perception of the shield's own, the Q-network reads only the frames of the checks that need it: its
        decisions, and the checks between them where the held action became unsafe (the same actions,
        fewer forward passes)."""
        both = None if hasattr(self.agent, "aux_many") else self.agent.q_and_aux_many(observations)
        auxes = self.agent.aux_many(observations) if both is None else [aux for _, aux in both]
        readings = [(ShieldedACC.perceived_distance(aux), ShieldedACC.brake_lights(aux)) for aux in auxes]
        actions = [self._shields[i].keep_held(*reading, float(obs["speed"][0]), envs[i].world.time)
                   for i, obs, reading in zip(slots, observations, readings, strict=True)]  # fmt: skip
        open_ = [k for k, action in enumerate(actions) if action is None]
        if both is None:
            q_values = self.agent.q_many([observations[k] for k in open_]) if open_ else []
        else:  # the shield reads the Q-network's own head: one forward pass gave both
            q_values = [both[k][0] for k in open_]
        for k, q in zip(open_, q_values, strict=True):
            actions[k] = self._shields[slots[k]].rank(q)
        return readings, [int(a) for a in actions]


def _read_truth(world: World, frames: int) -> float:
    """What a reading of the last ``frames`` frames estimates: where the lead was over them, from now."""
    if frames == 1:
        return world.distance
    ahead = [d - (world.ego_position - ego) for d, ego, _ in map(world.recent, range(1, frames))]
    return float(np.mean([*ahead, world.distance]))


class ClassicalOnActions:
    """The true-state constant-time-gap controller on the ACC's own discrete actions and period; each
    decision is also checked against the shield's rule on the true state (``unsafe_by_bound``)."""

    looks, frames = False, 1

    def __init__(self, config: ACCConfig, shield: ShieldConfig | None = None) -> None:
        self.policy = DiscreteClassicalACC(config.accelerations, period=config.decision_period)
        self.config, self.shield = config, shield or ShieldConfig()
        self.period = config.decision_period

    def reset(self, count: int) -> None:
        pass

    def decide(
        self, envs: Sequence[ACCEnv], slots: Sequence[int], records: Sequence[DriveRecord]
    ) -> list[int]:
        actions = []
        for i in slots:
            w = envs[i].world
            obs = {"speed": np.array([w.ego_speed]), "set_gap": np.array([envs[i].set_gap])}
            action = self.policy.act(obs, {"distance": w.distance, "lead_speed": w.lead_speed,
                                           "lead_accel": w.lead_accel})  # fmt: skip
            records[i].unsafe_by_bound += not self._safe(action, w.distance, w.ego_speed, w.lead_speed)
            actions.append(action)
        return actions

    def _safe(self, action: int, distance: float, speed: float, lead_speed: float) -> bool:
        """The shield's rule with the true distance and lead speed (no perception error)."""
        c = self.shield
        accel = np.array([self.config.accelerations[action]])
        closest, _ = worst_case_gaps(distance, speed, accel, lead_speed, c, self.config.decision_period)
        return bool(closest[0] >= c.margin)


def _start(env: ACCEnv, start: DriveStart) -> None:
    options = {"set_gap": start.set_gap, "start_time": start.start_time, "ego_speed": start.ego_speed,
               "initial_distance": initial_distance(start.gap, start.ego_speed)}  # fmt: skip
    env.reset(seed=start.seed, options=options)


def _hold(env: ACCEnv, accel: float, steps: int, record: DriveRecord) -> None:
    """One decision's physics steps, each watched: the closest approach, braking and jerk."""
    world, dt = env.world, env.world.dynamics.dt
    for _ in range(steps):
        before = world.ego_speed
        world.step(accel)
        if world.collided:  # bumpers touched: the ego's speed was set to the lead's, no braking of its own
            record.collided, record.min_distance, record.min_ttc = True, 0.0, 0.0
            return
        actual = (world.ego_speed - before) / dt
        record.hardest_braking = min(record.hardest_braking, actual)
        record.jerk += abs(actual - record.accel)
        record.accel = actual
        record.min_distance = min(record.min_distance, world.distance)
        closing = world.ego_speed - world.lead_speed
        if closing > CLOSING:
            record.min_ttc = min(record.min_ttc, world.distance / closing)


def _row(env: ACCEnv, record: DriveRecord) -> dict[str, float]:
    """A trace's row at a decision: the state, and what the ACC perceived (nan for the classical one)."""
    w, errors = env.world, record.perception_errors
    perceived = w.distance + errors[-1] if errors else math.nan
    return {"time": w.time, "distance": w.distance, "ego": w.ego_speed, "lead": w.lead_speed,
            "set_gap": env.set_gap, "perceived": perceived}  # fmt: skip


def run_drives(
    config: ACCConfig, driver: Driver, starts: Sequence[DriveStart], batch: int = BATCH, trace: bool = False
) -> list[DriveRecord]:
    """Every start driven for ``config.time_limit`` seconds (or to a collision), ``batch`` at a time, the
    driver asked every ``driver.period`` seconds."""
    config = replace(config, shield_frames=getattr(driver, "frames", 1))  # absent: the newest frame only
    envs = [ACCEnv(config) for _ in range(min(batch, len(starts)))]
    steps = round(driver.period / config.world.dynamics.dt)
    decisions = math.ceil(config.time_limit / driver.period - 1e-9)
    out: list[DriveRecord] = []
    for first in range(0, len(starts), batch):
        chunk = starts[first : first + batch]
        records = [DriveRecord(s, trace=[] if trace else None) for s in chunk]
        for env, start in zip(envs, chunk, strict=False):
            _start(env, start)
        driver.reset(len(chunk))
        live = list(range(len(chunk)))
        for _ in range(decisions):
            if not live:
                break
            actions = driver.decide(envs, live, records)
            for i, action in zip(live, actions, strict=True):
                env, record = envs[i], records[i]
                if record.trace is not None:
                    record.trace.append(_row(env, record))
                _hold(env, env.config.accelerations[action], steps, record)
                if driver.looks:
                    env.capture_frame()
            live = [i for i in live if not records[i].collided]
        for record in records:
            record.jerk /= config.time_limit
        out += records
    return out
