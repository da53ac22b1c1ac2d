import math

import numpy as np
import pytest

from dqn_btom.world import DynamicsConfig, World, WorldConfig, Zone


def test_ego_acceleration_is_clipped_to_its_limits():
    world = World(WorldConfig(lead="constant"))
    world.step(10.0)
    assert world.ego_accel == WorldConfig().dynamics.accel_max
    world.step(-10.0)
    assert world.ego_accel == WorldConfig().dynamics.accel_min


def test_driving_into_the_lead_is_a_collision_and_hold_stops_there():
    world = World(WorldConfig(lead="follow_leading_vehicle"))
    world.reset(ego_speed=20.0, initial_distance=10.0)
    steps = world.hold(2.0, 1000)
    assert world.collided
    assert steps < 1000
    assert world.distance == 0.0


def test_following_at_lead_speed_keeps_the_distance():
    world = World(WorldConfig(lead="constant"))
    world.reset()
    world.hold(0.0, 200)
    assert not world.collided
    assert world.distance == pytest.approx(15.0)
    assert world.time_gap == pytest.approx(15.0 / 8.0)
    assert world.zone is Zone.YELLOW


def test_time_gap_is_defined_at_standstill():
    world = World(WorldConfig(lead="follow_leading_vehicle"))
    world.reset(ego_speed=0.0, initial_distance=5.0)
    assert world.time_gap == pytest.approx(5.0 / DynamicsConfig().speed_floor)


def test_brake_lights_follow_the_lead_deceleration():
    world = World(WorldConfig(lead="hard_braking"))
    world.reset(ego_speed=12.0, initial_distance=40.0)
    lit = []
    for _ in range(round(14.0 / world.dynamics.dt)):
        world.step(0.0)
        lit.append((world.time, world.lead_braking))
    assert not any(on for t, on in lit if t < 9.9)
    assert any(on for t, on in lit if 10.0 <= t <= 12.0)


def test_render_may_light_or_darken_the_brake_lights_whatever_the_lead_does():
    world = World(WorldConfig(lead="hard_braking"))
    world.reset(ego_speed=12.0, initial_distance=20.0)
    cruising = {on: world.render(brake_lights=on) for on in (None, True, False)}
    assert np.array_equal(cruising[None], cruising[False])
    assert not np.array_equal(cruising[None], cruising[True])
    world.hold(0.0, round(10.5 / world.dynamics.dt))
    assert world.lead_braking
    braking = {on: world.render(brake_lights=on) for on in (None, True, False)}
    assert np.array_equal(braking[None], braking[True]) and not np.array_equal(braking[None], braking[False])


def test_render_reflects_the_distance():
    world = World(WorldConfig(lead="constant"))
    world.reset(initial_distance=8.0)
    near = world.render()
    world.reset(initial_distance=40.0)
    far = world.render()
    empty = World(WorldConfig(lead="constant"))
    empty.reset(initial_distance=5000.0)
    background = empty.render().astype(int)
    assert np.count_nonzero(np.abs(near - background).max(-1)) > 4 * np.count_nonzero(
        np.abs(far - background).max(-1)
    )


def test_bad_reset_fails_with_a_clear_line():
    world = World()
    with pytest.raises(ValueError, match="initial distance must be positive"):
        world.reset(initial_distance=-1.0)
    with pytest.raises(ValueError, match="ego speed must lie in"):
        world.reset(ego_speed=-3.0)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="start time must be a finite number"):
            world.reset(start_time=bad)


def test_a_drive_may_start_later_in_the_lead_profile():
    world = World(lead="follow_leading_vehicle")
    world.reset(start_time=17.0)  # one second before the lead brakes for its stop
    assert world.time == 17.0 and world.lead_speed == world.ego_speed == 10.0
    world.hold(0.0, 60)
    assert world.lead_braking and world.lead_speed < 10.0
    world.reset(start_time=30.0)  # after the stop: both stand
    assert world.lead_speed == world.ego_speed == 0.0


def test_world_config_from_plain_data_validates_nested_sections():
    config = WorldConfig.from_mapping(
        {"weather": "fog", "camera": {"height": 36, "width": 64}, "zones": {"red": 0.8}}
    )
    assert (config.camera.height, config.zones.red, config.weather) == (36, 0.8, "fog")
    with pytest.raises(ValueError, match="unknown key"):
        WorldConfig.from_mapping({"camera": {"hieght": 36}})
    with pytest.raises(ValueError, match="unknown weather"):
        World(WorldConfig(weather="sandstorm"))


def test_a_world_that_remembers_renders_the_frames_of_its_last_steps_as_they_were():
    world = World(WorldConfig(lead="hard_braking"))
    world.remember(3)
    world.reset(ego_speed=10.0, initial_distance=20.0)
    # before the drive both drove at their starting speeds: the ego 10 m/s, the lead its profile's
    dt, lead_speed = world.dynamics.dt, world.lead_speed
    frame, travel = world.render_recent(2)
    assert travel == pytest.approx(2 * dt * 10.0)
    expected = world.camera.render(20.0 - 2 * dt * (lead_speed - 10.0), -travel, False)
    np.testing.assert_array_equal(frame, expected)
    frames, positions = [], []
    for _ in range(40):  # into the lead's braking: its lights come on in the remembered frames too
        frames.append(world.render(np.random.default_rng(5)))
        positions.append(world.ego_position)
        world.step(0.0)
    for back in (1, 2, 3):
        seen, travel = world.render_recent(back, np.random.default_rng(5))
        np.testing.assert_array_equal(seen, frames[-back])
        assert travel == pytest.approx(world.ego_position - positions[-back])
    with pytest.raises(ValueError, match="the world remembers 3 past steps, not 4"):
        world.render_recent(4)


def test_a_world_that_remembers_nothing_renders_no_past_frame():
    world = World()
    with pytest.raises(ValueError, match="the world remembers 0 past steps, not 1"):
        world.render_recent(1)
    with pytest.raises(ValueError, match="steps must be >= 0"):
        world.remember(-1)
