import pytest

from dqn_btom.world.zones import Zone, ZoneBounds


@pytest.mark.parametrize(
    ("gap", "zone"),
    [
        (0.5, Zone.RED),
        (0.999, Zone.RED),
        (1.0, Zone.YELLOW),
        (1.99, Zone.YELLOW),
        (2.0, Zone.GREEN),
        (7.0, Zone.GREEN),
        (7.01, Zone.FREE),
        (100.0, Zone.FREE),
    ],
)
def test_default_bounds_follow_figure_3b(gap, zone):
    assert ZoneBounds().classify(gap) is zone


def test_custom_bounds_move_the_zones():
    bounds = ZoneBounds(red=0.8, yellow=1.5, green=4.0)
    assert bounds.classify(0.9) is Zone.YELLOW
    assert bounds.classify(4.5) is Zone.FREE


@pytest.mark.parametrize(
    ("red", "yellow", "green"), [(2.0, 1.0, 7.0), (1.0, 1.0, 7.0), (0.0, 2.0, 7.0), (1.0, 8.0, 7.0)]
)
def test_bounds_must_increase(red, yellow, green):
    with pytest.raises(ValueError, match="zone bounds must increase"):
        ZoneBounds(red=red, yellow=yellow, green=green)
