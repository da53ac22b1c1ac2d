"""The dashcam frames an ACC's observation stacks: the last ``frames`` captures, ``stride`` captures apart.

A frame-stacked ACC learns on frames a decision period apart (one capture a step); its shield may check
more often than it decides (dqn_btom/envs/shield_clock.py), a capture at every check, so the stack skips
the captures between its frames and the ACC is shown what it learnt on at every check.
"""

from __future__ import annotations

import numpy as np


class FrameStack:
    """Every capture over the stack's span, newest last, in one HxWx3n uint8 array."""

    def __init__(self, height: int, width: int, frames: int, stride: int = 1) -> None:
        self.frames, self.stride = frames, stride
        span = (frames - 1) * stride + 1
        self.history = np.zeros((height, width, 3 * span), np.uint8)
        self._picked = np.concatenate([np.arange(3 * k * stride, 3 * k * stride + 3) for k in range(frames)])

    def restrided(self, stride: int) -> FrameStack:
        """The same stack ``stride`` captures apart, its history restarted from the newest frame."""
        height, width, _ = self.history.shape
        other = FrameStack(height, width, self.frames, stride)
        other.fill(self.newest)
        return other

    @property
    def newest(self) -> np.ndarray:
        """The newest frame (a view: write into it to capture in place)."""
        return self.history[..., -3:]

    def fill(self, frame: np.ndarray) -> None:
        """Every slot ``frame``: the first frame of an episode fills the stack, as replay rebuilds it, and
        after a gap in the ACC's control (a driver who drove) the older frames no longer belong to it."""
        for k in range(self.history.shape[-1] // 3):
            self.history[..., 3 * k : 3 * k + 3] = frame

    def shift(self) -> np.ndarray:
        """Make room for a capture: the older frames move back one, the newest slot returned to write."""
        self.history[..., :-3] = self.history[..., 3:]
        return self.newest

    def image(self) -> np.ndarray:
        """The observation's image: the stacked frames, oldest first (a copy)."""
        return self.history.copy() if self.stride == 1 else self.history[..., self._picked]
