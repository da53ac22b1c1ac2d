"""Gymnasium task environments built on the world, registered on ``import dqn_btom``."""

from __future__ import annotations

import gymnasium as gym

from dqn_btom.envs.acc import ACCConfig, ACCEnv
from dqn_btom.envs.acca import ACCAConfig, ACCAEnv
from dqn_btom.envs.rewards import ACCAReward, ACCReward

ACC_ID = "dqn_btom/ACC-v0"
ACCA_ID = "dqn_btom/ACCA-v0"

__all__ = [
    "ACCA_ID",
    "ACC_ID",
    "ACCAConfig",
    "ACCAEnv",
    "ACCAReward",
    "ACCConfig",
    "ACCEnv",
    "ACCReward",
    "register_envs",
]


def register_envs() -> None:
    """Register every task env with Gymnasium (idempotent)."""
    if ACC_ID not in gym.registry:
        gym.register(id=ACC_ID, entry_point="dqn_btom.envs.acc:ACCEnv")
    if ACCA_ID not in gym.registry:
        gym.register(id=ACCA_ID, entry_point="dqn_btom.envs.acca:ACCAEnv")
