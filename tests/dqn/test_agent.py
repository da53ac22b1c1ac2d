import re

import gymnasium as gym
import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from dqn_btom.dqn.agent import DQNAgent, random_shift
from dqn_btom.dqn.config import DQNConfig, linear_schedule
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


def random_batch(n: int = 64, seed: int = 0) -> Batch:
    rng = np.random.default_rng(seed)
    return Batch(
        rng.uniform(-1, 1, (n, 2)).astype(np.float32),
        rng.integers(0, 3, n),
        rng.normal(0, 1, n).astype(np.float32),
        rng.uniform(-1, 1, (n, 2)).astype(np.float32),
        rng.random(n) < 0.3,
        np.full(n, 0.9, np.float32),
    )


def chosen_q(a: DQNAgent, batch: Batch) -> torch.Tensor:
    with torch.no_grad():
        q = a.online(torch.from_numpy(batch.obs))
    return q[torch.arange(len(batch.action)), torch.from_numpy(batch.action)]


def td_targets_by_hand(a: DQNAgent, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
    """The Double-DQN target r + g Q'(s', argmax_a Q(s', a)) and the vanilla r + g max_a Q'(s', a)."""
    with torch.no_grad():
        next_obs = torch.from_numpy(batch.next_obs)
        online_next, target_next = a.online(next_obs), a.target(next_obs)
    assert (online_next.argmax(1) != target_next.argmax(1)).sum() >= 10, "the nets must disagree"
    keep = torch.from_numpy(batch.discount) * torch.from_numpy(~batch.terminated).float()
    reward = torch.from_numpy(batch.reward)
    double = reward + keep * target_next[torch.arange(len(reward)), online_next.argmax(1)]
    return double, reward + keep * target_next.max(1).values


def perturb_target(a: DQNAgent) -> None:
    """A target net that disagrees with the online one about the best action."""
    torch.manual_seed(1)
    with torch.no_grad():
        for p in a.target.parameters():
            p.add_(torch.randn_like(p))


@pytest.mark.parametrize("double_dqn", [True, False])
def test_the_td_loss_is_against_the_double_or_the_vanilla_target_computed_by_hand(double_dqn):
    a = agent(double_dqn=double_dqn, huber_delta=100.0)  # Huber = MSE / 2 here: every error counts
    perturb_target(a)
    batch = random_batch()
    q = chosen_q(a, batch)
    double, vanilla = td_targets_by_hand(a, batch)
    expected = F.huber_loss(q, double if double_dqn else vanilla, delta=100.0).item()
    other = F.huber_loss(q, vanilla if double_dqn else double, delta=100.0).item()
    assert abs(expected - other) > 0.05 * expected  # the two targets are told apart
    assert a.update(batch)["losses/td_loss"] == pytest.approx(expected, rel=1e-5)


def test_the_huber_delta_sets_where_the_loss_turns_linear():
    batch = constant_batch(50.0, True)
    losses = {delta: agent(huber_delta=delta).update(batch)["losses/td_loss"] for delta in (1.0, 2.0)}
    error = 50.0 - chosen_q(agent(), batch).mean().item()  # the same weights: the same seed
    for delta, loss in losses.items():
        assert loss == pytest.approx(delta * (abs(error) - 0.5 * delta), rel=1e-4)


def test_the_gradient_is_clipped_to_max_grad_norm_and_keeps_its_direction():
    batch = constant_batch(1000.0, True)
    free, clipped = agent(max_grad_norm=1e12), agent(max_grad_norm=0.01)
    norms = {name: a.update(batch)["losses/grad_norm"] for name, a in (("free", free), ("clip", clipped))}
    grad = lambda a: torch.cat([p.grad.flatten() for p in a.online.parameters()])  # noqa: E731
    assert norms["free"] == pytest.approx(norms["clip"]) and norms["free"] > 1.0  # reported before the clip
    assert grad(free).norm().item() == pytest.approx(norms["free"], rel=1e-4)
    assert grad(clipped).norm().item() == pytest.approx(0.01, rel=1e-3)
    torch.testing.assert_close(grad(clipped), grad(free) * (0.01 / norms["free"]), rtol=1e-3, atol=1e-9)


def test_the_q_values_metric_is_the_mean_q_of_the_actions_taken():
    a = agent()
    batch = random_batch()
    before = chosen_q(a, batch).mean().item()
    assert a.update(batch)["losses/q_values"] == pytest.approx(before, rel=1e-5)


def test_a_checkpoint_of_another_config_names_every_key_that_differs():
    saved = agent(gamma=0.5, batch_size=16).state_dict()
    with pytest.raises(
        ValueError,
        match=r"^checkpoint was made with a different DQN config \(differs in: batch_size, gamma\)$",
    ):
        agent().load_state_dict(saved)


def test_each_exploratory_act_is_one_step_of_the_schedule():
    a = agent(exploration_fraction=0.1)  # epsilon from 1.0 to 0.05 over 100 steps
    for _ in range(50):
        a.act(np.zeros(2, np.float32))
    assert a.steps == 50 and a.epsilon == pytest.approx(0.525)
    assert a.state_dict()["epsilon"] == pytest.approx(0.525)  # recorded for inspection


def test_the_default_seed_is_zero_and_the_target_net_is_frozen():
    default = DQNAgent(VECTOR, gym.spaces.Discrete(3), DQNConfig(network=MLP), total_timesteps=10)
    obs = np.ones((1, 2), np.float32)
    np.testing.assert_array_equal(default.q_values(obs), agent().q_values(obs))
    assert not any(p.requires_grad for p in default.target.parameters())


def test_an_auxiliary_head_exists_only_with_a_positive_aux_weight():
    def make(weight: float, **kw) -> DQNAgent:
        config = DQNConfig(network=SMALL_CNN, aux_weight=weight)
        return DQNAgent(IMAGES, gym.spaces.Discrete(3), config, 10, **kw)

    assert make(0.0, aux_outputs=2).aux_outputs == 0 and make(1.0, aux_outputs=2).aux_outputs == 2
    assert make(1.0).aux_outputs == 0  # none asked for


def test_the_wrong_action_space_is_named():
    with pytest.raises(TypeError, match="^DQN needs a Discrete action space, got Box$"):
        DQNAgent(VECTOR, gym.spaces.Box(-1, 1, (1,)), DQNConfig(network=MLP), 10)


def test_bfloat16_runs_the_forward_pass_in_bfloat16():
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 2)).astype(np.float32)
    full, half = agent().q_values(obs), agent(precision="bfloat16").q_values(obs)
    assert not np.array_equal(full, half)  # the same weights, rounded to bfloat16 on the way
    np.testing.assert_allclose(half, full, rtol=0.05, atol=0.02)


