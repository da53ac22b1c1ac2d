"""``dqn_btom/ACC-v0``: follow the lead from the dashcam image, choosing discrete accelerations (eq. 3)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dqn_btom import presets
from dqn_btom.envs.frame_stack import FrameStack
from dqn_btom.envs.rewards import ACCReward
from dqn_btom.world import World, WorldConfig, load_lead_profile


@dataclass(frozen=True)
class ACCConfig:
    """The ACC task. Times in s; ``set_gap`` fixes the set time gap, else it is drawn per episode."""

    world: WorldConfig = field(default_factory=WorldConfig)
    reward: ACCReward = field(default_factory=ACCReward)
    accelerations: tuple[float, ...] = (-3.5, -2.0, -1.0, -0.5, -0.2, 0.0, 0.2, 0.5, 1.0, 2.0)
    decision_period: float = 1.0
    max_steps: int = 30
    time_limit: float = 30.0
    set_gap: float | None = None
    set_gap_range: tuple[float, float] = (1.2, 7.0)
    # the share of episodes set to the range's floor rather than drawn from it: the setting an assistant
    # uses most, since every driver who wants a closer gap ends there and hands back just below it
    floor_share: float = 0.0
    initial_gap_range: tuple[float, float] | None = None  # None: the lead profile's initial distance
    # with initial_gap_range: the share of episodes that start instead within ``near_set_gap`` s of the
    # set gap, at the lead's speed: steady following at the set gap, where an assistant's ACC drives
    # nearly all the time (docs/notebook/learned_acc.md, "Steady following")
    near_set_share: float = 0.0
    near_set_gap: float = 0.3
    # with initial_gap_range: the ego starts this much faster than the lead (m/s, drawn uniformly), as
    # when a driver hands back while still closing in; None: at the lead's speed
    initial_closing_range: tuple[float, float] | None = None
    frame_stack: int = 1
    # the share of frames rendered with the lead's brake lights lit whether or not it brakes, drawn per
    # frame: an ACC trained behind a lead that never brakes read a lit lead farther away than it was,
    # just as a braking lead closes in (docs/notebook/learned_acc.md, "Brake lights and the braking
    # onset"); the driving protocols render them as the lead brakes (pipeline/evaluate.py)
    brake_light_share: float = 0.0
    # other lead presets (names or paths): each episode drives behind one drawn uniformly from these and
    # the world's own lead, so an ACC meets braking and stopping leads while it learns
    lead_mix: tuple[str, ...] = ()
    # each episode starts this many s (drawn uniformly) into the lead's profile, so that a braking event
    # late in a profile falls inside a short episode; None: at its start
    lead_start_range: tuple[float, float] | None = None
    # each episode the lead starts at (and a lead without a schedule cruises at) a speed drawn uniformly
    # from this range, so the ACC also learns to read distances behind faster and slower leads; None:
    # the profile's own speed
    lead_speed_range: tuple[float, float] | None = None
    # the dashcam frames of the last this many physics steps a step's info carries for a shield that
    # reads several (``info["shield_view"]``, :meth:`ACCEnv.shield_view`); 1: none
    shield_frames: int = 1
    # the stacked frames this many steps apart (dqn_btom/envs/frame_stack.py); 1: each step's frame
    stack_stride: int = 1
    # each frame the mean of the last this many physics steps' (World.expose; the shield's is not)
    exposure_frames: int = 1

    def __post_init__(self) -> None:
        presets.require_finite(self, "acc")
        dyn = self.world.dynamics
        if len(self.accelerations) < 2:
            raise ValueError("acc.accelerations needs at least two actions")
        bad = [a for a in self.accelerations if not dyn.accel_min <= a <= dyn.accel_max]
        if bad:
            raise ValueError(
                f"acc.accelerations {bad} lie outside the limits [{dyn.accel_min}, {dyn.accel_max}]"
            )
        steps = self.decision_period / dyn.dt
        if self.decision_period <= 0 or abs(steps - round(steps)) > 1e-6:
            raise ValueError(
                f"acc.decision_period must be a positive multiple of dt={dyn.dt}, got {self.decision_period}"
            )
        if self.max_steps < 1 or self.time_limit <= 0:
            raise ValueError("acc.max_steps and acc.time_limit must be positive")
        low, high = self.set_gap_range
        if not 0 < low <= high:
            raise ValueError(f"acc.set_gap_range must satisfy 0 < low <= high, got {self.set_gap_range}")
        for key in ("floor_share", "near_set_share", "brake_light_share"):
            if not 0 <= getattr(self, key) <= 1:
                raise ValueError(f"acc.{key} must lie in [0, 1], got {getattr(self, key)}")
        if self.near_set_gap < 0:
            raise ValueError(f"acc.near_set_gap must be >= 0, got {self.near_set_gap}")
        if self.set_gap is not None and self.set_gap <= 0:
            raise ValueError(f"acc.set_gap must be positive, got {self.set_gap}")
        if min(self.frame_stack, self.stack_stride) < 1:
            raise ValueError(
                f"acc.frame_stack, stack_stride must be >= 1: {self.frame_stack}, {self.stack_stride}"
            )
        for key in ("shield_frames", "exposure_frames"):
            if not 1 <= getattr(self, key) <= steps:
                raise ValueError(f"acc.{key} must lie in [1, {round(steps)}], got {getattr(self, key)}")
        start = self.lead_start_range
        if start is not None and not 0 <= start[0] <= start[1]:
            raise ValueError(f"acc.lead_start_range must satisfy 0 <= low <= high, got {start}")
        speeds = self.lead_speed_range
        if speeds is not None and not 0 < speeds[0] <= speeds[1] <= dyn.max_speed:
            raise ValueError(
                f"acc.lead_speed_range must satisfy 0 < low <= high <= {dyn.max_speed}, got {speeds}"
            )
        closing = self.initial_closing_range
        if closing is not None and not closing[0] <= closing[1]:
            raise ValueError(f"acc.initial_closing_range must satisfy low <= high, got {closing}")
        gaps = self.initial_gap_range
        if gaps is not None and not 0 < gaps[0] <= gaps[1]:
            raise ValueError(f"acc.initial_gap_range must satisfy 0 < low <= high, got {gaps}")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> ACCConfig:
        data = dict(mapping)
        if isinstance(data.get("world"), Mapping):
            data["world"] = WorldConfig.from_mapping(data["world"])
        if isinstance(data.get("reward"), Mapping):
            data["reward"] = presets.build(ACCReward, data["reward"], "acc.reward")
        return presets.build(cls, data, "acc")

    @property
    def gap_bounds(self) -> tuple[float, float]:
        """The range the set-gap observation can take."""
        if self.set_gap is not None:
            return min(self.set_gap, self.set_gap_range[0]), max(self.set_gap, self.set_gap_range[1])
        return self.set_gap_range


# what the affordance head regresses a frame with lit brake lights to (dark: 0): at 1 the squared errors
# of the distances and gaps drowned it, and the head read lit and dark frames alike (docs/notebook/
# learned_acc.md, "The brake-light affordance")
BRAKE_LIGHT_TARGET = 4.0


class ACCEnv(gym.Env):
    """The ego follows the lead; each step holds one acceleration for ``decision_period`` seconds.

    Observation: ``image`` (HxWx3k uint8, the last k frames stacked on channels, newest last),
    ``speed`` (m/s) and ``set_gap`` (s). Terminated on collision; truncated at ``max_steps`` or
    ``time_limit``. ``reset(options=...)`` may fix ``set_gap``, ``initial_distance``, ``ego_speed`` and
    ``start_time`` (s into the lead's profile) for one episode.

    The set gap is a goal: it changes the reward only, never the dynamics or the termination. So
    ``info["achieved"]`` (gap, speed, collision, acceleration) and :meth:`reward_for_goal` replay any
    step under another set gap (not named ``compute_reward``: SB3 would take the env for a goal env
    with achieved/desired-goal observations). ``info["aux_targets"]`` (``AUX_TARGETS``: the time gap up
    to 10 s, its log, distance / 50 m, opening speed (lead - ego) / 5 m/s, gap - set gap, and whether
    the newest frame shows the lead's brake lights lit, as ``BRAKE_LIGHT_TARGET`` or 0) are training
    targets for an auxiliary head; no policy may act on them. The last is what a safety layer needs
    first: a lead that begins to brake shows it in one frame, where the distance shows it only a decision
    later (``envs/acc_shield.py``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    goal_key = "set_gap"
    AUX_TARGETS = ("gap", "log_gap", "distance_50m", "opening_speed_5mps", "gap_error", "brake_lights")

    def __init__(self, config: ACCConfig | Mapping[str, Any] | None = None, render_mode: str | None = None):
        if config is None:
            config = ACCConfig()
        elif isinstance(config, Mapping):
            config = ACCConfig.from_mapping(config)
        elif not isinstance(config, ACCConfig):
            raise TypeError(f"config must be an ACCConfig or a mapping, got {type(config).__name__}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.world = World(config.world)
        self.world.remember(max(config.shield_frames, config.exposure_frames) - 1)
        self._shield_rng, self._episodes = np.random.default_rng(0), 0
        self._leads = (self.world.lead, *(load_lead_profile(lead) for lead in config.lead_mix))
        self._physics_steps = round(config.decision_period / config.world.dynamics.dt)
        cam = config.world.camera
        gap_low, gap_high = config.gap_bounds
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (cam.height, cam.width, 3 * config.frame_stack), np.uint8),
                "speed": spaces.Box(0.0, config.world.dynamics.max_speed, (1,), np.float32),
                "set_gap": spaces.Box(gap_low, gap_high, (1,), np.float32),
            }
        )
        self.action_space = spaces.Discrete(len(config.accelerations))
        self._accelerations = tuple(float(a) for a in config.accelerations)
        self._stack = FrameStack(cam.height, cam.width, config.frame_stack, config.stack_stride)
        self._scratch, self._raw = np.zeros((2, cam.height, cam.width, 3), np.uint8)
        self._lit = False  # whether the newest frame shows the brake lights lit (an affordance target)
        self.set_gap = config.set_gap if config.set_gap is not None else config.set_gap_range[0]
        self._steps, self._start_time = 0, 0.0

    def restack(self, stride: int) -> None:
        """Stack frames ``stride`` captures apart from now on (a learned ACC whose shield captures a frame
        at each check, :class:`~dqn_btom.envs.acc_policies.LearnedACC`), restarted from the newest."""
        self.config = replace(self.config, stack_stride=stride)
        self._stack = self._stack.restrided(stride)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        # the shield's extra frames draw their sensor noise from a stream of their own: the ACC's frames
        # and episodes are the same whether a shield reads one frame or several
        self._episodes = 0 if seed is not None else self._episodes + 1
        self._shield_rng = np.random.default_rng([max(self.np_random_seed, 0), self._episodes])
        options = options or {}
        if "set_gap" in options:
            self.change_set_gap(options["set_gap"])
        elif self.config.set_gap is not None:
            self.set_gap = self.config.set_gap
        elif self.config.floor_share > 0 and self.np_random.random() < self.config.floor_share:
            self.set_gap = self.config.set_gap_range[0]
        else:
            self.set_gap = float(self.np_random.uniform(*self.config.set_gap_range))
        if len(self._leads) > 1:
            self.world.lead = self._leads[int(self.np_random.integers(len(self._leads)))]
        if self.config.lead_speed_range is not None:
            speed = float(self.np_random.uniform(*self.config.lead_speed_range))
            self.world.lead = replace(self.world.lead, initial_speed=speed)
        start = options.get("start_time", 0.0)
        if self.config.lead_start_range is not None and "start_time" not in options:
            start = float(self.np_random.uniform(*self.config.lead_start_range))
        distance, ego_speed = options.get("initial_distance"), options.get("ego_speed")
        if distance is None and self.config.initial_gap_range is not None:
            # following at a random time gap (at the lead's speed unless closing), not the paper's 15 m
            gap = float(self.np_random.uniform(*self.config.initial_gap_range))
            lead_speed = self.world.lead.target_speed(start)
            near = self.config.near_set_share > 0 and self.np_random.random() < self.config.near_set_share
            if near:
                spread = self.config.near_set_gap
                gap = max(self.set_gap + float(self.np_random.uniform(-spread, spread)), 0.1)
            elif self.config.initial_closing_range is not None and ego_speed is None:
                closing = float(self.np_random.uniform(*self.config.initial_closing_range))
                ego_speed = min(max(lead_speed + closing, 0.0), self.world.dynamics.max_speed)
            distance = max(gap * (lead_speed if ego_speed is None else ego_speed), 2.0)
        self.world.reset(ego_speed=ego_speed, initial_distance=distance, start_time=start)
        self._start_time = start
        self._steps = 0
        self._accel = 0.0  # the acceleration the last decision held (the comfort term's)
        self._stack.fill(self._render(self._scratch))
        return self.observation(), self._info(None)

    def step(self, action: int):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in [0, {self.action_space.n}), got {action!r}")
        world = self.world
        self._accel = self._accelerations[int(action)]
        world.hold(self._accel, self._physics_steps)
        self._steps += 1
        self.capture_frame()
        terms = self.config.reward.terms(
            world.zone, world.collided, world.ego_speed, world.time_gap, self.set_gap, self._accel
        )
        terminated = world.collided
        truncated = not terminated and (
            self._steps >= self.config.max_steps
            or world.time - self._start_time >= self.config.time_limit - 1e-9
        )
        return self.observation(), float(sum(terms.values())), terminated, truncated, self._info(terms)

    def change_set_gap(self, set_gap: float) -> None:
        """Set the gap the ACC holds from its next decision on (the driver or an assistant turning the
        knob); it must lie in the range the ACC knows (``config.gap_bounds``)."""
        low, high = self.config.gap_bounds
        if not low <= float(set_gap) <= high:
            raise ValueError(f"set_gap must lie in [{low}, {high}], got {set_gap!r}")
        self.set_gap = float(set_gap)

    def reward_for_goal(self, achieved: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The reward of steps that ended in ``achieved`` rows (gap, speed, collision, acceleration held)
        under set gaps ``goal`` (one per row): exactly :meth:`step`'s reward, vectorised."""
        achieved = np.asarray(achieved, np.float64).reshape(-1, 4)
        gap, speed, collided, accel = achieved[:, 0], achieved[:, 1], achieved[:, 2] > 0.5, achieved[:, 3]
        zone = self.config.world.zones.classify_many(gap)
        goal = np.asarray(goal).reshape(-1)
        return sum(self.config.reward.batch_terms(zone, collided, speed, gap, goal, accel).values())

    @staticmethod
    def achieved_goal(achieved: np.ndarray) -> np.ndarray:
        """The set gap that ``achieved`` rows (gap, speed, collision, acceleration) meet: their gap."""
        return np.asarray(achieved)[..., :1]

    def capture_frame(self) -> None:
        """Render the newest frame into the stack, in place."""
        self._render(self._stack.shift())

    def restart_stack(self) -> None:
        """Fill the stack with its newest frame, as :meth:`reset` does: the frames before a gap in the
        ACC's control (a driver who drove) are no longer a decision period apart."""
        self._stack.fill(self._stack.newest.copy())

    def shield_view(self, frames: int) -> tuple[np.ndarray, np.ndarray]:
        """The dashcam frames of the last ``frames`` physics steps, oldest first, the newest the
        observation's own (:meth:`capture_frame`'s), and the ego's travel since each (m): what a shield
        that averages several readings reads (dqn_btom/envs/shield_perception.py). The world must
        remember ``frames - 1`` steps (``shield_frames``, or ``world.remember``)."""
        images = np.empty((frames, *self._scratch.shape), np.uint8)
        travel = np.zeros(frames)
        for k in range(frames - 1):
            _, travel[k] = self.world.render_recent(frames - 1 - k, self._shield_rng, images[k])
        images[-1] = self._raw if self.config.exposure_frames > 1 else self._stack.newest
        return images, travel

    def _render(self, out: np.ndarray) -> np.ndarray:
        share = self.config.brake_light_share
        lit = True if share > 0 and self.np_random.random() < share else None
        self._lit = bool(self.world.lead_braking) if lit is None else lit
        self.world.render(self.np_random, out=out, brake_lights=lit)
        if self.config.exposure_frames > 1:
            self._raw[...] = out  # the shield's
            self.world.expose(out, self.config.exposure_frames, self.np_random, lit)
        return out

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self._stack.newest.copy()
        return None

    def observation(self) -> dict[str, np.ndarray]:
        return {
            "image": self._stack.image(),
            "speed": np.array([self.world.ego_speed], np.float32),
            "set_gap": np.array([self.set_gap], np.float32),
        }

    def _info(self, terms: dict[str, float] | None) -> dict[str, Any]:
        world = self.world
        frames, exposed = self.config.shield_frames, self.config.exposure_frames > 1
        view = {"shield_view": self.shield_view(frames)} if frames > 1 or exposed else {}
        return {
            **view,
            "gap": world.time_gap,
            "zone": world.zone.label,
            "collision": world.collided,
            "distance": world.distance,
            "lead_speed": world.lead_speed,
            "lead_accel": world.lead_accel,
            "lead_braking": world.lead_braking,
            "ego_speed": world.ego_speed,
            "set_gap": self.set_gap,
            "time": world.time,
            "reward_terms": terms or {},
            "achieved": np.array([world.time_gap, world.ego_speed, world.collided, self._accel], np.float32),
            "aux_targets": np.array(
                [
                    min(world.time_gap, 10.0),
                    math.log(min(max(world.time_gap, 0.1), 10.0)),
                    min(world.distance, 200.0) / 50.0,
                    (world.lead_speed - world.ego_speed) / 5.0,
                    min(max(world.time_gap - self.set_gap, -5.0), 5.0),
                    BRAKE_LIGHT_TARGET * self._lit,
                ],
                np.float32,
            ),
        }
