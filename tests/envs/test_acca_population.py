"""ACCA-v0 with a driver population: who drives is drawn from the training pool only, a new driver
(a new run, told to the car) every ``episodes_per_driver`` episodes, reproducibly; a chosen driver
through ``reset(options=...)``; an unannounced change keeps the car's set gap and belief."""

import warnings

import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from dqn_btom.drivers.population import DriverPopulation
from dqn_btom.envs import ACCAEnv
from dqn_btom.envs.acca import DECREASE, KEEP

SMALL = {"world": {"camera": {"height": 36, "width": 64}}}
POPULATION = DriverPopulation(pool=30, held_out=8)


def _env(**keys):
    return ACCAEnv({"driver": POPULATION, "acc": SMALL, "use_belief": True, "max_steps": 1, **keys})


def _drivers(env, runs_of_episodes, seed=0):
    names = [env.reset(seed=seed)[1]["driver"]]
    names += [env.reset()[1]["driver"] for _ in range(runs_of_episodes - 1)]
    return names


def test_every_driver_comes_from_the_training_pool_and_changes_every_few_episodes():
    env = _env(episodes_per_driver=3)
    names = _drivers(env, 12)
    training = {d.name for d in POPULATION.training_drivers()}
    assert set(names) <= training
    assert all(len(set(names[i : i + 3])) == 1 for i in range(0, 12, 3))  # one driver per 3 episodes
    assert len(set(names)) >= 3
    assert names == _drivers(_env(episodes_per_driver=3), 12)  # the same seed, the same drivers
    assert names != _drivers(_env(episodes_per_driver=3), 12, seed=1)


def test_a_new_driver_starts_a_new_run_and_the_same_driver_keeps_it():
    env = _env(episodes_per_driver=2)
    env.reset(seed=0)
    env.step(DECREASE)
    kept = env.reset()[1]  # the second episode with this driver: the set gap and belief persist
    assert kept["set_gap"] == pytest.approx(4.8)
    env.step(KEEP)
    fresh = env.reset()[1]  # the next driver: the initial set gap and a uniform belief again
    assert fresh["set_gap"] == pytest.approx(5.0)
    assert env.belief.std == pytest.approx(ACCAEnv({"acc": SMALL}).belief.std)


def test_a_held_out_driver_is_seated_by_reset_options_and_a_change_is_silent():
    env = _env(episodes_per_driver=100)
    aggressive, conservative = POPULATION.held_out_drivers()[:2]
    info = env.reset(seed=0, options={"driver": aggressive})[1]
    assert info["driver"] == "aggressive" and info["preferred_gap"] == pytest.approx(0.9)
    for _ in range(3):
        env.step(DECREASE)
    belief = env.belief.log_belief.copy()
    env.change_driver(conservative)
    assert env.driver.config.name == "conservative" and env.set_gap == pytest.approx(4.4)
    assert (env.belief.log_belief == belief).all()  # the car was not told
    with pytest.raises(ValueError, match="pass a seed"):
        env.reset(options={"driver": aggressive})


def test_the_observer_inverts_the_nominal_driver_not_the_real_one():
    env = _env()
    env.reset(seed=0)
    assert env.observer.model.config == POPULATION.nominal()
    assert env.driver.config != POPULATION.nominal()


def test_the_run_state_round_trips_who_drives():
    env = _env(episodes_per_driver=4)
    env.reset(seed=3)
    env.step(DECREASE)
    state = env.state_dict()
    other = _env(episodes_per_driver=4)
    other.reset(seed=9)
    other.load_state_dict(state)
    assert other.driver.config == env.driver.config
    assert other.reset()[1]["driver"] == env.reset()[1]["driver"]


@pytest.mark.parametrize("weather", ["clear_noon", "wet_sunset"])
def test_the_population_env_passes_gymnasiums_and_sb3s_checkers(weather):
    make = lambda: ACCAEnv(  # noqa: E731
        {"driver": POPULATION, "acc": {"world": {"weather": weather}}, "use_belief": True}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gymnasium_check_env(make(), skip_render_check=True)
        sb3_check_env(make(), warn=False)


def test_a_new_run_of_a_preset_env_seats_its_own_driver_again():
    env = ACCAEnv({"driver": "conservative", "acc": SMALL})
    env.reset(seed=0, options={"driver": POPULATION.held_out_drivers()[0]})
    assert env.driver.config.name == "aggressive"
    env.change_driver("aggressive")
    assert env.reset(seed=1)[1]["driver"] == "conservative"