IMAGES = gym.spaces.Dict(
    {"image": gym.spaces.Box(0, 255, (12, 12, 3), np.uint8), "speed": gym.spaces.Box(0, 40, (1,), np.float32)}
)
SMALL_CNN = NetworkConfig(width=4, entry_blocks=1, hidden=16)


def image_batch(n: int = 16) -> Batch:
    rng = np.random.default_rng(3)
    image = lambda: rng.integers(0, 256, (n, 12, 12, 3)).astype(np.uint8)  # noqa: E731
    speed = lambda: rng.uniform(0, 10, (n, 1)).astype(np.float32)  # noqa: E731
    return Batch(
        {"image": image(), "speed": speed()},
        rng.integers(0, 3, n),
        rng.normal(0, 1, n).astype(np.float32),
        {"image": image(), "speed": speed()},
        np.zeros(n, bool),
        np.full(n, 0.9, np.float32),
    )


def test_updates_see_randomly_shifted_images_and_acting_sees_them_as_they_are():
    a = DQNAgent(IMAGES, gym.spaces.Discrete(3), DQNConfig(network=SMALL_CNN, augment_shift=2), 100, seed=0)
    batch = image_batch()
    generator = torch.Generator()
    generator.set_state(a.augment_generator.get_state())  # the shifts update() is about to draw
    shifted = {
        name: {
            "image": random_shift(torch.from_numpy(obs["image"]), 2, generator),
            "speed": torch.from_numpy(obs["speed"]),
        }
        for name, obs in (("obs", batch.obs), ("next_obs", batch.next_obs))
    }
    with torch.no_grad():
        rows = torch.arange(16)
        q = a.online(shifted["obs"])[rows, torch.from_numpy(batch.action)]
        target = torch.from_numpy(batch.reward) + 0.9 * a.target(shifted["next_obs"]).max(1).values
    expected = F.huber_loss(q, target).item()
    assert a.update(batch)["losses/td_loss"] == pytest.approx(expected, rel=1e-5)
    single = {k: v[0] for k, v in batch.obs.items()}
    assert len({a.act(single, eval_mode=True) for _ in range(5)}) == 1
    np.testing.assert_array_equal(a.q_values(batch.obs), a.q_values(batch.obs))  # no shift when acting


def test_the_policy_average_follows_the_online_net_by_policy_ema_and_acts_greedily():
    weights = lambda net: torch.cat([p.flatten() for p in net.parameters()])  # noqa: E731
    plain = agent(learning_rate=0.01)
    assert plain.average is None and plain.greedy is plain.online
    a = agent(learning_rate=0.01, policy_ema=0.25, exploration_initial=0.0, exploration_final=0.0)
    before = weights(a.average).clone()
    a.update(random_batch())
    torch.testing.assert_close(weights(a.average), 0.75 * before + 0.25 * weights(a.online))
    for seed in range(1, 40):  # until the average and the online net disagree on some observation
        a.update(random_batch(seed=seed))
    obs = np.random.default_rng(1).uniform(-1, 1, (256, 2)).astype(np.float32)
    with torch.no_grad():
        online = a.online(torch.from_numpy(obs)).argmax(1).numpy()
        average = a.average(torch.from_numpy(obs)).argmax(1).numpy()
    differ = np.flatnonzero(online != average)
    assert len(differ) > 0
    i = differ[0]
    assert a.act(obs[i], eval_mode=True) == average[i]  # greedy: the average
    assert a.act(obs[i]) == online[i]  # exploring (epsilon 0 here): the online net
    np.testing.assert_array_equal(a.q_values(obs).argmax(1), average)


