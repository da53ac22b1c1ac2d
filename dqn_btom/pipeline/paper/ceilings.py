"""What the learned ACC could reach: the two ceilings that decide whether a shortfall is in learning.

- **Perception**: a supervised probe — the ACC's own image backbone plus one output, trained to regress
  the log time gap from single frames rendered by the world behind the paper's lead — says how well one
  frame tells the gap.
- **Control**: the true-state constant-time-gap controller restricted to the ACC's discrete actions and
  decision period (``DiscreteClassicalACC``), put through the same set-gap step as the learned ACC
  (:func:`dqn_btom.pipeline.evaluate.set_gap_tracking`), says what the action set allows.

``python -m dqn_btom.pipeline.paper.ceilings [--weathers ...] [--frames N] [--epochs E]`` prints one JSON
line per measurement.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from dqn_btom.controllers import DiscreteClassicalACC
from dqn_btom.dqn import NetworkConfig
from dqn_btom.dqn.probe import ImageProbe, ProbeTraining
from dqn_btom.dqn.threads import use_threads
from dqn_btom.envs import ACCConfig
from dqn_btom.pipeline import cli
from dqn_btom.pipeline.evaluate import set_gap_tracking
from dqn_btom.world import CameraConfig, World, WorldConfig


def render_dataset(
    weather: str,
    frames: int,
    seed: int,
    gap_range: tuple[float, float] = (1.0, 7.0),
    speed: float = 8.0,
    camera: CameraConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``frames`` dashcam images of the ego at ``speed`` behind the paper's lead, at uniform time gaps."""
    world = World(WorldConfig(weather=weather, camera=camera or CameraConfig()))
    rng = np.random.default_rng(seed)
    gaps = rng.uniform(*gap_range, frames)
    images = np.empty((frames, world.camera.config.height, world.camera.config.width, 3), np.uint8)
    for i, gap in enumerate(gaps):
        world.reset(ego_speed=speed, initial_distance=gap * speed)
        world.render(rng, out=images[i])
    return images, gaps


def perception_probe(
    weather: str,
    frames: int = 6000,
    epochs: int = 25,
    batch_size: int = 64,
    learning_rate: float = 1e-3,
    network: NetworkConfig | None = None,
    seed: int = 0,
    camera: CameraConfig | None = None,
) -> dict[str, Any]:
    """Train the backbone + one output on log gap; median absolute gap error (s) on unseen frames."""
    images, gaps = render_dataset(weather, frames, seed, camera=camera)
    test_images, test_gaps = render_dataset(weather, max(frames // 6, 200), seed + 1, camera=camera)
    probe = ImageProbe(images.shape[1:], regressed=1, network=network, seed=seed)
    # one learning rate throughout (late_factor 1), as the probe has always been fitted
    training = ProbeTraining(epochs, batch_size, learning_rate, late_factor=1.0)
    started = time.perf_counter()
    probe.fit(images, np.log(gaps)[:, None], training=training, seed=seed)
    predicted = np.exp(probe.predict(test_images)[0][:, 0])
    errors = np.abs(predicted - test_gaps)
    near, far = test_gaps < 4.5, test_gaps >= 4.5
    return {
        "weather": weather,
        "camera": f"{images.shape[1]}x{images.shape[2]}, {(camera or CameraConfig()).fov_deg:g} deg",
        "frames": frames,
        "epochs": epochs,
        "median_error_s": float(np.median(errors)),
        "median_error_s_1_to_4.5": float(np.median(errors[near])),
        "median_error_s_4.5_to_7": float(np.median(errors[far])),
        "baseline_median_error_s": float(np.median(np.abs(np.exp(np.log(gaps).mean()) - test_gaps))),
        "train_s": time.perf_counter() - started,
    }


def control_ceiling(weather: str) -> dict[str, Any]:
    """The true-state discrete controller through the learned ACC's set-gap step protocol."""
    config = ACCConfig(world=WorldConfig(weather=weather))
    policy = DiscreteClassicalACC(config.accelerations, period=config.decision_period)
    return {"weather": weather, **set_gap_tracking(config, policy.act)}


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(
        prog="python -m dqn_btom.pipeline.paper.ceilings", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--weathers", nargs="+", default=["clear_noon", "wet_sunset"])
    parser.add_argument("--frames", type=int, default=6000)
    parser.add_argument("--epochs", type=int, default=25)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--camera", type=int, nargs=2, default=[72, 128], metavar=("HEIGHT", "WIDTH"))
    parser.add_argument("--fov", type=float, default=CameraConfig.fov_deg, help="horizontal, degrees")
    parser.add_argument("--skip-probe", action="store_true", help="only the control ceiling (instant)")
    args = parser.parse_args(argv)
    if args.frames < 64 or args.epochs < 1 or args.threads < 1:
        parser.error("--frames must be >= 64, --epochs and --threads >= 1")
    try:
        camera = CameraConfig(height=args.camera[0], width=args.camera[1], fov_deg=args.fov)
    except ValueError as error:
        parser.error(str(error))
    use_threads(args.threads)
    for weather in args.weathers:
        print(json.dumps({"name": "control_ceiling", **control_ceiling(weather)}), flush=True)
        if not args.skip_probe:
            result = perception_probe(weather, args.frames, args.epochs, camera=camera)
            print(json.dumps({"name": "perception_probe", **result}), flush=True)


if __name__ == "__main__":
    main()
