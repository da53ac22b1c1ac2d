"""The dashcam frames an ACC's observation stacks: the last ``frames`` captures, ``stride`` captures apart.

A frame-stacked ACC learns on frames a decision period apart (one capture a step); its shield may check
more often than it decides (dqn_btom/envs/shield_clock.py), a capture at every check, so the stack skips
the captures between its frames and the ACC is shown what it learnt on at every check.
"""

from __future__ import annotations

import cv2
import numpy as np


class FrameStack:
    """Every capture over the stack's span in a ring of HxWx3 uint8 frames: a capture is rendered in
    place into the oldest slot, so nothing is moved (the campaign captures at every check of thousands
    of drives); the observation's image stacks the picked frames, oldest first, along the channels."""

    def __init__(self, height: int, width: int, frames: int, stride: int = 1) -> None:
        self.frames, self.stride = frames, stride
        self.span = (frames - 1) * stride + 1
        self.history = np.zeros((self.span, height, width, 3), np.uint8)
        self._newest = self.span - 1  # the slot of the newest capture

    def restrided(self, stride: int) -> FrameStack:
        """The same stack ``stride`` captures apart, its history restarted from the newest frame."""
        _, height, width, _ = self.history.shape
        other = FrameStack(height, width, self.frames, stride)
        other.fill(self.newest)
        return other

    @property
    def newest(self) -> np.ndarray:
        """The newest frame (a view: write into it to capture in place)."""
        return self.history[self._newest]

    def fill(self, frame: np.ndarray) -> None:
        """Every slot ``frame``: the first frame of an episode fills the stack, as replay rebuilds it, and
        after a gap in the ACC's control (a driver who drove) the older frames no longer belong to it."""
        self.history[...] = frame

    def shift(self) -> np.ndarray:
        """Make room for a capture: the oldest slot becomes the newest, returned to write into."""
        self._newest = (self._newest + 1) % self.span
        return self.newest

    def image(self) -> np.ndarray:
        """The observation's image: the picked frames, oldest first, as one HxWx3n array (a copy)."""
        if self.frames == 1:
            return self.newest.copy()
        oldest = self._newest + 1
        picked = [self.history[(oldest + k * self.stride) % self.span] for k in range(self.frames)]
        return cv2.merge(picked)  # the channels interleaved in one pass (NumPy's concatenate: 5x slower)
