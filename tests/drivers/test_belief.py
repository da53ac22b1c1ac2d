import math
import re

import numpy as np
import pytest

from dqn_btom.controllers import FixedGapAssistant
from dqn_btom.drivers import ACCELERATE, BRAKE, NONE, DriverConfig, DriverModel, load_driver
from dqn_btom.drivers.belief import BeliefConfig, BeliefFilter, InversePlanner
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
        interventions += int(info["revealed_gap"] is not None)
        assert not (terminated or truncated)
    print(f"theta {theta} in {weather}: posterior mean {info['belief_mean']:.2f} +- {info['belief_std']:.2f}")
    assert abs(info["belief_mean"] - theta) <= 0.3


# --------------------------------------------------------------------------- by hand, on three points
GRID3 = BeliefConfig(low=1.0, high=3.0, step=1.0, drift=0.0)


def choice_by_hand(perceived: float, theta: float, tolerance: float, beta: float) -> list[float]:
    """P(none, brake, accelerate): utilities 0, -d - 1, d - 1 with d = (perceived - theta) / tolerance."""
    d = (perceived - theta) / tolerance
    weights = [math.exp(beta * u) for u in (0.0, -d - 1.0, d - 1.0)]
    return [w / sum(weights) for w in weights]


def noisy_choice_by_hand(
    gap: float, theta: float, sigma: float, tolerance: float, beta: float
) -> list[float]:
    """E over the perception noise xi ~ N(0, 1) of the choice at perceived gap * exp(sigma xi), by a
    fine trapezoid rule (the model uses Gauss-Hermite nodes)."""
    xi = np.linspace(-8.0, 8.0, 8001)
    density = np.exp(-0.5 * xi**2) / math.sqrt(2 * math.pi)
    rows = np.array([choice_by_hand(gap * math.exp(sigma * x), theta, tolerance, beta) for x in xi])
    return list(np.trapezoid(rows * density[:, None], xi, axis=0))


def test_the_inverse_planner_is_bayes_rule_on_a_three_point_grid_computed_by_hand():
    clear = load_weather("clear_noon")
    driver = load_driver({"tolerance": 0.5, "rationality": 2.0, "perception_noise": 0.0, "release_band": 1.0})
    model = DriverModel(driver, clear)
    assert model.sigma == 0.0  # clear noon: full visibility, so no perception noise at all
    planner = InversePlanner(model, BeliefFilter(GRID3))
    np.testing.assert_allclose(planner.belief.grid, [1.0, 2.0, 3.0])
    planner.observe_action(2.4, NONE)  # quiet at 2.4 s
    planner.observe_action(1.5, BRAKE)  # braked at 1.5 s
    planner.observe_release(2.2)  # handed back at 2.2 s
    spread = math.sqrt(1.0 / 3.0 + 1e-6)  # the release band, uniform: band^2 / 3
    posterior = []
    for theta in (1.0, 2.0, 3.0):
        quiet = choice_by_hand(2.4, theta, 0.5, 2.0)[NONE]
        brake = choice_by_hand(1.5, theta, 0.5, 2.0)[BRAKE]
        release = math.exp(-0.5 * ((2.2 - theta) / spread) ** 2) / spread
        posterior.append(quiet * brake * release / 3.0)
    posterior = np.array(posterior) / sum(posterior)
    np.testing.assert_allclose(planner.belief.probabilities, posterior, rtol=1e-9)
    assert planner.belief.mean == pytest.approx(posterior @ [1.0, 2.0, 3.0], rel=1e-9)


def test_the_observer_integrates_the_unseen_perception_noise():
    wet = load_weather("wet_sunset")
    driver = load_driver({"tolerance": 0.5, "rationality": 2.0, "perception_noise": 0.05})
    model = DriverModel(driver, wet)
    assert model.sigma == pytest.approx(0.05 + driver.perception_noise_visibility * (1 - wet.visibility))
    planner = InversePlanner(model, BeliefFilter(GRID3))
    planner.observe_action(2.6, ACCELERATE)
    posterior = np.array(
        [noisy_choice_by_hand(2.6, theta, model.sigma, 0.5, 2.0)[ACCELERATE] for theta in (1.0, 2.0, 3.0)]
    )
    np.testing.assert_allclose(planner.belief.probabilities, posterior / posterior.sum(), rtol=1e-4)
    spread = np.sqrt((np.array([1.0, 2.0, 3.0]) * model.sigma) ** 2 + driver.release_band**2 / 3 + 1e-6)
    np.testing.assert_allclose(model.release_spread(np.array([1.0, 2.0, 3.0])), spread, rtol=1e-12)


