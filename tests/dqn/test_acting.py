"""The acting copy: separable convolutions folded into dense ones compute the same Q-values, and the copy
follows every change of its source's weights (updates, loaded checkpoints)."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from dqn_btom.dqn.acting import acting_copy
from dqn_btom.dqn.agent import DQNAgent
from dqn_btom.dqn.backbones import SeparableConv
from dqn_btom.dqn.config import DQNConfig
from dqn_btom.dqn.networks import NetworkConfig, QNetwork
from dqn_btom.dqn.replay import Batch

IMAGES = gym.spaces.Dict(
    {"image": gym.spaces.Box(0, 255, (16, 24, 3), np.uint8), "speed": gym.spaces.Box(0, 40, (1,), np.float32)}
)
CNN = NetworkConfig(width=8, entry_blocks=2, middle_blocks=1, hidden=16)


def observations(n: int, seed: int = 0) -> dict[str, torch.Tensor]:
    rng = np.random.default_rng(seed)
    return {
        "image": torch.from_numpy(rng.integers(0, 256, (n, 16, 24, 3)).astype(np.uint8)),
        "speed": torch.from_numpy(rng.uniform(0, 10, (n, 1)).astype(np.float32)),
    }


@pytest.mark.parametrize("channels_last", [True, False])
def test_the_folded_copy_computes_the_same_q_values_and_affordances_with_no_separable_convolution(
    channels_last,
):
    torch.manual_seed(0)
    net = QNetwork(IMAGES, 4, NetworkConfig(**{**CNN.__dict__, "channels_last": channels_last}), 3)
    folded = acting_copy(net).network()
    assert not any(isinstance(m, SeparableConv) for m in folded.modules())
    assert sum(isinstance(m, SeparableConv) for m in net.modules()) == 8  # the source keeps its own
    obs = observations(8)
    with torch.no_grad():
        (q, aux), (q_folded, aux_folded) = net.forward_with_aux(obs), folded.forward_with_aux(obs)
    torch.testing.assert_close(q_folded, q, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(aux_folded, aux, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    ("backbone", "space"),
    [
        ("nature", gym.spaces.Box(0, 255, (36, 36, 3), np.uint8)),
        ("mlp", gym.spaces.Box(-1.0, 1.0, (2,), np.float32)),
    ],
)
def test_a_network_without_separable_convolutions_has_no_copy(backbone, space):
    assert acting_copy(QNetwork(space, 3, NetworkConfig(backbone=backbone))) is None


def image_batch(seed: int, n: int = 16) -> Batch:
    rng = np.random.default_rng(seed)
    obs, next_obs = ({k: v.numpy() for k, v in observations(n, seed + i).items()} for i in (0, 100))
    return Batch(
        obs,
        rng.integers(0, 3, n),
        rng.normal(0, 1, n).astype(np.float32),
        next_obs,
        np.zeros(n, bool),
        np.full(n, 0.9, np.float32),
    )


def make_agent(seed: int = 0, **overrides) -> DQNAgent:
    config = DQNConfig(network=CNN, learning_rate=0.01, exploration_initial=0.0, exploration_final=0.0)
    return DQNAgent(IMAGES, gym.spaces.Discrete(3), DQNConfig(**{**config.__dict__, **overrides}), 100, seed)


def q_of_the_network(net: QNetwork, obs: dict[str, np.ndarray]) -> np.ndarray:
    with torch.no_grad():
        return net({k: torch.from_numpy(v[None]) for k, v in obs.items()})[0].numpy()


@pytest.mark.parametrize("policy_ema", [0.0, 0.5])
def test_acting_follows_every_update_and_every_loaded_checkpoint(policy_ema):
    a = make_agent(policy_ema=policy_ema)
    obs = {k: v[0] for k, v in image_batch(seed=7).obs.items()}
    for seed in range(3):
        expected = q_of_the_network(a.greedy, obs)
        np.testing.assert_allclose(a.perceive(obs)[0], expected, rtol=1e-5, atol=1e-6)
        a.update(image_batch(seed))
    other = make_agent(seed=1, policy_ema=policy_ema)
    before = a.perceive(obs)[0]
    a.load_policy(other.state_dict())  # weights copied in place: the copy must notice
    after = a.perceive(obs)[0]
    assert not np.allclose(after, before)
    np.testing.assert_allclose(after, q_of_the_network(a.greedy, obs), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(after, other.perceive(obs)[0], rtol=1e-5, atol=1e-6)


def test_exploring_acts_with_the_online_net_as_it_is_after_each_update():
    a = make_agent(policy_ema=0.01)
    obs = [{k: v[i] for k, v in image_batch(seed=9, n=64).obs.items()} for i in range(64)]
    for seed in range(5):
        a.update(image_batch(seed))
        online = [int(np.argmax(q_of_the_network(a.online, o))) for o in obs]
        assert [a.act(o) for o in obs] == online


def test_perceiving_many_in_one_batch_gives_each_observation_what_perceiving_it_alone_does():
    config = DQNConfig(network=CNN, aux_weight=1.0, policy_ema=0.5)
    a = DQNAgent(IMAGES, gym.spaces.Discrete(3), config, 100, seed=2, aux_outputs=2)
    batch = image_batch(seed=3).obs
    singles = [{k: v[i] for k, v in batch.items()} for i in range(5)]
    for (q, aux), one in zip(a.perceive_many(singles), singles, strict=True):
        alone_q, alone_aux = a.perceive(one)
        np.testing.assert_allclose(q, alone_q, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(aux, alone_aux, rtol=1e-5, atol=1e-6)


def test_perceiving_many_vectors_without_an_auxiliary_head():
    space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    config = DQNConfig(network=NetworkConfig(backbone="mlp", mlp_layers=(8,)))
    a = DQNAgent(space, gym.spaces.Discrete(2), config, 100, seed=0)
    vectors = [np.full(4, v, np.float32) for v in (-0.5, 0.1, 0.9)]
    for (q, aux), one in zip(a.perceive_many(vectors), vectors, strict=True):
        np.testing.assert_allclose(q, a.perceive(one)[0], rtol=1e-5, atol=1e-6)
        assert aux is None
    ((q, aux),) = a.perceive_many(vectors[:1])  # a batch of one (the last drive still running)
    np.testing.assert_allclose(q, a.perceive(vectors[0])[0], rtol=1e-5, atol=1e-6)
