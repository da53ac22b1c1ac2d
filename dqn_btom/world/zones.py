"""Time-gap zones of Figure 3b: red, yellow, green and free driving, in seconds of time gap."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from dqn_btom import presets


class Zone(enum.IntEnum):
    """Where the lead vehicle sits, by time gap. Ordered from closest to farthest."""

    RED = 0
    YELLOW = 1
    GREEN = 2
    FREE = 3

    @property
    def label(self) -> str:
        return self.name.lower()


@dataclass(frozen=True)
class ZoneBounds:
    """Upper bounds (s) of the red, yellow and green zones; anything beyond ``green`` is free driving.

    Defaults are our reading of Figure 3b and Table 1 (docs/guide/tasks.md): red < 1.0 s, yellow 1.0-2.0 s,
    green 2.0-7.0 s, free > 7.0 s.
    """

    red: float = 1.0
    yellow: float = 2.0
    green: float = 7.0

    def __post_init__(self) -> None:
        presets.require_finite(self, "zones")
        if not 0.0 < self.red < self.yellow < self.green:
            raise ValueError(
                f"zone bounds must increase, 0 < red < yellow < green; got red={self.red}, "
                f"yellow={self.yellow}, green={self.green}"
            )

    def classify(self, time_gap: float) -> Zone:
        return Zone(int(self.classify_many(np.asarray(time_gap))))

    def classify_many(self, time_gaps: np.ndarray) -> np.ndarray:
        """The zone (as its integer value) of each time gap: red below ``red``, yellow below ``yellow``,
        green up to and including ``green``, free beyond."""
        gaps = np.asarray(time_gaps, np.float64)
        return (gaps >= self.red).astype(np.int64) + (gaps >= self.yellow) + (gaps > self.green)
