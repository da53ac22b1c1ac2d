"""One person's drive: the ACCA env with them at the wheel, the assistant, the clock and the log.

The env is the grids' own (dqn_btom/envs/acca.py) driven one physics step at a time
(:meth:`ACCAEnv.advance`) so that a frame can be shown at every step; the person is seated through
:meth:`ACCAEnv.seat_person`. Keys arrive from the web server's threads and are applied on the drive's
thread at the next physics step, so every key event is logged with the world's time and gap as the env
saw them. The log (``session.jsonl``, :class:`SessionLog`) gets a line per key event, per decision, per
interval and per second of driving, each flushed as it is written.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from dqn_btom.controllers import DECREASE, INCREASE, KEEP, SET
from dqn_btom.drive.config import DriveConfig
from dqn_btom.drivers.model import ACTIONS
from dqn_btom.envs.acca import ACCAEnv
from dqn_btom.world import CameraConfig
from dqn_btom.world.camera import Camera

Policy = Callable[[Any, dict[str, Any]], int]
LOG_FILE = "session.jsonl"


class SessionLog:
    """JSON lines, each flushed and synced as written: a killed server loses at most the line being
    written."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file = path.open("a", encoding="utf-8")
        self._lock = threading.Lock()

    def write(self, kind: str, **fields: Any) -> None:
        line = json.dumps({"kind": kind, **fields}, allow_nan=False, default=_plain)
        with self._lock:
            self._file.write(line + "\n")
            self._file.flush()

    def close(self) -> None:
        with self._lock:
            self._file.close()


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON")


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass
class Frame:
    """What the page shows now: the dashcam as JPEG and the numbers beside it."""

    jpeg: bytes
    state: dict[str, Any]
    number: int


