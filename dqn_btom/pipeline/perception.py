"""The shield's own perception, trained at the end of every ACC run and measured on frames
it never saw: the error bound and brake-light threshold the shield then assumes
(dqn_btom/envs/shield_perception.py; docs/reference/shield.md).

Frames are rendered by the world in the run's weather and camera, the lead at log-uniform distances
(dense close in, where the shield needs them most) anywhere along the road's markings, its lights lit
in half of them; the network regresses the log distance and classifies the lights (dqn/probe.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom import presets
from dqn_btom.dqn import checkpoint
from dqn_btom.dqn.probe import ImageProbe, ProbeTraining
from dqn_btom.envs import ACCConfig
from dqn_btom.envs.acc_shield import MAX_FRAMES
from dqn_btom.envs.shield_perception import LIT_PROBABILITY, PERCEPTION_FILE, ShieldPerception
from dqn_btom.world import World

# edges (m) of the bands of perceived distance the error bound is measured in: close in, at the floor,
# at the set gaps drivers choose, far
BAND_EDGES = (0.0, 3.0, 6.5, 10.0, 15.0, 22.0, 30.0, 45.0, 70.0)
DARK_CAP = 0.05  # a frame reads surely dark below this probability at most
MIN_FRAMES = 20  # test frames perceived in a band for its largest error to count
SCORED_WITHIN = 30.0  # m: the validation scores the distance read closer than this


@dataclass(frozen=True)
class PerceptionConfig:
    """``frames`` rendered to train on and ``test_frames`` to measure on, ``epochs`` of Adam at
    ``learning_rate`` in batches of ``batch_size`` (dqn/probe.py), the lead ``nearest`` to ``farthest``
    m ahead. A run's come from ``experiment.perception_frames`` (both counts) and ``perception_epochs``."""

    frames: int = 20_000
    test_frames: int = 20_000
    epochs: int = 20
    batch_size: int = 64
    learning_rate: float = 1e-3
    nearest: float = 0.5
    farthest: float = 70.0

    def __post_init__(self) -> None:
        presets.require_finite(self, "perception")
        if self.frames < 100 or self.test_frames < 100:
            raise ValueError(
                f"experiment.perception_frames must be 0 (no perception) or >= 100, got {self.frames}"
            )
        if self.epochs < 1:
            raise ValueError(f"experiment.perception_epochs must be >= 1, got {self.epochs}")
        if self.batch_size < 1 or not self.learning_rate > 0 or not 0 < self.nearest < self.farthest:
            raise ValueError("perception needs batch_size >= 1, learning_rate > 0, 0 < nearest < farthest")

    @property
    def training(self) -> ProbeTraining:
        return ProbeTraining(self.epochs, self.batch_size, self.learning_rate)


