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

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom.dqn import checkpoint
from dqn_btom.dqn.probe import ImageProbe
from dqn_btom.envs.acc import ACCConfig, ACCEnv
from dqn_btom.world.weather import load_weather

PERCEPTION_FILE = "perception.pt"  # beside the ACC's best.pt
# an observation's key for the frames a shield reading several takes its distance from (ACCEnv.shield_view):
# added by whoever drives the ACC, never part of the env's observation space
VIEW = "shield_view"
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
        # np.interp's arithmetic in plain Python (the same bits, a tenth of the time: a campaign asks
        # this a few times a check for every drive)
        x, b = self.knots, self.bounds
        if not distance < x[-1]:  # beyond the last knot (or NaN, which stays NaN)
            return b[-1] + max(distance - x[-1], 0.0) * self.growth
        if distance <= x[0]:
            return b[0]
        j = bisect.bisect_right(x, distance) - 1
        if x[j] == distance:
            return b[j]
        return (b[j + 1] - b[j]) / (x[j + 1] - x[j]) * (distance - x[j]) + b[j]


class ShieldPerception:
    """Reads frames (the newest of an observation's stacked frames) into the distance the shield acts
    on and the brake lights as lit (True), surely dark (False) or unsure (None)."""

    def __init__(self, probe: ImageProbe, record: dict[str, Any], frames: int = 1) -> None:
        """``frames``: how many frames each reading averages (:meth:`read`); its bound must have been
        measured (``record["error_frames"]``, pipeline/perception.py)."""
        self.probe, self.record, self.frames = probe, record, frames
        measured = {"1": record["error"], **record.get("error_frames", {})}
        if str(frames) not in measured:
            raise ValueError(
                f"the shield's perception was measured for {', '.join(sorted(measured))} frames a reading, "
                f"not {frames}: python -m dqn_btom.pipeline.perception <its run> measures it"
            )
        e = measured[str(frames)]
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
    def load(cls, path: str | Path, frames: int = 1) -> ShieldPerception:
        """A ``perception.pt`` reading ``frames`` frames at a time; ValueError in one line for a file of
        another kind, or one not measured for that many frames."""
        state = checkpoint.load(path, required=("perception",))["perception"]
        missing = [k for k in ("probe", "world", "error", "dark_below") if k not in state]
        if missing:
            raise ValueError(f"perception checkpoint {path} lacks {', '.join(missing)}")
        try:
            return cls(ImageProbe.from_state(state["probe"], f"perception {path}"), state, frames)
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None

    @classmethod
    def beside(cls, acc_checkpoint: str | Path, frames: int = 1) -> ShieldPerception | None:
        """The perception trained in the run of ``acc_checkpoint`` (its folder's), or None."""
        path = Path(acc_checkpoint).parent / PERCEPTION_FILE
        return cls.load(path, frames) if path.is_file() else None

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
        return self.read_views([(np.asarray(image)[None, ..., -3:], np.zeros(1)) for image in images])

    def read_observations(self, observations: Sequence[Any]) -> list[tuple[float, bool | None]]:
        """:meth:`read_views` of each observation's ``VIEW``, or of its newest frame where it reads one
        and the env gave no view (an exposed frame is an average: the view holds the frame unaveraged)."""
        if self.frames == 1 and not any(VIEW in obs for obs in observations):
            return self.read([obs["image"] for obs in observations])
        if any(VIEW not in obs for obs in observations):
            raise ValueError(f"a shield reading {self.frames} frames needs each observation's {VIEW!r}")
        return self.read_views([obs[VIEW] for obs in observations])

    def read_views(self, views: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[tuple[float, bool | None]]:
        """(distance in m, lights) for each view: frames (k, H, W, 3) of the last k physics steps, oldest
        first, and the ego's travel since each. The distance is the mean of the frames' readings, each
        less the ego's travel since: where the lead was over those frames, in front of the ego now, read
        with one frame's noise averaged out (a lead drives only forwards, so it is now no nearer); the
        lights are the newest frame's."""
        frames = np.concatenate([np.asarray(view[0]) for view in views])
        values, lights = self.probe.predict(frames)
        readings, out, start = np.exp(values[:, 0]), [], 0
        for view_frames, travel in views:
            end = start + len(view_frames)
            ahead = readings[start:end] - np.asarray(travel)
            d = float(ahead[0]) if end - start == 1 else float(np.mean(ahead))  # a mean of one: itself
            p = float(lights[end - 1, 0])
            out.append((d, _lights(p, self.dark_below) if d + self.error(d) <= self.lights_within else None))
            start = end
        return out


def without_view(obs: Mapping[str, Any]) -> Mapping[str, Any]:
    """An observation as the env gave it: without the shield's frames (``VIEW``)."""
    return {k: v for k, v in obs.items() if k != VIEW} if VIEW in obs else obs


def seen_in(obs: Mapping[str, Any], info: Mapping[str, Any]) -> Mapping[str, Any]:
    """``obs`` with the shield's frames of its step's ``info`` where the env gave some (``shield_frames``)."""
    return {**obs, VIEW: info[VIEW]} if VIEW in info else obs


def with_view(obs: dict[str, Any], env: ACCEnv, frames: int) -> dict[str, Any]:
    """``obs`` with the last ``frames`` frames of ``env`` for a shield reading several, or the newest
    unaveraged where the env exposes its frames longer (``VIEW``)."""
    if frames > 1 or env.config.exposure_frames > 1:
        obs[VIEW] = env.shield_view(frames)
    return obs


def _lights(probability: float, dark_below: float) -> bool | None:
    return True if probability > LIT_PROBABILITY else False if probability < dark_below else None


def _weather(config: ACCConfig) -> dict[str, Any]:
    return asdict(load_weather(config.world.weather))
