"""Greedy evaluation and its metrics: the ACC's driving quality and the ACCA's Table 1.

``dqn-btom-eval checkpoint=PATH episodes=N [weather=... driver=... lead=...]`` re-creates the run's
env from the run folder's ``config.yaml`` (with any overrides on top), evaluates the checkpoint
greedily and writes ``metrics.json`` beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

from dqn_btom.controllers import BASELINES, baseline_assistants
from dqn_btom.dqn import rollout
from dqn_btom.envs import ACCAEnv, ACCConfig, ACCEnv
from dqn_btom.envs.acca_config import ACCAConfig, baseline_env_config
from dqn_btom.world import Zone

Policy = Callable[[Any, dict[str, Any]], int]


@dataclass(frozen=True)
class EvaluationSeeds:
    """Every evaluation's seeds, in one place. A run of seed k trains on episodes drawn from seed k; each
    evaluation below starts from its own offset, so none replays a training episode or another's."""

    validation: int = 7_000  # absolute: the drives that score best.pt for an ACC (``tracking_score``)
    checkpoint_choice: int = 10_000  # k + this: the trainer's evaluations that pick best.pt
    metrics: int = 20_000  # k + this: a run's metrics.json, the baselines and the control ceiling
    reevaluation: int = 30_000  # k + this: dqn-btom-eval on a saved checkpoint
    calibration: int = 40_000  # k + this: the change detector's calibration on training drivers
    perception: int = 60_000  # k + this: the shield's perception's training frames (+ 1: its test frames)


SEEDS = EvaluationSeeds()


def evaluate_baselines_on(
    config: ACCAConfig, episodes: int, seed: int, names: Sequence[str] = BASELINES
) -> dict[str, dict[str, Any]]:
    """The baseline assistants ``names`` (dqn_btom/controllers.py) on the ACCA of ``config``, each
    evaluated as a learner's run is (the same episodes from the same seed), on the task they speak."""
    assistants = baseline_assistants(config.gap_floor, config.gap_max, config.gap_step)
    task = baseline_env_config(config)
    return {name: evaluate_policy(ACCAEnv(task), assistants[name].act, episodes, seed) for name in names}


def protocol_config(config: ACCConfig, **changes: Any) -> ACCConfig:
    """A trained ACC's config for a fixed driving protocol, then ``changes``: its training's augmentations
    off, however it trained — the world's own lead (no ``lead_mix``), from the profile's start at its own
    speed, brake lights lit only as the lead brakes, set gaps from the whole range (no ``floor_share``)
    and starting gaps from ``initial_gap_range`` (no ``near_set_share``)."""
    off = {
        "lead_mix": (),
        "lead_start_range": None,
        "lead_speed_range": None,
        "brake_light_share": 0.0,
        "floor_share": 0.0,
        "near_set_share": 0.0,
    }
    return replace(config, **{**off, **changes})


def evaluate_policy(env: gym.Env, act: Policy, episodes: int, seed: int) -> dict[str, Any]:
    """Run ``episodes`` episodes (:func:`~dqn_btom.dqn.trainer.rollout`: only the first reset is seeded,
    so the ACCA's set gap and belief persist as in a car that keeps its driver) and compute the env's
    metrics."""
    base = env.unwrapped
    steps: list[dict[str, Any]] = []
    returns = rollout(env, act, episodes, seed, on_step=steps.append)
    metrics: dict[str, Any] = {
        "episodes": episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
    }
    if isinstance(base, ACCEnv):
        metrics.update(acc_metrics(steps, episodes))
    elif isinstance(base, ACCAEnv):
        metrics.update(acca_metrics(steps, base.config.interval))
    return metrics


def acc_metrics(steps: list[dict[str, Any]], episodes: int) -> dict[str, float]:
    """Collision rate (per episode), RMS gap error and the share of decisions in each zone."""
    gaps = np.array([i["gap"] - i["set_gap"] for i in steps])
    zones = [i["zone"] for i in steps]
    metrics = {
        "collision_rate": sum(i["collision"] for i in steps) / episodes,
        "rms_gap_error": float(np.sqrt(np.mean(np.square(np.clip(gaps, -10.0, 10.0))))),
    }
    for zone in Zone:
        metrics[f"time_in_{zone.label}"] = zones.count(zone.label) / len(zones)
    return metrics


