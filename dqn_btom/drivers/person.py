"""A person at the wheel: their live key presses as the driver the ACCA env asks (:class:`AtTheWheel`).

The simulated driver (dqn_btom/drivers/takeover.py) decides at every check and hands back at a gap
drawn by eye; a person holds a key instead. While a key is held they drive (brake or accelerate at a
fixed rate); the press is an intervention and the gap at release is their revealed preference. The
observer (eq. 1) sees the same evidence as from a simulated driver: an action at every press, a release
at every release, and every ``check_interval`` without a key held a quiet check (``none``), which is
evidence that the gap is within their tolerance.

The keys arrive from another thread (the web page's); :meth:`Person.press` and :meth:`Person.release`
only record them, and :meth:`Person.tick`, on the env's thread, acts on the latest.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from dqn_btom import presets
from dqn_btom.drivers.belief import InversePlanner
from dqn_btom.drivers.model import ACCELERATE, BRAKE, NONE
from dqn_btom.drivers.takeover import QUIET, TIME_SLACK, Tick

KEYS = {"brake": BRAKE, "accelerate": ACCELERATE}


@dataclass(frozen=True)
class PersonConfig:
    """How a held key drives (m/s², the ego's limits clip them) and how often a quiet moment counts."""

    brake: float = -3.0
    accelerate: float = 1.5
    check_interval: float = 1.0

    def __post_init__(self) -> None:
        presets.require_finite(self, "person")
        if self.brake >= 0 or self.accelerate <= 0:
            raise ValueError(
                f"person: brake must be < 0 and accelerate > 0, got {self.brake} and {self.accelerate}"
            )
        if self.check_interval <= 0:
            raise ValueError(f"person: check_interval must be positive, got {self.check_interval}")


class Person:
    """One person's inputs across a drive. ``held`` is the key held now (None: none)."""

    def __init__(self, config: PersonConfig, observer: InversePlanner) -> None:
        self.config, self.observer = config, observer
        self.direction: int | None = None
        self._held: int | None = None
        self._lock = threading.Lock()
        self.reset(0.0)

    # ------------------------------------------------------------------ from the page's thread
    def press(self, key: str) -> None:
        """``brake`` or ``accelerate`` is held down (another key held before is let go)."""
        if key not in KEYS:
            raise ValueError(f"key must be one of {', '.join(KEYS)}, got {key!r}")
        with self._lock:
            self._held = KEYS[key]

    def release(self) -> None:
        with self._lock:
            self._held = None

    @property
    def held(self) -> int | None:
        with self._lock:
            return self._held

    # ------------------------------------------------------------------ on the env's thread
    def reset(self, now: float) -> None:
        """A new episode: whoever drives, the next quiet check is one interval away (a held key stays)."""
        self.in_control = False
        self.next_check = now + self.config.check_interval

    @property
    def engaged(self) -> bool:
        return self.in_control

    def tick(self, now: float, gap: float, rng: np.random.Generator) -> Tick:
        """Act on the key held now: take control, change direction, hand back, or a quiet check."""
        held = self.held
        intervention = revealed = None
        flagged = False
        if held is not None and (not self.in_control or held != self.direction):
            intervention = self.direction = held
            self.in_control = True
            flagged = self.observer.observe_action(gap, held)
        elif held is None and self.in_control:
            self.in_control, revealed = False, gap
            flagged = self.observer.observe_release(gap)
            self.next_check = now + self.config.check_interval
        elif held is None and now >= self.next_check - TIME_SLACK:
            self.next_check += self.config.check_interval
            flagged = self.observer.observe_action(gap, NONE)
        if intervention is None and revealed is None and not flagged:
            return QUIET
        return Tick(intervention, revealed, flagged)

    def acceleration(self, distance: float, ego_speed: float, lead_speed: float) -> float:
        """The held key's rate (a person drives by the pedal, not by a gap)."""
        if self.direction == BRAKE:
            return self.config.brake
        return self.config.accelerate if self.direction == ACCELERATE else 0.0

    @property
    def preferred_gap(self) -> float:
        """Unknown: nobody tells the car a person's preference (no oracle drives a person)."""
        return math.nan
