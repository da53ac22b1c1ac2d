from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dqn_btom  # noqa: F401  (registers the envs)
from dqn_btom.envs import ACC_ID, ACCConfig, ACCEnv
from dqn_btom.world import WorldConfig

HOLD = ACCConfig().accelerations.index(0.0)  # the action that holds speed
FULL_THROTTLE = len(ACCConfig().accelerations) - 1


@pytest.mark.parametrize(
    "config", [{}, {"frame_stack": 3}, {"world": {"weather": "wet_sunset"}, "set_gap": 5.0}]
)
def test_registered_env_passes_gymnasiums_checker(config):
    env = gym.make(ACC_ID, config=config)
    check_env(env.unwrapped, skip_render_check=True)


def test_same_seed_gives_the_same_frames_and_rewards():
    def rollout(seed: int) -> tuple[list[bytes], list[float]]:
        env = ACCEnv({"world": {"weather": "wet_sunset"}})
        obs, _ = env.reset(seed=seed)
        frames, rewards = [obs["image"].tobytes()], []
        for action in [0, 3, 7, 5, 5, 2]:
            obs, reward, *_ = env.step(action)
            frames.append(obs["image"].tobytes())
            rewards.append(reward)
        return frames, rewards

    assert rollout(3) == rollout(3)
    assert rollout(3)[0] != rollout(4)[0]


def test_observation_holds_image_speed_and_set_gap():
    env = ACCEnv({"frame_stack": 2, "set_gap": 5.0})
    obs, info = env.reset(seed=0)
    assert obs["image"].shape == (72, 128, 6) and obs["image"].dtype == np.uint8
    assert obs["speed"][0] == pytest.approx(8.0)
    assert obs["set_gap"][0] == pytest.approx(5.0)
    assert set(info) >= {"gap", "zone", "collision", "distance", "lead_speed"}
    assert info["distance"] == pytest.approx(15.0) and info["zone"] == "yellow"
    obs2, *_ = env.step(HOLD)
    np.testing.assert_array_equal(obs2["image"][..., :3], obs["image"][..., 3:])  # the stack shifts


def test_a_stack_stride_keeps_the_stacked_frames_that_many_steps_apart_and_restack_changes_it():
    env = ACCEnv({"frame_stack": 2, "stack_stride": 2, "set_gap": 5.0, "decision_period": 0.5})
    start, _ = env.reset(seed=0)
    assert start["image"].shape == (72, 128, 6)
    assert np.array_equal(start["image"][..., :3], start["image"][..., 3:])  # the first frame fills it
    images = [start["image"]] + [env.step(HOLD)[0]["image"] for _ in range(3)]
    for before, now in zip(images, images[2:], strict=False):  # frames two steps apart, newest last
        np.testing.assert_array_equal(now[..., :3], before[..., 3:])
    assert not np.array_equal(images[2][..., :3], images[1][..., 3:])  # not the step before
    env.restack(1)  # one step apart from now on, the history restarted from the newest frame
    restarted = env.observation()["image"]
    assert np.array_equal(restarted[..., :3], restarted[..., 3:]) and env.config.stack_stride == 1
    after = env.step(HOLD)[0]["image"]
    np.testing.assert_array_equal(after[..., :3], restarted[..., 3:])


def test_set_gap_is_drawn_per_episode_from_the_range_or_fixed():
    env = ACCEnv({"set_gap_range": [2.0, 3.0]})
    gaps = {env.reset(seed=s)[0]["set_gap"][0] for s in range(10)}
    assert len(gaps) > 5 and all(2.0 <= g <= 3.0 for g in gaps)
    fixed = ACCEnv({"set_gap": 5.0})
    assert {fixed.reset(seed=s)[0]["set_gap"][0] for s in range(5)} == {5.0}
    assert env.reset(seed=0, options={"set_gap": 2.5})[0]["set_gap"][0] == 2.5


def test_floor_share_sets_that_share_of_episodes_to_the_floor_and_draws_the_rest():
    env = ACCEnv({"set_gap_range": [1.2, 7.0], "floor_share": 0.3})
    gaps = np.array([env.reset(seed=s)[0]["set_gap"][0] for s in range(400)])
    at_floor = np.isclose(gaps, 1.2)
    assert 0.22 < at_floor.mean() < 0.38  # 120 expected of 400; binomial std 9
    assert np.all((gaps >= 1.2) & (gaps <= 7.0)) and np.std(gaps[~at_floor]) > 1.4  # uniform: 1.67
    plain = ACCEnv({"set_gap_range": [1.2, 7.0]})
    assert not np.isclose([plain.reset(seed=s)[0]["set_gap"][0] for s in range(400)], 1.2).any()


