"""``dqn-btom-render``: look at what the agent sees — sample PNGs and an MP4 of one drive with a HUD.

The ego follows the lead with the classical constant-time-gap ACC at the physics rate; every physics
step becomes one video frame (20 fps at dt = 0.05 s). PNGs come in two kinds: ``agent_*.png`` is the
frame exactly as the agent receives it, ``hud_*.png`` the enlarged frame with the HUD.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from dqn_btom import presets
from dqn_btom.controllers import ConstantTimeGapController
from dqn_btom.pipeline import cli
from dqn_btom.world import CameraConfig, World, WorldConfig, Zone

_ZONE_BGR = {
    Zone.RED: (40, 40, 230),
    Zone.YELLOW: (40, 210, 240),
    Zone.GREEN: (60, 190, 60),
    Zone.FREE: (200, 200, 200),
}
_HUD_HEIGHT = 44


def draw_hud(frame_rgb: np.ndarray, world: World, set_gap: float, scale: int) -> np.ndarray:
    """The frame enlarged ``scale`` times, as BGR for OpenCV, with a HUD strip below it."""
    h, w = frame_rgb.shape[:2]
    big = cv2.resize(frame_rgb[:, :, ::-1], (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    hud = np.full((_HUD_HEIGHT, big.shape[1], 3), 25, np.uint8)
    zone = world.zone
    cv2.rectangle(hud, (6, 8), (34, 36), _ZONE_BGR[zone], -1)
    lines = (
        f"gap {world.time_gap:5.2f}s  set {set_gap:4.2f}s  {zone.label}",
        f"v {world.ego_speed:5.2f} m/s  lead {world.lead_speed:5.2f} m/s  "
        f"d {world.distance:6.2f} m  t {world.time:5.1f}s",
    )
    font_scale = max(0.35, min(0.5, big.shape[1] / 1100))
    for row, text in enumerate(lines):
        cv2.putText(
            hud,
            text,
            (42, 18 + 18 * row),
            cv2.FONT_HERSHEY_SIMPLEX,
            font_scale,
            (235, 235, 235),
            1,
            cv2.LINE_AA,
        )
    return np.vstack((big, hud))


def render_drive(
    out_dir: Path,
    weather: str,
    lead: str,
    seconds: float,
    set_gap: float,
    height: int,
    width: int,
    scale: int,
    samples: int,
    seed: int,
) -> dict[str, object]:
    """Drive once and write the MP4 and sample PNGs into ``out_dir``; returns what was written."""
    for key, value in (("--seconds", seconds), ("--set-gap", set_gap)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{key} must be a finite number > 0, got {value}")
    if samples < 0 or scale < 1:
        raise ValueError(f"--samples must be >= 0 and --scale >= 1, got {samples} and {scale}")
    config = WorldConfig(lead=lead, weather=weather, camera=CameraConfig(height=height, width=width))
    world = World(config)
    controller = ConstantTimeGapController()
    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    steps = max(1, round(seconds / config.dynamics.dt))
    sample_at = set(np.linspace(0, steps - 1, samples).round().astype(int).tolist()) if samples else set()
    fps = round(1.0 / config.dynamics.dt)
    video_path = out_dir / f"{weather}_{lead}.mp4"
    writer = None
    pngs: list[str] = []
    try:
        for step in range(steps):
            frame = world.render(rng)
            hud = draw_hud(frame, world, set_gap, scale)
            if writer is None:
                fourcc = cv2.VideoWriter.fourcc(*"mp4v")
                writer = cv2.VideoWriter(str(video_path), fourcc, fps, (hud.shape[1], hud.shape[0]))
                if not writer.isOpened():
                    raise RuntimeError(f"OpenCV could not open an MP4 writer for {video_path}")
            writer.write(hud)
            if step in sample_at:
                stem = f"{weather}_{lead}_{step:05d}"
                cv2.imwrite(str(out_dir / f"agent_{stem}.png"), frame[:, :, ::-1])
                cv2.imwrite(str(out_dir / f"hud_{stem}.png"), hud)
                pngs += [f"agent_{stem}.png", f"hud_{stem}.png"]
            accel = controller.acceleration(world.distance, world.ego_speed, world.lead_speed, set_gap)
            world.step(accel)
            if world.collided:
                break
    finally:
        if writer is not None:
            writer.release()
    return {
        "video": video_path.name,
        "frames": step + 1,
        "fps": fps,
        "pngs": pngs,
        "collided": world.collided,
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(prog="dqn-btom-render", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--weather", default="clear_noon", help=f"one of {presets.available('weather')} or a .yaml"
    )
    parser.add_argument("--lead", default="constant", help=f"one of {presets.available('lead')} or a .yaml")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of the drive (s)")
    parser.add_argument("--set-gap", type=float, default=2.0, help="the ACC's set time gap (s)")
    parser.add_argument("--height", type=int, default=72)
    parser.add_argument("--width", type=int, default=128)
    parser.add_argument("--scale", type=int, default=4, help="enlargement of the HUD video")
    parser.add_argument("--samples", type=int, default=4, help="number of sample PNG pairs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("renders"))
    args = parser.parse_args(argv)
    try:
        written = render_drive(
            args.out,
            args.weather,
            args.lead,
            args.seconds,
            args.set_gap,
            args.height,
            args.width,
            args.scale,
            args.samples,
            args.seed,
        )
    except (ValueError, TypeError) as error:
        parser.exit(2, f"dqn-btom-render: error: {error}\n")
    print(json.dumps({"out": str(args.out), **written}))


if __name__ == "__main__":
    main()
