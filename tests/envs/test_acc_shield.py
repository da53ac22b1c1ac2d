"""The learned ACC's safety shield: it keeps a safe greedy action, overrides a reckless one behind braking
leads, and stops — and stays stopped — where perception at close range is no measurement."""

import math
from dataclasses import fields

import numpy as np
import pytest

from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc_shield import PerceivedDistanceShield, ShieldConfig
from dqn_btom.world import CameraConfig, WorldConfig

ACTIONS = ACCConfig().accelerations
RECKLESS = np.asarray(ACTIONS)  # Q-values that rank the hardest acceleration first, the hardest brake last


def drive(
    lead: str,
    shield: PerceivedDistanceShield | None,
    perceive=lambda d: d,
    set_gap: float = 1.2,
    q_values: np.ndarray = RECKLESS,
):
    """A 30 s drive behind ``lead`` of a policy whose Q-values are ``q_values`` (by default it always
    wants to accelerate); the shield sees ``perceive(true distance)``. Returns (collided, final distance,
    final ego speed)."""
    config = ACCConfig(
        world=WorldConfig(lead=lead, camera=CameraConfig(height=16, width=32)),
        set_gap=set_gap,
        initial_gap_range=(set_gap, set_gap),
        max_steps=30,
    )
    env = ACCEnv(config)
    _, info = env.reset(seed=0)
    if shield is not None:
        shield.reset()
    done = False
    while not done:
        if shield is None:
            action = int(np.argmax(q_values))
        else:
            action = shield.choose(q_values, perceive(info["distance"]), info["ego_speed"])
        _, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info["collision"], info["distance"], info["ego_speed"]


def make_shield(**keys) -> PerceivedDistanceShield:
    """The reckless policy tailgates as close as the shield allows, so the shield's assumed braking
    covers follow_leading_vehicle's 3 m/s^2 here (the default, 1.5, is for an ACC that keeps its gap)."""
    return PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig(**{"lead_brake": 3.0, **keys}))


@pytest.mark.parametrize(
    "lead, lead_brake",
    [("constant", 3.0), ("follow_leading_vehicle", 3.0), ("hard_braking", 5.0), ("stop_and_go", 3.0)],
)
def test_a_reckless_policy_collides_alone_and_not_through_the_shield(lead, lead_brake):
    # the shield's guarantee holds where its assumed lead braking covers the lead's (hard_braking: 5 m/s^2)
    assert drive(lead, None)[0] is True  # the baseline: without the shield it runs into every lead
    collided, distance, _ = drive(lead, make_shield(lead_brake=lead_brake))
    assert collided is False and distance > 0


def test_one_decision_late_a_lead_braking_harder_than_assumed_is_not_always_survived():
    # what the lead_safety numbers mean: a 5 m/s^2 stop behind a tailgater, assumed 3 m/s^2, collides
    assert drive("hard_braking", make_shield(lead_brake=3.0))[0] is True


@pytest.mark.parametrize("set_gap", [1.0, 1.2, 1.4, 1.6])
def test_a_lead_that_began_braking_at_the_last_decision_is_braked_for_at_once(set_gap):
    # follow_leading_vehicle brakes at 3 m/s^2 from 18 s, as a decision is taken: a second later its mean
    # speed has fallen by half that; read as the braking itself (onset 1) the shield lets an ACC that
    # holds its speed drive on, and it is too late a second after
    hold = np.zeros(len(ACTIONS))
    hold[ACTIONS.index(0.0)] = 1.0
    default = PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig())
    assert drive("follow_leading_vehicle", default, set_gap=set_gap, q_values=hold)[0] is False
    late = PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig(onset=1.0))
    assert drive("follow_leading_vehicle", late, set_gap=set_gap, q_values=hold)[0] is True


def test_behind_a_stopped_lead_it_stops_near_the_standstill_distance_and_stays():
    collided, distance, speed = drive("follow_leading_vehicle", make_shield())
    assert not collided and speed == pytest.approx(0.0, abs=0.3)
    assert 2.0 < distance < ShieldConfig().standstill + ShieldConfig().resume


def test_a_lead_that_fills_the_frame_reads_far_and_the_stopped_ego_still_waits():
    # the ACC's regression reads a lead closer than 5 m as 8 m away (no measurement at all there)
    blind = lambda d: d if d >= 5.0 else 8.0  # noqa: E731
    assert drive("follow_leading_vehicle", make_shield(), perceive=lambda d: d)[0] is False
    collided, distance, _ = drive("follow_leading_vehicle", make_shield(), perceive=blind)
    assert collided is False and distance > 0.5


def test_steady_following_keeps_the_greedy_action():
    shield = make_shield()
    q = np.zeros(len(ACTIONS))
    q[ACTIONS.index(0.2)] = 1.0
    chosen = [shield.choose(q, 9.6 - 0.0 * k, 8.0) for k in range(10)]  # 1.2 s at 8 m/s, steady
    assert chosen == [ACTIONS.index(0.2)] * 10 and shield.interventions == 0