def test_initial_gap_range_starts_each_episode_following_at_a_random_gap():
    env = ACCEnv({"initial_gap_range": [2.0, 4.0]})
    starts = [env.reset(seed=s)[1] for s in range(20)]
    gaps = [i["gap"] for i in starts]
    assert min(gaps) >= 2.0 - 1e-6 and max(gaps) <= 4.0 + 1e-6 and np.std(gaps) > 0.3
    assert all(i["ego_speed"] == i["lead_speed"] for i in starts)
    assert ACCEnv().reset(seed=0)[1]["distance"] == pytest.approx(15.0)  # without it: the paper's 15 m


def test_near_set_share_starts_that_share_of_episodes_near_the_set_gap_and_leaves_the_rest_as_drawn():
    config = {"initial_gap_range": [0.8, 7.0], "initial_closing_range": [0.0, 2.0]}
    env = ACCEnv({**config, "near_set_share": 0.4, "near_set_gap": 0.3})
    starts = [env.reset(seed=s)[1] for s in range(400)]
    steady = np.array([i["ego_speed"] == i["lead_speed"] for i in starts])  # the others close in
    assert 0.32 < steady.mean() < 0.48  # 160 expected of 400; binomial std 10
    assert all(abs(i["gap"] - i["set_gap"]) <= 0.3 + 1e-6 for i, s in zip(starts, steady, strict=True) if s)
    far = [abs(i["gap"] - i["set_gap"]) for i, s in zip(starts, steady, strict=True) if not s]
    assert np.std(far) > 1.0  # the others: drawn from initial_gap_range, as configured
    everyone = ACCEnv({**config, "near_set_share": 1.0, "near_set_gap": 0.1})
    assert all(abs(everyone.reset(seed=s)[1]["gap"] - everyone.set_gap) <= 0.1 + 1e-6 for s in range(50))
    plain, off = ACCEnv(config), ACCEnv({**config, "near_set_share": 0.0})  # 0: the draws of before
    gaps = [[env.reset(seed=s)[1]["gap"] for s in range(20)] for env in (plain, off)]
    assert gaps[0] == gaps[1]


def test_brake_light_share_lights_that_share_of_frames_behind_a_lead_that_never_brakes():
    def lit_frames(share: float) -> list[bool]:
        env = ACCEnv({"brake_light_share": share})  # clear noon: no sensor noise, frames exact
        env.reset(seed=0)
        lit = []
        for _ in range(10):
            env.reset()
            for _ in range(20):
                obs = env.step(HOLD)[0]
                frames = {on: env.world.render(brake_lights=on) for on in (True, False)}
                assert not np.array_equal(frames[True], frames[False])
                assert any(np.array_equal(obs["image"], frame) for frame in frames.values())
                lit.append(np.array_equal(obs["image"], frames[True]))
        return lit

    assert 0.4 < np.mean(lit_frames(0.5)) < 0.6  # 100 expected of 200; binomial std 7
    assert not any(lit_frames(0.0)) and all(lit_frames(1.0))


def test_initial_closing_range_starts_the_ego_faster_or_slower_than_the_lead_at_the_drawn_gap():
    env = ACCEnv({"initial_gap_range": [0.8, 1.0], "initial_closing_range": [-2.0, 2.0]})
    starts = [env.reset(seed=s)[1] for s in range(20)]
    closing = np.array([i["ego_speed"] - i["lead_speed"] for i in starts])
    assert closing.min() >= -2.0 - 1e-6 and closing.max() <= 2.0 + 1e-6 and closing.std() > 0.5
    assert all(0.8 - 1e-6 <= i["gap"] <= 1.0 + 1e-6 for i in starts)  # the time gap at the ego's speed
    with pytest.raises(ValueError, match="initial_closing_range must satisfy"):
        ACCEnv({"initial_closing_range": [2.0, 1.0]})
    with pytest.raises(ValueError, match="initial_closing_range: expected a finite number"):
        ACCEnv({"initial_closing_range": [1.0, float("nan")]})
    with pytest.raises(ValueError, match=r"^acc.initial_closing_range must be finite, got \(1.0, nan\)$"):
        ACCConfig(initial_closing_range=(1.0, float("nan")))  # the Python API, past the config parser


def test_the_gap_tracking_bonus_never_makes_a_step_worth_less_than_eq3_alone():
    env = ACCEnv({"set_gap": 2.0, "reward": {"gap_tracking": 20.0}})
    env.reset(seed=0, options={"initial_distance": 60.0})  # 7.5 s: far off the set gap
    terms = env.step(HOLD)[4]["reward_terms"]
    assert terms["gap_tracking"] == 0.0  # beyond gap_error_cap: no bonus, and no penalty either


