"""The DQN learner's hyper-parameters (``agent.dqn.*``) and the exploration schedule."""

from __future__ import annotations

from dataclasses import dataclass, field

from dqn_btom import presets
from dqn_btom.dqn.networks import NetworkConfig
from dqn_btom.dqn.precision import PRECISIONS


@dataclass(frozen=True)
class DQNConfig:
    """Learner hyper-parameters. ``learning_rate`` is the paper's alpha in eq. (2).

    ``tau == 1`` copies the online net into the target every ``target_update_interval`` updates;
    ``tau < 1`` averages it in (Polyak) after every update. Epsilon decays linearly from
    ``exploration_initial`` to ``exploration_final`` over ``exploration_fraction`` of the run's steps.
    ``augment_shift`` > 0 pads images by that many pixels and crops them back at a random offset
    (DrQ's random shift, for any aspect ratio). ``precision="bfloat16"`` runs the networks under CPU
    autocast (weights, loss and optimiser stay float32): faster updates on CPUs with AVX512-BF16
    (docs/notebook/performance.md), at bfloat16's three significant digits; ``"auto"`` picks bfloat16
    where the CPU runs it natively and float32 elsewhere (``dqn_btom/dqn/precision.py``).

    ``aux_weight`` > 0 adds the mean squared error of the network's auxiliary head against the env's
    ``info["aux_targets"]`` to the TD loss. ``relabel_fraction`` > 0 replays that share of each batch
    under goals drawn from the goal's range, the reward recomputed by the env's ``reward_for_goal``
    (for envs whose ``goal_key`` entry changes the reward only).

    ``policy_ema`` > 0 keeps an exponential moving average of the online weights (that fraction of the
    online net averaged in after every update) and acts greedily with it: evaluation, ``best.pt`` and a
    deployed checkpoint use the average, exploration and learning the online net. With a learning rate
    high enough to learn in few updates the greedy policy of one update differs from the next one's;
    the average is the policy of the last ~1 / ``policy_ema`` updates (Polyak averaging of the iterates).

    ``action_gap`` = alpha > 0 learns with Bellemare et al. (2016)'s advantage-learning operator: the TD
    target less alpha * (max_b Q'(s, b) - Q'(s, a)), by the target net. It widens the gap between the
    best action's value and the others', so that an approximation error no longer reorders actions of
    nearly equal value (the learned ACC's greedy action at its set gap, docs/notebook/learned_acc.md);
    the greedy policy it converges to is the optimal one.
    """

    gamma: float = 0.99
    learning_rate: float = 1e-4
    batch_size: int = 32
    buffer_size: int = 100_000
    learning_starts: int = 1_000
    train_freq: int = 1
    gradient_steps: int = 1
    target_update_interval: int = 1_000
    tau: float = 1.0
    double_dqn: bool = False
    huber_delta: float = 1.0
    max_grad_norm: float = 10.0
    exploration_initial: float = 1.0
    exploration_final: float = 0.05
    exploration_fraction: float = 0.1
    n_step: int = 1
    augment_shift: int = 0
    precision: str = "float32"
    aux_weight: float = 0.0
    relabel_fraction: float = 0.0
    relabel_future: float = 0.0
    policy_ema: float = 0.0
    action_gap: float = 0.0
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self) -> None:
        presets.require_finite(self, "dqn")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"dqn.gamma must lie in [0, 1], got {self.gamma}")
        if self.learning_rate <= 0:
            raise ValueError(f"dqn.learning_rate must be positive, got {self.learning_rate}")
        for key in (
            "batch_size",
            "buffer_size",
            "train_freq",
            "gradient_steps",
            "target_update_interval",
            "n_step",
        ):
            if getattr(self, key) < 1:
                raise ValueError(f"dqn.{key} must be >= 1, got {getattr(self, key)}")
        if self.learning_starts < 0 or self.augment_shift < 0:
            raise ValueError("dqn.learning_starts and dqn.augment_shift must be >= 0")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"dqn.tau must lie in (0, 1], got {self.tau}")
        for key in ("exploration_initial", "exploration_final", "exploration_fraction"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"dqn.{key} must lie in [0, 1], got {getattr(self, key)}")
        if self.huber_delta <= 0 or self.max_grad_norm <= 0:
            raise ValueError("dqn.huber_delta and dqn.max_grad_norm must be positive")
        if self.aux_weight < 0:
            raise ValueError(f"dqn.aux_weight must be >= 0, got {self.aux_weight}")
        for key in ("relabel_fraction", "relabel_future", "policy_ema"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"dqn.{key} must lie in [0, 1], got {getattr(self, key)}")
        if not 0.0 <= self.action_gap < 1.0:  # alpha = 1 would leave the greedy values unanchored
            raise ValueError(f"dqn.action_gap must lie in [0, 1), got {self.action_gap}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"dqn.precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")


def linear_schedule(start: float, end: float, duration: int, t: int) -> float:
    """``start`` at t = 0, ``end`` from t = duration on, linear in between."""
    if duration <= 0:
        return end
    return start + (end - start) * min(t / duration, 1.0)