def test_a_fast_closing_distance_overrides_the_greedy_choice_with_a_brake():
    shield = make_shield()
    shield.choose(RECKLESS, 30.0, 10.0)  # the first frame: steady following assumed
    action = shield.choose(RECKLESS, 22.0, 10.0)  # the distance fell by 8 m in 1 s: the lead brakes
    assert ACTIONS[action] < 0 and shield.interventions == 1


@pytest.mark.parametrize("key", [f.name for f in fields(ShieldConfig) if f.name != "enabled"])
@pytest.mark.parametrize("value", [math.nan, math.inf, 0.0, -1.0])
def test_bad_shield_settings_fail_in_one_line(key, value):
    with pytest.raises(ValueError, match=f"acc shield {key} must be a finite number > 0"):
        ShieldConfig(**{key: value})


@pytest.mark.parametrize("gap", [1.05, 5.0])  # a driver drove for 50 ms, or for 4 s, in between
def test_a_decision_after_a_gap_in_control_starts_the_estimate_afresh(gap):
    # 30 m, then 22 m: after a gap in control no braking lead is inferred from it; one period later it is
    late, now = make_shield(), make_shield()
    for shield, second in ((late, gap), (now, 1.0)):
        shield.choose(RECKLESS, 30.0, 10.0, time=0.0)
        shield.choose(RECKLESS, 22.0, 10.0, time=second)
    assert late._lead_speed == pytest.approx(10.0) and now._lead_speed < 4.0


def test_a_hand_back_while_closing_in_reads_as_closing_not_as_a_braking_lead():
    # the driver hands back at 7.2 m, the ego 2 m/s faster than the lead at 8 m/s: the first frame's
    # guess (steady following) is no measurement, so the next estimate shows no braking
    shield = make_shield()
    shield.choose(RECKLESS, 7.2, 10.0, time=0.0)
    shield.choose(RECKLESS, 7.2 - 2.0 + 0.5, 9.0, time=1.0)  # braked at 2 m/s^2 for one period
    assert shield._lead_decel == 0.0 and shield._lead_speed == pytest.approx(8.0)


def chosen_through(greedy: float, frames: list[tuple[float, float]]) -> list[float]:
    """The accelerations a fresh shield lets through, one decision a period, for a Q-network that
    always ranks ``greedy`` first, at each frame's perceived distance and ego speed."""
    q_values = np.zeros(len(ACTIONS))
    q_values[ACTIONS.index(greedy)] = 1.0
    shield = PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig())
    return [ACTIONS[shield.choose(q_values, d, v, time=float(t))] for t, (d, v) in enumerate(frames)]


def test_a_lead_seen_braking_hard_is_still_assumed_braking_when_the_next_frame_reads_it_softer():
    # steady at 15 m and 10 m/s, then the lead brakes: the next frame reads 12.4 m, and after the ego's
    # hardest brake 10.3 m, a noisy frame in which its braking looks slight (the traced wet collision
    # behind follow_leading_vehicle: the shield had let the ACC accelerate there)
    frames = [(15.0, 10.0)] * 3 + [(12.4, 10.0), (10.3, 7.0)]
    chosen = chosen_through(1.0, frames)
    assert chosen[:3] == [1.0] * 3 and chosen[3] < 0 and chosen[4] < 0


def test_one_frame_read_short_behind_a_steady_lead_brakes_once_and_no_longer():
    frames = [(d, 10.0) for d in [15.0] * 4 + [13.0] + [15.0] * 3]
    chosen = chosen_through(1.0, frames)
    assert chosen[4] < 0 and chosen[:4] + chosen[5:] == [1.0] * 7


def test_a_lead_seen_braking_hard_is_still_assumed_braking_when_the_next_frame_reads_it_faster():
    # steady at 18.6 m and 10 m/s, then the lead brakes at 3 m/s^2: the next frame reads 15.2 m, and
    # after the ego's hardest brake 13.6 m, a frame read 0.4 m far and the one before 1.3 m short, so
    # the lead's speed seems to rise (the wet collision behind follow_leading_vehicle traced on an
    # AVX-512 machine, docs/notebook/learned_acc.md: the shield had let the ACC accelerate there)
    frames = [(18.6, 10.0)] * 3 + [(15.2, 10.0), (13.6, 6.5)]
    chosen = chosen_through(2.0, frames)
    assert chosen[:3] == [2.0] * 3 and chosen[3] < 0 and chosen[4] < 0


def test_a_lead_that_drives_on_after_braking_is_believed_after_two_rises():
    # the lead brakes hard, then the gap opens 1 m per period at two decisions in a row: the first rise
    # leaves its speed well below where the braking began (still braking), the second is believed
    frames = [(20.0, 8.0)] * 3 + [(17.0, 8.0), (13.0, 6.0), (14.0, 6.0), (15.0, 6.0)]
    chosen = chosen_through(1.0, frames)
    assert chosen[3] < 0 and chosen[4] < 0 and chosen[5] < 0 and chosen[6] == 1.0
