"""A driver as a BToM generative model (Figure 2): perceive -> desire -> act.

- Perceive: the perceived time gap is the true one times exp(sigma * xi), xi ~ N(0, 1), with sigma
  growing as the weather's visibility drops.
- Desire: a preferred gap theta = base + weather offset, with a tolerance around it.
- Act: none / brake / accelerate, Boltzmann-rational (rationality beta) over utilities that reward
  correcting a gap outside the tolerance and cost an intervention otherwise.

The same :meth:`DriverModel.choice_probabilities` drives the simulated human (:meth:`decide`) and scores
observed actions for the observer (:meth:`action_likelihood`, which integrates the same function over
the perception noise the observer cannot see): there is no second copy of the model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dqn_btom import presets
from dqn_btom.world.weather import Weather

NONE, BRAKE, ACCELERATE = 0, 1, 2
ACTIONS = ("none", "brake", "accelerate")
_HERMITE_X, _HERMITE_W = np.polynomial.hermite.hermgauss(11)
_QUADRATURE_XI = math.sqrt(2.0) * _HERMITE_X  # nodes for E[f(xi)], xi ~ N(0, 1)
_QUADRATURE_W = _HERMITE_W / math.sqrt(math.pi)


@dataclass(frozen=True)
class DriverConfig:
    """Everything that makes one driver. Gaps and tolerances in s; noise is relative (a log-gap std)."""

    name: str = "custom"
    preferred_gap: float = 2.0
    tolerance: float = 0.5
    rationality: float = 12.0
    reaction_time: float = 1.0
    check_interval: float = 1.0
    perception_noise: float = 0.015
    perception_noise_visibility: float = 0.035
    weather_offsets: dict[str, float] = field(default_factory=dict)
    visibility_offset: float = 0.0
    release_band: float = 0.05
    max_intervention: float = 25.0

    def __post_init__(self) -> None:
        where = f"driver {self.name!r}"
        presets.require_finite(self, "driver")
        if self.preferred_gap <= 0:
            raise ValueError(f"{where}: preferred_gap must be positive, got {self.preferred_gap}")
        if self.tolerance <= 0:
            raise ValueError(f"{where}: tolerance must be > 0, got {self.tolerance}")
        if self.rationality < 0:
            raise ValueError(f"{where}: rationality must be >= 0, got {self.rationality}")
        for key in ("reaction_time", "perception_noise", "perception_noise_visibility", "release_band"):
            if getattr(self, key) < 0:
                raise ValueError(f"{where}: {key} must be >= 0, got {getattr(self, key)}")
        if self.check_interval <= 0 or self.max_intervention <= 0:
            raise ValueError(f"{where}: check_interval and max_intervention must be positive")


def load_driver(spec: str | Mapping[str, Any] | DriverConfig, **overrides: Any) -> DriverConfig:
    """A driver from a preset name (``conservative``, ``aggressive``), a YAML path or a mapping;
    ``overrides`` replace single fields."""
    return presets.load(DriverConfig, "driver", spec, **overrides)


class DriverModel:
    """One driver in one weather: the generative side and the likelihoods the observer inverts."""

    def __init__(self, config: DriverConfig, weather: Weather) -> None:
        self.config = config
        lost = 1.0 - weather.visibility
        self.sigma = config.perception_noise + config.perception_noise_visibility * lost
        offset = config.weather_offsets.get(weather.name, config.visibility_offset * lost)
        self.preferred_gap = config.preferred_gap + offset  # theta in this context

    # ---------------------------------------------------------------- perceive, desire, act
    def perceive(self, gap: float, rng: np.random.Generator) -> float:
        return gap * math.exp(self.sigma * rng.standard_normal())

    def choice_probabilities(
        self, perceived_gap: np.ndarray | float, theta: np.ndarray | float
    ) -> np.ndarray:
        """P(none, brake, accelerate) of a driver preferring ``theta`` who perceives ``perceived_gap``.

        Utilities in units of the tolerance: d = (perceived - theta) / tolerance; none is worth 0,
        braking -d - 1 and accelerating d - 1, so correcting pays only outside the tolerance band.
        Shapes broadcast; the last axis of the result holds the three actions.
        """
        d = (np.asarray(perceived_gap, np.float64) - np.asarray(theta, np.float64)) / self.config.tolerance
        # one array per action, stacked only at the end: on the observer's (grid x nodes) a sixth of the
        # time of max and sum over a stacked last axis of three, with the same numbers (the same sums in
        # the same order; checked bit for bit on 20,000 gaps, docs/notebook/performance.md)
        logits = [self.config.rationality * u for u in (np.zeros_like(d), -d - 1.0, d - 1.0)]
        peak = np.maximum(np.maximum(logits[0], logits[1]), logits[2])
        weights = [np.exp(logit - peak) for logit in logits]
        total = weights[0] + weights[1] + weights[2]
        return np.stack([w / total for w in weights], axis=-1)

    def decide(self, gap: float, rng: np.random.Generator) -> int:
        """The simulated driver's action at a true ``gap``: perceive it, then choose."""
        probabilities = self.choice_probabilities(self.perceive(gap, rng), self.preferred_gap)
        return int(rng.choice(3, p=probabilities))

    def action_likelihood(self, gap: float, theta: np.ndarray) -> np.ndarray:
        """P(action | true gap, theta) for every theta, shape (len(theta), 3): the observer's view,
        integrating the same choice model over the unseen perception noise (Gauss-Hermite)."""
        perceived = gap * np.exp(self.sigma * _QUADRATURE_XI)  # (nodes,)
        probabilities = self.choice_probabilities(perceived[None, :], np.asarray(theta)[:, None])
        return np.tensordot(probabilities, _QUADRATURE_W, axes=([1], [0]))

    # ---------------------------------------------------------------- the revealed preference
    def release_spread(self, theta: np.ndarray | float) -> np.ndarray:
        """Std (s) of the gap at which a driver preferring ``theta`` hands control back."""
        theta = np.asarray(theta, np.float64)
        return np.sqrt((theta * self.sigma) ** 2 + self.config.release_band**2 / 3.0 + 1e-6)

    def sample_release_gap(self, rng: np.random.Generator) -> float:
        """Where this driver, judging by eye, will consider the gap right again."""
        theta = self.preferred_gap
        return theta * math.exp(self.sigma * rng.standard_normal())

    def release_log_likelihood(self, revealed_gap: float, theta: np.ndarray) -> np.ndarray:
        """log p(revealed gap | theta): Gaussian around theta with :meth:`release_spread`."""
        spread = self.release_spread(theta)
        return -0.5 * ((revealed_gap - theta) / spread) ** 2 - np.log(spread)
