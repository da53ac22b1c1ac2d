"""A campaign's drives to its numbers: collisions with the one-sided 95% upper confidence bound on their
rate (Clopper-Pearson: 0 of 1,000 drives bounds it at 0.3%), the closest approach, braking and comfort,
the shield's interventions, and the perceived distance's error against the truth, tails included, by
true distance (:mod:`dqn_btom.pipeline.safety` drives them)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.pipeline.safety import DriveRecord


def upper_bound(events: int, trials: int, confidence: float = 0.95) -> float:
    """The one-sided Clopper-Pearson upper confidence bound on a rate seen ``events`` times in ``trials``."""
    if trials == 0:
        return 1.0
    return 1.0 if events >= trials else float(stats.beta.ppf(confidence, events + 1, trials - events))


# true distances the perception error is reported by: closer than the ACC trained at (0.8 s at 8 m/s),
# following at the floor, at the set gaps most drivers choose, and far
DISTANCE_BANDS = ((0.0, 6.5), (6.5, 15.0), (15.0, 30.0), (30.0, math.inf))


def _tails(errors: np.ndarray, bounds: np.ndarray | None) -> dict[str, float | int | None]:
    """The perceived distance's error (perceived minus true, m): its size and its dangerous side's tail
    (read farther than it is), tails included, and the share of decisions it exceeded ``bounds`` at."""
    if errors.size == 0:
        return {"decisions": 0}
    size = np.abs(errors)
    beyond = {} if bounds is None else {"beyond_bound": float(np.mean(size > bounds))}
    return {
        **beyond,
        "decisions": int(errors.size),
        "abs_p50": float(np.percentile(size, 50)),
        "abs_p95": float(np.percentile(size, 95)),
        "abs_p99": float(np.percentile(size, 99)),
        "over_p99": float(np.percentile(errors, 99)),
        "over_max": float(errors.max()),
        "under_max": float(-errors.min()),
    }


def percentile(values: Sequence[float], q: float) -> float:
    """``np.percentile`` (linear), but a percentile between two infinite values (a time to collision of
    a drive that never closed in) is infinite, not NaN."""
    ordered = np.sort(np.asarray(values, float))
    at = (len(ordered) - 1) * q / 100
    low, high = ordered[math.floor(at)], ordered[math.ceil(at)]
    if np.isinf(low):
        return float(low)
    if np.isinf(high):
        return float(low) if at == math.floor(at) else math.inf
    return float(np.percentile(np.minimum(ordered, high), q))  # what lies above ``high`` weighs nothing


def summarise(records: Sequence[DriveRecord], shield: ShieldConfig | None = None) -> dict[str, Any]:
    """Per-drive records to the campaign's numbers: collisions with their bound, closest approach,
    braking, comfort, shield interventions, the perceived distance's error (tails included, and how often
    it exceeded what the shield assumed at that reading: the records' ``assumed_errors``, else ``shield``'s
    at the true distance) and the brake lights the ACC missed or imagined."""
    collisions = sum(r.collided for r in records)
    ttc = np.array([r.min_ttc for r in records])
    errors = np.concatenate([np.asarray(r.perception_errors, float) for r in records]) if records else []
    out = {
        "drives": len(records),
        "collisions": int(collisions),
        "collision_rate": collisions / max(len(records), 1),
        "collision_rate_upper95": upper_bound(int(collisions), len(records)),
        "min_distance": float(min(r.min_distance for r in records)),
        "min_distance_p1": float(np.percentile([r.min_distance for r in records], 1)),
        "min_ttc": float(ttc.min()),
        "min_ttc_p1": percentile(ttc, 1),
        "hardest_braking": float(min(r.hardest_braking for r in records)),
        "mean_abs_jerk": float(np.mean([r.jerk for r in records])),
        "interventions_per_drive": float(np.mean([r.interventions for r in records])),
        "unsafe_by_bound_per_drive": float(np.mean([r.unsafe_by_bound for r in records])),
    }
    if len(errors):
        truth = np.concatenate([np.asarray(r.true_distances, float) for r in records])
        errors = np.asarray(errors)
        assumed = [np.asarray(r.assumed_errors, float) for r in records]
        bounds = None if shield is None else np.array([shield.error(d) for d in truth])
        if all(len(a) == len(r.perception_errors) for a, r in zip(assumed, records, strict=True)):
            bounds = np.concatenate(assumed)
        out["perception"] = {**_tails(errors, bounds), "by_distance": {
            f"{low:g}-{high:g} m": _tails(errors[(truth >= low) & (truth < high)],
                                          None if bounds is None else bounds[(truth >= low) & (truth < high)])
            for low, high in DISTANCE_BANDS
        }}  # fmt: skip
        braking = sum(r.braking_frames for r in records)
        decisions = len(errors)
        out["brake_lights"] = {
            "braking_decisions": int(braking),
            "missed": int(sum(r.lights_missed for r in records)),
            "read_dark": int(sum(r.lights_read_dark for r in records)),
            "false_alarms": int(sum(r.lights_false for r in records)),
            "unsure": int(sum(r.lights_unsure for r in records)),
            "dark_decisions": int(decisions - braking),
        }
    return out
