"""Q-networks: an image backbone (``xception_lite`` or ``nature``) or an ``mlp``, and a Q head.

Dict observations: the image (uint8, HxWxC) goes through the backbone, every other entry (speed, set
gap, belief summary, ...) is flattened and joins the image features before the head. Pixels become
floats inside ``forward``, so the replay buffer and the agent move uint8 only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn

IMAGE_KEY = "image"


@dataclass(frozen=True)
class NetworkConfig:
    """Which backbone, and its size. ``width``/``middle_blocks``/``entry_blocks`` size xception_lite."""

    backbone: str = "xception_lite"
    width: int = 32
    entry_blocks: int = 2
    middle_blocks: int = 1
    hidden: int = 256
    mlp_layers: tuple[int, ...] = (128, 128)
    channels_last: bool = True  # measured faster on CPU for both image backbones

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise ValueError(f"unknown backbone {self.backbone!r}; valid: {', '.join(sorted(BACKBONES))}")
        if self.width < 1 or self.entry_blocks < 1 or self.middle_blocks < 0 or self.hidden < 1:
            raise ValueError("network width, entry_blocks and hidden must be >= 1, middle_blocks >= 0")


class SeparableConv(nn.Sequential):
    """Depthwise 3x3 then pointwise 1x1: Xception's building block."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__(
            nn.Conv2d(c_in, c_in, 3, padding=1, groups=c_in, bias=False),
            nn.Conv2d(c_in, c_out, 1),
        )