def test_predict_is_the_random_walk_sum_of_eq1_by_hand():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=3.0, step=1.0, drift=1.0))
    belief.update(np.log([0.7, 0.2, 0.1]))
    belief.predict()
    grid = [1.0, 2.0, 3.0]
    expected = np.zeros(3)
    for j, s in enumerate(grid):  # P(s' | s) = N(s'; s, drift) normalised over the grid's s'
        column = np.array([math.exp(-0.5 * (t - s) ** 2) for t in grid])
        expected += column / column.sum() * [0.7, 0.2, 0.1][j]
    np.testing.assert_allclose(belief.probabilities, expected, rtol=1e-12)


def test_the_summary_is_the_mean_std_and_entropy_of_the_posterior():
    belief = BeliefFilter(GRID3)
    p = np.array([0.5, 0.3, 0.2])
    belief.update(np.log(p))
    mean = p @ [1.0, 2.0, 3.0]
    std = math.sqrt(p @ (np.array([1.0, 2.0, 3.0]) - mean) ** 2)
    np.testing.assert_allclose(belief.summary(), [mean, std, -(p * np.log(p)).sum()], rtol=1e-6)


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"low": 0.0}, "belief grid needs 0 < low < high, got low=0.0, high=8.0"),
        ({"low": 3.0, "high": 3.0}, "belief grid needs 0 < low < high, got low=3.0, high=3.0"),
        ({"step": 0.0}, "belief step must lie in (0, high - low), got 0.0"),
        ({"low": 1.0, "high": 3.0, "step": 2.0}, "belief step must lie in (0, high - low), got 2.0"),
        ({"low": 1.0, "high": 3.0, "step": 3.5}, "belief step must lie in (0, high - low), got 3.5"),
        ({"drift": -0.1}, "belief drift must be >= 0, got -0.1"),
    ],
)
def test_a_bad_belief_grid_is_refused_in_one_line(config, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        BeliefConfig(**config)


def test_without_drift_predict_leaves_the_belief_as_it_was():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=3.0, step=1.0, drift=0.0))
    belief.update(np.log([0.7, 0.2, 0.1]))
    for _ in range(3):
        belief.predict()
    np.testing.assert_allclose(belief.probabilities, [0.7, 0.2, 0.1], rtol=1e-12)


def test_a_vanishing_belief_names_the_cause():
    with pytest.raises(
        FloatingPointError, match="^the belief vanished: an observation had zero likelihood everywhere$"
    ):
        BeliefFilter().update(np.full(BeliefFilter().grid.shape, -np.inf))


# ------------------------------------------------------------------------------ a change of driver
def _switch_drive(config, first=1.5, second=5.0, checks=400, seed=0):
    """A synthetic driver at ``first`` s, then (unannounced) one at ``second`` s: releases near their
    preference after every intervention, quiet checks otherwise, as the Takeover produces them."""
    rng = np.random.default_rng(seed)
    model = DriverModel(DriverConfig(preferred_gap=first), load_weather("clear_noon"))
    belief = BeliefFilter(config)
    planner = InversePlanner(model, belief)
    means, flags = [], []
    for t in range(checks):
        theta = first if t < checks // 2 else second
        gap = theta * np.exp(0.3 * rng.standard_normal())
        action = model.choice_probabilities(gap, theta).argmax()
        belief.predict()
        flagged = planner.observe_action(gap, int(action))
        if action != 0:
            flagged |= planner.observe_release(theta * np.exp(model.sigma * rng.standard_normal()))
        means.append(belief.mean)
        flags.append(flagged)
    return np.array(means), np.array(flags), belief


