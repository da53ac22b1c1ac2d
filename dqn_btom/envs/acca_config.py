"""The ACCA task's configuration (``acca`` in the Hydra config) and the shield on the set gap.

:class:`ACCAConfig` says what the task is — the ACC in the car, the driver, the belief (eq. 1), the
reward (eq. 4), the interval and the safe range of set gaps; :func:`shielded_set_gap` is what an action
does to the set gap, kept in that range whatever a policy asks. The env itself lives in
dqn_btom/envs/acca.py.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from dqn_btom import presets
from dqn_btom.controllers import DECREASE, INCREASE, KEEP, SET
from dqn_btom.drivers import DriverConfig
from dqn_btom.drivers.belief import BeliefConfig
from dqn_btom.drivers.population import DriverPopulation, load_drivers
from dqn_btom.envs.acc import ACCConfig
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.envs.rewards import ACCAReward

SET_TARGETS = ("none", "belief", "truth")  # what SET goes to; "none": the paper's three actions


@dataclass(frozen=True)
class ACCAConfig:
    """The ACCA task. Gaps in s; ``interval`` is the length of one decision interval in s."""

    acc: ACCConfig = field(default_factory=ACCConfig)
    acc_checkpoint: str | None = None  # a trained ACC (dqn_btom checkpoint); None: the classical ACC
    acc_shield: ShieldConfig = field(default_factory=ShieldConfig)  # the learned ACC's safety override
    driver: str | DriverConfig | DriverPopulation = "conservative"
    belief: BeliefConfig = field(default_factory=BeliefConfig)
    reward: ACCAReward = field(default_factory=ACCAReward)
    interval: float = 10.0
    max_steps: int = 15
    gap_step: float = 0.2
    initial_set_gap: float = 5.0
    gap_floor: float = 1.2
    gap_max: float = 7.0
    persist_set_gap: bool = True
    start_at_set_gap: bool = True  # each episode starts following at the set gap, not at the lead's distance
    use_belief: bool = False
    episodes_per_driver: int = 10  # with a population: a new driver (a new run) every this many episodes
    set_to: str = "none"  # a fourth action that sets the gap at once: SET_TARGETS
    keep_action: bool = True  # with set_to, False puts set in keep's place: +step, -step, set (which keeps)

    def __post_init__(self) -> None:
        presets.require_finite(self, "acca")
        if self.set_to not in SET_TARGETS:
            raise ValueError(f"acca.set_to must be one of {', '.join(SET_TARGETS)}, got {self.set_to!r}")
        if not self.keep_action and self.set_to == "none":
            raise ValueError("acca.keep_action=false needs a set action: acca.set_to=belief or truth")
        red = self.acc.world.zones.red
        if self.gap_floor < red:
            raise ValueError(f"acca.gap_floor {self.gap_floor} lies inside the red zone (< {red} s)")
        if self.gap_floor > self.gap_max:
            raise ValueError(f"acca.gap_floor {self.gap_floor} is above acca.gap_max {self.gap_max}")
        if not self.gap_floor <= self.initial_set_gap <= self.gap_max:
            raise ValueError(
                f"acca.initial_set_gap must lie in [{self.gap_floor}, {self.gap_max}], "
                f"got {self.initial_set_gap}"
            )
        if self.gap_step <= 0:
            raise ValueError(f"acca.gap_step must be positive, got {self.gap_step}")
        steps = self.interval / self.acc.world.dynamics.dt
        if self.interval <= 0 or abs(steps - round(steps)) > 1e-6:
            raise ValueError(f"acca.interval must be a positive multiple of dt, got {self.interval}")
        if self.max_steps < 1 or self.episodes_per_driver < 1:
            raise ValueError("acca.max_steps and acca.episodes_per_driver must be >= 1")
        low, high = self.acc.gap_bounds
        if not (low <= self.gap_floor and self.gap_max <= high):
            raise ValueError("acca's [gap_floor, gap_max] must lie within acc.set_gap_range")
        if isinstance(self.driver, str):
            object.__setattr__(self, "driver", load_drivers(self.driver))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> ACCAConfig:
        data = dict(mapping)
        if isinstance(data.get("acc"), Mapping):
            data["acc"] = ACCConfig.from_mapping(data["acc"])
        if isinstance(data.get("driver"), Mapping):
            data["driver"] = load_drivers(data["driver"])
        if isinstance(data.get("belief"), Mapping):
            data["belief"] = presets.build(BeliefConfig, data["belief"], "acca.belief")
        if isinstance(data.get("reward"), Mapping):
            data["reward"] = presets.build(ACCAReward, data["reward"], "acca.reward")
        if isinstance(data.get("acc_shield"), Mapping):
            data["acc_shield"] = presets.build(ShieldConfig, data["acc_shield"], "acca.acc_shield")
        return presets.build(cls, data, "acca")


def shielded_set_gap(set_gap: float, action: int, config: ACCAConfig, target: float = math.nan) -> float:
    """The shield: the set gap after ``action``, whatever the policy asks kept in [gap_floor, gap_max]
    (rounded to the microsecond so that steps of 0.2 s do not accumulate float error, and rounded before
    the clip so that the rounding cannot step outside a bound with more than six decimals). ``SET`` goes
    to the setting nearest ``target`` on the grid of ``gap_step`` from the floor, the gaps the steps reach
    from there."""
    if action == SET:
        steps = round((target - config.gap_floor) / config.gap_step)
        proposed = config.gap_floor + steps * config.gap_step
    else:
        proposed = set_gap + {INCREASE: config.gap_step, DECREASE: -config.gap_step, KEEP: 0.0}[action]
    return min(max(round(proposed, 6), config.gap_floor), config.gap_max)


def baseline_env_config(config: ACCAConfig) -> ACCAConfig:
    """The task the baseline assistants (dqn_btom/controllers.py) drive beside a learner on ``config``:
    they speak the actions with keep (``KEEP``), so where the learner has set in keep's place
    (``keep_action=False``) they drive the same task with keep restored."""
    return config if config.keep_action else replace(config, keep_action=True)
