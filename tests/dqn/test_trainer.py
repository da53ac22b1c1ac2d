import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, Trainer, checkpoint, train
from dqn_btom.pipeline.paper.figures import scalars

from . import chain

CHAIN_DQN = DQNConfig(
    gamma=chain.GAMMA,
    learning_rate=1e-3,
    batch_size=64,
    buffer_size=20_000,
    learning_starts=500,
    target_update_interval=100,
    exploration_initial=1.0,  # a uniformly random behaviour policy: off-policy Q-learning must find Q*
    exploration_final=1.0,
    network=NetworkConfig(backbone="mlp", mlp_layers=(64, 64)),
)


@pytest.mark.parametrize(
    "precision", ["float32", pytest.param("bfloat16", marks=pytest.mark.slow)]
)  # bfloat16: CPU autocast of the networks' forward passes, three significant digits
def test_learned_q_values_match_value_iteration_within_5_percent(tmp_path, precision):
    dqn = dataclasses.replace(CHAIN_DQN, precision=precision)
    trainer = Trainer(
        chain.ChainEnv, dqn, TrainConfig(total_timesteps=6000, threads=1, eval_episodes=2), tmp_path
    )
    trainer.run()
    learned = trainer.agent.q_values(np.eye(chain.N_STATES, dtype=np.float32))
    optimal = chain.optimal_q()
    print("learned Q:\n", learned.round(3), "\noptimal Q*:\n", optimal.round(3))
    np.testing.assert_allclose(learned, optimal, rtol=0.05)


def test_tensorboard_holds_the_learners_keys(tmp_path):
    train(
        chain.ChainEnv,
        CHAIN_DQN,
        TrainConfig(total_timesteps=1200, threads=1, eval_episodes=1, log_interval=50),
        tmp_path,
    )
    events = EventAccumulator(str(tmp_path / "tensorboard"))
    events.Reload()
    keys = set(events.Tags()["scalars"])
    assert {
        "losses/td_loss",
        "losses/q_values",
        "charts/epsilon",
        "charts/episodic_return",
        "charts/episodic_length",
        "charts/SPS",
    } <= keys
    assert json.loads((tmp_path / "train_summary.json").read_text())["global_step"] == 1200


def test_same_seed_twice_gives_identical_losses_and_returns(tmp_path):
    config = TrainConfig(total_timesteps=1500, seed=5, threads=1, eval_episodes=3, log_interval=10)
    first = train(chain.ChainEnv, CHAIN_DQN, config, tmp_path / "a")
    second = train(chain.ChainEnv, CHAIN_DQN, config, tmp_path / "b")
    assert first["evaluations"] == second["evaluations"]
    for key in ("losses/td_loss", "charts/episodic_return"):
        assert scalars(tmp_path / "a", key) == scalars(tmp_path / "b", key)
    train(chain.ChainEnv, CHAIN_DQN, TrainConfig(**{**config.__dict__, "seed": 6}), tmp_path / "c")
    assert scalars(tmp_path / "c", "losses/td_loss") != scalars(tmp_path / "a", "losses/td_loss")


class CrashError(RuntimeError):
    pass


class CrashingChain(chain.ChainEnv):
    """Dies like a killed process after a number of steps."""

    steps_left = 0

    def step(self, action):
        CrashingChain.steps_left -= 1
        if CrashingChain.steps_left < 0:
            raise CrashError
        return super().step(action)


def test_a_killed_run_resumes_exactly(tmp_path):
    config = TrainConfig(
        total_timesteps=2500, seed=1, threads=1, eval_episodes=2, checkpoint_interval=400, log_interval=10
    )
    reference = Trainer(chain.ChainEnv, CHAIN_DQN, config, tmp_path / "reference")
    reference.run()

    CrashingChain.steps_left = 1730  # the eval env's steps count too; it dies between checkpoints
    crashed = Trainer(CrashingChain, CHAIN_DQN, config, tmp_path / "run")
    with pytest.raises(CrashError):
        crashed.run()
    resumed = Trainer(chain.ChainEnv, CHAIN_DQN, config, tmp_path / "run")
    resumed.run(resume=True)

    for a, b in zip(reference.agent.online.parameters(), resumed.agent.online.parameters(), strict=True):
        assert torch.equal(a, b)
    assert resumed.episodes == reference.episodes and resumed.global_step == 2500
    # TensorBoard's episode log is continuous: the killed run's tail was purged, not duplicated
    assert scalars(tmp_path / "run", "charts/episodic_return") == scalars(
        tmp_path / "reference", "charts/episodic_return"
    )


