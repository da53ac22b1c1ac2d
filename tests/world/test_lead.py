import pytest

from dqn_btom import presets
from dqn_btom.world import World, WorldConfig, load_lead_profile

PROFILES = ["constant", "follow_leading_vehicle", "hard_braking", "stop_and_go", "sinusoidal"]


def drive(lead: str, seconds: float) -> list[tuple[float, float, float]]:
    """(time, lead speed, lead acceleration) over a drive in which the ego stays far behind."""
    world = World(WorldConfig(lead=lead))
    world.reset(ego_speed=0.0, initial_distance=500.0)
    trace = []
    for _ in range(round(seconds / world.dynamics.dt)):
        world.step(0.0)
        trace.append((world.time, world.lead_speed, world.lead_accel))
    return trace


def test_every_required_profile_is_a_preset():
    assert set(PROFILES) <= set(presets.available("lead"))


def test_constant_profile_is_the_papers_scenario():
    lead = load_lead_profile("constant")
    assert (lead.initial_speed, lead.initial_distance) == (8.0, 15.0)
    assert all(speed == pytest.approx(8.0) for _, speed, _ in drive("constant", 30.0))


def test_follow_leading_vehicle_comes_to_a_full_stop_and_stays():
    trace = drive("follow_leading_vehicle", 40.0)
    assert trace[0][1] == pytest.approx(10.0)
    assert all(speed == 0.0 for t, speed, _ in trace if t > 30.0)


def test_hard_braking_brakes_harder_than_the_ego_can():
    trace = drive("hard_braking", 25.0)
    hardest = min(accel for _, _, accel in trace)
    assert hardest <= -5.0 + 1e-9
    assert hardest < WorldConfig().dynamics.accel_min
    assert trace[-1][1] == pytest.approx(12.0, abs=0.1)  # back to cruising speed


def test_stop_and_go_stops_and_repeats():
    trace = drive("stop_and_go", 60.0)
    stopped = [t for t, speed, _ in trace if speed == 0.0]
    assert stopped, "the lead never stopped"
    assert any(t < 24.0 for t in stopped) and any(t > 24.0 for t in stopped)
    assert max(speed for t, speed, _ in trace if 20.0 < t < 24.0) == pytest.approx(8.0, abs=0.1)


def test_sinusoidal_speed_swings_by_its_amplitude():
    speeds = [speed for t, speed, _ in drive("sinusoidal", 48.0) if t > 8.0]
    assert max(speeds) == pytest.approx(14.0, abs=0.2)
    assert min(speeds) == pytest.approx(6.0, abs=0.2)


def test_unknown_profile_lists_the_valid_names():
    with pytest.raises(ValueError, match="unknown lead 'teleport'; valid: constant, follow_leading_vehicle"):
        load_lead_profile("teleport")


def test_a_user_profile_from_a_mapping_and_from_a_yaml_file(tmp_path):
    custom = load_lead_profile({"initial_speed": 5.0, "initial_distance": 10.0, "schedule": [[3.0, 9.0]]})
    assert custom.target_speed(1.0) == 5.0 and custom.target_speed(4.0) == 9.0
    path = tmp_path / "crawl.yaml"
    path.write_text("initial_speed: 2.0\ninitial_distance: 8.0\n")
    assert load_lead_profile(str(path)).initial_speed == 2.0


@pytest.mark.parametrize(
    ("mapping", "error"),
    [
        ({"initial_speed": 5.0, "initial_distance": -1.0}, "initial_distance must be positive"),
        (
            {"initial_speed": 5.0, "initial_distance": 10.0, "schedule": [[5.0, 1.0], [2.0, 3.0]]},
            "increasing",
        ),
        ({"initial_speed": 5.0, "initial_distance": 10.0, "warp": 9}, "unknown key"),
        ({"initial_speed": "fast", "initial_distance": 10.0}, "expected a number"),
    ],
)
def test_bad_profiles_fail_with_one_clear_line(mapping, error):
    with pytest.raises((ValueError, TypeError), match=error) as info:
        load_lead_profile(mapping)
    assert "\n" not in str(info.value)
