import pytest

from dqn_btom import presets
from dqn_btom.world import load_weather


def test_the_papers_weathers_and_two_more_are_presets():
    assert {"clear_noon", "wet_sunset", "clear_night", "fog"} <= set(presets.available("weather"))


@pytest.mark.parametrize("name", presets.available("weather"))
def test_every_preset_loads_with_its_name(name):
    assert load_weather(name).name == name


def test_wet_sunset_is_described_as_harder_than_clear_noon():
    clear, wet = load_weather("clear_noon"), load_weather("wet_sunset")
    assert wet.glare_strength > clear.glare_strength
    assert wet.wetness > 0 and wet.noise_std > 0 and wet.contrast < clear.contrast
    assert wet.visibility < clear.visibility


def test_unknown_weather_lists_the_valid_names():
    with pytest.raises(
        ValueError, match="unknown weather 'monsoon'; valid: clear_night, clear_noon, fog, wet_sunset"
    ):
        load_weather("monsoon")


def test_a_user_weather_overrides_a_preset():
    base = presets.load_mapping("weather", "clear_noon")
    dusk = load_weather({**base, "name": "dusk", "contrast": 0.7, "noise_std": 4.0})
    assert (dusk.name, dusk.contrast, dusk.noise_std) == ("dusk", 0.7, 4.0)


@pytest.mark.parametrize(
    ("override", "error"),
    [
        ({"contrast": 1.5}, "contrast must lie in"),
        ({"road_near": [300, 0, 0]}, "0-255"),
        ({"noise_std": -1.0}, "noise_std must be >= 0"),
        ({"glare": 3}, "unknown key"),
        ({"headlights": "yes"}, "expected true or false"),
    ],
)
def test_bad_weather_fails_at_construction(override, error):
    base = presets.load_mapping("weather", "clear_noon")
    with pytest.raises((ValueError, TypeError), match=error):
        load_weather({**base, **override})
