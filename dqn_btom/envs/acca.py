"""``dqn_btom/ACCA-v0``: suggest time-gap changes that suit the driver, learning from their interventions.

One step is one decision interval (``interval`` seconds of driving). The assistant's action changes the
ACC's set gap by +0.2 s, -0.2 s or keeps it; with ``set_to`` (beyond the paper) a fourth action sets it
at once to the legal gap nearest the belief's mean. The env clips the result to [gap_floor, gap_max],
so no policy can leave the safe range (the shield, with the task's config, is in
dqn_btom/envs/acca_config.py). Then the ACC drives — the classical controller, or a trained ACC
checkpoint — while the simulated driver watches: every ``check_interval`` they may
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

from dqn_btom.controllers import DECREASE, INCREASE, KEEP, SET
from dqn_btom.drivers import DriverConfig, DriverModel
from dqn_btom.drivers.belief import BeliefFilter, InversePlanner
from dqn_btom.drivers.person import Person, PersonConfig
from dqn_btom.drivers.population import DriverPopulation, load_drivers
from dqn_btom.drivers.takeover import AtTheWheel, Takeover, Tick
from dqn_btom.envs.acc import ACCEnv
from dqn_btom.envs.acc_policies import ContinuousClassicalACC, LearnedACC
from dqn_btom.envs.acca_config import SET_TARGETS, ACCAConfig, shielded_set_gap
from dqn_btom.world import Zone

__all__ = ["DECREASE", "INCREASE", "KEEP", "SET", "SET_TARGETS", "ACCAConfig", "ACCAEnv", "shielded_set_gap"]


@dataclass
class _Interval:
    """What one decision interval has seen so far, physics step by physics step."""

    intervened: bool
    direction: int | None
    revealed: float | None = None
    driver_zones: set[Zone] = field(default_factory=set)  # passed with the driver in control
    min_gap_acc: float = math.inf
    speed_sum: float = 0.0
    interventions: int = 0
    to_flag: int | None = None  # the interventions up to the step a change was first flagged
    ticks: int = 0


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
            else ContinuousClassicalACC()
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
        # the paper's three suggestions, and SET beside them unless it takes keep's place (or is off)
        with_set = config.set_to != "none" and config.keep_action
        self.action_space = spaces.Discrete(SET + 1 if with_set else KEEP + 1)
        self._physics_per_interval = round(config.interval / config.acc.world.dynamics.dt)
        self._frame = np.zeros((cam.height, cam.width, 3), np.uint8)
        self._episodes_with_driver = 0
        self._new_run()

    def _seat(self, driver: DriverConfig) -> None:
        """``driver`` takes the wheel (told to the car or not: the observer and the belief are kept)."""
        self.driver = DriverModel(driver, self.world.weather)
        self.takeover: AtTheWheel = Takeover(self.driver, self.observer)
        self.person: Person | None = None

    def seat_person(self, config: PersonConfig) -> Person:
        """A person takes the wheel, their keys the driver's inputs (dqn_btom/drivers/person.py): the same
        observer, belief and shield; until the next ``reset(seed=...)``, which seats the config's driver."""
        if self.config.set_to == "truth":
            raise ValueError("acca.set_to=truth needs the driver's true preference: a person's is unknown")
        self.person = Person(config, self.observer)
        self.person.reset(self.world.time)
        self.takeover = self.person
        return self.person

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
            and self.person is None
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
        self.begin_interval(action)
        while not self.interval_over:
            self.advance()
        return self.end_interval()

    def begin_interval(self, action: int) -> None:
        """The assistant's ``action`` changes the set gap; then :meth:`advance` drives the interval one
        physics step at a time (what :meth:`step` does at once; a live drive paces it by the clock)."""
        c = self.config
        if not self.action_space.contains(action):
            names = {INCREASE: f"+{c.gap_step} s", DECREASE: f"-{c.gap_step} s", KEEP: "keep"}
            names[SET] = f"set to the {c.set_to}"
            if not c.keep_action:
                names[KEEP] = names.pop(SET)
            labels = [f"{number} ({what})" for number, what in sorted(names.items())]
            raise ValueError(f"action must be {', '.join(labels[: self.action_space.n])}, got {action!r}")
        action = SET if action == KEEP and not c.keep_action else int(action)
        target = math.nan
        if action == SET:  # the belief at the end of the last interval: what the observation showed
            target = self.driver.preferred_gap if c.set_to == "truth" else self.belief.mean
        self.set_gap = shielded_set_gap(self.set_gap, action, c, target)
        self.acc_env.change_set_gap(self.set_gap)
        self.belief.predict()
        self._interval = _Interval(self.takeover.engaged, self.takeover.direction)

    @property
    def interval_over(self) -> bool:
        run = self._interval
        return run.ticks >= self._physics_per_interval or self.world.collided

    def advance(self) -> Tick:
        """One physics step of the interval: the driver (:class:`Takeover` or a person) watches, and
        whoever is in control drives; the observer sees every check and release."""
        world, takeover, run = self.world, self.takeover, self._interval
        gap = world.time_gap
        tick = takeover.tick(world.time, gap, self.np_random)
        if tick.intervention is not None:
            run.intervened, run.direction = True, tick.intervention
            run.interventions += 1
        if tick.revealed_gap is not None:
            run.revealed = tick.revealed_gap
        if tick.flagged and run.to_flag is None:
            run.to_flag = run.interventions
        if takeover.in_control:
            run.driver_zones.add(world.zone)
            accel = takeover.acceleration(world.distance, world.ego_speed, world.lead_speed)
        else:
            accel = self.acc.acceleration(self.acc_env)
            run.min_gap_acc = min(run.min_gap_acc, gap)
        world.step(accel)
        run.speed_sum += world.ego_speed
        run.ticks += 1
        return tick

    def end_interval(self):
        """The interval's observation, reward (eq. 4's terms), termination and info, as :meth:`step`."""
        c, run = self.config, self._interval
        outcome = {
            "intervened": run.intervened,
            "direction": run.direction if run.intervened else None,
            "revealed_gap": run.revealed,
            "driver_zones": run.driver_zones,
            "collision": self.world.collided,
            "mean_speed": run.speed_sum / self._physics_per_interval,
            "min_gap_acc": run.min_gap_acc,
            "interventions": run.interventions,
            "interventions_to_flag": run.interventions if run.to_flag is None else run.to_flag,
        }
        self._steps += 1
        self.world.render(self.np_random, out=self._frame)
        terms = c.reward.interval_terms(outcome, self.set_gap, self.world.time_gap)
        terminated = outcome["collision"]
        truncated = not terminated and self._steps >= c.max_steps
        reward = float(sum(terms.values()))
        return self.observation(), reward, terminated, truncated, self._info(outcome, terms)

    def render(self) -> np.ndarray | None:
        return self._frame.copy() if self.render_mode == "rgb_array" else None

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
            # those up to the first change flagged in the interval (all of them where none was)
            "interventions_to_flag": outcome.get("interventions_to_flag", 0),
            "belief_mean": self.belief.mean,
            "belief_std": self.belief.std,
            # the truth, for the oracle baseline and tests only (a person's: unknown, NaN)
            "preferred_gap": self.driver.preferred_gap if self.person is None else math.nan,
            "driver": self.driver.config.name if self.person is None else "person",
            "changes_flagged": self.belief.changes,
            "reward_terms": terms or {},
        }
