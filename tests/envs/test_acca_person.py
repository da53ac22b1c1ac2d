"""The ACCA env one physics step at a time, and a person at its wheel (issue 45's seam)."""

import math

import numpy as np
import pytest

from dqn_btom.controllers import KEEP
from dqn_btom.drivers.person import PersonConfig
from dqn_btom.envs.acca import ACCAEnv


def test_an_interval_driven_step_by_step_is_the_step():
    whole, stepped = ACCAEnv({"driver": "aggressive"}), ACCAEnv({"driver": "aggressive"})
    whole.reset(seed=3)
    stepped.reset(seed=3)
    for action in (0, 1, 2, 1, 1):
        expected = whole.step(action)
        stepped.begin_interval(action)
        ticks = 0
        while not stepped.interval_over:
            stepped.advance()
            ticks += 1
        got = stepped.end_interval()
        assert ticks == 200 or got[2]  # 10 s at dt = 0.05, unless it collided
        np.testing.assert_array_equal(got[0]["image"], expected[0]["image"])
        assert got[1:4] == expected[1:4]
        assert {k: v for k, v in got[4].items() if k != "reward_terms"} == {
            k: v for k, v in expected[4].items() if k != "reward_terms"
        }


def test_a_seated_person_drives_while_a_key_is_held_and_is_nobody_the_car_knows():
    env = ACCAEnv({"driver": "population", "episodes_per_driver": 1})
    env.reset(seed=0)
    person = env.seat_person(PersonConfig(brake=-2.0))
    person.press("brake")
    _, _, _, _, info = env.step(KEEP)
    assert info["intervened"] and info["direction"] == "brake" and info["interventions"] == 1
    assert info["driver"] == "person" and math.isnan(info["preferred_gap"])
    person.release()
    _, _, _, _, info = env.step(KEEP)
    assert info["revealed_gap"] is not None
    for _ in range(3):  # a population env draws its next driver every episode, but not over a person
        env.reset()
        assert env.takeover is person


def test_no_person_sits_where_the_set_action_goes_to_the_drivers_true_gap():
    env = ACCAEnv({"set_to": "truth"})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="a person's is unknown"):
        env.seat_person(PersonConfig())