class EntryBlock(nn.Module):
    """ReLU-SepConv-ReLU-SepConv-MaxPool/2 with a strided 1x1 shortcut (Xception's entry flow)."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.ReLU(),
            SeparableConv(c_in, c_out),
            nn.ReLU(),
            SeparableConv(c_out, c_out),
            nn.MaxPool2d(3, stride=2, padding=1),
        )
        self.shortcut = nn.Conv2d(c_in, c_out, 1, stride=2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.shortcut(x)


class MiddleBlock(nn.Module):
    """Three ReLU-SepConv layers with an identity shortcut (Xception's middle flow)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        for _ in range(3):
            layers += [nn.ReLU(), SeparableConv(channels, channels)]
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


def xception_lite(in_channels: int, config: NetworkConfig) -> tuple[nn.Module, int]:
    """A scaled-down Xception: stride-4 stem, entry blocks doubling width, middle blocks, exit, pooling.

    No BatchNorm: with a target network, running statistics would differ between the online and the
    target copy. Returns the module and its feature size.
    """
    w = config.width
    layers: list[nn.Module] = [nn.Conv2d(in_channels, w, 4, stride=4)]
    channels = w
    for i in range(config.entry_blocks):
        out = w * 2**i  # the first block keeps the stem's width: it runs at the highest resolution
        layers.append(EntryBlock(channels, out))
        channels = out
    layers += [MiddleBlock(channels) for _ in range(config.middle_blocks)]
    exit_channels = channels * 2
    layers += [SeparableConv(channels, exit_channels), nn.ReLU(), nn.AdaptiveAvgPool2d(1), nn.Flatten()]
    return nn.Sequential(*layers), exit_channels


def nature(in_channels: int, config: NetworkConfig, image_shape: tuple[int, int]) -> tuple[nn.Module, int]:
    """Mnih et al. (2015): three convolutions and a flatten (its positional features are kept)."""
    net = nn.Sequential(
        nn.Conv2d(in_channels, 32, 8, stride=4),
        nn.ReLU(),
        nn.Conv2d(32, 64, 4, stride=2),
        nn.ReLU(),
        nn.Conv2d(64, 64, 3, stride=1),
        nn.ReLU(),
        nn.Flatten(),
    )
    with torch.no_grad():
        size = net(torch.zeros(1, in_channels, *image_shape)).shape[1]
    return net, size


BACKBONES = {"xception_lite": xception_lite, "nature": nature, "mlp": None}
# Smallest image each backbone can take: xception_lite needs its stride-4 stem plus one pixel per
# entry block; nature needs its 8x8/4, 4x4/2 and 3x3/1 convolutions.
_MIN_IMAGE = {"nature": 36}


def minimum_image_side(config: NetworkConfig) -> int:
    if config.backbone == "xception_lite":
        return 4 * 2**config.entry_blocks
    return _MIN_IMAGE.get(config.backbone, 1)


class QNetwork(nn.Module):
    """Q(s, .) for a Box or a Dict observation space with an optional ``image`` entry."""

    def __init__(self, observation_space: gym.Space, n_actions: int, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        self.image_key: str | None = None
        self.vector_keys: list[str] = []
        features = 0
        if isinstance(observation_space, gym.spaces.Dict):
            spaces = dict(observation_space.spaces)
        elif isinstance(observation_space, gym.spaces.Box):
            spaces = {"": observation_space}
        else:
            raise TypeError(
                f"observation space must be a Box or a Dict, got {type(observation_space).__name__}"
            )
        if IMAGE_KEY in spaces:
            image = spaces.pop(IMAGE_KEY)
            if config.backbone == "mlp":
                raise ValueError(
                    "backbone 'mlp' takes vector observations; use xception_lite or nature for images"
                )
            h, w, c = image.shape
            side = minimum_image_side(config)
            if min(h, w) < side:
                raise ValueError(
                    f"image {h}x{w} is too small for backbone {config.backbone!r}: it needs >= {side}x{side}"
                )
            self.image_key = IMAGE_KEY
            if config.backbone == "nature":
                self.backbone, size = nature(c, config, (h, w))
            else:
                self.backbone, size = xception_lite(c, config)
            features += size
        else:
            self.backbone = None
        for key, space in spaces.items():
            if not isinstance(space, gym.spaces.Box):
                raise TypeError(f"observation entry {key!r} must be a Box, got {type(space).__name__}")
            self.vector_keys.append(key)
            features += int(np.prod(space.shape))
        if self.backbone is None:
            layers: list[nn.Module] = []
            for size in config.mlp_layers:
                layers += [nn.Linear(features, size), nn.ReLU()]
                features = size
            self.head = nn.Sequential(*layers, nn.Linear(features, n_actions))
        else:
            self.head = nn.Sequential(
                nn.Linear(features, config.hidden), nn.ReLU(), nn.Linear(config.hidden, n_actions)
            )
        self.use_channels_last = config.channels_last and self.backbone is not None
        if self.use_channels_last:
            self.to(memory_format=torch.channels_last)

    def forward(self, obs: Mapping[str, torch.Tensor] | torch.Tensor) -> torch.Tensor:
        if isinstance(obs, torch.Tensor):
            obs = {"": obs}
        parts = []
        if self.image_key is not None:
            image = obs[self.image_key].permute(0, 3, 1, 2)  # NHWC uint8 -> NCHW view, channels_last strides
            if not self.use_channels_last:
                image = image.contiguous()  # reorder while still one byte per value
            parts.append(self.backbone(torch.div(image, 255.0)))  # to float in the same pass
        parts += [obs[key].float().flatten(1) for key in self.vector_keys]
        return self.head(torch.cat(parts, dim=1) if len(parts) > 1 else parts[0])


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def count_macs(module: nn.Module, example: Mapping[str, torch.Tensor] | torch.Tensor) -> int:
    """Multiply-accumulates of one forward pass on ``example`` (convolutions and linear layers)."""
    total = 0

    def conv_hook(layer: nn.Conv2d, _inputs: tuple, output: torch.Tensor) -> None:
        nonlocal total
        kh, kw = layer.kernel_size
        total += output.numel() * (layer.in_channels // layer.groups) * kh * kw

    def linear_hook(layer: nn.Linear, _inputs: tuple, output: torch.Tensor) -> None:
        nonlocal total
        total += output.numel() * layer.in_features

    handles = []
    for layer in module.modules():
        if isinstance(layer, nn.Conv2d):
            handles.append(layer.register_forward_hook(conv_hook))
        elif isinstance(layer, nn.Linear):
            handles.append(layer.register_forward_hook(linear_hook))
    try:
        with torch.no_grad():
            module(example)
    finally:
        for handle in handles:
            handle.remove()
    return total
