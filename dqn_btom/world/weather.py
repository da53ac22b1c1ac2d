"""Weather and lighting presets, each a YAML file in ``conf/weather/`` carrying CARLA's preset name.

A preset is only a description of the scene's light; :mod:`dqn_btom.world.camera` turns it into
pixels. Nothing here rewards or penalises an agent: a weather is harder only because its pixels are.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from dqn_btom import presets

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class Weather:
    """Colours (RGB 0-255) and optical effects of one weather and time of day.

    ``illumination`` scales the light falling on the lead's rear (1 in daylight; low against a low sun
    or at night); taillights and brake lights emit their own light. ``contrast`` < 1 pulls every colour
    toward mid-grey (haze, dusk). ``fog_density`` is the extinction coefficient (1/m) of Koschmieder's
    law. ``glare_*`` adds a low sun's veiling glare; ``wetness`` mirrors taillights in the road;
    ``noise_std`` is the sensor noise. ``visibility`` (0-1) summarises how readable the scene is for the
    simulated drivers' perception.
    """

    name: str
    sky_zenith: RGB
    sky_horizon: RGB
    road_near: RGB
    road_far: RGB
    verge: RGB
    lane_mark: RGB
    lead_body: RGB
    lead_window: RGB
    lead_dark: RGB
    taillight: RGB
    brake_light: RGB
    illumination: float = 1.0
    headlights: bool = False
    headlight_range: float = 35.0
    contrast: float = 1.0
    fog_density: float = 0.0
    fog_colour: RGB = (200, 200, 200)
    glare_strength: float = 0.0
    glare_position: tuple[float, float] = (0.6, 0.42)
    glare_radius: float = 0.25
    glare_colour: RGB = (255, 215, 160)
    wetness: float = 0.0
    noise_std: float = 0.0
    visibility: float = 1.0

    def __post_init__(self) -> None:
        where = f"weather {self.name!r}"
        for field in fields(self):
            value = getattr(self, field.name)
            if field.type == "RGB" and not all(0 <= c <= 255 for c in value):
                raise ValueError(f"{where}: {field.name} must hold three values in 0-255, got {value}")
        for key in ("illumination", "contrast", "wetness", "visibility"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"{where}: {key} must lie in [0, 1], got {getattr(self, key)}")
        for key in ("fog_density", "glare_strength", "noise_std"):
            if getattr(self, key) < 0:
                raise ValueError(f"{where}: {key} must be >= 0, got {getattr(self, key)}")
        if self.headlight_range <= 0 or self.glare_radius <= 0:
            raise ValueError(f"{where}: headlight_range and glare_radius must be positive")


def load_weather(spec: str | Mapping[str, Any] | Weather) -> Weather:
    """A weather from a preset name, a YAML path, a mapping, or an existing :class:`Weather`."""
    return presets.load(Weather, "weather", spec)
