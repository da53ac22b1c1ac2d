"""Where a shield's checks fall: twice a decision period unless the ACC stacks frames a period apart."""

import numpy as np

from dqn_btom.envs import ACCConfig
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.envs.shield_clock import CheckClock, checks

CONFIG = ACCConfig()


def test_the_shield_checks_twice_a_period_unless_the_acc_stacks_frames_a_period_apart():
    stacked = ACCConfig(world=CONFIG.world, set_gap_range=(1.2, 3.0), frame_stack=2)
    assert checks(CONFIG, ShieldConfig()) == (0.5, 2)
    assert checks(stacked, ShieldConfig()) == (1.0, 1)
    assert checks(CONFIG, ShieldConfig(check_every=1.0)) == (1.0, 1)  # an override is taken as it is


def test_the_clock_marks_each_periods_first_check_a_decision_and_puts_the_held_action_first_between():
    clock = CheckClock(CONFIG, ShieldConfig())
    assert clock.tick(0.0) and clock.held_first(np.array([3.0, 1.0, 2.0])).tolist() == [3.0, 1.0, 2.0]
    clock.hold(1)
    assert not clock.tick(0.5) and clock.held == 1
    assert clock.held_first(np.array([3.0, 1.0, 2.0])).tolist() == [3.0, 4.0, 2.0]
    clock.hold(1)
    assert clock.tick(1.0)  # the next period: a decision again
    clock.hold(2)
    assert clock.tick(7.0)  # a gap in the clock (a driver drove): a decision at once
