"""What ACC-v0 tells a learner beyond its observation: the reward as a function of the set gap (for
relabelling), the auxiliary targets the image shows, and the lead profiles an episode may draw."""

import math

import numpy as np
import pytest

from dqn_btom.envs import ACCEnv
from dqn_btom.envs.acc import BRAKE_LIGHT_TARGET
from dqn_btom.world import Zone

TRACKING = {
    "reward": {"gap_tracking": 60.0, "comfort": 5.0, "steady": 2.0, "scale": 0.01},
    "initial_gap_range": [0.6, 8.0],
}


def random_steps(env: ACCEnv, steps: int, seed: int = 0) -> list[tuple[float, dict]]:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    out = []
    while len(out) < steps:
        _, reward, terminated, truncated, info = env.step(int(env.action_space.sample()))
        out.append((reward, info))
        if terminated or truncated:
            env.reset()
    return out


def test_reward_for_goal_is_the_step_reward_for_any_set_gap():
    env = ACCEnv(TRACKING)
    steps = random_steps(env, 600)
    achieved = np.array([info["achieved"] for _, info in steps])
    assert {info["zone"] for _, info in steps} == {"red", "yellow", "green", "free"}
    assert achieved[:, 2].any()  # collisions too
    np.testing.assert_allclose(  # the acceleration each decision held, which the comfort term prices
        -0.05 * np.abs(achieved[:, 3]), [info["reward_terms"]["comfort"] for _, info in steps], rtol=1e-6
    )
    held = achieved[:, 3] != 0  # and the steady term prices any change of speed the same
    assert held.any() and not held.all()
    np.testing.assert_allclose(-0.02 * held, [info["reward_terms"]["steady"] for _, info in steps], rtol=1e-6)
    own = env.reward_for_goal(achieved, np.array([info["set_gap"] for _, info in steps]))
    np.testing.assert_allclose(own, [r for r, _ in steps], rtol=1e-5, atol=1e-6)
    # under another set gap only the tracking term moves, by exactly its weight times the change in error
    other = env.reward_for_goal(achieved, np.full(len(steps), 3.0))
    reward = env.config.reward
    set_gaps = np.array([info["set_gap"] for _, info in steps])
    error_own = np.minimum(np.abs(achieved[:, 0] - set_gaps), reward.gap_error_cap)
    error_other = np.minimum(np.abs(achieved[:, 0] - 3.0), reward.gap_error_cap)
    expected = reward.scale * reward.gap_tracking * (error_own - error_other)
    np.testing.assert_allclose(other - own, expected, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(env.achieved_goal(achieved)[:, 0], achieved[:, 0])


def test_batch_terms_classify_zones_as_the_world_does():
    env = ACCEnv()
    gaps = np.array([0.3, 0.99, 1.0, 1.99, 2.0, 7.0, 7.01])
    zones = env.config.world.zones.classify_many(gaps)
    assert [Zone(int(z)) for z in zones] == [env.config.world.zones.classify(float(g)) for g in gaps]


def test_aux_targets_are_the_gap_distance_closing_speed_gap_error_and_brake_lights():
    env = ACCEnv(TRACKING)
    for _, info in random_steps(env, 100, seed=3):
        gap, log_gap, distance, closing, error, lights = info["aux_targets"]
        assert lights == BRAKE_LIGHT_TARGET * (info["lead_accel"] < -env.config.world.brake_light_threshold)
        assert gap == pytest.approx(min(info["gap"], 10.0), rel=1e-5)
        assert log_gap == pytest.approx(math.log(min(max(info["gap"], 0.1), 10.0)), rel=1e-5, abs=1e-6)
        assert distance == pytest.approx(min(info["distance"], 200.0) / 50.0, rel=1e-5)
        assert closing == pytest.approx((info["lead_speed"] - info["ego_speed"]) / 5.0, rel=1e-5, abs=1e-6)
        assert error == pytest.approx(min(max(info["gap"] - info["set_gap"], -5.0), 5.0), rel=1e-5, abs=1e-6)
    assert len(ACCEnv.AUX_TARGETS) == len(info["aux_targets"])


def test_the_brake_light_target_is_what_the_frame_shows_lit_ones_drawn_at_random_included():
    # brake_light_share lights them whether or not the lead brakes: the target follows the frame
    env = ACCEnv({**TRACKING, "brake_light_share": 0.5})
    lit = []
    for _, info in random_steps(env, 60, seed=4):
        lights = info["aux_targets"][ACCEnv.AUX_TARGETS.index("brake_lights")]
        braking = info["lead_accel"] < -env.config.world.brake_light_threshold
        assert lights == BRAKE_LIGHT_TARGET or not braking
        lit.append(lights > 0)
    assert 0.2 < np.mean(lit) < 0.8


def test_lead_mix_draws_each_listed_profile_and_start_times_from_the_range():
    env = ACCEnv({"lead_mix": ["hard_braking", "follow_leading_vehicle"], "lead_start_range": [5.0, 15.0]})
    names, starts = set(), []
    env.reset(seed=0)
    for _ in range(30):
        env.reset()
        names.add(env.world.lead.name)
        starts.append(env.world.time)
        assert env.world.lead_speed == pytest.approx(env.world.lead.target_speed(env.world.time))
    assert names == {"constant", "hard_braking", "follow_leading_vehicle"}
    assert min(starts) >= 5.0 and max(starts) <= 15.0 and max(starts) - min(starts) > 5.0
    # the time limit counts from the episode's start, not from the profile's
    env = ACCEnv({"lead_start_range": [12.0, 12.0], "time_limit": 3.0, "max_steps": 50})
    env.reset(seed=0)
    steps = 0
    truncated = False
    while not truncated:
        _, _, _, truncated, _ = env.step(0 if steps else 5)
        steps += 1
    assert steps == 3


@pytest.mark.parametrize(
    ("config", "error"),
    [
        ({"lead_mix": ["no_such_lead"]}, "unknown lead 'no_such_lead'"),
        ({"lead_start_range": [5.0, 1.0]}, "lead_start_range must satisfy"),
        ({"lead_start_range": [-1.0, 1.0]}, "lead_start_range must satisfy"),
    ],
)
def test_bad_lead_options_fail_at_construction(config, error):
    with pytest.raises(ValueError, match=error):
        ACCEnv(config)
