"""The acting copy: the network's forward pass for one observation in NumPy, separable convolutions folded,
computes the same Q-values and affordances, and follows every change of its source's weights (updates,
loaded checkpoints)."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from dqn_btom.dqn.acting import acting_copy
from dqn_btom.dqn.agent import DQNAgent
from dqn_btom.dqn.config import DQNConfig
from dqn_btom.dqn.networks import HeadConfig, NetworkConfig, QNetwork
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


def forward_in_torch(net: QNetwork, obs: dict[str, np.ndarray] | np.ndarray):
    batch = {k: torch.from_numpy(v[None]) for k, v in obs.items()} if isinstance(obs, dict) else obs[None]
    with torch.no_grad():
        q, aux = net.forward_with_aux(batch if isinstance(obs, dict) else torch.from_numpy(batch))
    return q[0].numpy(), None if aux is None else aux[0].numpy()


HEADS = {
    "plain": (HeadConfig(), 0),
    "dueling, auxiliary head": (HeadConfig(depth=2, dueling=True), 3),
    "affordances beside the image": (HeadConfig(affordances=True), 3),
    "affordances only": (HeadConfig(dueling=True, affordances=True, sees_image=False), 3),
}


@pytest.mark.parametrize("channels_last", [True, False])
@pytest.mark.parametrize("head", list(HEADS))
def test_the_numpy_copy_computes_the_q_values_and_affordances_of_the_network(channels_last, head):
    torch.manual_seed(0)
    head_config, aux_outputs = HEADS[head]
    config = NetworkConfig(**{**CNN.__dict__, "channels_last": channels_last, "head": head_config})
    net = QNetwork(IMAGES, 4, config, aux_outputs)
    copy = acting_copy(net)
    batch = observations(6)
    for i in range(6):
        obs = {k: v[i].numpy() for k, v in batch.items()}
        (q, aux), (q_torch, aux_torch) = copy(obs), forward_in_torch(net, obs)
        assert q.dtype == np.float32 and q.shape == (4,)
        np.testing.assert_allclose(q, q_torch, rtol=1e-5, atol=1e-6)
        if aux_outputs:
            np.testing.assert_allclose(aux, aux_torch, rtol=1e-5, atol=1e-6)
        else:
            assert aux is None and aux_torch is None


@pytest.mark.parametrize(
    ("backbone", "space", "obs"),
    [
        ("nature", gym.spaces.Box(0, 255, (36, 40, 3), np.uint8), None),
        ("mlp", gym.spaces.Box(-1.0, 1.0, (2,), np.float32), np.array([0.3, -0.7], np.float32)),
    ],
)
def test_the_numpy_copy_computes_the_other_backbones_too(backbone, space, obs):
    torch.manual_seed(1)
    if obs is None:  # nature flattens its last map: the copy must keep PyTorch's (C, H, W) order
        space = gym.spaces.Dict({"image": space})
        obs = {"image": np.random.default_rng(0).integers(0, 256, (36, 40, 3)).astype(np.uint8)}
    net = QNetwork(space, 3, NetworkConfig(backbone=backbone, hidden=16))
    np.testing.assert_allclose(acting_copy(net)(obs)[0], forward_in_torch(net, obs)[0], rtol=1e-5, atol=1e-6)


def test_a_network_with_a_module_the_copy_does_not_know_acts_through_pytorch_alike():
    a = make_agent()
    a.online.backbone[1].body[0] = torch.nn.GELU()  # an entry block's first activation
    assert acting_copy(a.online) is None
    obs = {k: v[0] for k, v in image_batch(seed=4).obs.items()}
    q_torch = q_of_the_network(a.online, obs)
    np.testing.assert_allclose(a.q_and_aux(obs)[0], q_torch, rtol=1e-5, atol=1e-6)
    assert a.act(obs, eval_mode=True) == int(np.argmax(q_torch))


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
        np.testing.assert_allclose(a.q_and_aux(obs)[0], expected, rtol=1e-5, atol=1e-6)
        a.update(image_batch(seed))
    other = make_agent(seed=1, policy_ema=policy_ema)
    before = a.q_and_aux(obs)[0]
    a.load_policy(other.state_dict())  # weights copied in place: the copy must notice
    after = a.q_and_aux(obs)[0]
    assert not np.allclose(after, before)
    np.testing.assert_allclose(after, q_of_the_network(a.greedy, obs), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(after, other.q_and_aux(obs)[0], rtol=1e-5, atol=1e-6)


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
    for (q, aux), one in zip(a.q_and_aux_many(singles), singles, strict=True):
        alone_q, alone_aux = a.q_and_aux(one)
        np.testing.assert_allclose(q, alone_q, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(aux, alone_aux, rtol=1e-5, atol=1e-6)


def test_perceiving_many_vectors_without_an_auxiliary_head():
    space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    config = DQNConfig(network=NetworkConfig(backbone="mlp", mlp_layers=(8,)))
    a = DQNAgent(space, gym.spaces.Discrete(2), config, 100, seed=0)
    vectors = [np.full(4, v, np.float32) for v in (-0.5, 0.1, 0.9)]
    for (q, aux), one in zip(a.q_and_aux_many(vectors), vectors, strict=True):
        np.testing.assert_allclose(q, a.q_and_aux(one)[0], rtol=1e-5, atol=1e-6)
        assert aux is None
    ((q, aux),) = a.q_and_aux_many(vectors[:1])  # a batch of one (the last drive still running)
    np.testing.assert_allclose(q, a.q_and_aux(vectors[0])[0], rtol=1e-5, atol=1e-6)


def test_the_numpy_copy_follows_any_stride_padding_and_pool_of_plain_convolutions():
    torch.manual_seed(3)
    net = QNetwork(IMAGES, 3, CNN)
    net.backbone = torch.nn.Sequential(  # every case the grid's backbones do not have, same feature size
        torch.nn.Conv2d(3, 6, 1, padding=1),
        torch.nn.ReLU(),
        torch.nn.Conv2d(6, 8, (3, 2), stride=(2, 1), padding=(0, 1)),
        torch.nn.MaxPool2d(2),
        torch.nn.Conv2d(8, net.image_features, 3, stride=2, padding=1, bias=False),
        torch.nn.AdaptiveAvgPool2d(1),
        torch.nn.Flatten(),
    )
    obs = {k: v[0].numpy() for k, v in observations(1, seed=5).items()}
    np.testing.assert_allclose(acting_copy(net)(obs)[0], forward_in_torch(net, obs)[0], rtol=1e-5, atol=1e-6)
