"""The dashcam's sensor noise: a bank of noise frames, drawn once per camera size and noise level."""

from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=4)
def noise_bank(std: float, height: int, width: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The sensor's noise frames, split into their positive and negative parts. The bank is part of the
    sensor, so it has a fixed seed (which frame shows is drawn per render), and every camera of the same
    size and noise shares one, read-only: drawing it is most of a camera's construction."""
    rng = np.random.default_rng(0xCA3)
    noise = rng.normal(0.0, std, (count, height, width, 3))
    pos = np.clip(noise + 0.5, 0, 255).astype(np.uint8)
    neg = np.clip(-noise + 0.5, 0, 255).astype(np.uint8)
    pos.setflags(write=False)
    neg.setflags(write=False)
    return pos, neg
