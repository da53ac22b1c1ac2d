import gymnasium as gym
import numpy as np
import pytest
import torch

from dqn_btom.dqn.networks import NetworkConfig, QNetwork, count_macs, count_parameters

IMAGE = gym.spaces.Dict(
    {
        "image": gym.spaces.Box(0, 255, (72, 128, 6), np.uint8),
        "speed": gym.spaces.Box(0, 40, (1,), np.float32),
        "set_gap": gym.spaces.Box(0, 8, (1,), np.float32),
    }
)


def batch(n: int = 4) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return {
        "image": torch.randint(0, 256, (n, 72, 128, 6), dtype=torch.uint8, generator=g),
        "speed": torch.rand(n, 1, generator=g),
        "set_gap": torch.rand(n, 1, generator=g),
    }


@pytest.mark.parametrize("backbone", ["xception_lite", "nature"])
def test_image_backbones_give_one_q_value_per_action(backbone):
    net = QNetwork(IMAGE, 5, NetworkConfig(backbone=backbone))
    q = net(batch())
    assert q.shape == (4, 5) and q.dtype == torch.float32


def test_scalars_reach_the_q_values():
    net = QNetwork(IMAGE, 3, NetworkConfig(width=8))
    obs = batch(1)
    other = {**obs, "set_gap": obs["set_gap"] + 5.0}
    assert not torch.allclose(net(obs), net(other))


def test_xception_lite_is_residual_depthwise_separable_and_sized_by_config():
    small = QNetwork(IMAGE, 3, NetworkConfig(width=16, middle_blocks=0))
    large = QNetwork(IMAGE, 3, NetworkConfig(width=32, middle_blocks=2))
    depthwise = [
        m for m in large.modules() if isinstance(m, torch.nn.Conv2d) and m.groups == m.in_channels > 1
    ]
    assert len(depthwise) >= 2 * 2 + 3 * 2 + 1  # entry, middle and exit flows
    assert count_parameters(large) > 2 * count_parameters(small)
    example = {k: v[:1] for k, v in batch().items()}
    assert count_macs(large, example) > count_macs(small, example) > 0


def test_macs_count_matches_a_hand_computed_layer():
    layer = torch.nn.Sequential(
        torch.nn.Conv2d(3, 8, 3, padding=1), torch.nn.Flatten(), torch.nn.Linear(8 * 4 * 4, 2)
    )
    assert count_macs(layer, torch.zeros(1, 3, 4, 4)) == 8 * 16 * 3 * 9 + 8 * 16 * 2


def test_channels_last_and_contiguous_layouts_compute_the_same_q_values():
    torch.manual_seed(0)
    fast = QNetwork(IMAGE, 4, NetworkConfig(width=8, channels_last=True))
    plain = QNetwork(IMAGE, 4, NetworkConfig(width=8, channels_last=False))
    plain.load_state_dict(fast.state_dict())
    torch.testing.assert_close(fast(batch()), plain(batch()), rtol=1e-4, atol=1e-5)


def test_mlp_for_vector_observations():
    net = QNetwork(gym.spaces.Box(-1, 1, (4,), np.float32), 2, NetworkConfig(backbone="mlp"))
    assert net(torch.zeros(3, 4)).shape == (3, 2)


def test_bad_networks_fail_before_any_work():
    with pytest.raises(ValueError, match="unknown backbone 'resnet'; valid: mlp, nature, xception_lite"):
        NetworkConfig(backbone="resnet")
    tiny = gym.spaces.Dict({"image": gym.spaces.Box(0, 255, (12, 20, 3), np.uint8)})
    with pytest.raises(
        ValueError, match="image 12x20 is too small for backbone 'xception_lite': it needs >= 16x16"
    ):
        QNetwork(tiny, 2, NetworkConfig())
    with pytest.raises(ValueError, match="too small for backbone 'nature'"):
        QNetwork(tiny, 2, NetworkConfig(backbone="nature"))
    with pytest.raises(ValueError, match="backbone 'mlp' takes vector observations"):
        QNetwork(IMAGE, 2, NetworkConfig(backbone="mlp"))


@pytest.mark.parametrize("channels", [3, 4, 16])
def test_the_entry_shortcut_is_a_stride_2_pointwise_conv_and_trains_in_channels_last(channels):
    # fewer input channels than oneDNN's channel block once corrupted the heap here (a strided 1x1
    # convolution's backward on channels_last input): same values and weight gradients as the reference
    from dqn_btom.dqn.backbones import EntryBlock

    torch.manual_seed(0)
    block = EntryBlock(channels, 8).to(memory_format=torch.channels_last)
    x = torch.randn(4, channels, 9, 16).contiguous(memory_format=torch.channels_last)
    for _ in range(20):  # repeated: the corruption did not always show on the first call
        block.zero_grad()
        block.shortcut(x[:, :, ::2, ::2]).square().sum().backward()
    weight = block.shortcut.weight.detach().contiguous().requires_grad_(True)
    reference = torch.nn.functional.conv2d(x.contiguous(), weight, block.shortcut.bias.detach(), stride=2)
    reference.square().sum().backward()
    assert torch.allclose(block.shortcut(x[:, :, ::2, ::2]), reference, atol=1e-5)
    assert torch.allclose(block.shortcut.weight.grad, weight.grad, atol=1e-4)
    assert block(x).shape == (4, 8, 5, 8)
