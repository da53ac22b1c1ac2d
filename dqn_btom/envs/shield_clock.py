"""Where a shield's checks fall in a learned ACC's decision periods.

The Q-network decides once a decision period, as it was trained; its shield may check more often
(``ShieldConfig.check_every``; twice a period by default), each check on a new frame, keeping the held
action unless it became unsafe, so the rule's worst case commits the ego only until the next check.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dqn_btom.envs.acc import ACCConfig
from dqn_btom.envs.acc_shield import ShieldConfig


class CheckClock:
    """Where a shield's check falls in the ACC's decision periods: a check that is not one ``check``
    after the last (a new drive, a driver who drove) or that completes a period is a decision of the
    controller; between decisions the action held ranks first."""

    def __init__(self, config: ACCConfig, shield: ShieldConfig) -> None:
        self.check, self.ticks = checks(config, shield)
        self._tick, self._held, self._time = 0, 0, None

    def env_config(self, config: ACCConfig) -> ACCConfig:
        """``config`` with a step per check: the env a controller through this shield drives; a
        frame-stacked ACC's frames still a decision period apart."""
        stride = config.stack_stride * self.ticks if config.frame_stack > 1 else config.stack_stride
        return replace(
            config, decision_period=self.check, max_steps=config.max_steps * self.ticks, stack_stride=stride
        )

    def reset(self) -> None:
        self._tick, self._time = 0, None

    def tick(self, time: float | None) -> bool:
        """Note a check at the world's ``time``: whether it is a decision of the controller."""
        if time is not None and (self._time is None or abs(time - self._time - self.check) > 1e-6):
            self._tick = 0
        self._time = time
        return self._tick % self.ticks == 0

    def held_first(self, ranking: np.ndarray) -> np.ndarray:
        """``ranking`` (higher first), the held action put first between decisions."""
        if self._tick % self.ticks == 0:
            return ranking
        ranking = ranking.copy()
        ranking[self._held] = ranking.max() + 1.0
        return ranking

    @property
    def held(self) -> int:
        """The action chosen at the last check."""
        return self._held

    def hold(self, action: int) -> int:
        self._held, self._tick = action, self._tick + 1
        return action


def checks(config: ACCConfig, shield: ShieldConfig) -> tuple[float, int]:
    """The shield's check interval (s) on an ACC of ``config`` and the checks per decision (``check_every``
    None: two); ValueError in one line where ``check_every`` does not divide the decision period. A
    frame-stacked ACC is shown frames a period apart at every check (``ACCConfig.stack_stride``)."""
    period = config.decision_period
    if shield.check_every is None:  # twice a period
        return period / 2, 2
    ticks = round(period / min(shield.check_every, period))
    if abs(ticks * shield.check_every - period) > 1e-9 and shield.check_every < period:
        raise ValueError(
            f"acc_shield.check_every must divide the decision period {period} s, got {shield.check_every}"
        )
    return period / ticks, ticks
