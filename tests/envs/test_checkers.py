"""Every registered env passes Gymnasium's and Stable-Baselines3's env checkers in every weather behind
every lead preset (their determinism checks compare ``info`` too: a NaN there fails them)."""

import itertools
import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import dqn_btom  # noqa: F401  (registers the envs)
from dqn_btom import presets
from dqn_btom.envs import ACC_ID, ACCA_ID

PRESETS = list(itertools.product(presets.available("weather"), presets.available("lead")))


def _make(env_id: str, weather: str, lead: str) -> gym.Env:
    world = {"weather": weather, "lead": lead}
    config = {"world": world} if env_id == ACC_ID else {"acc": {"world": world}, "use_belief": True}
    return gym.make(env_id, config=config).unwrapped


@pytest.mark.parametrize("env_id", [ACC_ID, ACCA_ID])
@pytest.mark.parametrize(("weather", "lead"), PRESETS)
def test_the_env_passes_gymnasiums_and_sb3s_checkers(env_id, weather, lead):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checkers' advice (e.g. on image bounds), not failures
        gymnasium_check_env(_make(env_id, weather, lead), skip_render_check=True)
        sb3_check_env(_make(env_id, weather, lead), warn=False)
