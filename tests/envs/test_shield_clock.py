"""Where a shield's checks fall: twice a decision period, a stacked ACC's frames still a period apart."""

import numpy as np

from dqn_btom.envs import ACCConfig
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.envs.shield_clock import CheckClock, checks

CONFIG = ACCConfig()


def test_the_shield_checks_twice_a_period_and_a_stacked_acc_still_sees_frames_a_period_apart():
    stacked = ACCConfig(world=CONFIG.world, set_gap_range=(1.2, 3.0), frame_stack=2)
    assert checks(CONFIG, ShieldConfig()) == checks(stacked, ShieldConfig()) == (0.5, 2)
    assert checks(CONFIG, ShieldConfig(check_every=1.0)) == (1.0, 1)  # an override is taken as it is
    checked = CheckClock(stacked, ShieldConfig()).env_config(stacked)
    assert (checked.decision_period, checked.stack_stride, checked.max_steps) == (
        0.5,
        2,
        2 * stacked.max_steps,
    )
    assert CheckClock(CONFIG, ShieldConfig()).env_config(CONFIG).stack_stride == 1  # one frame: no stride
    assert CheckClock(stacked, ShieldConfig(check_every=1.0)).env_config(stacked).stack_stride == 1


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
