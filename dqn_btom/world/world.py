"""One world for every task: the ego and the lead on a straight road, seen through the dashcam.

The ACC and the ACCA environments both drive this class; it holds no reward and no policy.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dqn_btom import presets
from dqn_btom.world.camera import Camera, CameraConfig
from dqn_btom.world.dynamics import DynamicsConfig, integrate, time_gap
from dqn_btom.world.lead import LeadProfile, load_lead_profile
from dqn_btom.world.weather import Weather, load_weather
from dqn_btom.world.zones import Zone, ZoneBounds


@dataclass(frozen=True)
class WorldConfig:
    """Everything that defines the world: which lead, which weather, and its physics and optics."""

    lead: str | dict[str, Any] = "constant"  # a preset name, a YAML path or the profile's fields
    weather: str | dict[str, Any] = "clear_noon"
    dynamics: DynamicsConfig = field(default_factory=DynamicsConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    zones: ZoneBounds = field(default_factory=ZoneBounds)
    brake_light_threshold: float = 0.5  # m/s^2 of lead deceleration that lights its brake lights

    def __post_init__(self) -> None:
        presets.require_finite(self, "world")
        if self.brake_light_threshold < 0:
            raise ValueError(f"world.brake_light_threshold must be >= 0, got {self.brake_light_threshold}")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> WorldConfig:
        """Build from plain (YAML-like) data, validating every key and type."""
        data = dict(mapping)
        nested = {"dynamics": DynamicsConfig, "camera": CameraConfig, "zones": ZoneBounds}
        for key, sub in nested.items():
            if key in data and isinstance(data[key], Mapping):
                data[key] = presets.build(sub, data[key], f"world.{key}")
        return presets.build(cls, data, "world")


@functools.lru_cache(maxsize=16)
def shared_camera(config: CameraConfig, weather: Weather) -> Camera:
    """The one camera of this geometry and weather every world shares: a camera keeps nothing from one
    frame to the next, and building one (its background, lane marks and glare) is most of a world's
    construction, which a safety campaign does for hundreds of drives at a time."""
    return Camera(config, weather)


class World:
    """Longitudinal ego and lead vehicles, advanced in physics steps of ``dynamics.dt`` seconds.

    Positions are bumper positions along the road: ``distance`` is lead's rear bumper minus ego's front
    bumper, and a collision is that distance reaching zero.
    """

    def __init__(
        self,
        config: WorldConfig | None = None,
        *,
        lead: str | Mapping[str, Any] | LeadProfile | None = None,
        weather: str | Mapping[str, Any] | Weather | None = None,
    ) -> None:
        self.config = config or WorldConfig()
        self.lead: LeadProfile = load_lead_profile(lead if lead is not None else self.config.lead)
        self.weather: Weather = load_weather(weather if weather is not None else self.config.weather)
        self.dynamics = self.config.dynamics
        self.zones = self.config.zones
        self.camera = shared_camera(self.config.camera, self.weather)
        self._recent: deque[tuple[float, float, bool]] | None = None
        self.reset()

    def remember(self, steps: int) -> None:
        """Keep the states of the last ``steps`` physics steps (distance, ego position, brake lights), so
        that their dashcam frames can be rendered afterwards (:meth:`render_recent`): a camera films every
        step, while a policy reads one frame a decision. Takes effect from the next :meth:`reset`."""
        if steps < 0:
            raise ValueError(f"steps must be >= 0, got {steps}")
        kept = 0 if self._recent is None else self._recent.maxlen or 0
        self._recent = deque(maxlen=max(kept, steps)) if max(kept, steps) else None

    def reset(
        self, ego_speed: float | None = None, initial_distance: float | None = None, start_time: float = 0.0
    ) -> None:
        """Start a new drive: the lead ``initial_distance`` ahead (its profile's by default), at
        ``start_time`` s of the lead's profile, driving the profile's speed for that time; the ego at the
        lead's speed unless ``ego_speed`` says otherwise."""
        if not (math.isfinite(start_time) and start_time >= 0):
            raise ValueError(f"start time must be a finite number >= 0, got {start_time}")
        distance = self.lead.initial_distance if initial_distance is None else initial_distance
        lead_speed = self.lead.target_speed(start_time) if start_time else self.lead.initial_speed
        speed = lead_speed if ego_speed is None else ego_speed
        if distance <= 0:
            raise ValueError(f"initial distance must be positive, got {distance}")
        if not 0.0 <= speed <= self.dynamics.max_speed:
            raise ValueError(f"ego speed must lie in [0, {self.dynamics.max_speed}], got {speed}")
        self.time = float(start_time)
        self.ego_position = 0.0
        self.ego_speed = float(speed)
        self.ego_accel = 0.0
        self.lead_position = float(distance)
        self.lead_speed = lead_speed
        self.lead_accel = 0.0
        self.collided = False
        if self._recent is not None:  # before the drive, both drove at their starting speeds
            dt, steps = self.dynamics.dt, self._recent.maxlen or 0
            for back in range(steps, 0, -1):
                ego = self.ego_position - self.ego_speed * back * dt
                lead = self.lead_position - self.lead_speed * back * dt
                self._recent.append((max(lead - ego, 0.3), ego, False))

    def step(self, ego_accel: float) -> None:
        """Advance one physics step with the ego's commanded acceleration (clipped to its limits)."""
        dyn = self.dynamics
        accel = min(max(ego_accel, dyn.accel_min), dyn.accel_max)
        lead_accel = self.lead.acceleration(self.time, self.lead_speed, dyn.dt)
        if self._recent is not None:
            self._recent.append((self.distance, self.ego_position, self.lead_braking))
        self.ego_position, self.ego_speed = integrate(
            self.ego_position, self.ego_speed, accel, dyn.dt, dyn.max_speed
        )
        self.lead_position, self.lead_speed = integrate(
            self.lead_position, self.lead_speed, lead_accel, dyn.dt, dyn.max_speed
        )
        self.ego_accel, self.lead_accel = accel, lead_accel
        self.time += dyn.dt
        if self.lead_position - self.ego_position <= 0.0:
            self.collided = True
            self.ego_position = self.lead_position  # bumpers touch; no interpenetration
            self.ego_speed = min(self.ego_speed, self.lead_speed)

    def hold(self, ego_accel: float, steps: int) -> int:
        """Hold one acceleration for up to ``steps`` physics steps; stops early on a collision."""
        for done in range(1, steps + 1):
            self.step(ego_accel)
            if self.collided:
                return done
        return steps

    @property
    def distance(self) -> float:
        """Bumper-to-bumper distance to the lead (m)."""
        return self.lead_position - self.ego_position

    @property
    def time_gap(self) -> float:
        """Time gap to the lead (s), with the ego's speed floored (``dynamics.speed_floor``)."""
        return time_gap(self.distance, self.ego_speed, self.dynamics.speed_floor)

    @property
    def zone(self) -> Zone:
        return self.zones.classify(self.time_gap)

    @property
    def lead_braking(self) -> bool:
        return self.lead_accel < -self.config.brake_light_threshold

    def render(
        self,
        rng: np.random.Generator | None = None,
        out: np.ndarray | None = None,
        brake_lights: bool | None = None,
    ) -> np.ndarray:
        """The dashcam frame (RGB uint8, HxWx3) of the current state; ``brake_lights`` lights or darkens
        the lead's brake lights whatever it does (None: lit while it brakes)."""
        lit = self.lead_braking if brake_lights is None else brake_lights
        return self.camera.render(self.distance, self.ego_position, lit, rng, out)

    def expose(
        self,
        image: np.ndarray,
        frames: int,
        rng: np.random.Generator | None = None,
        brake_lights: bool | None = None,
    ) -> np.ndarray:
        """``image`` (this step's frame, :meth:`render`'s) averaged in place with the frames of the
        ``frames - 1`` physics steps before it (as many as :meth:`remember` keeps): a longer exposure, over
        which the frames' independent sensor noise averages out while the lead moves a little."""
        extra = min(frames - 1, 0 if self._recent is None else len(self._recent))
        if extra:
            total = image.astype(np.uint16)
            for back in range(1, extra + 1):
                total += self.render_recent(back, rng, brake_lights=brake_lights)[0]
            image[...] = (total + (extra + 1) // 2) // (extra + 1)
        return image

    def render_recent(
        self,
        back: int,
        rng: np.random.Generator | None = None,
        out: np.ndarray | None = None,
        brake_lights: bool | None = None,
    ) -> tuple[np.ndarray, float]:
        """The dashcam frame of the state ``back`` physics steps ago (1 to :meth:`remember`'s ``steps``),
        its brake lights as :meth:`render`'s (None: lit as the lead braked then), and the ego's travel
        since (m)."""
        distance, ego, braked = self.recent(back)
        lit = braked if brake_lights is None else brake_lights
        return self.camera.render(distance, ego, lit, rng, out), self.ego_position - ego

    def recent(self, back: int) -> tuple[float, float, bool]:
        """The state ``back`` physics steps ago: distance, ego position, whether the lead braked."""
        if self._recent is None or not 1 <= back <= len(self._recent):
            kept = 0 if self._recent is None else len(self._recent)
            raise ValueError(f"the world remembers {kept} past steps, not {back}")
        return self._recent[-back]