def acca_metrics(steps: list[dict[str, Any]], interval: float) -> dict[str, float]:
    """Table 1's fields and interventions per minute of driving."""
    success = np.array([i["success"] for i in steps], bool)
    gaps = np.array([i["set_gap"] for i in steps])
    on_success = float(gaps[success].mean()) if success.any() else math.nan
    on_failure = float(gaps[~success].mean()) if (~success).any() else math.nan
    return {
        "success_rate": float(success.mean()),
        "mean_set_gap": float(gaps.mean()),
        "mean_gap_success": on_success,
        "fail_rate": float(1.0 - success.mean()),
        "mean_gap_failure": on_failure,
        "gap_difference": on_failure - on_success,
        "interventions_per_minute": float(
            sum(i["interventions"] for i in steps) / (len(steps) * interval / 60.0)
        ),
        "collision_rate": float(np.mean([i["collision"] for i in steps])),
    }


# ------------------------------------------------------------------------------ set-gap tracking
TRACKING_SET_GAPS = (1.2, 2.0, 3.0, 4.4, 5.1, 6.0)


def set_gap_tracking(
    config: ACCConfig,
    act: Policy,
    set_gaps: Sequence[float] = TRACKING_SET_GAPS,
    step: float = 1.0,
    duration: float = 40.0,
    window: tuple[float, float] = (20.0, 40.0),
    seed: int = 0,
    handback: tuple[float, float] | None = None,
    moving_above: float = 0.0,
) -> dict[str, Any]:
    """How well an ACC holds the gap it is set to, after a ``step`` change of the set gap.

    For each set gap g the ego starts in steady following (at the lead's speed) at g + step, and, where
    g - step is not below the ACC's lowest set gap, at g - step too. With ``handback`` = (gap, closing
    speed), a set gap whose g - step lies below that floor starts instead at max(g - step, gap), the ego
    that many m/s faster than the lead (a driver handing back while still closing in). Each start drives
    ``duration`` s with the set gap at g. ``held`` is the mean time gap over the ``window`` (s),
    ``error`` the mean |gap - g| there, both averaged over the starts. Gaps are read at each decision,
    and only while the ego drives faster than ``moving_above`` m/s (a stopped car has no time gap).
    """
    env_config = protocol_config(
        config,
        set_gap=None,
        time_limit=duration,
        max_steps=math.ceil(duration / config.decision_period) + 1,
    )
    env = ACCEnv(env_config)
    floor = config.set_gap_range[0]
    lead_speed = env.world.lead.initial_speed
    rows = []
    for index, goal in enumerate(set_gaps):
        starts, closing = [goal + step], [0.0]
        if goal - step >= floor - 1e-9:
            starts, closing = [*starts, goal - step], [0.0, 0.0]
        elif handback is not None and max(goal - step, handback[0]) < goal - 1e-9:
            starts, closing = [*starts, max(goal - step, handback[0])], [0.0, handback[1]]
        drives = [
            _hold(env, act, goal, start, lead_speed + dv, window, seed + 100 * index + k, moving_above)
            for k, (start, dv) in enumerate(zip(starts, closing, strict=True))
        ]
        rows.append(
            {
                "set_gap": goal,
                "starts": starts,
                "held": float(np.mean([d[0] for d in drives])),
                "error": float(np.mean([d[1] for d in drives])),
                "collision": any(d[2] for d in drives),
            }
        )
    return {
        "step": step,
        "window": list(window),
        "rows": rows,
        "mean_error": float(np.mean([r["error"] for r in rows])),
        "max_error": float(np.max([r["error"] for r in rows])),
    }


