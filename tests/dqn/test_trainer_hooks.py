"""What the training loop adds around the agent: extras from ``info`` into the replay, a task's own idea
of "best", and checkpoints that say which env they learnt in."""

import gymnasium as gym
import numpy as np
import pytest

from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, Trainer, checkpoint
from dqn_btom.envs import ACCEnv

from . import chain

SMALL = NetworkConfig(width=4, entry_blocks=1, hidden=16)
ACC = {"world": {"camera": {"height": 16, "width": 32}}, "max_steps": 5, "initial_gap_range": [1.2, 7.0]}


def test_a_score_decides_which_evaluation_writes_best_pt(tmp_path):
    scores = iter([3.0, 1.0, 2.0, 5.0, 0.0])  # the fourth evaluation is the best
    trainer = Trainer(
        chain.ChainEnv,
        DQNConfig(learning_starts=10, network=NetworkConfig(backbone="mlp", mlp_layers=(8,))),
        TrainConfig(total_timesteps=100, eval_interval=20, eval_episodes=1, threads=1),
        tmp_path,
        score=lambda agent: next(scores),
    )
    trainer.run()
    assert [e["score"] for e in trainer.evaluations] == [3.0, 1.0, 2.0, 5.0, 0.0]
    best = checkpoint.load(tmp_path / "checkpoints" / "best.pt")
    assert best["global_step"] == trainer.evaluations[3]["step"]


def acc_trainer(tmp_path, steps: int, **dqn) -> Trainer:
    """A small ACC run of ``steps`` env steps, already run."""
    config = DQNConfig(network=SMALL, **dqn)
    trainer = Trainer(
        lambda: ACCEnv(ACC), config, TrainConfig(total_timesteps=steps, eval_episodes=1, threads=1), tmp_path
    )
    trainer.run()
    return trainer


def test_checkpoints_record_the_envs_config_and_the_aux_head(tmp_path):
    trainer = acc_trainer(tmp_path, 20, learning_starts=8, batch_size=4, aux_weight=1.0)
    assert trainer.agent.aux_outputs == len(ACCEnv.AUX_TARGETS)
    for name in ("last.pt", "best.pt"):
        state = checkpoint.load(tmp_path / "checkpoints" / name)
        assert state["env_config"]["world"]["camera"]["height"] == 16
        assert state["agent"]["aux_outputs"] == len(ACCEnv.AUX_TARGETS)
    assert trainer.buffer.extra_keys == ("aux_targets",)


class NoInfo(gym.Wrapper):
    def reset(self, **kwargs):
        obs, _ = self.env.reset(**kwargs)
        return obs, {}


@pytest.mark.parametrize(
    ("dqn", "error"),
    [
        ({"aux_weight": 1.0}, r"dqn.aux_weight > 0 needs info\['aux_targets'\], which this env"),
        ({"relabel_fraction": 0.5}, r"relabel_fraction > 0 needs info\['achieved'\], which this env"),
    ],
)
def test_extras_the_env_does_not_report_fail_in_one_line(tmp_path, dqn, error):
    with pytest.raises(ValueError, match=error):
        Trainer(
            lambda: NoInfo(ACCEnv(ACC)), DQNConfig(network=SMALL, **dqn), TrainConfig(threads=1), tmp_path
        )


def test_relabelling_needs_a_goal_conditioned_env(tmp_path):
    with pytest.raises(ValueError, match="goal_key and reward_for_goal"):
        Trainer(
            chain.ChainEnv,
            DQNConfig(relabel_fraction=0.5, network=NetworkConfig(backbone="mlp")),
            TrainConfig(threads=1),
            tmp_path,
        )


def test_a_relabelling_run_replays_the_acc_under_other_set_gaps(tmp_path):
    trainer = acc_trainer(tmp_path, 40, learning_starts=30, batch_size=16, relabel_fraction=1.0)
    batch = trainer.buffer.sample(64, trainer.relabel)
    assert batch.relabelled.all()
    assert len(np.unique(batch.obs["set_gap"])) > 32  # goals drawn anew, not the episodes' few