def _checks_to_follow(means, start=200, target=5.0):
    """Checks after the change until the belief's mean is within 0.3 s of the new driver's gap."""
    return int(np.flatnonzero(np.abs(means[start:] - target) < 0.3)[0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_change_detector_and_forgetting_follow_a_new_driver_sooner_than_the_random_walk(seed):
    # measured (seeds 0-2): the random walk takes 8-9 checks, each an intervention; both others 0
    plain, plain_flags, _ = _switch_drive(BeliefConfig(), seed=seed)
    detected, flags, belief = _switch_drive(BeliefConfig(change_threshold=8.0), seed=seed)
    forgetful, forgetful_flags, _ = _switch_drive(BeliefConfig(hazard=0.03), seed=seed)
    assert not plain_flags.any() and not forgetful_flags.any()  # only the detector flags
    assert not flags[:200].any()  # the steady first driver raises no alarm
    assert belief.changes == 1 and 200 <= int(np.argmax(flags)) <= 202
    assert _checks_to_follow(plain) >= 5
    assert _checks_to_follow(detected) <= 2 and _checks_to_follow(forgetful) <= 2


def test_a_steady_driver_is_not_disturbed_by_the_change_aware_beliefs():
    steady = dict(first=3.0, second=3.0)
    plain, _, _ = _switch_drive(BeliefConfig(), **steady)
    for config in (BeliefConfig(change_threshold=8.0), BeliefConfig(hazard=0.03)):
        means, flags, _ = _switch_drive(config, **steady)
        assert not flags.any()
        assert np.abs(means[100:] - plain[100:]).max() < 0.15


def test_the_credible_interval_holds_its_mass():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=3.0, step=0.01))
    belief.update(-0.5 * ((belief.grid - 2.0) / 0.1) ** 2)
    low, high = belief.credible_interval(0.9)
    assert low == pytest.approx(2.0 - 0.1645, abs=0.02) and high == pytest.approx(2.0 + 0.1645, abs=0.02)


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"hazard": 1.0}, "belief hazard must lie in [0, 1), got 1.0"),
        ({"hazard": -0.1}, "belief hazard must lie in [0, 1), got -0.1"),
        ({"hazard": float("nan")}, "belief.hazard must be finite, got nan"),
        ({"change_threshold": -1.0}, "belief change_threshold must be a finite number >= 0, got -1.0"),
        ({"change_threshold": float("inf")}, "belief.change_threshold must be finite, got inf"),
        ({"change_allowance": -0.1}, "belief change_allowance must be a finite number >= 0, got -0.1"),
        ({"change_allowance": float("nan")}, "belief.change_allowance must be finite, got nan"),
        ({"drift": float("nan")}, "belief.drift must be finite, got nan"),
    ],
)
def test_bad_change_settings_fail_in_one_line(config, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        BeliefConfig(**config)


def test_the_hazard_mixes_the_prior_in_with_weight_h():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=3.0, step=1.0, drift=0.0, hazard=0.1))
    belief.update(np.log([0.7, 0.2, 0.1]))
    belief.predict()  # b <- (1 - h) b + h prior
    np.testing.assert_allclose(belief.probabilities, 0.9 * np.array([0.7, 0.2, 0.1]) + 0.1 / 3, rtol=1e-12)


def test_the_detectors_restarted_belief_drifts_as_the_running_one_does():
    # a threshold under one nat is a threshold too: the restarted belief still drifts with time
    detector, plain = BeliefFilter(BeliefConfig(change_threshold=0.5)), BeliefFilter()
    detector.predict()
    plain.predict()
    np.testing.assert_allclose(detector.detector_state()["fresh"], plain.log_belief, rtol=1e-12)
    uniform = np.full(len(plain.grid), -np.log(len(plain.grid)))
    assert not np.allclose(plain.log_belief, uniform)  # the drift moved the uniform start


def _weak_evidence_for_a_new_driver(belief):
    """Thirty checks that pin the driver at 1 s, then checks that favour 3 s each by well under a nat:
    only their sum over many checks reveals the change. Returns the flags of the second part."""
    for _ in range(30):
        belief.update(np.log([0.9, 0.05, 0.05]))
    return [belief.update(np.log([0.3, 0.35, 0.4])) for _ in range(40)]


