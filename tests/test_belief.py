import numpy as np
import pytest

from dqn_btom.belief import BeliefConfig, BeliefFilter, InversePlanner
from dqn_btom.controllers import FixedGapAssistant
from dqn_btom.drivers import NONE, DriverModel, load_driver
from dqn_btom.envs import ACCAEnv
from dqn_btom.world import load_weather


def test_uniform_start_and_summaries():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=3.0, step=0.5))
    np.testing.assert_allclose(belief.probabilities, 0.2)
    assert belief.mean == pytest.approx(2.0)
    assert belief.entropy == pytest.approx(np.log(5))
    assert belief.summary().dtype == np.float32 and belief.summary().shape == (3,)


def test_update_is_bayes_rule():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=2.0, step=0.5, drift=0.0))
    likelihood = np.array([0.1, 0.3, 0.6])
    belief.update(np.log(likelihood))
    np.testing.assert_allclose(belief.probabilities, likelihood / likelihood.sum())
    belief.update(np.log(likelihood))
    np.testing.assert_allclose(belief.probabilities, likelihood**2 / (likelihood**2).sum())


def test_an_uninformative_observation_leaves_the_belief_as_it_was():
    belief = BeliefFilter()
    belief.update(-0.5 * ((belief.grid - 3.0) / 0.4) ** 2)
    before = belief.probabilities.copy()
    belief.update(np.full(belief.grid.shape, -7.3))
    np.testing.assert_allclose(belief.probabilities, before, rtol=1e-12)


def test_predict_spreads_the_belief_by_the_drift_and_keeps_its_mass():
    belief = BeliefFilter(BeliefConfig(drift=0.1))
    belief.update(np.where(np.isclose(belief.grid, 4.0), 0.0, -np.inf))  # a point mass at 4 s
    belief.predict()
    assert belief.probabilities.sum() == pytest.approx(1.0)
    assert belief.mean == pytest.approx(4.0, abs=1e-6)
    assert belief.std == pytest.approx(0.1, rel=0.05)


def test_stable_over_a_hundred_thousand_updates():
    belief = BeliefFilter()
    rng = np.random.default_rng(0)
    for _ in range(100_000):
        belief.predict() if rng.random() < 0.1 else None
        belief.update(-0.5 * ((belief.grid - 2.5 - 0.3 * rng.standard_normal()) / 1.5) ** 2)
    assert np.isfinite(belief.log_belief).all()
    assert belief.probabilities.sum() == pytest.approx(1.0, abs=1e-9)
    assert belief.mean == pytest.approx(2.5, abs=0.3)


def test_intervals_without_intervention_narrow_the_posterior():
    model = DriverModel(load_driver("conservative"), load_weather("clear_noon"))
    planner = InversePlanner(model, BeliefFilter())
    entropies = [planner.belief.entropy]
    for _ in range(10):  # ten quiet checks at 4.4 s
        planner.observe_action(4.4, NONE)
        entropies.append(planner.belief.entropy)
    assert all(b < a for a, b in zip(entropies, entropies[1:], strict=False))
    assert abs(planner.belief.mean - 4.4) < 0.6  # a driver who is quiet at 4.4 s wants about that


def test_a_vanishing_belief_fails_loudly():
    belief = BeliefFilter()
    with pytest.raises(FloatingPointError, match="vanished"):
        belief.update(np.full(belief.grid.shape, -np.inf))
    with pytest.raises(ValueError, match="likelihood has shape"):
        belief.update(np.zeros(3))


THETAS = [1.2, 1.8, 2.5, 3.3, 4.0, 4.8, 5.6, 6.5]


@pytest.mark.parametrize("weather", ["clear_noon", "wet_sunset"])
@pytest.mark.parametrize("theta", THETAS)
def test_posterior_mean_within_0_3_s_after_at_most_5_interventions(weather, theta):
    """A driver with preferred gap theta rides with the ACC at a set gap they dislike; after at most five
    interventions the ADAS's posterior mean is within 0.3 s of theta."""
    far = 7.0 if theta < 4.0 else 1.2
    driver = {"name": "probe", "preferred_gap": theta, "tolerance": 0.5, "weather_offsets": {weather: 0.0}}
    env = ACCAEnv(
        {"driver": driver, "acc": {"world": {"weather": weather}}, "initial_set_gap": far, "max_steps": 100}
    )
    env.reset(seed=int(theta * 10))
    interventions = 0
    while interventions < 5:
        _, _, terminated, truncated, info = env.step(FixedGapAssistant().act({}, {}))
        interventions += int(np.isfinite(info["revealed_gap"]))
        assert not (terminated or truncated)
    print(f"theta {theta} in {weather}: posterior mean {info['belief_mean']:.2f} +- {info['belief_std']:.2f}")
    assert abs(info["belief_mean"] - theta) <= 0.3
