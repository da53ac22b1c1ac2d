"""The campaign's counting: the bound on a rate, the starts, every physics step watched, the perception
error recorded against the truth."""

import math
from dataclasses import replace

import numpy as np
import pytest

from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc import BRAKE_LIGHT_TARGET
from dqn_btom.pipeline.safety import (
    ClassicalOnActions,
    DriveStart,
    ShieldedLearnedACC,
    admissible,
    draw_starts,
    initial_distance,
    run_drives,
)
from dqn_btom.pipeline.safety_summary import summarise, upper_bound
from dqn_btom.world import load_lead_profile


def _config(lead: str = "constant", **changes) -> ACCConfig:
    base = ACCConfig()
    return replace(base, world=replace(base.world, lead=lead), time_limit=12.0, max_steps=12, **changes)


def test_starts_put_half_the_set_gaps_at_the_floor_and_follow_the_lead_from_its_profiles_start():
    config, lead = _config(), load_lead_profile("stop_and_go")
    starts = draw_starts(config, lead, 400, seed=3)
    assert starts == draw_starts(config, lead, 400, seed=3) and starts != draw_starts(
        config, lead, 400, seed=4
    )
    at_floor = np.mean([s.set_gap == config.set_gap_range[0] for s in starts])
    assert 0.4 < at_floor < 0.6
    assert {s.start_time for s in starts} == {0.0}
    assert all(config.set_gap_range[0] <= s.gap <= config.set_gap_range[1] for s in starts)
    assert all(0.9 * 8.0 <= s.ego_speed <= 1.1 * 8.0 for s in starts)


def test_every_start_leaves_room_to_stop_behind_the_lead_braking_at_its_hardest():
    config, lead = _config(), load_lead_profile("hard_braking")  # 5 m/s^2, harder than the ego's 3.5
    starts = draw_starts(config, lead, 300, seed=1)
    for s in starts:
        lead_speed = lead.target_speed(s.start_time)
        assert admissible(initial_distance(s.gap, s.ego_speed), s.ego_speed, lead_speed, lead, config)
    # at 12 m/s the worst case needs about 1.5 s: the shortest gaps are refused there
    assert min(s.gap for s in starts) > 1.3
    assert not admissible(12.0 * 1.2, 12.0, 12.0, lead, config)


def test_the_classical_controller_follows_a_constant_lead_without_coming_close():
    config = _config()
    records = run_drives(
        config, ClassicalOnActions(config), draw_starts(config, load_lead_profile("constant"), 8, 0)
    )
    summary = summarise(records)
    assert summary["collisions"] == 0 and summary["collision_rate_upper95"] == pytest.approx(
        upper_bound(0, 8)
    )
    assert summary["min_distance"] > 2.0 and summary["hardest_braking"] >= -3.5 - 1e-9


def test_the_classical_controllers_decisions_are_checked_against_the_shields_rule_on_the_true_state():
    # roomy following behind a constant lead is safe by the rule; 1.2 s at 12 m/s behind hard_braking,
    # which stops at 5 m/s^2, is not once it brakes (the rule assumes 3 m/s^2, read from the true speed)
    roomy = DriveStart(set_gap=3.0, gap=3.0, ego_speed=8.0, start_time=0.0, seed=0)
    config = _config()
    (record,) = run_drives(config, ClassicalOnActions(config), [roomy])
    assert record.unsafe_by_bound == 0
    config = _config("hard_braking")
    tight = DriveStart(set_gap=1.2, gap=1.2, ego_speed=12.0, start_time=9.0, seed=0)
    (record,) = run_drives(config, ClassicalOnActions(config), [tight])
    assert record.unsafe_by_bound > 0
    assert summarise([record])["unsafe_by_bound_per_drive"] == record.unsafe_by_bound


class _Accelerates:
    """A learned ACC that always wants the hardest acceleration and perceives the lead 25 m ahead."""

    aux_outputs = len(ACCEnv.AUX_TARGETS)

    def q_and_aux_many(self, observations):
        aux = np.zeros(len(ACCEnv.AUX_TARGETS))
        aux[ACCEnv.AUX_TARGETS.index("distance_50m")] = 0.5
        return [(np.arange(10, dtype=float), aux) for _ in observations]  # the last action ranks first


