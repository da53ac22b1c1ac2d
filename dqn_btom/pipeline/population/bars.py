"""The population grid's bars, each judged by its 95% interval over seeds (issue 42).

Every bar is a quantity one seed's cell measures on its own (the held-out drivers' mean success, the
share settled within five interventions, ...); the claim is the mean over seeds with the percentile
bootstrap's interval (``pipeline/intervals.py``), and a bar is met only where the whole interval lies on
its side: the lower bound for "at least", the upper bound for "at most", both for a range.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from dqn_btom.pipeline import intervals

Rows = dict[str, dict[str, Any]]  # one seed's assistant rows, by name (the best fixed step as "best_fixed")


@dataclass(frozen=True)
class Bar:
    """A target: its label, what one seed's cell measures for it, and the bounds its interval must keep."""

    label: str
    measure: Callable[[Rows, dict[str, Any]], float]  # (assistants, the DQN's change row) -> value
    at_least: float | None = None
    at_most: float | None = None


def _per_hour_ratio(a: Rows, _: dict[str, Any]) -> float:
    return a["dqn_belief"]["interventions_per_hour"] / max(a["best_fixed"]["interventions_per_hour"], 1e-9)


BARS = (
    Bar("success >= 95% of the oracle's (held-out mean)", lambda a, _: a["dqn_belief"]["of_oracle"], 0.95),
    Bar("worst driver >= 85% of the oracle's", lambda a, _: a["dqn_belief"]["worst_of_oracle"], 0.85),
    Bar(
        "no worse than belief-greedy",
        lambda a, _: a["dqn_belief"]["success_rate"] - a["belief_greedy"]["success_rate"],
        0.0,
    ),
    Bar("settled within 5 interventions for 90%", lambda a, _: a["dqn_belief"]["settle_within_5"], 0.9),
    Bar("median interventions to settle <= 3", lambda a, _: a["dqn_belief"]["settle_median"], at_most=3),
    Bar("change flagged within 2 interventions for 90%", lambda _, c: c["flag_within_2"], 0.9),
    Bar("<= 1 false alarm per 10 h (steady drivers)", lambda _, c: c["false_alarms_per_10h"], at_most=1),
    Bar("settled after a change within 5 interventions for 90%", lambda _, c: c["settle_within_5"], 0.9),
    Bar("interventions per hour <= half the best fixed step's", _per_hour_ratio, at_most=0.5),
    Bar(
        "90% credible interval covers the preferred gap 85-95%",
        lambda a, _: a["dqn_belief"]["credible_coverage"],
        0.85,
        0.95,
    ),
)
NEEDED = ("dqn_belief", "belief_greedy")  # with the weather's best fixed step: the rows the bars read


def claims(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """Each bar per weather (its ``cell``), in the form a reproduction is compared on
    (:mod:`dqn_btom.pipeline.paper.verdict`): every seed's value, the mean with its interval, and whether
    the interval meets the bar."""
    out = []
    for weather, seeds in summary["per_seed"].items():
        best = summary["best_fixed"][weather]["assistant"]
        rows = [{**a, "best_fixed": a[best]} for a in seeds["assistants"]]
        for bar in BARS:
            values = [bar.measure(a, c) for a, c in zip(rows, seeds["changes"], strict=True)]
            interval = intervals.over_seeds(values)
            out.append(
                {
                    "target": bar.label,
                    "cell": weather,
                    "per_seed": values,
                    "point": interval.point,
                    "low": interval.low,
                    "high": interval.high,
                    "met": intervals.keeps(interval, bar.at_least, bar.at_most),
                }
            )
    return out
