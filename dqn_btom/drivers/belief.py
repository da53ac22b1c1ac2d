"""The ADAS's belief about its driver: eq. (1) as a discrete Bayes filter, and BToM inverse planning.

The hidden state s is the driver's preferred time gap theta, on a grid. Eq. (1),

    b_{t+1}(s') ∝ P(o_{t+1} | s') * sum_s P(s' | s, a_t) b_t(s),

is :meth:`BeliefFilter.predict` (the sum: preferences drift slowly, a Gaussian random walk) followed by
:meth:`BeliefFilter.update` (the product with the observation's likelihood). Both work on log
probabilities, normalised after every step, so 10^5 updates stay finite and exact to rounding.

:class:`InversePlanner` supplies the likelihoods from the driver model itself: an action the driver took
(or did not take) at a gap the ADAS measured, and the gap at which the driver handed control back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dqn_btom.drivers.model import DriverModel


@dataclass(frozen=True)
class BeliefConfig:
    """Grid of preferred gaps (s) and the drift of preferences per prediction step (s)."""

    low: float = 0.5
    high: float = 8.0
    step: float = 0.05
    drift: float = 0.02

    def __post_init__(self) -> None:
        if not 0 < self.low < self.high:
            raise ValueError(f"belief grid needs 0 < low < high, got low={self.low}, high={self.high}")
        if not 0 < self.step < self.high - self.low:
            raise ValueError(f"belief step must lie in (0, high - low), got {self.step}")
        if self.drift < 0:
            raise ValueError(f"belief drift must be >= 0, got {self.drift}")


def _logsumexp(values: np.ndarray, axis: int | None = None) -> np.ndarray:
    peak = np.max(values, axis=axis, keepdims=True)
    peak = np.where(np.isfinite(peak), peak, 0.0)
    with np.errstate(divide="ignore"):  # log(0) = -inf is the right answer for an empty sum
        total = np.log(np.sum(np.exp(values - peak), axis=axis, keepdims=True)) + peak
    return total if axis is None else np.squeeze(total, axis=axis)


class BeliefFilter:
    """A log-space discrete Bayes filter over ``grid``; starts uniform."""

    SUMMARY_SIZE = 3  # mean, std, entropy

    def __init__(self, config: BeliefConfig | None = None) -> None:
        self.config = config or BeliefConfig()
        c = self.config
        self.grid = np.arange(c.low, c.high + 0.5 * c.step, c.step)
        n = len(self.grid)
        if c.drift > 0:
            # log P(s' | s): a random walk, each row (one s') normalised over s' for every s
            diff = (self.grid[:, None] - self.grid[None, :]) / c.drift
            kernel = -0.5 * diff**2
            self._log_kernel = kernel - _logsumexp(kernel, axis=0)[None, :]
        else:
            self._log_kernel = np.where(np.eye(n, dtype=bool), 0.0, -np.inf)
        self.reset()

    def reset(self) -> None:
        self.log_belief = np.full(len(self.grid), -np.log(len(self.grid)))

    def predict(self) -> None:
        """sum_s P(s' | s) b(s): the preference may have drifted since the last step."""
        self.log_belief = _logsumexp(self._log_kernel + self.log_belief[None, :], axis=1)
        self._normalise()

    def update(self, log_likelihood: np.ndarray) -> None:
        """Multiply in P(o | s') (given as a log, per grid point) and renormalise."""
        log_likelihood = np.asarray(log_likelihood, np.float64)
        if log_likelihood.shape != self.grid.shape:
            raise ValueError(f"likelihood has shape {log_likelihood.shape}, the grid {self.grid.shape}")
        self.log_belief = self.log_belief + log_likelihood
        self._normalise()

    def _normalise(self) -> None:
        total = _logsumexp(self.log_belief)
        if not np.isfinite(total):
            raise FloatingPointError("the belief vanished: an observation had zero likelihood everywhere")
        self.log_belief = self.log_belief - total

    @property
    def probabilities(self) -> np.ndarray:
        return np.exp(self.log_belief)

    @property
    def mean(self) -> float:
        return float(self.probabilities @ self.grid)

    @property
    def std(self) -> float:
        p = self.probabilities
        return float(np.sqrt(max(p @ self.grid**2 - (p @ self.grid) ** 2, 0.0)))

    @property
    def entropy(self) -> float:
        p = self.probabilities
        return float(-(p[p > 0] * self.log_belief[p > 0]).sum())

    def summary(self) -> np.ndarray:
        """(mean, std, entropy) as float32, for an agent's observation."""
        return np.array([self.mean, self.std, self.entropy], np.float32)


class InversePlanner:
    """BToM inverse planning: the posterior over a driver's preferred gap from what the ADAS sees.

    The observer knows the driver model's form and the weather (so the perception noise) but not theta.
    """

    def __init__(self, model: DriverModel, belief: BeliefFilter) -> None:
        self.model = model
        self.belief = belief

    def observe_action(self, gap: float, action: int) -> None:
        """The driver, at measured ``gap``, did ``action`` (``NONE`` counts: a quiet moment is evidence)."""
        likelihood = self.model.action_likelihood(gap, self.belief.grid)[:, action]
        self.belief.update(np.log(np.maximum(likelihood, 1e-300)))

    def observe_release(self, revealed_gap: float) -> None:
        """The driver handed control back at ``revealed_gap``: their preference, seen through their eyes."""
        self.belief.update(self.model.release_log_likelihood(revealed_gap, self.belief.grid))
