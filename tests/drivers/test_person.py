"""A person's keys as the driver (dqn_btom/drivers/person.py): the observer sees from them exactly the
evidence it sees from a simulated driver's checks and releases."""

import math

import numpy as np
import pytest

from dqn_btom.drivers import DriverModel, load_driver
from dqn_btom.drivers.belief import BeliefConfig, BeliefFilter, InversePlanner
from dqn_btom.drivers.model import ACCELERATE, BRAKE, NONE
from dqn_btom.drivers.person import Person, PersonConfig
from dqn_btom.world import load_weather

RNG = np.random.default_rng(0)


def _observer() -> InversePlanner:
    model = DriverModel(load_driver("conservative"), load_weather("clear_noon"))
    return InversePlanner(model, BeliefFilter(BeliefConfig()))


def test_a_press_is_an_intervention_and_the_release_reveals_the_gap_as_a_simulated_drivers_would():
    person, twin = Person(PersonConfig(), _observer()), _observer()
    assert person.tick(0.05, 3.0, RNG).intervention is None and not person.in_control
    person.press("brake")
    tick = person.tick(0.10, 3.0, RNG)
    assert tick.intervention == BRAKE and person.in_control and person.direction == BRAKE
    twin.observe_action(3.0, BRAKE)
    assert person.acceleration(20.0, 10.0, 10.0) == PersonConfig().brake
    assert person.tick(0.15, 3.2, RNG).intervention is None  # still held: one intervention
    person.release()
    tick = person.tick(0.20, 3.4, RNG)
    assert tick.revealed_gap == 3.4 and not person.in_control
    twin.observe_release(3.4)
    np.testing.assert_array_equal(person.observer.belief.log_belief, twin.belief.log_belief)


def test_switching_keys_is_a_new_intervention_and_drives_the_other_way():
    person = Person(PersonConfig(accelerate=1.2), _observer())
    person.press("brake")
    person.tick(0.05, 2.0, RNG)
    person.press("accelerate")
    tick = person.tick(0.10, 2.0, RNG)
    assert tick.intervention == ACCELERATE
    assert person.acceleration(20.0, 10.0, 10.0) == 1.2


def test_every_check_interval_without_a_key_is_a_quiet_check():
    person, twin = Person(PersonConfig(check_interval=1.0), _observer()), _observer()
    for step in range(1, 61):  # 3 s at dt = 0.05: quiet checks at 1, 2 and 3 s
        person.tick(step * 0.05, 2.5, RNG)
    for _ in range(3):
        twin.observe_action(2.5, NONE)
    np.testing.assert_allclose(person.observer.belief.log_belief, twin.belief.log_belief)
    assert not np.allclose(twin.belief.log_belief, _observer().belief.log_belief)  # evidence it was


def test_a_person_has_no_known_preference_and_refuses_what_is_not_a_key():
    person = Person(PersonConfig(), _observer())
    assert math.isnan(person.preferred_gap)
    with pytest.raises(ValueError, match="key must be one of brake, accelerate, got 'horn'"):
        person.press("horn")


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"brake": 1.0}, "brake must be < 0"),
        ({"accelerate": float("nan")}, "finite"),
        ({"check_interval": 0.0}, "check_interval must be positive"),
    ],
)
def test_the_persons_config_refuses_what_cannot_drive(keys, message):
    with pytest.raises(ValueError, match=message):
        PersonConfig(**keys)
