import math
from dataclasses import replace

import pytest

from dqn_btom.controllers import DiscreteClassicalACC
from dqn_btom.envs import ACCAEnv, ACCConfig
from dqn_btom.envs.acca import DECREASE
from dqn_btom.pipeline.evaluate import (
    MOVING_LEADS,
    SAFETY_LEADS,
    TRACKING_SET_GAPS,
    acc_metrics,
    acca_metrics,
    evaluate_policy,
    lead_safety,
    moving_lead_tracking,
    set_gap_tracking,
    tracking_score,
)


def test_table1_fields_from_intervals():
    steps = [
        {"success": s, "set_gap": g, "interventions": n, "collision": False}
        for s, g, n in [(True, 1.2, 0), (True, 1.4, 0), (False, 2.6, 2), (False, 2.4, 1)]
    ]
    m = acca_metrics(steps, interval=10.0)
    assert m["success_rate"] == 0.5 and m["fail_rate"] == 0.5 and m["mean_set_gap"] == pytest.approx(1.9)
    assert m["mean_gap_success"] == pytest.approx(1.3) and m["mean_gap_failure"] == pytest.approx(2.5)
    assert m["gap_difference"] == pytest.approx(1.2)
    assert m["interventions_per_minute"] == pytest.approx(3 / (40 / 60))
    assert math.isnan(acca_metrics(steps[2:], 10.0)["mean_gap_success"])  # no success: undefined, not 0


def test_acc_metrics_count_zones_and_gap_error():
    steps = [
        {"gap": 2.0, "set_gap": 2.0, "zone": "green", "collision": False},
        {"gap": 0.8, "set_gap": 2.0, "zone": "red", "collision": True},
    ]
    m = acc_metrics(steps, episodes=1)
    assert m["collision_rate"] == 1.0 and m["time_in_red"] == 0.5 and m["time_in_green"] == 0.5
    assert m["rms_gap_error"] == pytest.approx(math.sqrt(1.2**2 / 2))


def test_an_acca_evaluation_is_one_continuing_run():
    env = ACCAEnv({"driver": "aggressive", "max_steps": 3})
    m = evaluate_policy(env, lambda obs, info: DECREASE, episodes=2, seed=0)
    assert m["episodes"] == 2
    assert env.set_gap == pytest.approx(5.0 - 6 * 0.2)  # the second episode went on from the first's gap


# ------------------------------------------------------------------------------ the learned ACC's protocols
def classical() -> tuple[ACCConfig, DiscreteClassicalACC]:
    config = ACCConfig(initial_gap_range=(1.2, 7.0))
    return config, DiscreteClassicalACC(config.accelerations, period=config.decision_period)


def test_set_gap_tracking_tells_a_controller_that_holds_the_gap_from_one_that_holds_its_speed():
    config, policy = classical()
    held = set_gap_tracking(config, policy.act)
    keep_speed = set_gap_tracking(config, lambda obs, info: config.accelerations.index(0.0))
    assert [r["set_gap"] for r in held["rows"]] == list(TRACKING_SET_GAPS)
    assert [r["starts"] for r in held["rows"]][:3] == [[2.2], [3.0], [4.0, 2.0]]  # one step either side
    for row in held["rows"][:4]:  # measured: 0.04-0.08 s up to 4.4 s
        assert row["error"] < 0.15 and abs(row["held"] - row["set_gap"]) < 0.15
    for row in keep_speed["rows"]:  # it stays where it started, a step of 1 s away
        assert row["error"] == pytest.approx(1.0, abs=0.02)
    assert not any(r["collision"] for r in held["rows"])


def test_behind_stop_and_go_only_the_moving_time_counts_and_a_speed_keeper_is_told_from_the_classical():
    config, policy = classical()
    behind = moving_lead_tracking(config, policy.act)
    assert set(behind) == set(MOVING_LEADS)
    stop_and_go = replace(config, world=replace(config.world, lead="stop_and_go"))
    everything = set_gap_tracking(stop_and_go, policy.act)
    # standing behind the stopped lead the time gap grows without bound: counted, it swamps the error
    assert behind["stop_and_go"]["mean_error"] < 1.0 < everything["mean_error"]
    keep_speed = moving_lead_tracking(config, lambda obs, info: config.accelerations.index(0.0))
    assert keep_speed["sinusoidal"]["mean_error"] > behind["sinusoidal"]["mean_error"] + 0.3
    assert not any(r["collision"] for lead in MOVING_LEADS for r in behind[lead]["rows"])


def test_a_handback_start_closes_in_below_the_floor_and_a_too_eager_acc_overshoots_it():
    config, policy = classical()
    rows = set_gap_tracking(config, policy.act, (1.2, 3.0), handback=(0.9, 1.5))["rows"]
    assert [r["starts"] for r in rows] == [[2.2, 0.9], [4.0, 2.0]]  # only where g - 1 s is below the floor
    assert rows[0]["error"] < 0.15  # measured: 0.05 s

    def panic(obs, info):  # brakes as hard as it can whenever it is below the set gap
        return 0 if info["gap"] < info["set_gap"] else policy.act(obs, info)

    overshoot = set_gap_tracking(config, panic, (1.2,), handback=(0.9, 1.5))["rows"][0]  # measured: 0.23 s
    assert overshoot["error"] > rows[0]["error"] + 0.1


def test_a_drive_cut_short_by_a_collision_has_no_held_gap_and_scores_worst():
    config, policy = classical()
    throttle = len(config.accelerations) - 1
    crashed = set_gap_tracking(config, lambda obs, info: throttle)
    assert all(r["collision"] for r in crashed["rows"])
    assert math.isinf(crashed["rows"][0]["error"])
    assert tracking_score(config, lambda obs, info: throttle) < -10
    assert tracking_score(config, policy.act) > -0.5


def test_lead_safety_counts_collisions_behind_each_braking_lead():
    config, policy = classical()
    safe = lead_safety(config, policy.act, episodes=4, seed=0)
    assert set(safe) == set(SAFETY_LEADS)
    assert all(m["collision_rate"] == 0.0 for m in safe.values())  # the override brakes for any lead
    keep_speed = lead_safety(config, lambda obs, info: config.accelerations.index(0.0), episodes=4, seed=0)
    assert keep_speed["constant"]["collision_rate"] == 0.0
    assert keep_speed["follow_leading_vehicle"]["collision_rate"] == 1.0  # it drives into the stopped lead


def test_the_driving_protocols_drive_without_the_training_augmentations():
    """However the ACC trained (lit brake lights, leads at other speeds and times of their profile, set
    gaps at the floor, starts near the set gap): a policy that acts on every pixel drives the protocols
    alike."""
    by_pixels = lambda obs, info: int(obs["image"].sum()) % 10  # noqa: E731
    augmented = {
        "brake_light_share": 1.0,
        "lead_speed_range": (6.0, 11.0),
        "lead_start_range": (0.0, 20.0),
        "floor_share": 1.0,
        "near_set_share": 1.0,
    }
    runs = []
    for keys in ({}, augmented):
        config = ACCConfig(initial_gap_range=(1.0, 4.0), **keys)
        tracking = set_gap_tracking(config, by_pixels, set_gaps=(2.0,))
        runs.append((tracking, lead_safety(config, by_pixels, episodes=2)))
    assert runs[0] == runs[1]