def render_frames(
    config: ACCConfig, count: int, seed: int, nearest: float, farthest: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` frames of ``config``'s world: images, true distances (m), whether the lights were lit."""
    world = World(config.world)
    camera = world.camera.config
    rng = np.random.default_rng(seed)
    distances = np.exp(rng.uniform(np.log(nearest), np.log(farthest), count))
    lit = rng.random(count) < 0.5
    offsets = rng.uniform(0.0, camera.dash_period, count)  # where along the lane marks the ego is
    images = np.empty((count, camera.height, camera.width, 3), np.uint8)
    for i in range(count):
        world.reset(initial_distance=float(distances[i]))
        world.ego_position, world.lead_position = float(offsets[i]), float(offsets[i] + distances[i])
        world.render(rng, out=images[i], brake_lights=bool(lit[i]))
    return images, distances, lit


def measure(probe: ImageProbe, images: np.ndarray, truth: np.ndarray, lit: np.ndarray) -> dict[str, Any]:
    """The perception's record on unseen frames: the error bound by perceived distance, the threshold
    below which no lit frame read (halved, at most ``DARK_CAP``), and by true distance the error's and the
    lights' tails. The bound at each band's near edge is the largest error of any frame perceived in that
    band or nearer (a band with fewer than ``MIN_FRAMES``: the largest of all), so it never shrinks with
    distance and holds between the edges it is interpolated over."""
    values, probabilities = probe.predict(images)
    perceived, p = np.exp(values[:, 0]), probabilities[:, 0]
    error = np.abs(perceived - truth)
    edges = np.array(BAND_EDGES)
    highs = [*edges[1:-1], np.inf]  # the farthest band holds every frame perceived beyond it
    dark_below = min(float(p[lit].min(initial=1.0)) / 2, DARK_CAP)
    by_band = {}
    for lo, hi in zip(edges[:-1], highs, strict=True):
        band = (truth >= lo) & (truth < hi)
        if not band.any():
            continue
        on, off = band & lit, band & ~lit
        by_band[f"{lo:g}-{hi:g} m"] = {
            "frames": int(band.sum()),
            "abs_p50": float(np.percentile(error[band], 50)),
            "abs_p99": float(np.percentile(error[band], 99)),
            "abs_max": float(error[band].max()),
            "lit_read_lit": float(np.mean(p[on] > LIT_PROBABILITY)) if on.any() else None,
            "lit_read_dark": float(np.mean(p[on] < dark_below)) if on.any() else None,
            "dark_read_dark": float(np.mean(p[off] < dark_below)) if off.any() else None,
            "dark_read_lit": float(np.mean(p[off] > LIT_PROBABILITY)) if off.any() else None,
        }
    return {"error": error_bound(perceived, error), "dark_below": dark_below, "by_true_distance": by_band}


def error_bound(perceived: np.ndarray, error: np.ndarray) -> dict[str, Any]:
    """The bound by perceived distance: at each band's near edge the largest ``error`` of any reading
    perceived in that band or nearer (a band with fewer than ``MIN_FRAMES``: the largest of all)."""
    edges = np.array(BAND_EDGES)
    highs = [*edges[1:-1], np.inf]  # the farthest band holds every reading beyond it
    worst = []
    for lo, hi in zip(edges[:-1], highs, strict=True):
        band = (perceived >= lo) & (perceived < hi)
        worst.append(float(error[band].max()) if band.sum() >= MIN_FRAMES else np.inf)
    worst = [w if np.isfinite(w) else float(error.max()) for w in worst]
    bounds = [float(b) for b in np.maximum.accumulate(worst)]
    growth = max((bounds[-1] - bounds[-2]) / (edges[-2] - edges[-3]), 0.0)
    return {"knots": [float(k) for k in edges[:-1]], "bounds": bounds, "growth": float(growth)}


def render_views(
    config: ACCConfig, count: int, seed: int, nearest: float, farthest: float, frames: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` views of ``frames`` consecutive physics steps each, oldest first, as a shield reading
    several frames gets them (ACCEnv.shield_view): the lead ``nearest`` to ``farthest`` m ahead at every
    frame, ego and lead each at a speed of their own (0 to the world's top speed); the images
    (count, frames, H, W, 3), the true distance at each frame and the ego's travel since it (m)."""
    world = World(config.world)
    camera, dt, top = world.camera.config, config.world.dynamics.dt, config.world.dynamics.max_speed
    rng = np.random.default_rng(seed)
    newest = np.exp(rng.uniform(np.log(nearest), np.log(farthest), count))
    ego_speed, lead_speed = rng.uniform(0.0, top, count), rng.uniform(0.0, top, count)
    lit = rng.random(count) < 0.5
    offsets = rng.uniform(0.0, camera.dash_period, count)
    back = (frames - 1 - np.arange(frames))[None, :] * dt
    distances = newest[:, None] - (lead_speed - ego_speed)[:, None] * back
    # a view that would have the lead outside the range the perception learnt (or behind the ego) before
    # its newest frame drives at the lead's speed instead
    outside = ((distances < nearest) | (distances > farthest)).any(axis=1)
    ego_speed[outside] = lead_speed[outside]
    travel = ego_speed[:, None] * back
    distances[outside] = newest[outside, None]
    images = np.empty((count, frames, camera.height, camera.width, 3), np.uint8)
    for i in range(count):
        for k in range(frames):
            world.ego_position = float(offsets[i] - travel[i, k])
            world.lead_position = world.ego_position + float(distances[i, k])
            world.render(rng, out=images[i, k], brake_lights=bool(lit[i]))
    return images, distances, travel


def measure_frames(probe: ImageProbe, images: np.ndarray, distances: np.ndarray, travel: np.ndarray) -> dict:
    """The error bound of a reading averaged over the last k frames of each view, for k = 2 to the
    views' length: each frame's reading less the ego's travel since, averaged, against the same average
    of the true distances (where the lead was over the frames, in front of the ego now)."""
    count, frames = images.shape[:2]
    values, _ = probe.predict(images.reshape(count * frames, *images.shape[2:]))
    readings = np.exp(values[:, 0]).reshape(count, frames)
    out = {}
    for k in range(2, frames + 1):
        perceived = (readings[:, -k:] - travel[:, -k:]).mean(axis=1)
        truth = (distances[:, -k:] - travel[:, -k:]).mean(axis=1)
        out[str(k)] = error_bound(perceived, np.abs(perceived - truth))
    return out


def train(config: ACCConfig, perception: PerceptionConfig, seed: int) -> tuple[ImageProbe, dict[str, Any]]:
    """The shield's perception for ``config``'s world, trained and measured; its record."""
    p = perception
    images, truth, lit = render_frames(config, p.frames, seed, p.nearest, p.farthest)
    probe = ImageProbe(images.shape[1:], regressed=1, labels=1, seed=seed)
    check = render_frames(config, max(p.frames // 10, 100), seed + 2, p.nearest, p.farthest)
    scores = probe.fit(images, np.log(truth)[:, None], lit[:, None], p.training, seed, _scorer(*check))
    del images
    test = render_frames(config, p.test_frames, seed + 1, p.nearest, p.farthest)
    record = measure(probe, *test)
    del test
    record["error_frames"] = measure_views(probe, config, p, seed)
    # no wall time in it: the file is keyed by content, and the same seed must give the same file
    record["trained"] = {"config": asdict(p), "seed": seed, "validation": scores}
    return probe, record


def measure_views(probe: ImageProbe, config: ACCConfig, p: PerceptionConfig, seed: int) -> dict[str, Any]:
    """:func:`measure_frames` on ``p.test_frames`` views of ``MAX_FRAMES`` frames of their own (seed + 3)."""
    views = render_views(config, p.test_frames, seed + 3, p.nearest, p.farthest, MAX_FRAMES)
    return measure_frames(probe, *views)


def _scorer(images: np.ndarray, truth: np.ndarray, lit: np.ndarray) -> Callable[[ImageProbe], float]:
    """How the late epochs' weights are chosen between, on validation frames of their own (seed + 2):
    the 99th percentile of the distance's error where the shield follows (closer than ``SCORED_WITHIN``)."""
    near = truth < SCORED_WITHIN

    def score(probe: ImageProbe) -> float:
        values, _ = probe.predict(images[near])
        return float(np.percentile(np.abs(np.exp(values[:, 0]) - truth[near]), 99))

    return score


def ensure(config: ACCConfig, perception: PerceptionConfig, seed: int, checkpoints: Path) -> Path:
    """``checkpoints/perception.pt`` for an ACC run: trained unless one of the same config and seed is
    there already (a resumed run)."""
    path = checkpoints / PERCEPTION_FILE
    wanted = {"config": asdict(perception), "seed": seed}
    if path.is_file():
        found = ShieldPerception.load(path)
        trained = found.record.get("trained", {})
        if {k: trained.get(k) for k in wanted} == wanted:
            if "error_frames" not in found.record:  # measured before readings of several frames: measure
                record = {k: v for k, v in found.record.items() if k not in ("probe", "world")}
                record["error_frames"] = measure_views(found.probe, config, perception, seed)
                checkpoint.save(path, ShieldPerception.payload(found.probe, config, record))
            return path
    probe, record = train(config, perception, seed)
    checkpoint.save(path, ShieldPerception.payload(probe, config, record))
    return path


def main(argv: list[str] | None = None) -> None:
    """``python -m dqn_btom.pipeline.perception RUN...``: measure the perceptions of finished ACC runs
    for readings of several frames where they were measured before that (nothing is retrained)."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m dqn_btom.pipeline.perception", description=main.__doc__)
    parser.add_argument("runs", nargs="+", type=Path, help="ACC run folders (with checkpoints/perception.pt)")
    for run in parser.parse_args(argv).runs:
        checkpoints = run / "checkpoints"
        try:
            trained = ShieldPerception.load(checkpoints / PERCEPTION_FILE).record["trained"]
            config = ACCConfig.from_mapping(checkpoint.load(checkpoints / "best.pt")["env_config"])
            ensure(config, PerceptionConfig(**trained["config"]), int(trained["seed"]), checkpoints)
        except (ValueError, KeyError, TypeError, FileNotFoundError) as error:
            parser.exit(2, f"python -m dqn_btom.pipeline.perception: error: {run}: {error}\n")
        print(f"{run}: measured for 1-{MAX_FRAMES} frames a reading")


if __name__ == "__main__":
    main()
