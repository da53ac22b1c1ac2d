"""Interval estimates over seeds, and the rule a claim is judged by.

A handful of seeds' mean ± std cannot tell a real difference from one bad seed (Henderson et al., 2018),
so every number a report claims is a point estimate with a 95% interval over its seeds: the percentile
bootstrap of the mean, stratified where several cells are pooled, each cell's seeds resampled apart
(Agarwal et al., 2021, "Deep RL at the edge of the statistical precipice"; SciPy's ``bootstrap`` does the
resampling). A threshold is met only when the whole interval clears it: the lower bound for an "at least"
bar, the upper bound for an "at most" bar. Fewer than two seeds give no interval, and so meet no bar.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
RESAMPLES = 9_999
SEED = 0  # the bootstrap's own draw: one report's intervals are the same on every rerun


@dataclass(frozen=True)
class Interval:
    """A mean over seeds and its bootstrap interval (NaN bounds: fewer than two finite seeds)."""

    point: float
    low: float
    high: float

    @property
    def defined(self) -> bool:
        """Whether it has both bounds (fewer than two finite seeds give none)."""
        return math.isfinite(self.low) and math.isfinite(self.high)

    def overlaps(self, other: Interval) -> bool:
        """Whether the two intervals share a value (False where either has none)."""
        return self.low <= other.high and other.low <= self.high  # NaN compares False

    def as_dict(self) -> dict[str, float]:
        return {"point": self.point, "low": self.low, "high": self.high}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Interval:
        return cls(*(math.nan if data.get(k) is None else float(data[k]) for k in ("point", "low", "high")))

    def __str__(self) -> str:
        if not math.isfinite(self.point):
            return "—"
        if not math.isfinite(self.low):
            return f"{self.point:.2f}"
        return f"{self.point:.2f} [{self.low:.2f}, {self.high:.2f}]"


def _mean_of_means(*groups: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean([np.mean(g, axis=axis) for g in groups], axis=0)


def stratified(groups: Sequence[Sequence[float | None]]) -> Interval:
    """The mean over ``groups`` (cells) of each group's mean over its seeds, with the interval of the
    stratified bootstrap: each group's seeds resampled on their own. A group with a seed that is not
    finite (a drive that collided, a ratio to zero) makes the estimate undefined (NaN)."""
    if not groups or any(len(g) == 0 or any(v is None or not math.isfinite(v) for v in g) for g in groups):
        return Interval(math.nan, math.nan, math.nan)
    samples = [np.asarray(g, np.float64) for g in groups]
    point = float(_mean_of_means(*samples))
    if min(len(s) for s in samples) < 2:
        return Interval(point, math.nan, math.nan)
    if all(np.ptp(s) == 0 for s in samples):  # nothing to resample: the interval is the point
        return Interval(point, point, point)
    result = stats.bootstrap(
        tuple(samples),
        _mean_of_means,
        n_resamples=RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(SEED),
    )
    low, high = result.confidence_interval
    return Interval(point, float(low), float(high))


def over_seeds(values: Sequence[float | None]) -> Interval:
    """The mean of one cell's seeds and its bootstrap interval."""
    return stratified([values])


def keeps(interval: Interval, at_least: float | None, at_most: float | None) -> bool:
    """The rule: the whole interval at or above ``at_least`` and at or below ``at_most`` (None: no such
    side). An interval with NaN bounds, fewer than two seeds, keeps no bound."""
    return bool(
        (at_least is None or interval.low >= at_least) and (at_most is None or interval.high <= at_most)
    )


@dataclass(frozen=True)
class Claim:
    """One cell of a target: each seed's value, the bar and which side of it the interval must lie."""

    target: str  # the summary's target key
    cell: str  # "driver/weather", "weather/set gap", ...
    per_seed: tuple[float, ...]
    bar: float
    at_least: bool  # True: the interval's lower bound must reach ``bar``; False: its upper bound stay within

    @cached_property
    def interval(self) -> Interval:
        return over_seeds(self.per_seed)

    @property
    def met(self) -> bool:
        return keeps(self.interval, self.bar, None) if self.at_least else keeps(self.interval, None, self.bar)

    def as_dict(self) -> dict[str, Any]:
        return {
            "target": self.target,
            "cell": self.cell,
            "per_seed": list(self.per_seed),
            **self.interval.as_dict(),
            "bar": self.bar,
            "at_least": self.at_least,
            "met": self.met,
        }


def claim(target: str, cell: str, per_seed: Sequence[float | None], bar: float, at_least: bool) -> Claim:
    """A :class:`Claim`, a seed without a value (None) read as NaN, which fails its bar."""
    values = tuple(math.nan if v is None else float(v) for v in per_seed)
    return Claim(target, cell, values, float(bar), at_least)


def all_met(claims: Sequence[Claim]) -> bool:
    """Whether every claim is met (False for none: nothing measured meets no bar)."""
    return bool(claims) and all(c.met for c in claims)
