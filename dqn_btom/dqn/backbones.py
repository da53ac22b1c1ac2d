"""Image backbones: ``xception_lite`` (a scaled-down Xception) and ``nature`` (Mnih et al. 2015)."""

from __future__ import annotations

from typing import Protocol

import torch
from torch import nn


class BackboneSize(Protocol):
    """What a backbone reads of ``NetworkConfig`` (kept structural: networks.py imports this module)."""

    backbone: str
    width: int
    entry_blocks: int
    middle_blocks: int


class SeparableConv(nn.Sequential):
    """Depthwise 3x3 then pointwise 1x1: Xception's building block."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__(
            nn.Conv2d(c_in, c_in, 3, padding=1, groups=c_in, bias=False),
            nn.Conv2d(c_in, c_out, 1),
        )


class EntryBlock(nn.Module):
    """ReLU-SepConv-ReLU-SepConv-MaxPool/2 with a strided 1x1 shortcut (Xception's entry flow).

    The shortcut takes every second pixel, then a stride-1 1x1 convolution: the same function as a
    stride-2 1x1 convolution, without oneDNN's strided 1x1 backward-weights kernel, which on channels_last
    input with fewer input channels than its channel block (8 with AVX2, 16 with AVX-512) writes past
    its workspace (oneDNN issue 6035): heap corruption, an abort on AMD EPYC.
    """

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.ReLU(),
            SeparableConv(c_in, c_out),
            nn.ReLU(),
            SeparableConv(c_out, c_out),
            nn.MaxPool2d(3, stride=2, padding=1),
        )
        self.shortcut = nn.Conv2d(c_in, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.shortcut(x[:, :, ::2, ::2])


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


def xception_lite(in_channels: int, config: BackboneSize) -> tuple[nn.Module, int]:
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


def nature(in_channels: int, config: BackboneSize, image_shape: tuple[int, int]) -> tuple[nn.Module, int]:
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


def minimum_image_side(config: BackboneSize) -> int:
    if config.backbone == "xception_lite":
        return 4 * 2**config.entry_blocks
    return _MIN_IMAGE.get(config.backbone, 1)
