"""Greedy evaluation and its metrics: the ACC's driving quality and the ACCA's Table 1.

``dqn-btom-eval checkpoint=PATH episodes=N [weather=... driver=... lead=...]`` re-creates the run's
env from the run folder's ``config.yaml`` (with any overrides on top), evaluates the checkpoint
greedily and writes ``metrics.json`` beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from dqn_btom.envs import ACCAEnv, ACCEnv
from dqn_btom.world import Zone

Policy = Callable[[Any, dict[str, Any]], int]
EVAL_SEED_OFFSET = 20_000  # a run of seed k is evaluated from seed k + 20000: episodes it never trained on


def evaluate_policy(env: gym.Env, act: Policy, episodes: int, seed: int) -> dict[str, Any]:
    """Run ``episodes`` episodes and compute the env's metrics.

    Only the first reset is seeded: the episodes after it continue one run, so an env whose state
    persists across episodes (the ACCA's set gap and belief, as in a car that keeps its driver) is
    evaluated the way it is used, from its initial set gap on.
    """
    base = env.unwrapped
    returns, steps = [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed) if episode == 0 else env.reset()
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(act(obs, info))
            total += float(reward)
            steps.append(info)
            done = terminated or truncated
        returns.append(total)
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
