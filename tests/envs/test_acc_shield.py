"""The learned ACC's safety shield: its worst case is the kinematics it claims, it keeps a safe greedy
action, overrides a reckless one behind every lead inside its assumptions, and only there, and waits
behind a stopped lead until it sees it drive away."""

import math
from dataclasses import fields

import numpy as np
import pytest

from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc_shield import MAX_FRAMES, PerceivedDistanceShield, ShieldConfig, worst_case_gaps
from dqn_btom.world import CameraConfig, WorldConfig

ACTIONS = ACCConfig().accelerations
RECKLESS = np.asarray(ACTIONS)  # Q-values that rank the hardest acceleration first, the hardest brake last


def drive(
    lead: str,
    shield: PerceivedDistanceShield | None,
    perceive=lambda d: d,
    set_gap: float = 1.2,
    q_values: np.ndarray = RECKLESS,
    lights: bool = True,
):
    """A 30 s drive behind ``lead`` of a policy whose Q-values are ``q_values`` (by default it always
    wants to accelerate); the shield sees ``perceive(true distance)`` and, with ``lights``, the brake
    lights as the frame shows them, at every one of its checks. Returns (collided, final distance, final
    ego speed)."""
    check = 1.0 if shield is None else shield.check
    config = ACCConfig(
        world=WorldConfig(lead=lead, camera=CameraConfig(height=16, width=32)),
        set_gap=set_gap,
        initial_gap_range=(set_gap, set_gap),
        max_steps=round(30 / check),
        decision_period=check,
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
            lit = env.world.lead_braking if lights else None
            action = shield.choose(q_values, perceive(info["distance"]), info["ego_speed"], info["time"], lit)
        _, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info["collision"], info["distance"], info["ego_speed"]


def make_shield(check: float = 1.0, **keys) -> PerceivedDistanceShield:
    return PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig(**keys), check=check)


def test_the_worst_case_is_rss_kinematics():
    # equal speeds, the ego holds for 1 s then brakes at 3.5, the lead brakes at 3 from now: they stop
    # d + v^2 / 6 - (v + v^2 / 7) apart, and the ego, braking harder, is never closer than that
    config = ShieldConfig()
    closest, final = worst_case_gaps(20.0, 8.0, np.array([0.0]), 8.0, config, 1.0)
    expected = 20.0 + 64 / 6 - (8.0 + 64 / 7)
    assert final[0] == pytest.approx(expected, abs=0.05) and closest[0] == pytest.approx(expected, abs=0.05)
    # a lead that stands still: the ego accelerating at 2 for the hold covers 8 + 1 and then 10^2 / 7
    closest, final = worst_case_gaps(30.0, 8.0, np.array([2.0, -3.5]), 0.0, config, 1.0)
    assert final[0] == pytest.approx(30.0 - 9.0 - 100 / 7, abs=0.05)
    assert final[1] == pytest.approx(30.0 - 64 / 7, abs=0.05)


@pytest.mark.parametrize("check", [1.0, 0.5, 0.25])
@pytest.mark.parametrize("lead", ["constant", "follow_leading_vehicle", "stop_and_go", "sinusoidal"])
def test_a_reckless_policy_collides_alone_and_not_through_the_shield(lead, check):
    # every lead here brakes no harder than the shield's 3 m/s^2; the shield checking once, twice or four
    # times per decision period
    assert drive(lead, None)[0] is True or lead in ("constant", "sinusoidal")
    collided, distance, _ = drive(lead, make_shield(check))
    assert collided is False and distance > 0


def test_a_shorter_check_lets_the_ego_follow_closer_behind_the_same_lead():
    # a hold the shield may cut short after 0.5 s commits the ego for less: at the floor behind the
    # constant lead a reckless policy ends closer through a shield that checks twice a period
    _, once, _ = drive("constant", make_shield(1.0))
    _, twice, _ = drive("constant", make_shield(0.5))
    assert twice < once