def test_each_physics_step_is_watched_and_the_perceived_distance_is_recorded_against_the_true_one():
    config = _config("hard_braking")
    start = DriveStart(set_gap=1.2, gap=1.2, ego_speed=12.0, start_time=9.0, seed=0)
    (record,) = run_drives(config, _Unshielded(config), [start], trace=True)
    assert record.collided and record.min_distance <= 0.0 and record.min_ttc < 1.0
    # the trace is read at decisions; the closest approach between them is lower still
    assert record.min_distance < min(row["distance"] for row in record.trace)
    (shielded,) = run_drives(config, ShieldedLearnedACC(_Accelerates(), config), [start], trace=True)
    for row, error in zip(shielded.trace, shielded.perception_errors, strict=True):
        assert error == pytest.approx(25.0 - row["distance"])
    # a lead perceived at a steady 25 m, never braking: the shield cannot save an ACC it is lied to about,
    # and every braking frame counts as a missed brake light
    assert shielded.collided
    assert shielded.braking_frames > 0 and shielded.lights_missed == shielded.braking_frames
    assert shielded.lights_read_dark == shielded.braking_frames  # its head reads 0: surely dark
    assert shielded.lights_false == 0


class _Unshielded:
    """The hardest acceleration at every decision, no shield."""

    looks = True

    def __init__(self, config):
        self.action = int(np.argmax(config.accelerations))
        self.period = config.decision_period

    def reset(self, count):
        pass

    def decide(self, envs, slots, records):
        return [self.action for _ in slots]


def test_every_physics_step_of_a_hold_counts_as_it_would_one_step_at_a_time():
    from dqn_btom.pipeline.safety import DriveRecord, _hold

    config = _config("stop_and_go")
    held, stepped = ACCEnv(config), ACCEnv(config)
    for env in (held, stepped):
        env.reset(seed=3, options={"set_gap": 1.2, "ego_speed": 9.0, "initial_distance": 30.0})
    record = DriveRecord(DriveStart(1.2, 2.0, 9.0, 0.0, 3))
    want = {"hardest": 0.0, "jerk": 0.0, "last": 0.0, "closest": math.inf, "ttc": math.inf}
    w, dt = stepped.world, stepped.world.dynamics.dt
    for accel in [1.0, 0.0, -1.0, 0.5, -3.5, 2.0, 0.0, -2.0]:  # the lead cruises its first 8 s
        _hold(held, accel, 20, record)
        for _ in range(20):
            before = w.ego_speed
            w.step(accel)
            actual = (w.ego_speed - before) / dt
            want["hardest"] = min(want["hardest"], actual)
            want["jerk"] += abs(actual - want["last"])
            want["last"] = actual
            want["closest"] = min(want["closest"], w.distance)
            if w.ego_speed - w.lead_speed > 0.05:
                want["ttc"] = min(want["ttc"], w.distance / (w.ego_speed - w.lead_speed))
    got = (record.hardest_braking, record.jerk, record.accel, record.min_distance, record.min_ttc)
    assert got == tuple(want.values())  # exactly: the same arithmetic in the same order
    assert want["hardest"] < -1.0 and math.isfinite(want["ttc"]) and not record.collided


def test_a_drive_that_collided_stops_and_its_jerk_is_per_second_of_driving():
    config = _config("hard_braking")
    start = DriveStart(set_gap=1.2, gap=1.2, ego_speed=12.0, start_time=9.0, seed=0)
    (record,) = run_drives(config, _Unshielded(config), [start])
    assert record.collided and len(record.perception_errors) == 0
    assert math.isfinite(record.jerk) and record.jerk > 0


def test_the_error_a_decision_is_judged_against_is_the_one_its_shield_assumed_there():
    config = _config("constant")
    start = DriveStart(set_gap=1.2, gap=3.0, ego_speed=8.0, start_time=0.0, seed=0)
    loose = lambda distance: 500.0  # noqa: E731  (a perception measured to be off by up to 500 m)
    (record,) = run_drives(config, ShieldedLearnedACC(_Accelerates(), config, error=loose), [start])
    assert record.assumed_errors == [500.0] * len(record.perception_errors)
    assert summarise([record])["perception"]["beyond_bound"] == 0.0
    (strict,) = run_drives(config, ShieldedLearnedACC(_Accelerates(), config), [start])
    assert strict.assumed_errors[0] == pytest.approx(0.3 + 0.2 * 10.0)  # the configured model at 25 m
    assert summarise([strict])["perception"]["beyond_bound"] > 0.5  # the lead falls far behind 25 m