def test_reward_is_the_sum_of_named_eq3_terms_with_configured_weights():
    env = ACCEnv({"set_gap": 2.0, "reward": {"green": 7.0, "gap_tracking": 1.5, "scale": 0.5}})
    env.reset(seed=0, options={"initial_distance": 30.0})
    _, reward, _, _, info = env.step(HOLD)  # hold speed: 30 m at 8 m/s is 3.75 s, green
    terms = info["reward_terms"]
    assert info["zone"] == "green"
    assert terms["green"] == pytest.approx(0.5 * 7.0)
    assert terms["speed"] == pytest.approx(0.5 * 0.2 * 8.0**2)
    assert terms["gap_tracking"] == pytest.approx(0.5 * 1.5 * (2.0 - min(abs(info["gap"] - 2.0), 2.0)))
    assert terms["collision"] == terms["red"] == terms["yellow"] == 0.0
    assert reward == pytest.approx(sum(terms.values()))


def test_collision_terminates_with_the_collision_penalty():
    env = ACCEnv({"world": {"lead": "follow_leading_vehicle"}})
    env.reset(seed=0, options={"initial_distance": 5.0, "ego_speed": 15.0})
    for _ in range(10):
        _, reward, terminated, truncated, info = env.step(FULL_THROTTLE)
        if terminated:
            break
    assert terminated and not truncated and info["collision"]
    assert info["reward_terms"]["collision"] == -200.0
    assert info["reward_terms"]["red"] == -10.0


@pytest.mark.parametrize(
    ("config", "steps"),
    [
        ({"max_steps": 15, "time_limit": 100.0}, 15),
        ({"max_steps": 100, "time_limit": 6.0, "decision_period": 2.0}, 3),
    ],
)
def test_truncated_at_the_step_or_time_limit(config, steps):
    env = ACCEnv({**config, "set_gap": 1.9})
    env.reset(seed=0)
    taken, terminated, truncated = 0, False, False
    while not (terminated or truncated) and taken < 200:
        _, _, terminated, truncated, _ = env.step(HOLD)
        taken += 1
    assert truncated and not terminated and taken == steps


@pytest.mark.parametrize(
    ("config", "error"),
    [
        ({"accelerations": [-9.0, 0.0]}, "outside the limits"),
        ({"decision_period": 0.07}, "multiple of dt"),
        ({"set_gap_range": [3.0, 1.0]}, "set_gap_range"),
        ({"set_gap": -1.0}, "set_gap must be positive"),
        ({"floor_share": 1.5}, "floor_share must lie in"),
        ({"near_set_share": -0.1}, "near_set_share must lie in"),
        ({"near_set_gap": -0.3}, "near_set_gap must be >= 0"),
        ({"brake_light_share": 1.5}, "brake_light_share must lie in"),
        ({"frame_stack": 0}, "frame_stack"),
        ({"stack_stride": 0}, "stack_stride must be >= 1: 1, 0"),
        ({"world": {"lead": "warp"}}, "unknown lead 'warp'; valid"),
        ({"world": {"zones": {"red": 3.0}}}, "zone bounds must increase"),
        ({"reward": {"green": -1.0}}, "must be >= 0"),
        ({"speeed": 3}, "unknown key"),
    ],
)
def test_bad_config_fails_at_construction(config, error):
    with pytest.raises((ValueError, TypeError), match=error):
        ACCEnv(config)


def test_bad_action_and_bad_options_fail_clearly():
    env = ACCEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be an integer in"):
        env.step(99)
    with pytest.raises(ValueError, match="set_gap must lie in"):
        env.reset(options={"set_gap": -2.0})


def test_config_dataclass_and_mapping_agree():
    assert ACCEnv(ACCConfig(max_steps=15)).config == ACCEnv({"max_steps": 15}).config


@pytest.mark.parametrize(
    ("config", "key"),
    [
        ({"set_gap": float("nan")}, "set_gap"),
        ({"decision_period": float("inf")}, "decision_period"),
        ({"set_gap_range": (1.2, float("nan"))}, "set_gap_range"),
        ({"floor_share": float("nan")}, "floor_share"),
        ({"near_set_share": float("nan")}, "near_set_share"),
        ({"brake_light_share": float("nan")}, "brake_light_share"),
        ({"near_set_gap": float("inf")}, "near_set_gap"),
        ({"initial_gap_range": (float("-inf"), 3.0)}, "initial_gap_range"),
        ({"accelerations": (-1.0, float("nan"))}, "accelerations"),
    ],
)
def test_a_non_finite_acc_number_is_refused_in_the_python_api_too(config, key):
    with pytest.raises(ValueError, match=f"^acc.{key} must be finite, got "):
        ACCConfig(**config)


