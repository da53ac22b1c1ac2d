"""dqn_btom: drivers' mental models with POMDPs, BToM and a hand-written DQN (see README)."""

from dqn_btom.envs import register_envs

__version__ = "0.1.0"

register_envs()
