import math
import re

import numpy as np
import pytest

from dqn_btom import presets
from dqn_btom.drivers import ACCELERATE, BRAKE, NONE, DriverConfig, DriverModel, load_driver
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


def test_sigma_and_the_preferred_gap_follow_the_weather_exactly():
    fog = load_weather("fog")
    driver = load_driver(
        {
            "preferred_gap": 3.0,
            "perception_noise": 0.02,
            "perception_noise_visibility": 0.1,
            "weather_offsets": {"wet_sunset": -0.4},
            "visibility_offset": 2.0,
        }
    )
    for weather in (CLEAR, WET, fog):
        model = DriverModel(driver, weather)
        lost = 1.0 - weather.visibility
        assert model.sigma == pytest.approx(0.02 + 0.1 * lost, rel=1e-12)
        # a named offset wins (negative ones too); any other weather shifts by visibility lost
        offset = -0.4 if weather.name == "wet_sunset" else 2.0 * lost
        assert model.preferred_gap == pytest.approx(3.0 + offset, rel=1e-12)


def test_the_release_log_likelihood_is_the_gaussian_of_the_release_spread():
    model = DriverModel(load_driver({"preferred_gap": 3.0, "release_band": 0.3}), WET)
    theta = np.array([1.0, 2.5, 4.0])
    spread = np.sqrt((theta * model.sigma) ** 2 + 0.3**2 / 3 + 1e-6)
    expected = -0.5 * ((2.7 - theta) / spread) ** 2 - np.log(spread)
    np.testing.assert_allclose(model.release_log_likelihood(2.7, theta), expected, rtol=1e-12)
    assert np.argmax(model.release_log_likelihood(2.7, np.linspace(1, 5, 401))) == 170  # peaks at 2.7 s


def test_the_choice_probabilities_are_the_boltzmann_policy_by_hand():
    model = DriverModel(load_driver({"tolerance": 0.5, "rationality": 3.0}), CLEAR)
    for perceived, theta in ((2.0, 2.6), (3.1, 2.6), (2.6, 2.6)):
        d = (perceived - theta) / 0.5
        weights = np.exp(3.0 * np.array([0.0, -d - 1.0, d - 1.0]))
        np.testing.assert_allclose(model.choice_probabilities(perceived, theta), weights / weights.sum())


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"preferred_gap": 0.0}, "driver 'conservative': preferred_gap must be positive, got 0.0"),
        ({"rationality": -0.5}, "driver 'conservative': rationality must be >= 0, got -0.5"),
        ({"reaction_time": -1.0}, "driver 'conservative': reaction_time must be >= 0, got -1.0"),
        ({"release_band": -0.1}, "driver 'conservative': release_band must be >= 0, got -0.1"),
        (
            {"check_interval": 0.0},
            "driver 'conservative': check_interval and max_intervention must be positive",
        ),
        (
            {"max_intervention": 0.0},
            "driver 'conservative': check_interval and max_intervention must be positive",
        ),
    ],
)
def test_each_bad_driver_field_is_named_in_one_line(overrides, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        load_driver("conservative", **overrides)


def test_edge_drivers_are_accepted():
    indifferent = load_driver("conservative", rationality=0.0, reaction_time=0.0, check_interval=0.1)
    p = DriverModel(indifferent, CLEAR).choice_probabilities(9.0, 1.0)
    np.testing.assert_allclose(p, 1 / 3)  # rationality 0: every action equally likely
    assert load_driver("conservative", max_intervention=0.5).max_intervention == 0.5


def test_choices_stay_finite_at_extreme_gaps_row_by_row():
    model = DriverModel(load_driver({"tolerance": 0.1, "rationality": 12.0}), CLEAR)
    p = model.choice_probabilities(np.array([100.0, 1.0, 0.01]), np.array([1.0, 1.0, 1.0]))
    assert np.isfinite(p).all()
    np.testing.assert_allclose(
        p[:, [ACCELERATE, NONE, BRAKE]].diagonal(), 1.0, rtol=1e-4
    )  # far, right, close


@pytest.mark.parametrize("field", ["tolerance", "preferred_gap", "rationality"])
def test_a_driver_built_in_python_refuses_a_non_finite_field_by_name(field):
    with pytest.raises(ValueError, match=f"^driver\\.{field} must be finite, got nan$"):
        DriverConfig(**{field: float("nan")})


def test_the_driver_sees_the_true_gap_times_its_log_normal_perception_error():
    """perceived = gap * exp(sigma * eps), eps standard normal: the form the observer integrates over
    (``action_likelihood``) and the one a release gap is drawn from."""
    model = DriverModel(load_driver("conservative"), WET)
    eps = np.random.default_rng(5).standard_normal()
    assert model.perceive(3.0, np.random.default_rng(5)) == pytest.approx(3.0 * math.exp(model.sigma * eps))
    release = model.sample_release_gap(np.random.default_rng(5))
    assert release == pytest.approx(model.preferred_gap * math.exp(model.sigma * eps))
    assert model.sigma > 0 and eps != 0