def test_resume_refuses_a_checkpoint_of_another_config(tmp_path):
    train(chain.ChainEnv, CHAIN_DQN, TrainConfig(total_timesteps=600, threads=1, eval_episodes=1), tmp_path)
    other = DQNConfig(**{**CHAIN_DQN.__dict__, "learning_rate": 5e-4})
    with pytest.raises(ValueError, match="different DQN config \\(differs in: learning_rate\\)"):
        train(
            chain.ChainEnv,
            other,
            TrainConfig(total_timesteps=900, threads=1, eval_episodes=1),
            tmp_path,
            resume=True,
        )


def test_resume_refuses_a_corrupt_checkpoint(tmp_path):
    train(chain.ChainEnv, CHAIN_DQN, TrainConfig(total_timesteps=600, threads=1, eval_episodes=1), tmp_path)
    (tmp_path / "checkpoints" / "last.pt").write_bytes(b"\x00" * 100)
    with pytest.raises(ValueError, match="corrupt"):
        train(
            chain.ChainEnv,
            CHAIN_DQN,
            TrainConfig(total_timesteps=900, threads=1, eval_episodes=1),
            tmp_path,
            resume=True,
        )


def test_learns_from_the_acc_envs_pixels_through_xception_lite(tmp_path):
    from dqn_btom.envs import ACCEnv

    dqn = DQNConfig(
        batch_size=8,
        learning_starts=40,
        buffer_size=500,
        target_update_interval=20,
        network=NetworkConfig(width=8),
    )
    trainer = Trainer(
        lambda: ACCEnv({"frame_stack": 2}),
        dqn,
        TrainConfig(total_timesteps=90, frame_stack=2, eval_episodes=1, threads=1),
        tmp_path,
    )
    obs, _ = trainer.eval_env.reset(seed=0)
    before = trainer.agent.q_values({k: v[None] for k, v in obs.items()})
    summary = trainer.run()
    after = trainer.agent.q_values({k: v[None] for k, v in obs.items()})
    assert summary["updates"] == 50 and trainer.episodes == 3
    assert not np.allclose(before, after)
    assert trainer.buffer.nbytes <= 1.05 * 500 * (72 * 128 * 3 + 8)  # one frame per slot, not the stack


def test_trains_on_any_gymnasium_env_id(tmp_path):
    summary = train(
        "CartPole-v1",
        DQNConfig(learning_starts=100, network=NetworkConfig(backbone="mlp")),
        TrainConfig(total_timesteps=400, threads=1, eval_episodes=2),
        tmp_path,
    )
    assert summary["global_step"] == 400 and summary["updates"] == 300
    assert isinstance(gym.make("CartPole-v1").action_space, gym.spaces.Discrete)


def test_resuming_a_finished_run_changes_nothing(tmp_path):
    config = TrainConfig(total_timesteps=600, threads=1, eval_episodes=1)
    first = train(chain.ChainEnv, CHAIN_DQN, config, tmp_path)
    again = train(chain.ChainEnv, CHAIN_DQN, config, tmp_path, resume=True)
    assert again["evaluations"] == first["evaluations"] and again["updates"] == first["updates"]


class TenStepEnv(gym.Env):
    """Every episode is exactly 10 steps long, so evaluations land on known steps."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.full(2, self.t / 10, np.float32), float(action), False, self.t >= 10, {}


TINY_DQN = dataclasses.replace(CHAIN_DQN, learning_starts=20, batch_size=8)


def test_the_weights_an_evaluation_scored_at_the_last_step_are_not_scored_again(tmp_path):
    config = TrainConfig(total_timesteps=100, eval_interval=50, threads=1, eval_episodes=1)
    summary = train(TenStepEnv, TINY_DQN, config, tmp_path)
    assert [e["step"] for e in summary["evaluations"]] == [50, 100]  # the old loop added a second 100


def test_without_a_final_evaluation_best_pt_holds_the_final_weights_unscored(tmp_path):
    config = TrainConfig(total_timesteps=100, threads=1, final_evaluation=False)
    summary = train(TenStepEnv, TINY_DQN, config, tmp_path)
    assert summary["evaluations"] == [] and summary["eval_mean_return"] is None
    best = checkpoint.load(tmp_path / "checkpoints" / "best.pt")
    last = checkpoint.load(tmp_path / "checkpoints" / "last.pt")
    assert best["global_step"] == 100
    for key, weights in best["agent"]["online"].items():
        assert torch.equal(weights, last["agent"]["online"][key])


@pytest.mark.parametrize("seed", [-1, 2**31])
def test_a_seed_outside_what_numpy_gymnasium_and_torch_accept_is_refused(seed):
    with pytest.raises(ValueError, match=r"^train.seed must be an integer in \[0, 2147483648\)"):
        TrainConfig(seed=seed)


def test_the_seed_range_includes_its_edges():
    assert TrainConfig(seed=0) and TrainConfig(seed=2**31 - 1)
