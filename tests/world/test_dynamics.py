import math

import pytest

from dqn_btom.world.dynamics import DynamicsConfig, integrate, time_gap


def test_constant_acceleration_is_integrated_exactly():
    position, speed = 0.0, 5.0
    for _ in range(20):  # 1 s at dt = 0.05
        position, speed = integrate(position, speed, 2.0, 0.05, 40.0)
    assert speed == pytest.approx(7.0)
    assert position == pytest.approx(5.0 * 1.0 + 0.5 * 2.0 * 1.0**2)


def test_braking_stops_without_reversing():
    position, speed = 0.0, 1.0
    for _ in range(40):
        position, speed = integrate(position, speed, -3.5, 0.05, 40.0)
    assert speed == 0.0
    assert position == pytest.approx(1.0**2 / (2 * 3.5))


def test_speed_is_capped():
    _, speed = integrate(0.0, 39.99, 2.0, 0.05, 40.0)
    assert speed == 40.0


def test_time_gap_floors_the_speed():
    assert time_gap(20.0, 10.0, 0.5) == pytest.approx(2.0)
    assert time_gap(5.0, 0.0, 0.5) == pytest.approx(10.0)
    assert math.isfinite(time_gap(5.0, 0.0, 0.5))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"accel_min": 1.0}, "acceleration limits out of order"),
        ({"accel_min": -3.5, "accel_max": -1.0}, "acceleration limits out of order"),
        ({"dt": 0.0}, "dt must be positive"),
        ({"speed_floor": -1.0}, "speed_floor must be positive"),
    ],
)
def test_bad_dynamics_fail_at_construction(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DynamicsConfig(**kwargs)
