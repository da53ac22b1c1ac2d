"""A Q-network's forward pass for one observation, in NumPy: how the agent acts and perceives.

At batch 1 the small backbones are call overhead, not arithmetic: each oneDNN convolution call costs
about the same whatever its size, the grid's ACC makes eleven of them a decision, and every module call
adds PyTorch's dispatch; the same pass as NumPy index gathers and matrix products (im2col) is faster
(docs/notebook/performance.md, "Acting in NumPy", has the timings). Each separable convolution (a depthwise
3x3, then a pointwise 1x1) is linear, and so is the dense 3x3 convolution with weights
``W[o, c] = P[o, c] * D[c]`` and the pointwise bias: it runs as one gather and one product. In a batch
the dense form's nine-fold arithmetic costs more than the calls it saves, so learning (and
``q_and_aux_many``) keeps the network's own separable form. The two agree up to float rounding (~1e-6 on
a Q-value), not bit for bit.

The NumPy weights are read again after :meth:`ActingCopy.invalidate` (the agent calls it after every
update and load: the fused Adam step writes the weights without bumping their version counters) and
after any other in-place write to a source weight (``load_state_dict``, which does bump them). A call
keeps no state between calls, so threads may share a copy.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
from torch import nn

from dqn_btom.dqn.backbones import EntryBlock, MiddleBlock, SeparableConv
from dqn_btom.dqn.networks import QNetwork, QOutput


class _UnsupportedError(Exception):
    """A module this forward pass does not know: the agent then acts through PyTorch."""


def _numpy(tensor: torch.Tensor) -> np.ndarray:
    return tensor.detach().float().numpy().copy()


def _pair(value: int | tuple[int, ...]) -> tuple[int, int]:
    return (value, value) if isinstance(value, int) else (int(value[0]), int(value[1]))


def _patch_index(
    shape: tuple[int, int, int], kernel: tuple[int, int], stride: tuple[int, int], pad: tuple[int, int]
) -> tuple[np.ndarray, int, int]:
    """For each output pixel, the flat indices of its (kh, kw, channel) patch in the padded HWC map."""
    (h, w, c), (kh, kw), (sh, sw), (ph, pw) = shape, kernel, stride, pad
    width = w + 2 * pw
    out_h, out_w = (h + 2 * ph - kh) // sh + 1, (w + 2 * pw - kw) // sw + 1
    rows = (np.arange(out_h) * sh)[:, None, None, None] + np.arange(kh)[None, None, :, None]
    cols = (np.arange(out_w) * sw)[None, :, None, None] + np.arange(kw)[None, None, None, :]
    pixels = (rows * width + cols).reshape(out_h * out_w, kh * kw)
    index = pixels[:, :, None] * c + np.arange(c)[None, None, :]
    return index.reshape(out_h * out_w, kh * kw * c), out_h, out_w


class _Patches:
    """Gathers a convolution's or a pool's patches from an HWC map padded with ``fill``; the index for
    each input size is built once."""

    def __init__(self, kernel: Any, stride: Any, padding: Any, fill: float) -> None:
        self.kernel, self.stride, self.pad = _pair(kernel), _pair(stride), _pair(padding)
        self.fill = fill
        self._plans: dict[tuple[int, ...], tuple[np.ndarray, int, int]] = {}

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, int, int]:
        plan = self._plans.get(x.shape)
        if plan is None:
            plan = self._plans[x.shape] = _patch_index(x.shape, self.kernel, self.stride, self.pad)
        index, out_h, out_w = plan
        (ph, pw), (h, w, c) = self.pad, x.shape
        if ph or pw:
            padded = np.full((h + 2 * ph, w + 2 * pw, c), self.fill, np.float32)
            padded[ph : ph + h, pw : pw + w] = x
            x = padded
        return x.reshape(-1)[index], out_h, out_w


class _Conv:
    """A dense convolution as patches times a (kh·kw·C, O) matrix; a separable one folded into it."""

    def __init__(self, module: nn.Conv2d | SeparableConv) -> None:
        last = module[1] if isinstance(module, SeparableConv) else module
        first = module[0] if isinstance(module, SeparableConv) else module
        if isinstance(module, nn.Conv2d) and module.groups != 1:
            raise _UnsupportedError("a grouped convolution outside a separable one")
        if _pair(first.dilation) != (1, 1) or first.padding_mode != "zeros" or isinstance(first.padding, str):
            raise _UnsupportedError("a dilated, non-zero-padded or 'same'-padded convolution")
        self.module = module
        unpadded_1x1 = last.kernel_size == (1, 1) and _pair(last.padding) == (0, 0)
        self.pointwise = last is first and unpadded_1x1 and _pair(last.stride) == (1, 1)
        self.patches = _Patches(first.kernel_size, first.stride, first.padding, 0.0)
        self.refresh()

    def refresh(self) -> None:
        if isinstance(self.module, SeparableConv):  # W[o, c] = P[o, c] D[c]
            depthwise, pointwise = (
                _numpy(self.module[0].weight)[:, 0],
                _numpy(self.module[1].weight)[:, :, 0, 0],
            )
            weight, bias = pointwise[:, :, None, None] * depthwise[None], self.module[1].bias
        else:
            weight, bias = _numpy(self.module.weight), self.module.bias
        out_channels = weight.shape[0]
        self.weight = np.ascontiguousarray(weight.transpose(2, 3, 1, 0).reshape(-1, out_channels))
        self.bias = None if bias is None else _numpy(bias)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.pointwise:
            h, w, c = x.shape
            y = x.reshape(h * w, c) @ self.weight
        else:
            patches, h, w = self.patches(x)
            y = patches @ self.weight
        if self.bias is not None:
            y += self.bias
        return y.reshape(h, w, -1)


class _MaxPool:
    def __init__(self, module: nn.MaxPool2d) -> None:
        if module.ceil_mode or _pair(module.dilation) != (1, 1):
            raise _UnsupportedError("a max pool with ceil_mode or dilation")
        self.patches = _Patches(module.kernel_size, module.stride, module.padding, -np.inf)
        self.window = int(np.prod(_pair(module.kernel_size)))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        patches, h, w = self.patches(x)
        return patches.reshape(h * w, self.window, x.shape[2]).max(axis=1).reshape(h, w, -1)


class _Linear:
    def __init__(self, module: nn.Linear) -> None:
        self.module = module
        self.refresh()

    def refresh(self) -> None:
        self.weight = np.ascontiguousarray(_numpy(self.module.weight).T)
        self.bias = None if self.module.bias is None else _numpy(self.module.bias)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x @ self.weight
        return y if self.bias is None else y + self.bias


class _Chain:
    """Layers one after another; ``residual`` adds the input back (a middle block), ``shortcut`` adds
    that layer's output on every second pixel (an entry block's strided 1x1)."""

    def __init__(self, layers: list[Any], residual: bool = False, shortcut: _Conv | None = None) -> None:
        self.layers, self.residual, self.shortcut = layers, residual, shortcut

    def refresh(self) -> None:
        for layer in [*self.layers, self.shortcut]:
            if hasattr(layer, "refresh"):
                layer.refresh()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x
        for layer in self.layers:
            y = layer(y)
        if self.residual:
            return x + y
        return y if self.shortcut is None else y + self.shortcut(x[::2, ::2])


class _Dueling:
    def __init__(self, module: QOutput) -> None:
        self.advantage = _Linear(module.advantage)
        self.value = None if module.value is None else _Linear(module.value)

    def refresh(self) -> None:
        for layer in (self.advantage, self.value):
            if layer is not None:
                layer.refresh()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        advantage = self.advantage(x)
        return advantage if self.value is None else self.value(x) + advantage - advantage.mean()


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, np.float32(0.0))


def _global_mean(x: np.ndarray) -> np.ndarray:
    return x.mean(axis=(0, 1), keepdims=True)


def _flatten(x: np.ndarray) -> np.ndarray:
    return x.transpose(2, 0, 1).reshape(-1) if x.ndim == 3 else x.reshape(-1)  # torch's (C, H, W) order


def _layer(module: nn.Module) -> Callable[[np.ndarray], np.ndarray]:
    if isinstance(module, SeparableConv | nn.Conv2d):
        return _Conv(module)
    if isinstance(module, nn.Sequential):
        return _Chain([_layer(child) for child in module])
    if isinstance(module, EntryBlock):
        return _Chain(_layer(module.body).layers, shortcut=_Conv(module.shortcut))
    if isinstance(module, MiddleBlock):
        return _Chain(_layer(module.body).layers, residual=True)
    if isinstance(module, nn.Linear):
        return _Linear(module)
    if isinstance(module, QOutput):
        return _Dueling(module)
    if isinstance(module, nn.MaxPool2d):
        return _MaxPool(module)
    if isinstance(module, nn.AdaptiveAvgPool2d) and _pair(module.output_size) == (1, 1):
        return _global_mean
    simple = {nn.ReLU: _relu, nn.Flatten: _flatten}
    if type(module) in simple and (not isinstance(module, nn.Flatten) or module.start_dim == 1):
        return simple[type(module)]
    raise _UnsupportedError(type(module).__name__)


class ActingCopy:
    """``copy(obs)`` is ``source.forward_with_aux`` on one observation, as float32 NumPy arrays
    (Q-values, and the auxiliary prediction or None), current with ``source``'s weights."""

    def __init__(self, source: QNetwork) -> None:
        self.source = source
        self.backbone = None if source.backbone is None else _layer(source.backbone)
        self.aux_head = None if source.aux_head is None else _layer(source.aux_head)
        self.head = _layer(source.head)
        self._watched = list(source.parameters())
        self._seen = self._versions()

    def invalidate(self) -> None:
        """The source's weights changed: read them again before the next forward pass."""
        self._seen = None

    def _versions(self) -> tuple[tuple[int, int], ...]:
        return tuple((p.data_ptr(), p._version) for p in self._watched)

    def __call__(self, obs: Mapping[str, Any] | np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        seen = self._versions()
        if seen != self._seen:
            for part in (self.backbone, self.aux_head, self.head):
                if hasattr(part, "refresh"):
                    part.refresh()
            self._seen = seen
        net = self.source
        entries = obs if isinstance(obs, Mapping) else {"": obs}
        parts = []
        if self.backbone is not None:  # uint8 HxWxC -> float, as QNetwork.head_inputs does
            image = np.divide(entries[net.image_key], np.float32(255.0), dtype=np.float32)
            parts.append(self.backbone(image).reshape(-1))
        parts += [np.asarray(entries[key], np.float32).reshape(-1) for key in net.vector_keys]
        joined = np.concatenate(parts) if len(parts) > 1 else parts[0]
        aux = None
        if self.aux_head is not None:
            aux = self.aux_head(joined)
            if net.config.head.affordances:
                seen_part = joined if net.config.head.sees_image else joined[net.image_features :]
                joined = np.concatenate((seen_part, aux))
        return self.head(joined), aux


def acting_copy(network: QNetwork) -> ActingCopy | None:
    """An :class:`ActingCopy` of ``network``, or None where it holds a module the copy does not know."""
    try:
        return ActingCopy(network)
    except _UnsupportedError:
        return None