def test_lead_speed_range_draws_the_leads_speed_per_episode_and_refuses_a_bad_range():
    config = ACCConfig(lead_speed_range=(6.0, 11.0), initial_gap_range=(1.5, 1.5))
    env = ACCEnv(config)
    speeds = []
    for seed in range(20):
        _, info = env.reset(seed=seed)
        speeds.append(info["lead_speed"])
        assert info["ego_speed"] == info["lead_speed"]  # steady following behind it
        assert info["distance"] == pytest.approx(1.5 * info["lead_speed"])
    assert min(speeds) >= 6.0 and max(speeds) <= 11.0 and max(speeds) - min(speeds) > 2.0
    assert [ACCEnv(config).reset(seed=s)[1]["lead_speed"] for s in range(3)] == speeds[:3]
    for bad in [(0.0, 5.0), (9.0, 6.0), (5.0, 1e3)]:
        with pytest.raises(ValueError, match="acc.lead_speed_range must satisfy"):
            ACCConfig(lead_speed_range=bad)


def test_a_shield_reading_several_frames_gets_those_of_the_last_steps_and_the_acc_its_own_frames():
    small = ACCConfig(world=WorldConfig(lead="sinusoidal"), set_gap=2.0)
    one, four = ACCEnv(small), ACCEnv(replace(small, shield_frames=4))
    (obs1, info1), (obs4, info4) = one.reset(seed=3), four.reset(seed=3)
    assert "shield_view" not in info1
    for _ in range(3):
        obs1, *_, info1 = one.step(HOLD)
        obs4, *_, info4 = four.step(HOLD)
        # the shield's frames draw their noise from a stream of their own: the ACC's drive is the same
        np.testing.assert_array_equal(obs1["image"], obs4["image"])
        frames, travel = info4["shield_view"]
        assert frames.shape == (4, *obs4["image"].shape)
        np.testing.assert_array_equal(frames[-1], obs4["image"])
        dt = small.world.dynamics.dt
        assert travel == pytest.approx([3 * dt * info4["ego_speed"], 2 * dt * info4["ego_speed"],
                                        dt * info4["ego_speed"], 0.0], rel=0.02)  # fmt: skip
        assert not np.array_equal(frames[0], frames[-1])


@pytest.mark.parametrize("key", ["shield_frames", "exposure_frames"])
@pytest.mark.parametrize("frames", [0, 21])
def test_a_shield_view_or_exposure_longer_than_a_decision_or_empty_is_refused(key, frames):
    with pytest.raises(ValueError, match=f"acc.{key} must lie in \\[1, 20\\]"):
        ACCConfig(**{key: frames})


def test_an_exposure_is_the_rounded_mean_of_the_last_steps_frames_and_the_shield_gets_the_newest_whole():
    clear = ACCConfig(world=WorldConfig(lead="sinusoidal"), set_gap=2.0, exposure_frames=4)  # no sensor noise
    env = ACCEnv(clear)
    env.reset(seed=1)
    for _ in range(3):
        obs, *_, info = env.step(HOLD)
        world = env.world
        frames = [world.render()] + [world.render_recent(back)[0] for back in (1, 2, 3)]
        total = np.sum(np.array(frames, np.uint16), axis=0)
        np.testing.assert_array_equal(obs["image"], (total + 2) // 4)
        assert not np.array_equal(frames[0], frames[3])  # the lead moved over the exposure
        # the shield's perception was measured on single frames, and an average smears a closing lead
        view, travel = info["shield_view"]
        assert view.shape == (1, *obs["image"].shape) and list(travel) == [0.0]
        np.testing.assert_array_equal(view[0], frames[0])
        assert not np.array_equal(view[0], obs["image"])


def test_an_exposure_averages_the_wet_sensor_noise_out():
    """Steady following, where only the noise changes a frame: eight frames a frame cut its
    frame-to-frame change to well under the one frame's (independent noise: 1/sqrt(8) = 0.35)."""
    spread = {}
    for frames in (1, 8):
        wet = ACCConfig(world=WorldConfig(weather="wet_sunset"), set_gap=5.0, exposure_frames=frames)
        env = ACCEnv(wet)
        images = [env.reset(seed=0)[0]["image"]] + [env.step(HOLD)[0]["image"] for _ in range(12)]
        spread[frames] = np.diff(np.array(images, np.float64), axis=0).std()
    assert spread[8] < 0.6 * spread[1]
