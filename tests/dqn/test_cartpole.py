"""The learner on a problem with a known answer: CartPole-v1 solved within 100k env steps."""

import gymnasium as gym
import pytest

from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, train

# After RL Zoo's tuned CartPole DQN, with Double DQN and a lower learning rate (seeds 0-3 all reached
# 499.5-500 within 51k steps here; without them seed 2 never did). RL Zoo's target interval counts env steps,
# ours counts updates: one hard copy per training burst of 128 updates.
CARTPOLE = DQNConfig(
    gamma=0.99,
    learning_rate=1e-3,
    double_dqn=True,
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1_000,
    train_freq=256,
    gradient_steps=128,
    target_update_interval=128,
    exploration_fraction=0.16,
    exploration_final=0.04,
    network=NetworkConfig(backbone="mlp", mlp_layers=(256, 256)),
)


@pytest.mark.slow(minutes=2)
def test_dqn_solves_cartpole_within_100k_steps(tmp_path):
    config = TrainConfig(
        total_timesteps=100_000,
        seed=0,
        threads=1,
        eval_interval=5_000,
        eval_episodes=20,
        stop_at_return=475.0,
        checkpoint_interval=25_000,
    )
    summary = train("CartPole-v1", CARTPOLE, config, tmp_path)
    history = [(e["step"], round(e["mean_return"], 1)) for e in summary["evaluations"]]
    print(f"CartPole greedy evaluations (step, mean return over 20 episodes): {history}")
    assert summary["best_eval_return"] >= 475.0
    assert summary["global_step"] <= 100_000
    assert summary["best_eval_return"] > 10 * random_policy_return()


def random_policy_return(episodes: int = 20) -> float:
    env = gym.make("CartPole-v1")
    env.action_space.seed(0)
    total = 0.0
    for episode in range(episodes):
        env.reset(seed=episode)
        done = False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total += float(reward)
            done = terminated or truncated
    return total / episodes
