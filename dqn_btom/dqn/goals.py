"""Goal-conditioned replay and the per-step extras a learner keeps from ``info``.

An env whose observation entry ``goal_key`` changes the reward only (the ACC's set gap) offers
``reward_for_goal(achieved, goal)`` and reports ``info["achieved"]``: then a share of each batch can be
replayed under other goals (universal value functions). ``info["aux_targets"]`` feeds the auxiliary
head. Nothing here knows what the goal means.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

RewardFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class GoalRelabelling:
    """Replay a ``fraction`` of each batch under goals drawn uniformly from [``low``, ``high``].

    The goal is the observation entry ``goal_key``; ``reward(achieved, goal)`` recomputes each step's
    reward from the stored extra ``achieved`` (rows of achieved values and goals, vectorised). Sound
    only where the goal changes the reward alone, never the dynamics or the termination: then every
    transition is a real transition of every goal's task (Schaul et al. 2015's universal value
    functions, with Andrychowicz et al. 2017's relabelling).
    """

    goal_key: str
    low: np.ndarray
    high: np.ndarray
    reward: RewardFunction
    fraction: float = 0.5
    achieved_key: str = "achieved"
    future: float = 0.0  # share of the relabelled rows whose goal is one achieved later in the episode
    achieved_goal: Callable[[np.ndarray], np.ndarray] | None = None  # achieved rows -> the goal they meet
    horizon: int = 16  # how far ahead "later in the episode" looks, in steps

    def __post_init__(self) -> None:
        for key in ("fraction", "future"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"relabelling {key} must lie in [0, 1], got {getattr(self, key)}")
        if self.future > 0 and self.achieved_goal is None:
            raise ValueError("relabelling with future goals needs achieved_goal")


def relabelling(env: gym.Env, fraction: float, future: float) -> GoalRelabelling | None:
    """The env's goal relabelling for ``dqn.relabel_fraction`` = ``fraction`` > 0 and
    ``dqn.relabel_future`` = ``future`` (one line if the env has no goal)."""
    if fraction <= 0:
        return None
    base = env.unwrapped
    key = getattr(base, "goal_key", None)
    if key is None or not hasattr(base, "reward_for_goal"):
        raise ValueError("dqn.relabel_fraction > 0 needs an env with a goal_key and reward_for_goal()")
    space = env.observation_space[key]
    return GoalRelabelling(
        key,
        space.low,
        space.high,
        base.reward_for_goal,
        fraction,
        future=future,
        achieved_goal=getattr(base, "achieved_goal", None),
    )


def replay_extras(env: gym.Env, aux_weight: float, relabel_fraction: float, seed: int) -> dict[str, int]:
    """The ``info`` vectors the replay must keep for ``dqn.aux_weight`` and ``dqn.relabel_fraction``, and
    their sizes (read off one reset)."""
    needs = {"aux_targets": aux_weight > 0, "achieved": relabel_fraction > 0}
    wanted = [key for key, needed in needs.items() if needed]
    if not wanted:
        return {}
    _, info = env.reset(seed=seed)
    missing = [key for key in wanted if key not in info]
    if missing:
        why = {"aux_targets": "dqn.aux_weight > 0", "achieved": "dqn.relabel_fraction > 0"}
        reasons = ", ".join(f"{why[key]} needs info[{key!r}]" for key in missing)
        raise ValueError(f"{reasons}, which this env does not report")
    return {key: int(np.asarray(info[key]).size) for key in wanted}
