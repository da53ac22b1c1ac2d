"""The driver population: draws within its ranges, reproducible by seed, held-out drivers never trained
on, and bad ranges refused in one line before anything is drawn."""

import math
from dataclasses import replace

import pytest

from dqn_btom.drivers.population import DRAWN, DriverPopulation, load_drivers
from dqn_btom.world import load_weather

POPULATION = DriverPopulation()


def test_every_pool_driver_lies_within_the_ranges_and_the_ranges_are_used():
    pool = POPULATION.pool_drivers()
    for key in DRAWN:
        low, high = getattr(POPULATION, key)
        values = [getattr(d, key) for d in pool]
        assert all(low <= v <= high for v in values)
        assert max(values) - min(values) > 0.8 * (high - low)  # 200 uniform draws fill the range


def test_the_pool_is_fixed_by_the_seed():
    assert POPULATION.pool_drivers() == DriverPopulation().pool_drivers()
    other = replace(POPULATION, seed=POPULATION.seed + 1).pool_drivers()
    assert [d.preferred_gap for d in other] != [d.preferred_gap for d in POPULATION.pool_drivers()]


def test_held_out_drivers_are_never_training_drivers_and_cover_the_edges():
    held, training = POPULATION.held_out_drivers(), POPULATION.training_drivers()
    assert len(held) == POPULATION.held_out
    assert len(held) + len(training) == POPULATION.pool + len(POPULATION.anchors())
    assert not {d.name for d in held} & {d.name for d in training}
    assert not set(map(repr, held)) & set(map(repr, training))
    names = {d.name for d in held}
    assert {"aggressive", "conservative"} <= names  # both paper presets
    assert min(d.preferred_gap for d in held) <= 1.2  # at or below the legal floor
    assert max(d.preferred_gap for d in held) >= 6.8  # near the 7 s ceiling
    wet = load_weather("wet_sunset")
    assert any(d.visibility_offset * (1 - wet.visibility) < 0 and not d.weather_offsets for d in held)


def test_the_observer_assumes_the_middle_of_every_range():
    nominal = POPULATION.nominal()
    for key in DRAWN:
        assert getattr(nominal, key) == pytest.approx(sum(getattr(POPULATION, key)) / 2)


def test_a_driver_option_with_a_population_key_is_a_population_and_without_one_a_driver():
    population = load_drivers({"population": {"preferred_gap": [2.0, 3.0]}, "check_interval": 2.0})
    assert isinstance(population, DriverPopulation)
    assert population.preferred_gap == (2.0, 3.0)
    assert population.tolerance == POPULATION.tolerance  # the other ranges keep their defaults
    assert all(d.check_interval == 2.0 for d in population.training_drivers())  # the base driver's keys
    assert load_drivers("population") == POPULATION  # the shipped preset is the code's default
    assert load_drivers("aggressive").name == "aggressive"


@pytest.mark.parametrize(
    ("population", "message"),
    [
        ({"preferred_gap": [4.0, 2.0]}, "preferred_gap is reversed"),
        ({"tolerance": [0.0, 0.5]}, "tolerance must stay > 0"),
        ({"tolerance": [-0.5, -0.1]}, "tolerance must stay > 0"),
        ({"preferred_gap": [1.0, math.nan]}, "finite"),
        ({"rationality": [math.inf, math.inf]}, "finite"),
        ({"preferred_gap": [1.0]}, "expected 2 values"),
        ({"held_out": 300}, "held_out must lie in"),
        ({"held_out": 2}, "held_out must lie in"),
        ({"pool": 0}, "pool must be >= 1"),
        ({"tolerence": [0.4, 0.8]}, "unknown key"),
    ],
)
def test_a_bad_population_fails_in_one_line(population, message):
    with pytest.raises((ValueError, TypeError), match=message) as error:
        load_drivers({"population": population})
    assert "\n" not in str(error.value)