def test_a_reading_of_several_frames_is_scored_against_where_the_lead_was_over_them():
    from dqn_btom.pipeline.safety import _read_truth
    from dqn_btom.world import World

    world = World()
    world.remember(3)
    world.reset(ego_speed=10.0, initial_distance=20.0)  # the lead at its profile's speed
    for _ in range(5):
        world.step(1.0)
    ahead = [world.recent(b)[0] - (world.ego_position - world.recent(b)[1]) for b in (1, 2, 3)]
    assert _read_truth(world, 4) == pytest.approx((sum(ahead) + world.distance) / 4)
    assert _read_truth(world, 1) == world.distance


def test_the_drives_do_not_depend_on_how_they_are_batched():
    config = _config()
    starts = draw_starts(config, load_lead_profile("constant"), 9, 2)
    alone = [run_drives(config, ClassicalOnActions(config), [s])[0] for s in starts]
    together = run_drives(config, ClassicalOnActions(config), starts, batch=4)
    assert [(r.min_distance, r.jerk) for r in together] == [(r.min_distance, r.jerk) for r in alone]


class _OwnPerception:
    """An ACC whose shield reads a perception of its own (the true distance and brake lights) and whose
    Q-network prefers accelerating while slow, holding while fast; it counts the frames the Q-network
    reads."""

    aux_outputs = len(ACCEnv.AUX_TARGETS)

    def __init__(self):
        self.q_frames = 0

    def q_many(self, observations):
        self.q_frames += len(observations)
        return [
            np.arange(10.0) if obs["speed"][0] < 9.0 else -np.abs(np.arange(10.0) - 5) for obs in observations
        ]

    def aux_many(self, observations):
        out = []
        for obs in observations:
            aux = np.zeros(len(ACCEnv.AUX_TARGETS))
            aux[ACCEnv.AUX_TARGETS.index("distance_50m")] = obs["distance"] / 50.0
            aux[ACCEnv.AUX_TARGETS.index("brake_lights")] = BRAKE_LIGHT_TARGET * obs["braking"]
            out.append(aux)
        return out

    def q_and_aux_many(self, observations):
        return list(zip(self.q_many(observations), self.aux_many(observations), strict=True))


class _HeadOnly:
    """The same ACC read through one forward pass, as an ACC whose shield reads the Q-network's head."""

    aux_outputs = len(ACCEnv.AUX_TARGETS)

    def __init__(self, agent):
        self.q_and_aux_many = agent.q_and_aux_many


def test_between_decisions_the_q_network_reads_only_the_frames_where_the_held_action_became_unsafe(
    monkeypatch,
):
    config = _config("stop_and_go", set_gap_range=(1.2, 3.0))
    # the fake perception reads the truth from the observation the env gives
    original = ACCEnv.observation
    truth = {"distance": lambda w: w.distance, "braking": lambda w: w.lead_braking}
    monkeypatch.setattr(
        ACCEnv, "observation", lambda env: {**original(env), **{k: f(env.world) for k, f in truth.items()}}
    )
    starts = draw_starts(config, load_lead_profile("stop_and_go"), 6, 5)
    lazy = _OwnPerception()
    records = run_drives(config, ShieldedLearnedACC(lazy, config), starts)
    eager = _OwnPerception()
    again = run_drives(config, ShieldedLearnedACC(_HeadOnly(eager), config), starts)
    assert [(r.interventions, r.min_distance, r.jerk, r.collided) for r in records] == [
        (r.interventions, r.min_distance, r.jerk, r.collided) for r in again
    ]
    checks = eager.q_frames  # every check of every drive read its frame once
    assert not any(r.collided for r in records)
    assert checks == 6 * 24 and sum(r.interventions for r in records) > 0
    assert 6 * 12 <= lazy.q_frames < checks  # every decision, and only some checks between them
