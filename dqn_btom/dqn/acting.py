"""A Q-network's copy for acting on one observation at a time, with every separable convolution folded.

A separable convolution (a depthwise 3x3, then a pointwise 1x1) is a linear map, and so is the dense
3x3 convolution with weights ``W[o, c] = P[o, c] * D[c]`` (pointwise times depthwise) and the pointwise
bias: the same function in one call instead of two. At batch 1 a forward pass of these small backbones
is call overhead, not arithmetic — the depthwise kernel alone takes ~80 us per call at 36x64 — so the
folded copy acts in about half the time; in a batch the dense convolution's nine-fold arithmetic costs
more than the call it saves, so learning keeps the separable form (docs/performance.md). The two agree
up to float rounding (~1e-6 on a Q-value), not bit for bit.

The copy shares every other module, and so every other parameter, with its source; its folded weights
are recomputed after :meth:`ActingCopy.invalidate` (the agent calls it after every update and load: the
fused Adam step writes the weights without bumping their version counters) and after any other in-place
write to a folded source weight (``load_state_dict``, which does bump them).
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from dqn_btom.dqn.backbones import SeparableConv


class ActingCopy:
    """``network()`` is ``source`` with its separable convolutions folded, current with its weights."""

    def __init__(self, source: nn.Module) -> None:
        self.source = source
        self.folds: list[tuple[SeparableConv, nn.Conv2d]] = []
        self.folded = self._fold(source)
        self._seen: tuple[tuple[int, int], ...] | None = None

    def invalidate(self) -> None:
        """The source's weights changed: fold them again before the next forward pass."""
        self._seen = None

    def network(self) -> nn.Module:
        """The folded network, its weights refreshed first if the source's may have changed since."""
        seen = self._versions()
        if seen != self._seen:
            with torch.no_grad():
                for separable, dense in self.folds:  # W[o, c] = P[o, c] D[c]
                    depthwise, pointwise = separable[0].weight[:, 0], separable[1].weight[:, :, 0, 0]
                    dense.weight.copy_(pointwise[:, :, None, None] * depthwise[None])
                    dense.bias.copy_(separable[1].bias)
            self._seen = seen
        return self.folded

    def _versions(self) -> tuple[tuple[int, int], ...]:
        return tuple(
            (p.data_ptr(), p._version) for separable, _ in self.folds for p in separable.parameters()
        )

    def _fold(self, module: nn.Module) -> nn.Module:
        """``module`` itself where it holds no separable convolution, else a shallow copy with each
        folded (a module's ``_modules`` is copied, so the source keeps its own)."""
        if isinstance(module, SeparableConv):
            depthwise, pointwise = module[0], module[1]
            dense = nn.Conv2d(depthwise.in_channels, pointwise.out_channels, 3, padding=1)
            dense.requires_grad_(False)
            if depthwise.weight.is_contiguous(memory_format=torch.channels_last):
                dense.to(memory_format=torch.channels_last)
            self.folds.append((module, dense))
            return dense
        if not any(isinstance(m, SeparableConv) for m in module.modules()):
            return module
        folded = copy.copy(module)
        folded._modules = {name: self._fold(child) for name, child in module._modules.items()}
        return folded


def acting_copy(network: nn.Module) -> ActingCopy | None:
    """An :class:`ActingCopy` of ``network``, or None where it has nothing to fold."""
    if not any(isinstance(m, SeparableConv) for m in network.modules()):
        return None
    return ActingCopy(network)
