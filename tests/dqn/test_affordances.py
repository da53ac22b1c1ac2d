"""The auxiliary head and the affordance-reading Q head: what each loss trains, what each head reads,
and the dueling output."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from dqn_btom.dqn.agent import DQNAgent, DQNConfig, auxiliary_loss
from dqn_btom.dqn.networks import HeadConfig, NetworkConfig, QNetwork
from dqn_btom.dqn.replay import Batch

SPACE = gym.spaces.Dict(
    {
        "image": gym.spaces.Box(0, 255, (16, 16, 3), np.uint8),
        "speed": gym.spaces.Box(0, 40, (1,), np.float32),
    }
)
AFFORDANCES = HeadConfig(depth=2, dueling=True, affordances=True, sees_image=False)


def obs(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "image": rng.integers(0, 256, (n, 16, 16, 3)).astype(np.uint8),
        "speed": rng.uniform(0, 10, (n, 1)).astype(np.float32),
    }


def net(head: HeadConfig, aux: int = 2) -> QNetwork:
    torch.manual_seed(0)
    return QNetwork(SPACE, 4, NetworkConfig(width=4, entry_blocks=1, hidden=16, head=head), aux_outputs=aux)


def tensors(batch: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(v) for k, v in batch.items()}


def test_dueling_q_is_the_value_plus_centred_advantages():
    q_net = net(HeadConfig(dueling=True), aux=0)
    x = tensors(obs(5))
    inputs, _ = q_net.head_inputs(x)
    hidden = q_net.head[:-1](inputs)
    output = q_net.head[-1]
    value, advantage = output.value(hidden), output.advantage(hidden)
    torch.testing.assert_close(q_net(x), value + advantage - advantage.mean(dim=1, keepdim=True))
    torch.testing.assert_close(q_net(x).mean(dim=1, keepdim=True), value)


def test_head_depth_is_the_number_of_hidden_layers():
    for depth in (1, 3):
        linear = [m for m in net(HeadConfig(depth=depth), aux=0).head if isinstance(m, torch.nn.Linear)]
        assert len(linear) == depth


def test_an_affordance_head_reads_the_prediction_and_passes_no_gradient_into_the_backbone():
    q_net = net(AFFORDANCES)
    x = tensors(obs(6))
    q, aux = q_net.forward_with_aux(x)
    q.sum().backward()
    assert all(p.grad is None or not p.grad.any() for p in q_net.backbone.parameters())
    assert all(p.grad is None or not p.grad.any() for p in q_net.aux_head.parameters())
    # the image still reaches the Q-values, through the affordances alone
    with torch.no_grad():
        q_net.aux_head[-1].bias.add_(1.0)
    assert not torch.allclose(q_net(x), q.detach())
    assert q_net.head_reads_affordances_only
    assert not net(HeadConfig(affordances=True), aux=2).head_reads_affordances_only


@pytest.mark.parametrize(
    ("head", "error"),
    [
        ({"affordances": False, "sees_image": False}, "would see no image"),
        ({"depth": 0}, "head.depth must be >= 1"),
    ],
)
def test_head_misconfiguration_fails_clearly(head, error):
    with pytest.raises(ValueError, match=error):
        HeadConfig(**head)
    with pytest.raises(ValueError, match="head.affordances needs auxiliary targets"):
        net(HeadConfig(affordances=True), aux=0)


def batch_of(x: dict[str, np.ndarray], targets: np.ndarray, relabelled: np.ndarray | None = None) -> Batch:
    n = len(targets)
    return Batch(
        x,
        np.zeros(n, np.int64),
        np.zeros(n, np.float32),
        x,
        np.zeros(n, bool),
        np.full(n, 0.9, np.float32),
        extras={"aux_targets": targets},
        relabelled=relabelled,
    )


def test_the_auxiliary_regression_learns_what_the_image_shows():
    config = DQNConfig(learning_rate=3e-3, aux_weight=1.0, network=NetworkConfig(width=8, entry_blocks=1))
    agent = DQNAgent(SPACE, gym.spaces.Discrete(3), config, total_timesteps=100, seed=0, aux_outputs=1)
    x = obs(64, seed=1)
    x["image"][:] = (np.arange(64) * 4).astype(np.uint8)[:, None, None, None]  # one brightness per frame
    targets = (x["image"][:, 0, 0, :1] / 255.0).astype(np.float32)  # ... which is the target
    losses = [agent.update(batch_of(x, targets))["losses/aux_loss"] for _ in range(150)]
    assert losses[-1] < 0.05 * losses[0]


def test_the_auxiliary_loss_leaves_out_relabelled_rows():
    prediction = torch.zeros(4, 2)
    targets = np.array([[1.0, 1.0], [3.0, 3.0], [5.0, 5.0], [7.0, 7.0]], np.float32)
    x = obs(4)
    assert auxiliary_loss(prediction, batch_of(x, targets)).item() == pytest.approx(84 / 4)
    kept = auxiliary_loss(prediction, batch_of(x, targets, np.array([False, True, True, False])))
    assert kept.item() == pytest.approx((1 + 49) / 2)


def test_with_an_affordance_head_the_td_target_reads_the_online_perception():
    config = DQNConfig(gamma=0.5, aux_weight=1.0, double_dqn=True, network=NetworkConfig(width=4,
                       entry_blocks=1, hidden=16, head=AFFORDANCES))  # fmt: skip
    agent = DQNAgent(SPACE, gym.spaces.Discrete(4), config, total_timesteps=100, seed=0, aux_outputs=2)
    with torch.no_grad():  # make the target's perception differ from the online one's
        for p in agent.target.backbone.parameters():
            p.mul_(-3.0)
    x, nxt = obs(8, 1), obs(8, 2)
    zeros = {"aux_targets": np.zeros((8, 2), np.float32)}
    batch = Batch(x, np.zeros(8, np.int64), np.ones(8, np.float32), nxt, np.zeros(8, bool),
                  np.full(8, 0.5, np.float32), extras=zeros)  # fmt: skip
    with torch.no_grad():
        inputs, _ = agent.online.head_inputs(tensors(nxt))
        best = agent.online.head(inputs).argmax(dim=1, keepdim=True)
        expected_target = 1.0 + 0.5 * agent.target.head(inputs).gather(1, best).squeeze(1)
        q = agent.online(tensors(x))[:, 0]
    metrics = agent.update(batch)
    expected = torch.nn.functional.huber_loss(q, expected_target).item()
    assert metrics["losses/td_loss"] == pytest.approx(expected, rel=1e-5)


def test_with_an_affordance_head_advantage_learning_reads_the_online_perception_of_the_state():
    """-alpha (V'(s) - Q'(s, a)) by the target's head on the online net's affordances of s."""
    network = NetworkConfig(width=4, entry_blocks=1, hidden=16, head=AFFORDANCES)
    config = DQNConfig(gamma=0.5, aux_weight=1.0, action_gap=0.5, huber_delta=100.0, network=network)
    agent = DQNAgent(SPACE, gym.spaces.Discrete(4), config, total_timesteps=100, seed=0, aux_outputs=2)
    torch.manual_seed(1)
    with torch.no_grad():  # a target head that disagrees with the online one about the best action
        for p in agent.target.parameters():
            p.add_(torch.randn_like(p))
    x, nxt = obs(8, 1), obs(8, 2)
    action = np.arange(8) % 4
    batch = Batch(x, action, np.ones(8, np.float32), nxt, np.zeros(8, bool), np.full(8, 0.5, np.float32),
                  extras={"aux_targets": np.zeros((8, 2), np.float32)})  # fmt: skip
    rows = torch.arange(8)
    with torch.no_grad():
        next_inputs, _ = agent.online.head_inputs(tensors(nxt))
        vanilla = 1.0 + 0.5 * agent.target.head(next_inputs).max(dim=1).values
        inputs, _ = agent.online.head_inputs(tensors(x))
        here = agent.target.head(inputs)
        gap = here.max(dim=1).values - here[rows, torch.from_numpy(action)]
        q = agent.online.head(inputs)[rows, torch.from_numpy(action)]
    assert (gap > 1e-3).sum() >= 3  # some non-greedy actions: the gap matters
    expected = torch.nn.functional.huber_loss(q, vanilla - 0.5 * gap, delta=100.0).item()
    assert agent.update(batch)["losses/td_loss"] == pytest.approx(expected, rel=1e-5)


def test_the_auxiliary_loss_is_the_mean_squared_error_over_the_rows_under_their_own_goal():
    prediction = torch.tensor([[1.0, 2.0], [0.0, 0.0], [3.0, -1.0]])
    targets = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]], np.float32)
    empty = np.zeros((3, 1), np.float32)
    batch = Batch(
        empty,
        np.zeros(3, np.int64),
        np.zeros(3, np.float32),
        empty,
        np.zeros(3, bool),
        np.ones(3, np.float32),
        extras={"aux_targets": targets},
    )
    per_row = [(1 + 4) / 2, (1 + 1) / 2, (4 + 4) / 2]
    assert auxiliary_loss(prediction, batch).item() == pytest.approx(np.mean(per_row))
    batch.relabelled = np.array([True, True, False])  # one row kept: its own error, not half of it
    assert auxiliary_loss(prediction, batch).item() == pytest.approx(per_row[2])
    batch.relabelled = np.array([True, True, True])
    assert auxiliary_loss(prediction, batch).item() == 0.0
