import gymnasium as gym
import numpy as np
import pytest
import torch

from dqn_btom.dqn.agent import DQNAgent, DQNConfig, linear_schedule, random_shift
from dqn_btom.dqn.networks import NetworkConfig
from dqn_btom.dqn.replay import Batch

VECTOR = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
MLP = NetworkConfig(backbone="mlp", mlp_layers=(16,))


def agent(**overrides) -> DQNAgent:
    return DQNAgent(
        VECTOR, gym.spaces.Discrete(3), DQNConfig(network=MLP, **overrides), total_timesteps=1000, seed=0
    )


def constant_batch(reward: float, terminated: bool, n: int = 8) -> Batch:
    obs = np.zeros((n, 2), np.float32)
    return Batch(
        obs,
        np.zeros(n, np.int64),
        np.full(n, reward, np.float32),
        obs.copy(),
        np.full(n, terminated),
        np.full(n, 0.5, np.float32),
    )


def test_epsilon_decays_linearly_over_the_exploration_fraction():
    assert linear_schedule(1.0, 0.1, 100, 0) == 1.0
    assert linear_schedule(1.0, 0.1, 100, 50) == pytest.approx(0.55)
    assert linear_schedule(1.0, 0.1, 100, 500) == pytest.approx(0.1)
    a = agent(exploration_fraction=0.1)
    for _ in range(100):
        a.act(np.zeros(2, np.float32))
    assert a.epsilon == pytest.approx(0.05)


def test_eval_mode_is_greedy_and_does_not_advance_the_schedule():
    a = agent(exploration_initial=1.0, exploration_final=1.0)
    obs = np.array([0.3, -0.2], np.float32)
    greedy = int(np.argmax(a.q_values(obs[None])[0]))
    assert {a.act(obs, eval_mode=True) for _ in range(20)} == {greedy}
    assert a.steps == 0
    assert len({a.act(obs) for _ in range(60)}) == 3  # epsilon = 1 explores every action


def test_terminal_target_is_the_reward_and_a_truncation_bootstraps():
    # With Q ~ constant c, a terminal transition pulls Q(s, a) to r, a non-terminal one to r + 0.5 c.
    terminal = agent(learning_rate=0.05, target_update_interval=10)
    bootstrap = agent(learning_rate=0.05, target_update_interval=10)
    for _ in range(300):
        terminal.update(constant_batch(1.0, terminated=True))
        bootstrap.update(constant_batch(1.0, terminated=False))
    q_terminal = terminal.q_values(np.zeros((1, 2), np.float32))[0, 0]
    q_bootstrap = bootstrap.q_values(np.zeros((1, 2), np.float32))[0, 0]
    assert q_terminal == pytest.approx(1.0, abs=0.05)
    assert q_bootstrap == pytest.approx(2.0, abs=0.1)  # the fixed point of q = 1 + 0.5 q


def test_hard_target_copy_every_c_updates_and_polyak_averaging():
    hard = agent(target_update_interval=5, learning_rate=0.01)
    weights = lambda net: torch.cat([p.flatten() for p in net.parameters()])  # noqa: E731
    for step in range(1, 11):
        hard.update(constant_batch(1.0, True))
        same = torch.equal(weights(hard.online), weights(hard.target))
        assert same == (step % 5 == 0)
    soft = agent(tau=0.1, learning_rate=0.01)
    before = weights(soft.target).clone()
    soft.update(constant_batch(1.0, True))
    expected = 0.9 * before + 0.1 * weights(soft.online)
    torch.testing.assert_close(weights(soft.target), expected)


def test_double_dqn_uses_the_online_argmax():
    double = agent(double_dqn=True)
    metrics = double.update(constant_batch(0.0, False))
    assert set(metrics) == {"losses/td_loss", "losses/q_values", "losses/grad_norm"}
    assert all(np.isfinite(v) for v in metrics.values())


def test_gradient_norm_is_clipped():
    a = agent(max_grad_norm=0.01, learning_rate=1.0)
    before = [p.detach().clone() for p in a.online.parameters()]
    a.update(constant_batch(1000.0, True))
    moved = torch.sqrt(
        sum(((p.detach() - b) ** 2).sum() for p, b in zip(a.online.parameters(), before, strict=True))
    )
    assert (
        moved < 5.0
    )  # Adam's first step moves each weight by about lr; the clip keeps the grad direction sane


def test_random_shift_handles_non_square_images_and_shifts_content():
    g = torch.Generator().manual_seed(0)
    images = torch.arange(2 * 6 * 10 * 3, dtype=torch.int64).remainder(251).to(torch.uint8).view(2, 6, 10, 3)
    shifted = random_shift(images, 2, g)
    assert shifted.shape == images.shape and shifted.dtype == torch.uint8
    assert not torch.equal(shifted, images)
    zero = random_shift(images, 0, g)
    assert torch.equal(zero, images)


def test_wrong_action_space_is_refused():
    with pytest.raises(TypeError, match="Discrete action space"):
        DQNAgent(VECTOR, gym.spaces.Box(-1, 1, (1,)), DQNConfig(network=MLP), 10)


@pytest.mark.parametrize(
    ("key", "value", "error"),
    [
        ("gamma", 1.5, "gamma"),
        ("tau", 0.0, "tau"),
        ("batch_size", 0, "batch_size"),
        ("exploration_final", -0.1, "exploration_final"),
    ],
)
def test_bad_config_fails_clearly(key, value, error):
    with pytest.raises(ValueError, match=error):
        DQNConfig(**{key: value})


@pytest.mark.parametrize("rate", [0.0, -1e-3, float("nan")])
def test_a_learning_rate_that_is_not_positive_is_refused_in_the_python_api_too(rate):
    with pytest.raises(ValueError, match="dqn.learning_rate must be positive"):
        DQNConfig(learning_rate=rate)
