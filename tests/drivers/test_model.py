import numpy as np
import pytest

from dqn_btom import presets
from dqn_btom.drivers import ACCELERATE, BRAKE, NONE, DriverModel, load_driver
from dqn_btom.world import load_weather

CLEAR, WET = load_weather("clear_noon"), load_weather("wet_sunset")


def test_presets_follow_design_md():
    assert {"conservative", "aggressive"} <= set(presets.available("driver"))
    conservative, aggressive = (
        DriverModel(load_driver("conservative"), CLEAR),
        DriverModel(load_driver("aggressive"), CLEAR),
    )
    assert conservative.preferred_gap == pytest.approx(4.3)
    assert aggressive.preferred_gap < 1.0  # inside the red zone
    assert DriverModel(load_driver("conservative"), WET).preferred_gap > conservative.preferred_gap


def test_a_user_driver_from_config_lengthens_its_gap_when_wet():
    mine = load_driver({"name": "mine", "preferred_gap": 2.6, "weather_offsets": {"wet_sunset": 0.8}})
    assert DriverModel(mine, CLEAR).preferred_gap == pytest.approx(2.6)
    assert DriverModel(mine, WET).preferred_gap == pytest.approx(3.4)
    tuned = load_driver("aggressive", tolerance=0.3)
    assert tuned.tolerance == 0.3 and tuned.name == "aggressive"


def test_perception_gets_noisier_as_visibility_drops():
    driver = load_driver("conservative")
    clear, wet = DriverModel(driver, CLEAR), DriverModel(driver, WET)
    assert wet.sigma > clear.sigma > 0
    rng = np.random.default_rng(0)
    spread = lambda m: np.std([np.log(m.perceive(3.0, rng) / 3.0) for _ in range(4000)])  # noqa: E731
    assert spread(clear) == pytest.approx(clear.sigma, rel=0.1)
    assert spread(wet) == pytest.approx(wet.sigma, rel=0.1)


def test_the_driver_brakes_when_too_close_accelerates_when_too_far_and_rests_in_between():
    model = DriverModel(load_driver("conservative"), CLEAR)
    theta = model.preferred_gap
    p = model.choice_probabilities(np.array([theta - 2.0, theta, theta + 2.0]), theta)
    assert p[0].argmax() == BRAKE and p[1].argmax() == NONE and p[2].argmax() == ACCELERATE
    np.testing.assert_allclose(p.sum(axis=-1), 1.0)
    assert p[1, NONE] > 0.99


def test_lower_rationality_means_noisier_choices():
    sharp = DriverModel(load_driver("conservative"), CLEAR)
    loose = DriverModel(load_driver("conservative", rationality=2.0), CLEAR)
    gap = sharp.preferred_gap - 1.0  # just outside the tolerance
    assert (
        loose.choice_probabilities(gap, sharp.preferred_gap)[BRAKE]
        < sharp.choice_probabilities(gap, sharp.preferred_gap)[BRAKE]
    )


def test_generation_and_inference_use_the_same_model():
    """Sampled decisions match the likelihood the observer scores them with."""
    model = DriverModel(load_driver("conservative"), WET)
    rng = np.random.default_rng(1)
    gap = model.preferred_gap - 0.6  # at the tolerance edge: every action has real probability
    counts = np.bincount([model.decide(gap, rng) for _ in range(20_000)], minlength=3) / 20_000
    likelihood = model.action_likelihood(gap, np.array([model.preferred_gap]))[0]
    np.testing.assert_allclose(counts, likelihood, atol=0.015)


def test_release_gaps_are_scored_by_the_distribution_they_are_drawn_from():
    model = DriverModel(load_driver("conservative"), WET)
    rng = np.random.default_rng(2)
    draws = np.array([model.sample_release_gap(rng) for _ in range(5000)])
    assert draws.mean() == pytest.approx(model.preferred_gap, abs=0.02)
    assert draws.std() == pytest.approx(float(model.release_spread(model.preferred_gap)), rel=0.1)


@pytest.mark.parametrize(
    ("overrides", "error"),
    [
        ({"tolerance": 0.0}, "tolerance must be > 0"),
        ({"tolerance": -1.0}, "tolerance must be > 0"),
        ({"preferred_gap": -2.0}, "preferred_gap must be positive"),
        ({"weather_offsets": 3}, "expected a mapping"),
        ({"patience": 1}, "unknown key"),
    ],
)
def test_bad_drivers_fail_at_construction(overrides, error):
    with pytest.raises((ValueError, TypeError), match=error):
        load_driver("conservative", **overrides)


def test_unknown_driver_lists_the_presets():
    with pytest.raises(ValueError, match="unknown driver 'reckless'; valid: aggressive, conservative"):
        load_driver("reckless")