def test_a_crawling_ego_stops_behind_a_slow_lead_though_its_distance_reads_as_standing_still():
    # close in, the image reads a stopped lead at about the same distance while the ego rolls on (seen in
    # the campaign: 7.8 m read for 6.5 m ... 1 m); an ego slower than crawl within standstill + resume of a
    # lead slower still stops, and stays stopped while the reading does not grow
    shield = make_shield(0.5)
    for k, (distance, speed) in enumerate([(12.0, 4.0), (10.5, 3.5), (9.2, 2.9)]):
        shield.choose(RECKLESS, distance, speed, 0.5 * k, False)
    hardest = int(np.argmin(ACTIONS))
    chosen = [shield.choose(RECKLESS, 7.8, speed, 1.5 + 0.5 * k, False) for k, speed in enumerate([2.0, 1.0])]
    assert chosen == [hardest, hardest]


@pytest.mark.parametrize("lead, braking", [("follow_leading_vehicle", 3.0), ("hard_braking", 5.0)])
def test_the_guarantee_is_no_wider_than_its_assumed_lead_braking(lead, braking):
    # a shield that assumes 2 m/s^2 lets the reckless policy run into these leads; one that assumes
    # what they brake at does not
    assert drive(lead, make_shield(lead_brake=2.0))[0] is True
    assert drive(lead, make_shield(lead_brake=braking))[0] is False


def test_steady_following_at_the_floor_keeps_a_hold_and_refuses_to_close_in():
    shield = make_shield()
    hold, push = np.zeros(len(ACTIONS)), np.zeros(len(ACTIONS))
    hold[ACTIONS.index(0.0)], push[ACTIONS.index(2.0)] = 1.0, 1.0
    for k in range(2):  # two frames in, the lead's speed is read over two periods: to 0.5 m/s
        shield.choose(hold, 9.6, 8.0, float(k), False)
    before = shield.interventions
    chosen = [shield.choose(hold, 9.6, 8.0, float(k), False) for k in range(2, 8)]  # 1.2 s at 8 m/s
    assert chosen == [ACTIONS.index(0.0)] * 6 and shield.interventions == before
    assert ACTIONS[shield.choose(push, 9.6, 8.0, 8.0, False)] < 2.0 and shield.interventions == before + 1


def test_without_brake_lights_the_lead_may_have_braked_for_the_whole_last_period():
    # the same frames: an ACC that sees the lights off may hold; one that cannot tell must brake
    hold = np.zeros(len(ACTIONS))
    hold[ACTIONS.index(0.0)] = 1.0
    seen, unknown = make_shield(), make_shield()
    for k in range(4):
        a = seen.choose(hold, 9.6, 8.0, float(k), False)
        b = unknown.choose(hold, 9.6, 8.0, float(k), None)
    assert ACTIONS[a] == 0.0 and ACTIONS[b] < 0.0


def test_behind_a_stopped_lead_it_stops_and_waits_until_the_lead_drives_away():
    collided, distance, speed = drive("follow_leading_vehicle", make_shield())
    assert not collided and speed == pytest.approx(0.0, abs=0.3)
    assert ShieldConfig().margin < distance < ShieldConfig().standstill + ShieldConfig().resume
    collided, _, speed = drive("stop_and_go", make_shield())
    assert not collided and speed > 3.0  # stop and go: it went again with the lead


def test_a_distance_that_opens_faster_than_a_lead_can_pull_away_is_capped():
    shield = make_shield()
    for k in range(3):
        shield.choose(RECKLESS, 10.0, 0.0, float(k), False)  # stopped 10 m behind a stopped lead
    trusted, lead_speed = shield.estimate(25.0, 0.0, False)  # one frame reads it 15 m farther
    assert trusted < 10.0 + 1.0 + 2 * ShieldConfig().distance_error and lead_speed < 2.0


