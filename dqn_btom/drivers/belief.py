"""The ADAS's belief about its driver: eq. (1) as a discrete Bayes filter, and BToM inverse planning.

The hidden state s is the driver's preferred time gap theta, on a grid. Eq. (1),

    b_{t+1}(s') ∝ P(o_{t+1} | s') * sum_s P(s' | s, a_t) b_t(s),

is :meth:`BeliefFilter.predict` (the sum: preferences drift slowly, a Gaussian random walk) followed by
:meth:`BeliefFilter.update` (the product with the observation's likelihood). Both work on log
probabilities, normalised after every step, so 10^5 updates stay finite and exact to rounding.

A random walk follows a preference that drifts, not a driver who hands the wheel to someone else. Two
standard answers are options of the same filter: hazard-rate forgetting (``hazard``: with probability
h per prediction the driver may be anyone, b <- (1 - h) b + h prior, the transition of Adams & MacKay's
change-point model summed over run lengths) and a change detector (``change_threshold``: Page's CUSUM
of the log predictive ratio between a belief restarted from the prior and the running one, less an
allowance per observation, ``change_allowance``; above the threshold the change is flagged and the
restarted belief, which has seen only the new driver, replaces the old one).

:class:`InversePlanner` supplies the likelihoods from the driver model itself: an action the driver took
(or did not take) at a gap the ADAS measured, and the gap at which the driver handed control back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from dqn_btom import presets
from dqn_btom.drivers.model import DriverModel


@dataclass(frozen=True)
class BeliefConfig:
    """Grid of preferred gaps (s), the drift of preferences per prediction step (s), the hazard of a
    new driver per prediction step, the change detector's threshold (nats; 0: no detector) and its
    allowance (nats taken off every observation's log ratio, Page's reference value: quiet stretches
    bring the statistic back to zero, so the restarted belief stays fresh and a change shows at once)."""

    low: float = 0.5
    high: float = 8.0
    step: float = 0.05
    drift: float = 0.02
    hazard: float = 0.0
    change_threshold: float = 0.0
    change_allowance: float = 0.0

    def __post_init__(self) -> None:
        presets.require_finite(self, "belief")
        if not 0 < self.low < self.high:
            raise ValueError(f"belief grid needs 0 < low < high, got low={self.low}, high={self.high}")
        if not 0 < self.step < self.high - self.low:
            raise ValueError(f"belief step must lie in (0, high - low), got {self.step}")
        if not self.drift >= 0:  # also refuses nan
            raise ValueError(f"belief drift must be >= 0, got {self.drift}")
        if not 0.0 <= self.hazard < 1.0:
            raise ValueError(f"belief hazard must lie in [0, 1), got {self.hazard}")
        if not (math.isfinite(self.change_threshold) and self.change_threshold >= 0):
            raise ValueError(
                f"belief change_threshold must be a finite number >= 0, got {self.change_threshold}"
            )
        if not (math.isfinite(self.change_allowance) and self.change_allowance >= 0):
            raise ValueError(
                f"belief change_allowance must be a finite number >= 0, got {self.change_allowance}"
            )


def page_step(statistic: float, log_ratio: float, threshold: float, allowance: float) -> tuple[float, bool]:
    """One observation of Page's CUSUM: the statistic plus the log ratio less the allowance, back to
    zero when that falls to zero or below or (a flag) rises above the threshold."""
    statistic += log_ratio - allowance
    flagged = statistic > threshold
    return (0.0 if statistic <= 0 or flagged else statistic), flagged


def _logsumexp(values: np.ndarray, axis: int | None = None) -> np.ndarray:
    peak = np.max(values, axis=axis, keepdims=True)
    peak = np.where(np.isfinite(peak), peak, 0.0)
    with np.errstate(divide="ignore"):  # log(0) = -inf is the right answer for an empty sum
        total = np.log(np.sum(np.exp(values - peak), axis=axis, keepdims=True)) + peak
    return total if axis is None else np.squeeze(total, axis=axis)


def _normalised(log_belief: np.ndarray) -> np.ndarray:
    total = _logsumexp(log_belief)
    if not np.isfinite(total):
        raise FloatingPointError("the belief vanished: an observation had zero likelihood everywhere")
    return log_belief - total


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
        self.log_belief = self._prior()
        self.changes = 0  # changes of driver flagged since the reset
        self.last_log_ratio = 0.0  # the detector's last increment (a calibration replays them: update)
        self._restart()

    def _prior(self) -> np.ndarray:
        return np.full(len(self.grid), -np.log(len(self.grid)))

    def _restart(self) -> None:
        """The detector's alternative starts afresh: a belief that has seen nothing yet."""
        self._fresh, self._cusum = self._prior(), 0.0

    def predict(self) -> None:
        """sum_s P(s' | s) b(s): the preference may have drifted since the last step (and, with a hazard,
        the driver may have changed)."""
        self.log_belief = self._drifted(self.log_belief)
        if self.config.hazard > 0:
            h = self.config.hazard
            self.log_belief = np.logaddexp(np.log1p(-h) + self.log_belief, math.log(h) + self._prior())
        if self.config.change_threshold > 0:
            self._fresh = self._drifted(self._fresh)

    def _drifted(self, log_belief: np.ndarray) -> np.ndarray:
        return _normalised(_logsumexp(self._log_kernel + log_belief[None, :], axis=1))

    def update(self, log_likelihood: np.ndarray) -> bool:
        """Multiply in P(o | s') (given as a log, per grid point) and renormalise. Returns whether the
        change detector flagged a new driver with this observation; ``last_log_ratio`` keeps the
        observation's log predictive ratio, so a recorded run can replay the detector at any threshold
        (``dqn_btom.pipeline.population.detector_calibration``)."""
        log_likelihood = np.asarray(log_likelihood, np.float64)
        if log_likelihood.shape != self.grid.shape:
            raise ValueError(f"likelihood has shape {log_likelihood.shape}, the grid {self.grid.shape}")
        posterior = self.log_belief + log_likelihood
        if self.config.change_threshold <= 0:
            self.log_belief = _normalised(posterior)
            return False
        fresh = self._fresh + log_likelihood
        # Page's CUSUM of log p(o | restarted) - log p(o | running): both beliefs are normalised
        self.last_log_ratio = (_logsumexp(fresh) - _logsumexp(posterior)).item()
        self.log_belief, self._fresh = _normalised(posterior), _normalised(fresh)
        c = self.config
        self._cusum, flagged = page_step(
            self._cusum, self.last_log_ratio, c.change_threshold, c.change_allowance
        )
        if flagged:
            self.log_belief, self.changes = self._fresh, self.changes + 1
        if self._cusum == 0.0:
            self._restart()  # a flag, or the running belief explains the data at least as well
        return flagged

    def detector_state(self) -> dict[str, Any]:
        """The change detector's state (and the count of changes), for an exact resume."""
        return {"fresh": self._fresh.copy(), "cusum": self._cusum, "changes": self.changes}

    def load_detector_state(self, state: Mapping[str, Any]) -> None:
        self._fresh = np.asarray(state["fresh"], np.float64).copy()
        self._cusum, self.changes = float(state["cusum"]), int(state["changes"])

    def credible_interval(self, mass: float = 0.9) -> tuple[float, float]:
        """The central interval of the grid holding ``mass`` of the belief (s)."""
        cumulative = np.cumsum(self.probabilities)
        tail = 0.5 * (1.0 - mass)
        low = int(np.searchsorted(cumulative, tail))
        high = int(np.searchsorted(cumulative, 1.0 - tail))
        return float(self.grid[low]), float(self.grid[min(high, len(self.grid) - 1)])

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

    def observe_action(self, gap: float, action: int) -> bool:
        """The driver, at measured ``gap``, did ``action`` (``NONE`` counts: a quiet moment is evidence).
        Returns whether a change of driver was flagged."""
        likelihood = self.model.action_likelihood(gap, self.belief.grid)[:, action]
        return self.belief.update(np.log(np.maximum(likelihood, 1e-300)))

    def observe_release(self, revealed_gap: float) -> bool:
        """The driver handed control back at ``revealed_gap``: their preference, seen through their eyes."""
        return self.belief.update(self.model.release_log_likelihood(revealed_gap, self.belief.grid))
