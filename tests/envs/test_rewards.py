"""Eq. (3)'s and eq. (4)'s terms as numbers, over the whole space of inputs and weights."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dqn_btom.envs import ACCAEnv, ACCAReward, ACCReward
from dqn_btom.world import Zone

WEIGHT = st.floats(0.0, 50.0)
ZONES = st.sampled_from(list(Zone))
ACC_WEIGHTS = st.builds(
    ACCReward,
    collision=WEIGHT,
    green=WEIGHT,
    yellow=WEIGHT,
    red=WEIGHT,
    speed=WEIGHT,
    alive=WEIGHT,
    gap_tracking=WEIGHT,
    gap_error_cap=st.floats(0.1, 5.0),
    comfort=WEIGHT,
    steady=WEIGHT,
    scale=st.floats(0.01, 3.0),
)


@settings(max_examples=300, deadline=None)
@given(
    r=ACC_WEIGHTS,
    zone=ZONES,
    collided=st.booleans(),
    speed=st.floats(0.0, 40.0),
    gap=st.floats(0.0, 30.0),
    set_gap=st.floats(0.5, 8.0),
    accel=st.one_of(st.just(0.0), st.floats(-3.5, 2.0)),
)
def test_each_eq3_term_is_its_weight_in_its_own_situation_and_zero_elsewhere(
    r, zone, collided, speed, gap, set_gap, accel
):
    terms = r.terms(zone, collided, speed, gap, set_gap, accel)
    s = r.scale
    assert terms["collision"] == pytest.approx(-s * r.collision if collided else 0.0)
    assert terms["green"] == pytest.approx(s * r.green if zone == Zone.GREEN else 0.0)
    assert terms["yellow"] == pytest.approx(s * r.yellow if zone == Zone.YELLOW else 0.0)
    assert terms["red"] == pytest.approx(-s * r.red if zone == Zone.RED else 0.0)
    if zone == Zone.FREE:  # free driving: no zone term at all
        assert terms["green"] == terms["yellow"] == terms["red"] == 0.0
    assert terms["speed"] == pytest.approx(s * r.speed * speed**2)
    assert terms["alive"] == pytest.approx(s * r.alive)
    error = abs(gap - set_gap)
    bonus = s * r.gap_tracking * max(r.gap_error_cap - error, 0.0)  # linear fall-off, never negative
    assert terms["gap_tracking"] == pytest.approx(bonus, abs=1e-9)
    assert terms["comfort"] == pytest.approx(-s * r.comfort * abs(accel))  # braking costs as accelerating
    assert terms["steady"] == pytest.approx(-s * r.steady if accel != 0 else 0.0)  # however hard
    names = {"collision", "green", "yellow", "red", "speed", "alive", "gap_tracking", "comfort", "steady"}
    assert set(terms) == names


@settings(max_examples=50, deadline=None)
@given(
    r=ACC_WEIGHTS,
    steps=st.lists(
        st.tuples(ZONES, st.booleans(), st.floats(0, 40), st.floats(0, 30), st.floats(-3.5, 2.0)), min_size=1
    ),
)
def test_the_batched_terms_are_the_single_step_terms_row_by_row(r, steps):
    zone, collided, speed, gap, accel = (np.array(column) for column in zip(*steps, strict=True))
    batch = r.batch_terms(zone, collided, speed, gap, 2.5, accel)
    for i, (z, c, v, g, a) in enumerate(steps):
        for name, value in r.terms(Zone(z), c, v, g, 2.5, a).items():
            assert batch[name][i] == pytest.approx(value)


def test_the_tracking_bonus_is_largest_on_the_set_gap_and_gone_past_the_cap():
    r = ACCReward(gap_tracking=3.0, gap_error_cap=2.0)
    bonus = [r.terms(Zone.GREEN, False, 8.0, gap, 3.0)["gap_tracking"] for gap in (3.0, 3.5, 4.0, 5.0, 6.0)]
    assert bonus == pytest.approx([6.0, 4.5, 3.0, 0.0, 0.0])


ACCA_WEIGHTS = st.builds(
    ACCAReward,
    collision=WEIGHT,
    disagreement=WEIGHT,
    accepted=WEIGHT,
    speed=WEIGHT,
    alive=WEIGHT,
    scale=st.floats(0.01, 3.0),
)


@settings(max_examples=300, deadline=None)
@given(
    r=ACCA_WEIGHTS,
    intervened=st.booleans(),
    driver_zones=st.sets(ZONES),
    revealed=st.one_of(st.none(), st.floats(0.3, 9.0)),
    collided=st.booleans(),
    mean_speed=st.floats(0.0, 40.0),
    set_gap=st.floats(1.2, 7.0),
    gap_now=st.floats(0.3, 9.0),
)
def test_each_eq4_term_is_its_weight_in_its_own_situation_and_zero_elsewhere(
    r, intervened, driver_zones, revealed, collided, mean_speed, set_gap, gap_now
):
    terms = r.terms(
        intervened=intervened,
        driver_zones=driver_zones,
        revealed_gap=revealed,
        collided=collided,
        mean_speed=mean_speed,
        set_gap=set_gap,
        gap_now=gap_now,
    )
    s = r.scale
    drove_in_yellow_or_green = intervened and bool(driver_zones & {Zone.YELLOW, Zone.GREEN})
    reference = gap_now if revealed is None else revealed  # where the driver left it
    expected = -s * r.disagreement * abs(set_gap - reference) if drove_in_yellow_or_green else 0.0
    assert terms["disagreement"] == pytest.approx(expected, abs=1e-9)
    assert terms["collision"] == pytest.approx(-s * r.collision if collided else 0.0)
    assert terms["accepted"] == pytest.approx(0.0 if intervened else s * r.accepted)
    assert terms["speed"] == pytest.approx(s * r.speed * mean_speed)
    assert terms["alive"] == pytest.approx(s * r.alive)
    assert set(terms) == {"collision", "disagreement", "accepted", "speed", "alive"}


def test_the_disagreement_is_the_weighted_distance_to_the_revealed_gap_exactly():
    r = ACCAReward(disagreement=2.0, scale=0.5)
    common = {"intervened": True, "collided": False, "mean_speed": 8.0, "set_gap": 5.0, "gap_now": 1.5}
    assert r.terms(**common, driver_zones={Zone.GREEN}, revealed_gap=3.2)["disagreement"] == pytest.approx(
        -1.8
    )
    assert r.terms(**common, driver_zones={Zone.RED, Zone.YELLOW}, revealed_gap=None)[
        "disagreement"
    ] == pytest.approx(-3.5)  # no release in the interval: the gap it ended at
    assert r.terms(**common, driver_zones={Zone.RED}, revealed_gap=3.2)["disagreement"] == 0.0


class FullThrottle:
    """An ACC that never brakes: it must end the episode in a collision."""

    def reset(self) -> None:
        pass

    def acceleration(self, acc_env) -> float:
        return acc_env.world.dynamics.accel_max


def test_an_acca_collision_terminates_with_the_weighted_collision_term():
    env = ACCAEnv(
        {"driver": {"name": "passive", "tolerance": 100.0}, "reward": {"collision": 50.0, "scale": 0.5}}
    )
    env.reset(seed=0)
    env.acc = FullThrottle()
    _, reward, terminated, truncated, info = env.step(2)
    assert terminated and not truncated and info["collision"]
    assert info["reward_terms"]["collision"] == -25.0
    assert reward == pytest.approx(sum(info["reward_terms"].values()))


@pytest.mark.parametrize(("reward", "where"), [(ACCReward, "reward"), (ACCAReward, "acca.reward")])
@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_a_negative_or_non_finite_weight_is_refused_in_the_python_api(reward, where, bad):
    why = "must be >= 0" if bad < 0 else "must be finite"
    with pytest.raises(ValueError, match=f"^{re.escape(where)}.alive {why}, got {bad}$"):
        reward(alive=bad)


def test_an_interval_is_scored_by_the_gap_the_driver_handed_back_at_else_by_the_gap_at_its_end():
    reward = ACCAReward()
    outcome = {"intervened": True, "driver_zones": {Zone.GREEN}, "revealed_gap": 3.0, "collision": False,
               "mean_speed": 10.0}  # fmt: skip
    handed_back = reward.interval_terms(outcome, set_gap=5.0, gap_now=4.5)
    assert handed_back["disagreement"] == pytest.approx(-2.0)  # |5.0 - 3.0|, the revealed preference
    gave_up = reward.interval_terms({**outcome, "revealed_gap": None}, set_gap=5.0, gap_now=4.5)
    assert gave_up["disagreement"] == pytest.approx(-0.5)  # |5.0 - 4.5|: the gap where it ended
    assert handed_back["accepted"] == gave_up["accepted"] == 0.0