@pytest.mark.parametrize("key", [f.name for f in fields(ShieldConfig) if f.name not in ("enabled", "frames")])
@pytest.mark.parametrize("value", [math.nan, math.inf, 0.0, -1.0])
def test_bad_shield_settings_fail_in_one_line(key, value):
    with pytest.raises(ValueError, match=f"acc shield {key} must be a finite number > 0"):
        ShieldConfig(**{key: value})


@pytest.mark.parametrize("gap", [1.05, 5.0])  # a driver drove for 50 ms, or for 4 s, in between
def test_a_decision_after_a_gap_in_control_starts_the_estimate_afresh(gap):
    # 30 m, then 22 m: after a gap in control the second frame is a first frame; one period later the
    # lead is seen 8 m/s slower than the ego
    late, now = make_shield(), make_shield()
    for shield, second in ((late, gap), (now, 1.0)):
        shield.choose(RECKLESS, 30.0, 10.0, 0.0, False)
        shield.choose(RECKLESS, 22.0, 10.0, second, False)
    assert late._lead_speed == pytest.approx(10.0) and now._lead_speed == pytest.approx(2.0)


def test_where_the_image_cannot_tell_the_lights_a_stopped_ego_drives_on_once_the_lead_clearly_pulls_away():
    def stopped_then(readings: list[float], lights: bool | None) -> bool:
        """Whether an ego stopped 7 m behind a stopped lead drives on after these perceived distances."""
        shield = make_shield()
        for k in range(3):
            shield.choose(RECKLESS, 7.0, 0.0, float(k), False)
        assert shield._stopped
        for k, reading in enumerate(readings, start=3):
            action = shield.choose(RECKLESS, reading, 0.0, float(k), lights)
        return ACTIONS[action] > 0.0

    pulling_away = [8.0, 16.0, 24.0, 32.0, 40.0, 48.0]  # a lead driving off at 8 m/s, lights too far to read
    assert stopped_then(pulling_away, None)
    assert stopped_then(pulling_away, False)  # seen dark, as before
    assert not stopped_then(pulling_away, True)  # seen lit: it waits
    assert not stopped_then(pulling_away[:4], None)  # trusted (capped as it opens) below resume_unsure
    assert not stopped_then([8.0, 9.0, 10.5, 12.0, 13.0, 14.5], None)  # growing, but slower than crawl
    assert not stopped_then([7.0, 30.0, 31.0, 30.5, 31.5, 30.0], None)  # read far at once, then standing


@pytest.mark.parametrize("frames", [0, MAX_FRAMES + 1, 2.0, True, "2"])
def test_a_shield_reads_a_whole_number_of_frames_it_has_a_bound_for(frames):
    with pytest.raises(ValueError, match=f"shield frames must be a finite integer in \\[1, {MAX_FRAMES}\\]"):
        ShieldConfig(frames=frames)


def test_a_reading_that_places_the_lead_earlier_than_now_bounds_its_speed_lower():
    # the same readings: averaged over frames before the check, the lead stood there ``lag`` s ago and
    # may have braked since, so the bound on its speed now is lower by the lead's braking over the lag
    now = PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig())
    earlier = PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig(), lag=0.075)
    for distance in (20.0, 19.0, 18.0):
        _, bound_now = now.estimate(distance, 8.0, None)
        _, bound_earlier = earlier.estimate(distance, 8.0, None)
    assert bound_earlier == pytest.approx(bound_now - ShieldConfig().lead_brake * 0.075)


def test_a_lead_read_before_the_check_is_trusted_to_have_driven_on_no_faster_than_its_bound_allows():
    now = PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig())
    earlier = PerceivedDistanceShield(ACTIONS, 1.0, ShieldConfig(), lag=0.075)
    for distance in (20.0, 20.0, 20.0):  # a lead at the ego's 8 m/s, its lights dark
        trusted_now, _ = now.estimate(distance, 8.0, False)
        trusted_earlier, bound = earlier.estimate(distance, 8.0, False)
    assert bound > 1.0
    driven_on = (bound - ShieldConfig().lead_accel * 0.075) * 0.075
    assert trusted_earlier == pytest.approx(trusted_now + driven_on)