def test_a_checkpoint_restores_the_policy_average_and_an_old_one_without_it_acts_with_its_online_net():
    a = agent(learning_rate=0.01, policy_ema=0.1)
    for seed in range(5):
        a.update(random_batch(seed=seed))
    restored = agent(learning_rate=0.01, policy_ema=0.1)
    restored.load_state_dict(a.state_dict())
    obs = np.random.default_rng(2).uniform(-1, 1, (64, 2)).astype(np.float32)
    np.testing.assert_array_equal(restored.q_values(obs), a.q_values(obs))
    acting = agent(policy_ema=0.1)
    acting.load_policy(a.state_dict())
    np.testing.assert_array_equal(acting.q_values(obs), a.q_values(obs))
    old = {**a.state_dict(), "average": None}  # a checkpoint from before policy_ema
    acting.load_policy(old)
    with torch.no_grad():
        np.testing.assert_allclose(acting.q_values(obs), a.online(torch.from_numpy(obs)).numpy(), rtol=1e-6)


@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_policy_ema_outside_0_1_is_refused_in_one_line(value):
    with pytest.raises(ValueError, match="policy_ema"):
        DQNConfig(policy_ema=value)


def test_a_checkpoint_written_before_a_config_key_existed_resumes_with_its_default():
    a = agent(learning_rate=0.01)
    a.update(random_batch())
    old = a.state_dict()
    old["config"] = {k: v for k, v in old["config"].items() if k != "policy_ema"}  # before policy_ema
    del old["average"]
    resumed = agent(learning_rate=0.01)
    resumed.load_state_dict(old)
    obs = np.random.default_rng(3).uniform(-1, 1, (16, 2)).astype(np.float32)
    np.testing.assert_array_equal(resumed.q_values(obs), a.q_values(obs))
    with pytest.raises(ValueError, match="policy_ema"):  # a run that now asks for an average differs
        agent(learning_rate=0.01, policy_ema=0.1).load_state_dict(old)


def test_advantage_learning_lowers_the_target_of_a_non_greedy_action_by_alpha_times_its_gap():
    a = agent(huber_delta=100.0, action_gap=0.5)
    perturb_target(a)  # its greedy action differs from some of the actions taken
    batch = random_batch()
    q = chosen_q(a, batch)
    _, vanilla = td_targets_by_hand(a, batch)
    with torch.no_grad():
        here = a.target(torch.from_numpy(batch.obs))
    taken = here[torch.arange(len(q)), torch.from_numpy(batch.action).long()]
    gap = here.max(1).values - taken
    assert (gap > 1e-3).sum() >= 10 and (gap == 0).any()  # greedy and non-greedy actions both taken
    expected = F.huber_loss(q, vanilla - 0.5 * gap, delta=100.0).item()
    assert expected != pytest.approx(F.huber_loss(q, vanilla, delta=100.0).item(), rel=0.05)
    assert a.update(batch)["losses/td_loss"] == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("value", [-0.1, 1.0, float("nan")])
def test_action_gap_outside_0_1_is_refused_in_one_line(value):
    with pytest.raises(ValueError, match="action_gap"):
        DQNConfig(action_gap=value)


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"total_timesteps": 0}, "DQNAgent total_timesteps must be an integer >= 1, got 0"),
        ({"total_timesteps": 1.5}, "DQNAgent total_timesteps must be an integer >= 1, got 1.5"),
        ({"total_timesteps": 10, "aux_outputs": -1}, "DQNAgent aux_outputs must be an integer >= 0, got -1"),
    ],
)
def test_the_agent_refuses_a_bad_budget_or_head_size_in_one_line(keys, message):
    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        DQNAgent(env.observation_space, env.action_space, DQNConfig(network=NetworkConfig(width=8)), **keys)


def test_an_agent_that_only_acts_builds_no_optimizer_and_one_that_learns_gets_it_at_its_first_update():
    acting = agent()
    acting.act(np.zeros(2, np.float32), eval_mode=True)
    assert acting._optimizer is None
    learner = agent(learning_rate=0.01)
    before = [p.detach().clone() for p in learner.online.parameters()]
    learner.update(constant_batch(1.0, True))
    assert learner._optimizer is not None and learner.optimizer.param_groups[0]["lr"] == 0.01
    assert any(not torch.equal(a, b) for a, b in zip(before, learner.online.parameters(), strict=True))
    again = agent(learning_rate=0.01)
    again.load_state_dict(learner.state_dict())
    assert again.optimizer.state_dict()["state"].keys() == learner.optimizer.state_dict()["state"].keys()
