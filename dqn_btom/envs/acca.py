"""``dqn_btom/ACCA-v0``: suggest time-gap changes that suit the driver, learning from their interventions.

One step is one decision interval (``interval`` seconds of driving). The assistant's action changes the
ACC's set gap by +0.2 s, -0.2 s or keeps it; with ``set_to`` (beyond the paper) a fourth action sets it
at once to the legal gap nearest the belief's mean. The env clips the result to [gap_floor, gap_max],
so no policy can leave the safe range (the shield lives here). Then the ACC drives — the classical controller,
or a trained ACC checkpoint — while the simulated driver watches: every ``check_interval`` they may
intervene (brake or accelerate), take control after their reaction time, and hand it back once the gap
looks right to them; that gap is their revealed preference. The ADAS observes all of it and updates its
belief about the driver's preferred gap (eq. 1, by BToM inverse planning).

The set gap and the belief persist across the episodes of a run (a car keeps its driver's setting and
its knowledge of the driver); ``reset(seed=...)`` starts a new run from ``initial_set_gap`` and a
uniform belief, ``reset()`` without a seed continues. ``persist_set_gap=false`` restarts the set gap
every episode.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dqn_btom import presets
from dqn_btom.controllers import ConstantTimeGapController
from dqn_btom.drivers import DriverConfig, DriverModel
from dqn_btom.drivers.belief import BeliefConfig, BeliefFilter, InversePlanner
from dqn_btom.drivers.population import DriverPopulation, load_drivers
from dqn_btom.drivers.takeover import Takeover
from dqn_btom.envs.acc import ACCConfig, ACCEnv
from dqn_btom.envs.acc_policies import ClassicalACC, LearnedACC
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.envs.rewards import ACCAReward
from dqn_btom.world import Zone

INCREASE, DECREASE, KEEP = 0, 1, 2  # the paper's three suggestions
SET = 3  # with ``set_to``: the legal gap nearest the belief's mean, or (oracle only) the true preference
SET_TARGETS = ("none", "belief", "truth")  # "none": the paper's three actions
_DRIVER_CONTROL = ConstantTimeGapController(gain_space=0.4, gain_speed=0.6)  # a human closing in by hand


@dataclass(frozen=True)
class ACCAConfig:
    """The ACCA task. Gaps in s; ``interval`` is the length of one decision interval in s."""

    acc: ACCConfig = field(default_factory=ACCConfig)
    acc_checkpoint: str | None = None  # a trained ACC (dqn_btom checkpoint); None: the classical ACC
    acc_shield: ShieldConfig = field(default_factory=ShieldConfig)  # the learned ACC's safety override
    driver: str | DriverConfig | DriverPopulation = "conservative"
    belief: BeliefConfig = field(default_factory=BeliefConfig)
    reward: ACCAReward = field(default_factory=ACCAReward)
    interval: float = 10.0
    max_steps: int = 15
    gap_step: float = 0.2
    initial_set_gap: float = 5.0
    gap_floor: float = 1.2
    gap_max: float = 7.0
    persist_set_gap: bool = True
    start_at_set_gap: bool = True  # each episode starts following at the set gap, not at the lead's distance
    use_belief: bool = False
    episodes_per_driver: int = 10  # with a population: a new driver (a new run) every this many episodes
    set_to: str = "none"  # a fourth action that sets the gap at once: SET_TARGETS
    keep_action: bool = True  # with set_to, False puts set in keep's place: +step, -step, set (which keeps)

    def __post_init__(self) -> None:
        presets.require_finite(self, "acca")
        if self.set_to not in SET_TARGETS:
            raise ValueError(f"acca.set_to must be one of {', '.join(SET_TARGETS)}, got {self.set_to!r}")
        if not self.keep_action and self.set_to == "none":
            raise ValueError("acca.keep_action=false needs a set action: acca.set_to=belief or truth")
        red = self.acc.world.zones.red
        if self.gap_floor < red:
            raise ValueError(f"acca.gap_floor {self.gap_floor} lies inside the red zone (< {red} s)")
        if self.gap_floor > self.gap_max:
            raise ValueError(f"acca.gap_floor {self.gap_floor} is above acca.gap_max {self.gap_max}")
        if not self.gap_floor <= self.initial_set_gap <= self.gap_max:
            raise ValueError(
                f"acca.initial_set_gap must lie in [{self.gap_floor}, {self.gap_max}], "
                f"got {self.initial_set_gap}"
            )
        if self.gap_step <= 0:
            raise ValueError(f"acca.gap_step must be positive, got {self.gap_step}")
        steps = self.interval / self.acc.world.dynamics.dt
        if self.interval <= 0 or abs(steps - round(steps)) > 1e-6:
            raise ValueError(f"acca.interval must be a positive multiple of dt, got {self.interval}")
        if self.max_steps < 1 or self.episodes_per_driver < 1:
            raise ValueError("acca.max_steps and acca.episodes_per_driver must be >= 1")
        low, high = self.acc.gap_bounds
        if not (low <= self.gap_floor and self.gap_max <= high):
            raise ValueError("acca's [gap_floor, gap_max] must lie within acc.set_gap_range")
        if isinstance(self.driver, str):
            object.__setattr__(self, "driver", load_drivers(self.driver))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> ACCAConfig:
        data = dict(mapping)
        if isinstance(data.get("acc"), Mapping):
            data["acc"] = ACCConfig.from_mapping(data["acc"])
        if isinstance(data.get("driver"), Mapping):
            data["driver"] = load_drivers(data["driver"])
        if isinstance(data.get("belief"), Mapping):
            data["belief"] = presets.build(BeliefConfig, data["belief"], "acca.belief")
        if isinstance(data.get("reward"), Mapping):
            data["reward"] = presets.build(ACCAReward, data["reward"], "acca.reward")
        if isinstance(data.get("acc_shield"), Mapping):
            data["acc_shield"] = presets.build(ShieldConfig, data["acc_shield"], "acca.acc_shield")
        return presets.build(cls, data, "acca")


def shielded_set_gap(set_gap: float, action: int, config: ACCAConfig, target: float = math.nan) -> float:
    """The shield: the set gap after ``action``, whatever the policy asks kept in [gap_floor, gap_max]
    (rounded to the microsecond so that steps of 0.2 s do not accumulate float error, and rounded before
    the clip so that the rounding cannot step outside a bound with more than six decimals). ``SET`` goes
    to the setting nearest ``target`` on the grid of ``gap_step`` from the floor, the gaps the steps reach
    from there."""
    if action == SET:
        steps = round((target - config.gap_floor) / config.gap_step)
        proposed = config.gap_floor + steps * config.gap_step
    else:
        proposed = set_gap + {INCREASE: config.gap_step, DECREASE: -config.gap_step, KEEP: 0.0}[action]
    return min(max(round(proposed, 6), config.gap_floor), config.gap_max)


class ACCAEnv(gym.Env):
    """Observation: ``image`` (the dashcam), ``set_gap``, ``speed`` and, with ``use_belief``, ``belief``
    (posterior mean, std and entropy of the driver's preferred gap, and the mean minus the set gap).
    Actions: +0.2 s, -0.2 s, keep; with ``set_to``, also the gap the belief suggests (``SET``), and with
    ``keep_action=False`` that in keep's place (action 2): once the gap is set there, setting keeps it."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(self, config: ACCAConfig | Mapping[str, Any] | None = None, render_mode: str | None = None):
        if config is None:
            config = ACCAConfig()
        elif isinstance(config, Mapping):
            config = ACCAConfig.from_mapping(config)
        elif not isinstance(config, ACCAConfig):
            raise TypeError(f"config must be an ACCAConfig or a mapping, got {type(config).__name__}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.config, self.render_mode = config, render_mode
        self.acc_env = ACCEnv(config.acc)
        self.world = self.acc_env.world
        population = config.driver if isinstance(config.driver, DriverPopulation) else None
        self._training_drivers = population.training_drivers() if population else None
        # the car inverts the model of the driver it was set up for; with a population, a nominal one
        assumed = population.nominal() if population else config.driver
        self.belief = BeliefFilter(config.belief)
        self.observer = InversePlanner(DriverModel(assumed, self.world.weather), self.belief)
        self._seat(population.nominal() if population else config.driver)
        self.acc = (
            LearnedACC(
                config.acc_checkpoint, self.acc_env, (config.gap_floor, config.gap_max), config.acc_shield
            )
            if config.acc_checkpoint
            else ClassicalACC()
        )
        cam = config.acc.world.camera
        observation = {
            "image": spaces.Box(0, 255, (cam.height, cam.width, 3), np.uint8),
            "set_gap": spaces.Box(config.gap_floor, config.gap_max, (1,), np.float32),
            "speed": spaces.Box(0.0, config.acc.world.dynamics.max_speed, (1,), np.float32),
        }
        if config.use_belief:
            # mean, std and entropy of the posterior, and its mean relative to the set gap: the direction
            # the driver would like the setting moved, which a Q-network otherwise has to learn to subtract
            top = max(config.belief.high, 10.0)
            observation["belief"] = spaces.Box(
                np.array([0.0, 0.0, 0.0, -top], np.float32), np.full(4, top, np.float32), dtype=np.float32
            )
        self.observation_space = spaces.Dict(observation)
        self.action_space = spaces.Discrete(3 if config.set_to == "none" or not config.keep_action else 4)
        self._physics_per_interval = round(config.interval / config.acc.world.dynamics.dt)
        self._frame = np.zeros((cam.height, cam.width, 3), np.uint8)
        self._episodes_with_driver = 0
        self._new_run()

    def _seat(self, driver: DriverConfig) -> None:
        """``driver`` takes the wheel (told to the car or not: the observer and the belief are kept)."""
        self.driver = DriverModel(driver, self.world.weather)
        self.takeover = Takeover(self.driver, self.observer)

    def driver_preference(self, driver: DriverConfig) -> float:
        """The gap ``driver`` prefers in this env's weather (s)."""
        return DriverModel(driver, self.world.weather).preferred_gap

    def change_driver(self, driver: str | Mapping[str, Any] | DriverConfig) -> None:
        """Another driver takes over without telling the car: the set gap and the belief stay as they
        are, and the new driver starts watching at the next check."""
        new = load_drivers(driver)
        if not isinstance(new, DriverConfig):
            raise TypeError("change_driver takes one driver, not a population")
        self._seat(new)
        self.takeover.reset(self.world.time)

    def _new_run(self, driver: Any = None) -> None:
        self.set_gap = self.config.initial_set_gap
        self.belief.reset()
        self._steps = self._episodes_with_driver = 0
        if driver is not None:
            self.change_driver(driver)
        elif self._training_drivers is not None:
            drawn = self._training_drivers[int(self.np_random.integers(len(self._training_drivers)))]
            self._seat(drawn)
        else:
            self._seat(self.config.driver)  # a new run is the configured driver's, whoever drove before
        self.takeover.direction = None

    # ------------------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        driver = (options or {}).get("driver")
        if driver is not None and seed is None:
            raise ValueError("reset(options={'driver': ...}) starts a new run: pass a seed too")
        if seed is not None:
            self._new_run(driver)
        elif (
            self._training_drivers is not None
            and self._episodes_with_driver >= self.config.episodes_per_driver
        ):
            self._new_run()  # the population's next driver: a new run, told to the car
        elif not self.config.persist_set_gap:
            self.set_gap = self.config.initial_set_gap
        self._episodes_with_driver += 1
        start: dict[str, Any] = {"set_gap": self.set_gap}
        if self.config.start_at_set_gap:
            lead = self.world.lead
            start["initial_distance"] = max(self.set_gap * lead.initial_speed, 2.0)
        self.acc_env.reset(seed=int(self.np_random.integers(2**31)), options=start)
        self.acc.reset()
        self._steps = 0
        self.takeover.reset(self.world.time)
        self.world.render(self.np_random, out=self._frame)
        return self.observation(), self._info(None)

    def step(self, action: int):
        c = self.config
        if not self.action_space.contains(action):
            names = [f"0 (+{c.gap_step} s)", f"1 (-{c.gap_step} s)", "2 (keep)", f"3 (set to the {c.set_to})"]
            names[2:] = names[2:] if c.keep_action else [f"2 (set to the {c.set_to})"]
            raise ValueError(f"action must be {', '.join(names[: self.action_space.n])}, got {action!r}")
        action = SET if action == KEEP and not c.keep_action else int(action)
        target = math.nan
        if action == SET:  # the belief at the end of the last interval: what the observation showed
            target = self.driver.preferred_gap if c.set_to == "truth" else self.belief.mean
        self.set_gap = shielded_set_gap(self.set_gap, action, c, target)
        self.acc_env.change_set_gap(self.set_gap)
        self.belief.predict()
        outcome = self._drive_interval()
        self._steps += 1
        self.world.render(self.np_random, out=self._frame)
        terms = c.reward.interval_terms(outcome, self.set_gap, self.world.time_gap)
        terminated = outcome["collision"]
        truncated = not terminated and self._steps >= c.max_steps
        reward = float(sum(terms.values()))
        return self.observation(), reward, terminated, truncated, self._info(outcome, terms)

    def render(self) -> np.ndarray | None:
        return self._frame.copy() if self.render_mode == "rgb_array" else None

    # ------------------------------------------------------------------------------ one interval
    def _drive_interval(self) -> dict[str, Any]:
        """Drive one interval: the driver (:class:`Takeover`) watches every physics step, and whoever is
        in control drives; the observer sees every check and release."""
        world, takeover = self.world, self.takeover
        intervened = takeover.engaged
        direction = takeover.direction if intervened else None
        revealed: float | None = None
        driver_zones: set[Zone] = set()  # the zones the ego passed through with the driver in control
        min_gap_acc, speed_sum, interventions = math.inf, 0.0, 0
        for _ in range(self._physics_per_interval):
            gap = world.time_gap
            tick = takeover.tick(world.time, gap, self.np_random)
            if tick.intervention is not None:
                intervened, direction = True, tick.intervention
                interventions += 1
            if tick.revealed_gap is not None:
                revealed = tick.revealed_gap
            if takeover.in_control:
                driver_zones.add(world.zone)
                accel = _DRIVER_CONTROL.acceleration(
                    world.distance, world.ego_speed, world.lead_speed, takeover.release_at
                )
            else:
                accel = self.acc.acceleration(self.acc_env)
                min_gap_acc = min(min_gap_acc, gap)
            world.step(accel)
            speed_sum += world.ego_speed
            if world.collided:
                break
        return {
            "intervened": intervened,
            "direction": direction,
            "revealed_gap": revealed,
            "driver_zones": driver_zones,
            "collision": world.collided,
            "mean_speed": speed_sum / self._physics_per_interval,
            "min_gap_acc": min_gap_acc,
            "interventions": interventions,
        }

    # ------------------------------------------------------------------------------ run state
    def state_dict(self) -> dict[str, Any]:
        """What persists between episodes (the set gap, the belief, who drives), for an exact resume."""
        return {
            "set_gap": self.set_gap,
            "log_belief": self.belief.log_belief.copy(),
            "driver": asdict(self.driver.config),
            "episodes_with_driver": self._episodes_with_driver,
            "belief_detector": self.belief.detector_state(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.set_gap = float(state["set_gap"])
        self.belief.log_belief = np.asarray(state["log_belief"], np.float64).copy()
        if "driver" in state:  # saved before populations: the config's driver
            self._seat(load_drivers(dict(state["driver"])))
            self._episodes_with_driver = int(state["episodes_with_driver"])
            self.belief.load_detector_state(state["belief_detector"])

    # ------------------------------------------------------------------------------ views
    def observation(self) -> dict[str, np.ndarray]:
        obs = {
            "image": self._frame.copy(),
            "set_gap": np.array([self.set_gap], np.float32),
            "speed": np.array([self.world.ego_speed], np.float32),
        }
        if self.config.use_belief:
            summary = self.belief.summary()
            obs["belief"] = np.append(summary, np.float32(summary[0] - self.set_gap))
        return obs

    def _info(self, outcome: dict[str, Any] | None, terms: dict[str, float] | None = None) -> dict[str, Any]:
        outcome = outcome or {}
        intervened = bool(outcome.get("intervened", False))
        direction = outcome.get("direction")
        return {
            "set_gap": self.set_gap,
            "intervened": intervened,
            "direction": {None: None, 1: "brake", 2: "accelerate"}[direction],
            "revealed_gap": outcome.get("revealed_gap"),  # None: nobody handed back
            "success": not intervened,
            "collision": bool(outcome.get("collision", False)),
            "gap": self.world.time_gap,
            "zone": self.world.zone.label,
            "min_gap_acc": outcome.get("min_gap_acc", math.inf),
            "interventions": outcome.get("interventions", 0),
            "belief_mean": self.belief.mean,
            "belief_std": self.belief.std,
            "preferred_gap": self.driver.preferred_gap,  # the truth, for the oracle baseline and tests only
            "driver": self.driver.config.name,
            "changes_flagged": self.belief.changes,
            "reward_terms": terms or {},
        }