def test_the_change_detector_adds_up_weak_evidence_before_it_flags():
    config = BeliefConfig(low=1.0, high=3.0, step=1.0, drift=0.0, change_threshold=3.0)
    flags = _weak_evidence_for_a_new_driver(BeliefFilter(config))
    assert sum(flags) == 1 and 5 <= flags.index(True) <= 20  # measured: the 14th check
    # a threshold below one nat flags the same change too, and sooner
    low = BeliefConfig(low=1.0, high=3.0, step=1.0, drift=0.0, change_threshold=0.5)
    assert True in _weak_evidence_for_a_new_driver(BeliefFilter(low))[: flags.index(True)]


def test_the_allowance_drains_the_statistic_so_the_restarted_belief_starts_afresh():
    def after_quiet_stretch(allowance):
        config = BeliefConfig(
            low=1.0, high=3.0, step=1.0, drift=0.0, change_threshold=5.0, change_allowance=allowance
        )
        belief = BeliefFilter(config)
        for _ in range(30):
            belief.update(np.log([0.9, 0.05, 0.05]))
        belief.update(np.log([0.3, 0.35, 0.4]))  # the statistic rises a little
        rise = belief.detector_state()["cusum"]
        for _ in range(20):
            belief.update(np.zeros(3))  # observations that tell the two beliefs nothing apart: ratio 0
        return rise, belief.detector_state()

    rise, kept = after_quiet_stretch(0.0)
    assert rise > 0 and kept["cusum"] == pytest.approx(rise)  # without it, it stays up...
    assert not np.allclose(kept["fresh"], -np.log(3))  # ...and the restarted belief keeps its evidence
    _, drained = after_quiet_stretch(0.05)
    assert drained["cusum"] == 0.0 and np.allclose(drained["fresh"], -np.log(3))


def test_evidence_weaker_than_the_allowance_never_adds_up_to_a_flag():
    weak = dict(low=1.0, high=3.0, step=1.0, drift=0.0, change_threshold=3.0)
    assert True in _weak_evidence_for_a_new_driver(BeliefFilter(BeliefConfig(**weak)))
    strict = BeliefConfig(**weak, change_allowance=0.5)
    assert True not in _weak_evidence_for_a_new_driver(BeliefFilter(strict))


def test_the_change_detector_resumes_from_its_state_as_if_never_stopped():
    config = BeliefConfig(low=1.0, high=3.0, step=1.0, drift=0.1, change_threshold=3.0)
    running, resumed = BeliefFilter(config), BeliefFilter(config)
    for _ in range(30):
        running.predict()
        running.update(np.log([0.9, 0.05, 0.05]))
    running.update(np.log([0.3, 0.35, 0.4]))  # the detector's alternative is under way
    resumed.log_belief = running.log_belief.copy()
    resumed.load_detector_state(running.detector_state())
    flags = {}
    for name, belief in (("running", running), ("resumed", resumed)):
        flags[name] = []
        for _ in range(30):
            belief.predict()
            flags[name].append(belief.update(np.log([0.3, 0.35, 0.4])))
    assert flags["running"] == flags["resumed"] and True in flags["running"]
    np.testing.assert_array_equal(running.log_belief, resumed.log_belief)
    assert running.changes == resumed.changes == 1


def test_the_credible_interval_holds_ninety_percent_by_default():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=3.0, step=0.01))
    belief.update(-0.5 * ((belief.grid - 2.0) / 0.1) ** 2)
    assert belief.credible_interval() == belief.credible_interval(0.9)


def test_the_credible_interval_ends_at_the_grid_when_rounding_leaves_its_mass_short_of_one():
    belief = BeliefFilter(BeliefConfig(low=1.0, high=3.0, step=1.0))
    belief.log_belief = np.log(np.full(3, (1.0 - 1e-12) / 3))  # sums to just under 1, as rounding may
    assert np.cumsum(belief.probabilities)[-1] < 1.0
    assert belief.credible_interval(1.0) == (1.0, 3.0)