def _hold(
    env: ACCEnv,
    act: Policy,
    goal: float,
    start: float,
    speed: float,
    window: tuple[float, float],
    seed: int,
    moving_above: float,
) -> tuple[float, float, bool]:
    """One drive at set gap ``goal`` from steady following at gap ``start`` and ``speed``: the mean gap
    and the mean |gap - goal| over ``window`` while the ego drives faster than ``moving_above``, and
    whether it collided."""
    obs, info = env.reset(
        seed=seed, options={"set_gap": goal, "initial_distance": start * speed, "ego_speed": speed}
    )
    gaps, collided, done = [], False, False
    while not done:
        obs, _, terminated, truncated, info = env.step(act(obs, info))
        if window[0] - 1e-9 <= info["time"] <= window[1] + 1e-9 and info["ego_speed"] > moving_above:
            gaps.append(info["gap"])
        collided |= bool(info["collision"])
        done = terminated or truncated
    held = np.array(gaps) if gaps else np.array([math.inf])
    return float(held.mean()), float(np.abs(held - goal).mean()), collided


# pick best.pt; none of the reported set gaps. 1.3 s sits beside the floor, where the assistant holds
# the aggressive driver (docs/notebook/learned_acc.md, "Choosing best.pt beside the floor")
VALIDATION_SET_GAPS = (1.3, 1.4, 2.5, 3.7, 4.8, 5.6)
# best.pt must also close in from below the floor: the ACCA's aggressive driver hands back at about
# 0.9 s, inside the red zone, with the set gap at the 1.2 s floor (docs/notebook/learned_acc.md, "Hand-backs")
VALIDATION_HANDBACK = (0.8, 0.0)
SAFETY_LEADS = ("constant", "follow_leading_vehicle", "hard_braking")
# the leads a set-gap step is also tracked behind (issue 41): a lead whose speed swings, and stop-and-go
# traffic, where only the ego's moving time counts
MOVING_LEADS, MOVING_ABOVE = ("sinusoidal", "stop_and_go"), 3.0


def tracking_score(config: ACCConfig, act: Policy) -> float:
    """What "best" means for a learned ACC while it trains: minus its mean tracking error on the
    validation set gaps, minus 10 if it collided there (higher is better)."""
    result = set_gap_tracking(
        config, act, VALIDATION_SET_GAPS, seed=SEEDS.validation, handback=VALIDATION_HANDBACK
    )
    collided = any(row["collision"] for row in result["rows"])
    return -min(result["mean_error"], 100.0) - 10.0 * collided  # a drive cut short has no error: 100


def moving_lead_tracking(
    config: ACCConfig, act: Policy, seed: int = 0, leads: Sequence[str] = MOVING_LEADS
) -> dict[str, dict[str, Any]]:
    """:func:`set_gap_tracking` behind each of ``leads`` (the same starts, the lead's profile from its
    start), counting only the time the ego drives faster than ``MOVING_ABOVE``."""
    return {
        lead: set_gap_tracking(
            replace(config, world=replace(config.world, lead=lead)), act, seed=seed, moving_above=MOVING_ABOVE
        )
        for lead in leads
    }


def lead_safety(
    config: ACCConfig,
    act: Policy,
    leads: Sequence[str] = SAFETY_LEADS,
    episodes: int = 10,
    seed: int = 0,
    duration: float = 30.0,
) -> dict[str, dict[str, float]]:
    """Collision rate and RMS gap error behind each lead profile: ``episodes`` drives of ``duration`` s,
    set gaps drawn from the ACC's range, each starting in steady following at a gap from the same range
    (FollowLeadingVehicle's stop comes at 18 s, the hard braking at 10 s)."""
    out = {}
    for lead in leads:
        env_config = protocol_config(
            config,
            world=replace(config.world, lead=lead),
            set_gap=None,
            initial_gap_range=config.set_gap_range,
            time_limit=duration,
            max_steps=math.ceil(duration / config.decision_period),
        )
        metrics = evaluate_policy(ACCEnv(env_config), act, episodes, seed)
        out[lead] = {"collision_rate": metrics["collision_rate"], "rms_gap_error": metrics["rms_gap_error"]}
    return out
