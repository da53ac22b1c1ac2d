"""How one assistant serves a driver it has never met: drives on a population ACCA env, and what they
measure (success, interventions per hour, how fast the set gap settles within the driver's tolerance,
the belief's credible interval, and, after an unannounced change of driver, how fast it is noticed).

A drive is one run: ``reset(seed, options={"driver": ...})`` (a new driver, a uniform belief, the 5 s
initial set gap), then ``episodes`` episodes that keep the set gap and the belief, as in a car.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from dqn_btom.dqn.lockstep import LockstepPerception
from dqn_btom.drivers import DriverConfig
from dqn_btom.envs.acc_policies import LearnedACC
from dqn_btom.envs.acca import ACCAConfig, ACCAEnv

Policy = Callable[[Any, dict[str, Any]], int]


@dataclass(frozen=True)
class Change:
    """A second driver takes the wheel, unannounced, after ``after`` intervals of the drive."""

    driver: DriverConfig
    after: int


def drive(
    env: ACCAEnv,
    act: Policy,
    driver: DriverConfig,
    episodes: int,
    seed: int,
    change: Change | None = None,
) -> list[dict[str, Any]]:
    """One record per interval: the set gap, the gap held, the interventions, the truth and the belief."""
    records: list[dict[str, Any]] = []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed, options={"driver": driver}) if episode == 0 else env.reset()
        done = False
        while not done:
            if change is not None and len(records) == change.after:
                env.change_driver(change.driver)
                info = {**info, "preferred_gap": env.driver.preferred_gap}  # what the oracle would know
            obs, _, terminated, truncated, info = env.step(act(obs, info))
            done = terminated or truncated
            low, high = env.belief.credible_interval(0.9)
            records.append(
                {
                    "set_gap": info["set_gap"],
                    "gap": info["gap"],
                    "success": info["success"],
                    "interventions": info["interventions"],
                    "interventions_to_flag": info["interventions_to_flag"],
                    "collision": info["collision"],
                    "preferred_gap": info["preferred_gap"],
                    "tolerance": env.driver.config.tolerance,
                    "belief_mean": info["belief_mean"],
                    "belief_std": info["belief_std"],
                    "credible": (low, high),
                    "changes_flagged": info["changes_flagged"],
                }
            )
    return records


@dataclass(frozen=True)
class Drive:
    """What :func:`drive` drives: a driver's run of ``episodes`` episodes from ``seed``, maybe a change."""

    driver: DriverConfig
    episodes: int
    seed: int
    change: Change | None = None


def envs_for(config: ACCAConfig, drives: int) -> list[ACCAEnv]:
    """Envs of ``config`` for :func:`drive_many`: one where the ACC is the classical one (its drives run
    one after another), one per drive where it is a learned one (they run side by side)."""
    return [ACCAEnv(config) for _ in range(drives if config.acc_checkpoint else 1)]


def drive_many(envs: Sequence[ACCAEnv], act: Policy, drives: Sequence[Drive]) -> list[list[dict[str, Any]]]:
    """:func:`drive` for every drive. On one env they run one after another; on one env each, side by
    side, and the learned ACCs' decisions are taken in batched rounds across them (``LockstepPerception``,
    much cheaper than one by one: docs/notebook/performance.md): the same drives as alone, up to the float
    rounding of a batched forward pass."""
    if len(envs) == 1 or not isinstance(envs[0].acc, LearnedACC):
        return [drive(envs[0], act, d.driver, d.episodes, d.seed, d.change) for d in drives]
    if len(envs) < len(drives):
        raise ValueError(f"drive_many: {len(drives)} drives side by side need as many envs, got {len(envs)}")
    lockstep = LockstepPerception(envs[0].acc.sees)
    for env in envs:
        env.acc.decide_through(lockstep)
    jobs = [
        partial(drive, env, act, d.driver, d.episodes, d.seed, d.change)
        for env, d in zip(envs, drives, strict=False)
    ]
    return lockstep.run(jobs)


def settled_at(
    records: Sequence[dict[str, Any]], floor: float, ceiling: float, key: str = "set_gap"
) -> int | None:
    """The first interval from which the set gap (or ``key``: the belief's mean) stays within the
    driver's tolerance of the legal gap nearest their preference, to the end of ``records``; None if it
    is not there at the end."""
    inside = [
        abs(r[key] - min(max(r["preferred_gap"], floor), ceiling)) <= r["tolerance"] + 1e-9 for r in records
    ]
    if not inside or not inside[-1]:
        return None
    k = len(inside)
    while k > 0 and inside[k - 1]:
        k -= 1
    return k


def interventions_before(records: Sequence[dict[str, Any]], index: int | None) -> float:
    """Interventions in the intervals before ``index`` (inf where the gap never settled)."""
    return math.inf if index is None else float(sum(r["interventions"] for r in records[:index]))


def drive_metrics(records: Sequence[dict[str, Any]], interval: float, floor: float, ceiling: float) -> dict:
    """Success, interventions per hour, personalisation (interventions and minutes until settled) and
    the share of intervals whose 90% credible interval holds the driver's preferred gap."""
    hours = len(records) * interval / 3600.0
    settled, believed = (
        settled_at(records, floor, ceiling),
        settled_at(records, floor, ceiling, "belief_mean"),
    )
    covered = [r["credible"][0] - 1e-9 <= r["preferred_gap"] <= r["credible"][1] + 1e-9 for r in records]
    return {
        "success_rate": float(np.mean([r["success"] for r in records])),
        "interventions_per_hour": float(sum(r["interventions"] for r in records) / hours),
        "collision_rate": float(np.mean([r["collision"] for r in records])),
        "mean_set_gap": float(np.mean([r["set_gap"] for r in records])),
        "settle_interventions": interventions_before(records, settled),
        "settle_minutes": math.inf if settled is None else settled * interval / 60.0,
        # what the mental model needs, whatever the action set allows: the interventions the belief
        # had seen when its mean settled (an interval's record holds the belief at its end)
        "belief_settle_interventions": interventions_before(
            records, None if believed is None else believed + 1
        ),
        "credible_coverage": float(np.mean(covered)),
        "false_alarms": int(records[-1]["changes_flagged"]),
        "hours": hours,
    }


def change_metrics(records: Sequence[dict[str, Any]], after: int, floor: float, ceiling: float) -> dict:
    """After the change at interval ``after``: the new driver's interventions until the change was flagged
    (inf: never; those of the flagged interval up to the flag), until the set gap settled within their
    tolerance, and flags raised before the change."""
    before, later = records[:after], records[after:]
    flagged_before = int(before[-1]["changes_flagged"]) if before else 0
    delay = math.inf
    count = 0
    for r in later:
        if r["changes_flagged"] > flagged_before:
            delay = float(count + r["interventions_to_flag"])
            break
        count += r["interventions"]
    return {
        "flag_interventions": delay,
        "settle_interventions": interventions_before(later, settled_at(later, floor, ceiling)),
        "false_alarms_before": flagged_before,
    }
