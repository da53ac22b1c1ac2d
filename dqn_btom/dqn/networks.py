"""Q-networks: an image backbone (``xception_lite`` or ``nature``, in :mod:`dqn_btom.dqn.backbones`) or
an ``mlp``, an optional auxiliary head, and a Q head.

Dict observations: the image (uint8, HxWxC) goes through the backbone, every other entry (speed, set
gap, belief summary, ...) is flattened and joins the image features before the head. Pixels become
floats inside ``forward``, so the replay buffer and the agent move uint8 only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from dqn_btom import presets
from dqn_btom.dqn.backbones import BACKBONES, minimum_image_side, nature, xception_lite

IMAGE_KEY = "image"


@dataclass(frozen=True)
class HeadConfig:
    """The Q head on the backbone's features: a task's choice, apart from the backbone's size.

    ``affordances``: the head also reads the auxiliary head's prediction (needs auxiliary targets,
    ``dqn.aux_weight`` > 0), detached so that only the regression shapes it; with ``sees_image=false``
    it reads that prediction and the vector entries only, not the image features.
    """

    depth: int = 1  # hidden layers of ``NetworkConfig.hidden`` units before the Q-values
    dueling: bool = False  # Q = V + A - mean(A) (Wang et al. 2016)
    affordances: bool = False
    sees_image: bool = True

    def __post_init__(self) -> None:
        presets.require_finite(self, "network.head")  # nan passes every ``x < 1`` check
        if self.depth < 1:
            raise ValueError(f"head.depth must be >= 1, got {self.depth}")
        if not self.sees_image and not self.affordances:
            raise ValueError("head.sees_image=false needs head.affordances=true (it would see no image)")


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
    head: HeadConfig = field(default_factory=HeadConfig)

    def __post_init__(self) -> None:
        presets.require_finite(self, "network")
        if self.backbone not in BACKBONES:
            raise ValueError(f"unknown backbone {self.backbone!r}; valid: {', '.join(sorted(BACKBONES))}")
        if self.width < 1 or self.entry_blocks < 1 or self.middle_blocks < 0 or self.hidden < 1:
            raise ValueError("network width, entry_blocks and hidden must be >= 1, middle_blocks >= 0")


class QOutput(nn.Module):
    """The last layer: Q(s, .) directly, or dueling (Wang et al. 2016), Q = V(s) + A(s, .) - mean A(s, .):
    the state's value is learnt apart from the actions' small differences, so a large common reward
    (eq. 3 pays for every second in green) does not drown them."""

    def __init__(self, features: int, n_actions: int, dueling: bool) -> None:
        super().__init__()
        self.dueling = dueling
        self.advantage = nn.Linear(features, n_actions)
        self.value = nn.Linear(features, 1) if dueling else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        advantage = self.advantage(x)
        if self.value is None:
            return advantage
        return self.value(x) + advantage - advantage.mean(dim=1, keepdim=True)


class QNetwork(nn.Module):
    """Q(s, .) for a Box or a Dict observation space with an optional ``image`` entry.

    With ``aux_outputs`` > 0 a small MLP regresses that many auxiliary targets from the image features
    and the vector entries (UNREAL's auxiliary tasks; the vectors let it turn a distance seen in the
    image into a time gap at the observed speed). With ``config.head.affordances`` the Q head reads
    that prediction too — affordances it can use directly (Conditional Affordance Learning). The
    policy still acts on the observation only.
    """

    def __init__(
        self, observation_space: gym.Space, n_actions: int, config: NetworkConfig, aux_outputs: int = 0
    ) -> None:
        super().__init__()
        self.config, self.aux_outputs = config, aux_outputs
        if isinstance(observation_space, gym.spaces.Dict):
            spaces = dict(observation_space.spaces)
        elif isinstance(observation_space, gym.spaces.Box):
            spaces = {"": observation_space}
        else:
            raise TypeError(
                f"observation space must be a Box or a Dict, got {type(observation_space).__name__}"
            )
        image = spaces.pop(IMAGE_KEY, None)
        self.image_key = IMAGE_KEY if image is not None else None
        self.backbone, self.image_features = self._backbone(image) if image is not None else (None, 0)
        self.vector_keys = list(spaces)
        for key, space in spaces.items():
            if not isinstance(space, gym.spaces.Box):
                raise TypeError(f"observation entry {key!r} must be a Box, got {type(space).__name__}")
        joined = self.image_features + sum(int(np.prod(s.shape)) for s in spaces.values())
        head = config.head
        self.aux_head: nn.Module | None = None
        if aux_outputs:
            if self.backbone is None:
                raise ValueError("auxiliary targets are regressed from an image: they need an image backbone")
            self.aux_head = nn.Sequential(
                nn.Linear(joined, config.hidden), nn.ReLU(), nn.Linear(config.hidden, aux_outputs)
            )
        elif head.affordances:
            raise ValueError("head.affordances needs auxiliary targets (dqn.aux_weight > 0)")
        features = joined
        if head.affordances:
            features += aux_outputs - (0 if head.sees_image else self.image_features)
        sizes = config.mlp_layers if self.backbone is None else (config.hidden,) * head.depth
        layers: list[nn.Module] = []
        for size in sizes:
            layers += [nn.Linear(features, size), nn.ReLU()]
            features = size
        self.head = nn.Sequential(*layers, QOutput(features, n_actions, head.dueling))
        self.use_channels_last = config.channels_last and self.backbone is not None
        if self.use_channels_last:
            self.to(memory_format=torch.channels_last)

    def _backbone(self, image: gym.Space) -> tuple[nn.Module, int]:
        config = self.config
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
        return nature(c, config, (h, w)) if config.backbone == "nature" else xception_lite(c, config)

    def forward(self, obs: Mapping[str, torch.Tensor] | torch.Tensor) -> torch.Tensor:
        return self.forward_with_aux(obs)[0]

    def forward_with_aux(
        self, obs: Mapping[str, torch.Tensor] | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Q-values and the auxiliary prediction (None without auxiliary targets)."""
        inputs, aux = self.head_inputs(obs)
        return self.head(inputs), aux

    @property
    def head_reads_affordances_only(self) -> bool:
        """True when the Q head's input carries no gradient into the backbone: perception is learnt by
        the auxiliary regression alone, so any copy of this network may read this one's affordances."""
        return self.config.head.affordances and not self.config.head.sees_image

    def head_inputs(
        self, obs: Mapping[str, torch.Tensor] | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """What the Q head reads, and the auxiliary prediction."""
        if isinstance(obs, torch.Tensor):
            obs = {"": obs}
        parts, aux = [], None
        if self.image_key is not None:
            image = obs[self.image_key].permute(0, 3, 1, 2)  # NHWC uint8 -> NCHW view, channels_last strides
            if not self.use_channels_last:
                image = image.contiguous()  # reorder while still one byte per value
            parts.append(self.backbone(torch.div(image, 255.0)))  # to float in the same pass
        parts += [obs[key].float().flatten(1) for key in self.vector_keys]
        joined = torch.cat(parts, dim=1) if len(parts) > 1 else parts[0]
        if self.aux_head is not None:
            aux = self.aux_head(joined)
            if self.config.head.affordances:
                seen = joined if self.config.head.sees_image else joined[:, self.image_features :]
                joined = torch.cat((seen, aux.detach()), dim=1)
        return joined, aux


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
