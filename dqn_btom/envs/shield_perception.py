"""The shield's own perception: the distance to the lead and its brake lights, read from the dashcam
frame by a network of its own, with its measured error — so that the shield's guarantee is a statement
about one perception measured for it, not about whatever an ACC's affordance head learnt on the side.

Each ACC run trains one (dqn_btom/pipeline/perception.py) on frames rendered by the world in the run's
weather and camera, supervised with the true distance and lights, and measures it on frames it never
saw: per band of perceived distance the largest error (the bound the shield then assumes, ``error``),
and the probability below which no lit frame read (``dark_below``). It lies beside the ACC's weights,
``checkpoints/perception.pt``; a learned ACC whose run has one drives through a shield that reads it
(dqn_btom/envs/acc_policies.py), one without reads its own head as before.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom.dqn import checkpoint
from dqn_btom.dqn.probe import ImageProbe
from dqn_btom.envs.acc import ACCConfig
from dqn_btom.world.weather import load_weather

PERCEPTION_FILE = "perception.pt"  # beside the ACC's best.pt
# the lights read lit above this probability; between it and the measured ``dark_below`` the shield
# cannot tell (a far lead whose lights no frame shows reads about 0.5-0.9), and takes the lead to maybe brake
LIT_PROBABILITY = 0.85


@dataclass(frozen=True)
class ErrorBound:
    """The most a perceived distance was off, by perceived distance (m): linear between ``knots``,
    beyond the last growing as the farthest band did (a far lead is a few pixels)."""

    knots: tuple[float, ...]
    bounds: tuple[float, ...]
    growth: float

    def __call__(self, distance: float) -> float:
        beyond = max(distance - self.knots[-1], 0.0) * self.growth
        return float(np.interp(distance, self.knots, self.bounds)) + beyond


class ShieldPerception:
    """Reads frames (the newest of an observation's stacked frames) into the distance the shield acts
    on and the brake lights as lit (True), surely dark (False) or unsure (None)."""

    def __init__(self, probe: ImageProbe, record: dict[str, Any]) -> None:
        self.probe, self.record = probe, record
        e = record["error"]
        self.error = ErrorBound(tuple(e["knots"]), tuple(e["bounds"]), float(e["growth"]))
        self.dark_below = float(record["dark_below"])
        # the lights are measured on frames of a lead no farther than this: a lead that may lie beyond (its
        # reading plus the error there) reads unsure, whatever the frame shows (a lead past the range the
        # perception learnt reads nearer than it is: 83-88 m read within 70 m, its lights dark)
        self.lights_within = float(record.get("trained", {}).get("config", {}).get("farthest", np.inf))

    @staticmethod
    def payload(probe: ImageProbe, config: ACCConfig, record: dict[str, Any]) -> dict[str, Any]:
        """A checkpoint's payload: the network, the world it was trained for, its measurement."""
        world = {"camera": asdict(config.world.camera), "weather": _weather(config)}
        return {"perception": {"probe": probe.state(), "world": world, **record}}

    @classmethod
    def load(cls, path: str | Path) -> ShieldPerception:
        """A ``perception.pt``; ValueError in one line for a file of another kind."""
        state = checkpoint.load(path, required=("perception",))["perception"]
        missing = [k for k in ("probe", "world", "error", "dark_below") if k not in state]
        if missing:
            raise ValueError(f"perception checkpoint {path} lacks {', '.join(missing)}")
        return cls(ImageProbe.from_state(state["probe"], f"perception {path}"), state)

    @classmethod
    def beside(cls, acc_checkpoint: str | Path) -> ShieldPerception | None:
        """The perception trained in the run of ``acc_checkpoint`` (its folder's), or None."""
        path = Path(acc_checkpoint).parent / PERCEPTION_FILE
        return cls.load(path) if path.is_file() else None

    def check_fits(self, config: ACCConfig, where: str) -> None:
        """ValueError in one line where ``config``'s camera or weather is not the one it was measured in."""
        world = self.record["world"]
        if world["camera"] != asdict(config.world.camera):
            raise ValueError(f"the shield's perception {where} was trained for another camera than this one")
        if world["weather"] != _weather(config):
            raise ValueError(
                f"the shield's perception {where} was measured in weather {world['weather']['name']!r}, "
                f"this env's is {_weather(config)['name']!r}: its error bound does not hold there"
            )

    def read(self, images: Sequence[np.ndarray] | np.ndarray) -> list[tuple[float, bool | None]]:
        """(distance in m, lights) for each frame (H, W, 3k: the newest 3 channels are read)."""
        frames = np.stack([np.asarray(image)[..., -3:] for image in images])
        values, lights = self.probe.predict(frames)
        distances = np.exp(values[:, 0])
        seen = zip(distances, lights[:, 0], strict=True)
        within = self.lights_within
        return [
            (float(d), _lights(float(p), self.dark_below) if d + self.error(d) <= within else None)
            for d, p in seen
        ]


def _lights(probability: float, dark_below: float) -> bool | None:
    return True if probability > LIT_PROBABILITY else False if probability < dark_below else None


def _weather(config: ACCConfig) -> dict[str, Any]:
    return asdict(load_weather(config.world.weather))
