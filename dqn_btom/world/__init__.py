"""The embedded driving world: longitudinal dynamics, lead profiles, zones, weather and a dashcam.

It knows nothing of reinforcement learning; the task environments in :mod:`dqn_btom.envs` build on it.
"""

from dqn_btom.world.camera import Camera, CameraConfig
from dqn_btom.world.dynamics import DynamicsConfig, integrate, time_gap
from dqn_btom.world.lead import LeadProfile, load_lead_profile
from dqn_btom.world.weather import Weather, load_weather
from dqn_btom.world.world import World, WorldConfig
from dqn_btom.world.zones import Zone, ZoneBounds

__all__ = [
    "Camera",
    "CameraConfig",
    "DynamicsConfig",
    "LeadProfile",
    "Weather",
    "World",
    "WorldConfig",
    "Zone",
    "ZoneBounds",
    "integrate",
    "load_lead_profile",
    "load_weather",
    "time_gap",
]
