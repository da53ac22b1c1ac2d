"""The hand-written DQN (eq. 2): networks, replay, agent, checkpoints and the training loop.

Nothing here knows about driving; the same code learns CartPole.
"""

from dqn_btom.dqn.agent import DQNAgent
from dqn_btom.dqn.config import DQNConfig
from dqn_btom.dqn.networks import HeadConfig, NetworkConfig, QNetwork, count_macs, count_parameters
from dqn_btom.dqn.replay import Batch, ReplayBuffer
from dqn_btom.dqn.trainer import TrainConfig, Trainer, evaluate, rollout, train

__all__ = [
    "Batch",
    "DQNAgent",
    "DQNConfig",
    "HeadConfig",
    "NetworkConfig",
    "QNetwork",
    "ReplayBuffer",
    "TrainConfig",
    "Trainer",
    "count_macs",
    "count_parameters",
    "evaluate",
    "rollout",
    "train",
]