class DriveSession:
    """A drive of ``config.minutes`` world minutes at ``config.speed``; :meth:`run` on its own thread."""

    def __init__(self, env: ACCAEnv, act: Policy, config: DriveConfig, folder: Path, seed: int) -> None:
        self.env, self.act, self.config, self.folder = env, act, config, folder
        self.obs, self.info = env.reset(seed=seed)
        self.person = env.seat_person(config.person)
        camera = env.config.acc.world.camera
        view = CameraConfig(height=config.view_height, width=config.view_width, fov_deg=camera.fov_deg)
        self.view = Camera(view, env.world.weather)
        self.log = SessionLog(folder / LOG_FILE)
        self.keys: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self.time = 0.0  # world seconds driven (the env's world restarts its clock every episode)
        self.steps = 0
        self.interval = 0
        self.suggestion: dict[str, Any] = {}
        self.revealed: list[float] = []
        self.interventions = 0
        self.done = threading.Event()
        self.begun = threading.Event()  # set by the page's first connection (or at once, drive.wait_for_page)
        self._frame: Frame | None = None
        self._changed = threading.Condition()
        self._between = True  # the next physics step begins an interval (the assistant acts first)
        self._per_second = round(1.0 / env.config.acc.world.dynamics.dt)
        step = env.config.gap_step
        self._labels = {INCREASE: f"+{step:g} s", DECREASE: f"-{step:g} s", KEEP: "keep", SET: "set"}

    # ------------------------------------------------------------------ from the server's threads
    def press(self, key: str) -> None:
        """``brake`` / ``accelerate`` held, or None: released (refused here if not a key)."""
        if key not in ("brake", "accelerate"):
            raise ValueError(f"key must be brake or accelerate, got {key!r}")
        self.keys.put(key)

    def release(self) -> None:
        self.keys.put(None)

    def begin(self) -> None:
        """The page is open: the drive may start."""
        self.begun.set()

    def frame_after(self, number: int, timeout: float) -> Frame | None:
        """The newest frame once it is newer than ``number`` (None after ``timeout`` s without one)."""
        with self._changed:
            self._changed.wait_for(lambda: self._frame is not None and self._frame.number > number, timeout)
            return self._frame if self._frame is not None and self._frame.number > number else None

    # ------------------------------------------------------------------ the drive's thread
    def run(self, stop: threading.Event | None = None) -> None:
        """Drive in wall-clock time (``speed`` world seconds a second), a frame every 1/fps s."""
        dt = self.env.config.acc.world.dynamics.dt
        total = round(self.config.minutes * 60.0 / dt)
        self._publish()  # the first frame, for the page that opens the drive
        if not self.config.wait_for_page:
            self.begin()
        while not self.begun.wait(0.2):
            if stop is not None and stop.is_set():
                break
        self.log.write(
            "start", config=asdict(self.config), dt=dt, gap_step=self.env.config.gap_step, wall=time.time()
        )
        started = time.perf_counter()
        period = 1.0 / self.config.fps
        while self.steps < total and not (stop is not None and stop.is_set()):
            due = min(total, int((time.perf_counter() - started) * self.config.speed / dt) + 1)
            while self.steps < due:
                self._physics_step()
            self._publish()
            time.sleep(max(0.0, period - (time.perf_counter() - started) % period))
        self.log.write("end", time=self.time, interventions=self.interventions, wall=time.time())
        self.done.set()
        self._publish()

    def _physics_step(self) -> None:
        env = self.env
        self._apply_keys()
        if self._between:
            action = int(self.act(self.obs, self.info))
            before = env.set_gap
            env.begin_interval(action)
            self.suggestion = {
                "time": self.time,
                "action": self._labels[action],
                "from": before,
                "to": env.set_gap,
            }
            self.log.write(
                "decision", interval=self.interval, **self.suggestion, **self._scene(), **self._belief()
            )
            self._between = False
        tick = env.advance()
        self.steps += 1
        self.time = self.steps * env.config.acc.world.dynamics.dt
        if tick.intervention is not None:
            self.interventions += 1
            self.log.write(
                "intervention", time=self.time, direction=ACTIONS[tick.intervention], gap=env.world.time_gap
            )
        if tick.revealed_gap is not None:
            self.revealed.append(tick.revealed_gap)
            self.log.write("revealed", time=self.time, gap=tick.revealed_gap, **self._belief())
        if self.steps % self._per_second == 0:
            self.log.write("second", **self.state())
        if env.interval_over:
            self.obs, _, terminated, truncated, self.info = env.end_interval()
            self.log.write(
                "interval",
                interval=self.interval,
                time=self.time,
                success=self.info["success"],
                interventions=self.info["interventions"],
                set_gap=self.info["set_gap"],
                collision=self.info["collision"],
                **self._scene(),
                **self._belief(),
            )
            self.interval += 1
            self._between = True
            if terminated or truncated:  # a new stretch of road; the set gap and the belief persist
                self.obs, self.info = env.reset()

    def _apply_keys(self) -> None:
        """The oldest key event not yet applied: one a physics step, so that a release and the next press
        arriving together are still a hand-back and then an intervention to the person's tick."""
        try:
            key = self.keys.get_nowait()
        except queue.Empty:
            return
        if key is None:
            self.person.release()
        else:
            self.person.press(key)
        self.log.write("key", time=self.time, key=key or "release", gap=self.env.world.time_gap)

    def _belief(self) -> dict[str, float]:
        low, high = self.env.belief.credible_interval(0.9)
        return {"belief_mean": self.env.belief.mean, "belief_low": low, "belief_high": high}

    def _scene(self) -> dict[str, Any]:
        world, held = self.env.world, self.person.held
        return {
            "gap": _finite(world.time_gap),
            "zone": world.zone.label,
            "key": None if held is None else ACTIONS[held],
        }

    def state(self) -> dict[str, Any]:
        """The numbers the page shows and the per-second line logs."""
        world, env = self.env.world, self.env
        return {
            "time": round(self.time, 3),
            **self._scene(),
            "distance": world.distance,
            "speed": world.ego_speed,
            "set_gap": env.set_gap,
            "in_control": self.person.in_control,
            "interventions": self.interventions,
            "revealed": self.revealed[-1] if self.revealed else None,
            "suggestion": self.suggestion,
            **(self._belief() if self.config.show_belief else {}),
            "minutes_left": max(0.0, self.config.minutes - self.time / 60.0),
            "done": self.done.is_set(),
        }

    def _publish(self) -> None:
        world = self.env.world
        image = self.view.render(world.distance, world.ego_position, world.lead_braking)
        ok, jpeg = cv2.imencode(".jpg", image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 80])
        if not ok:
            raise RuntimeError("OpenCV could not encode the dashcam frame")
        with self._changed:
            number = self._frame.number + 1 if self._frame else 1
            self._frame = Frame(jpeg.tobytes(), self.state(), number)
            self._changed.notify_all()
