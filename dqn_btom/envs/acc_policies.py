"""The ACC that drives inside the ACCA env: the classical controller, or a trained DQN checkpoint."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom import presets
from dqn_btom.controllers import ConstantTimeGapController, DiscreteClassicalACC
from dqn_btom.envs.acc import BRAKE_LIGHT_TARGET, ACCConfig, ACCEnv
from dqn_btom.envs.acc_checkpoint import check_fits
from dqn_btom.envs.acc_shield import PerceivedDistanceShield, ShieldConfig
from dqn_btom.envs.shield_clock import CheckClock
from dqn_btom.envs.shield_perception import ShieldPerception, seen_in, with_view, without_view


class ContinuousClassicalACC:
    """The constant-time-gap controller, continuously (every physics step), on the true state."""

    def __init__(self, controller: ConstantTimeGapController | None = None) -> None:
        self.controller = controller or ConstantTimeGapController()

    def reset(self) -> None:
        pass

    def acceleration(self, acc_env: ACCEnv) -> float:
        w = acc_env.world
        return self.controller.acceleration(w.distance, w.ego_speed, w.lead_speed, acc_env.set_gap)


# The brake-light output, as a share of its target, read lit above LIT_ABOVE and dark below DARK_BELOW: a lead
# too far to show its lights reads about 0.73 in clear weather, 0.5-0.6 in wet (docs/notebook/learned_acc.md,
# "Where the shield's price comes from"), so a lit reading must clear that by a margin
LIT_ABOVE, DARK_BELOW = 0.85, 0.25


class PerceivingAgent:
    """An ACC's agent as its shield sees it: the Q-values its own, the distance and brake lights the
    shield's perception reads in the newest frame (dqn_btom/envs/shield_perception.py), written into the
    affordances' places, so every user of ``q_and_aux`` (a lockstep batch, the campaign) reads them."""

    aux_outputs = len(ACCEnv.AUX_TARGETS)
    _UNSURE = BRAKE_LIGHT_TARGET * (LIT_ABOVE + DARK_BELOW) / 2  # reads as neither lit nor dark
    _LIGHT_VALUES = {True: BRAKE_LIGHT_TARGET, False: 0.0, None: _UNSURE}

    def __init__(self, agent: Any, perception: ShieldPerception) -> None:
        self.agent, self.perception = agent, perception

    def q_and_aux(self, obs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        q_values, _ = self.agent.q_and_aux(without_view(obs))  # the agent's own fast path for one observation
        return q_values, self._affordances(*self.perception.read_observations([obs])[0])

    def q_and_aux_many(
        self, observations: Sequence[Mapping[str, Any]]
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        return list(zip(self.q_many(observations), self.aux_many(observations), strict=True))

    def q_many(self, observations: Sequence[Mapping[str, Any]]) -> list[np.ndarray]:
        """The Q-values alone, in one batched forward pass of the agent's network."""
        return [q for q, _ in self.agent.q_and_aux_many([without_view(obs) for obs in observations])]

    def aux_many(self, observations: Sequence[Mapping[str, Any]]) -> list[np.ndarray]:
        """What the perception reads alone, in the affordances' places (one batched forward pass)."""
        return [self._affordances(*seen) for seen in self.perception.read_observations(observations)]

    def _affordances(self, distance: float, lights: bool | None) -> np.ndarray:
        aux = np.zeros(self.aux_outputs)
        aux[ShieldedACC._DISTANCE] = distance / 50.0
        aux[ShieldedACC._LIGHTS] = self._LIGHT_VALUES[lights]
        return aux

    def act(self, obs: Mapping[str, Any], eval_mode: bool = True) -> int:
        return self.agent.act(without_view(obs), eval_mode=eval_mode)


def perceiving(
    agent: Any, checkpoint_path: str | Path, config: ACCConfig, frames: int = 1
) -> tuple[Any, ShieldPerception | None]:
    """What a shield on ``agent`` (the ACC of ``checkpoint_path``) reads through: a
    :class:`PerceivingAgent` on the perception trained in its run, reading ``frames`` frames at a time,
    checked against ``config``, or the agent itself (its affordance head) where the run has none; and
    that perception."""
    perception = ShieldPerception.beside(checkpoint_path, frames)
    if perception is None:
        if frames > 1:
            raise ValueError(
                f"acc_shield.frames={frames} needs the shield's own perception, and {checkpoint_path}'s run "
                "has none (experiment.perception_frames > 0 trains one)"
            )
        return agent, None
    perception.check_fits(config, f"beside {checkpoint_path}")
    return PerceivingAgent(agent, perception), perception


class ShieldedACC:
    """A trained ACC's greedy actions through :class:`PerceivedDistanceShield`, which reads the distance
    the DQN's own auxiliary head perceives in the frame (``ACCEnv.AUX_TARGETS``), never the true one.
    It is asked every ``check`` seconds (the shield's ``check_every``, dividing the decision period): on
    the ACC's decision grid the Q-network's ranking decides; in between the shield keeps the action held
    unless it became unsafe. It drives the env of :meth:`env_config` (one step per check). Called as
    ``policy(obs, info)`` (a rollout's policy) it reads the env's clock from ``info``, so each episode
    starts afresh."""

    _DISTANCE = ACCEnv.AUX_TARGETS.index("distance_50m")
    _LIGHTS = ACCEnv.AUX_TARGETS.index("brake_lights")

    @classmethod
    def fits(cls, agent: Any) -> bool:
        """Whether ``agent`` regresses ACC-v0's affordances, the perceived distance among them (an ACC
        trained before the brake-light affordance has all but that one)."""
        return getattr(agent, "aux_outputs", 0) in (cls._LIGHTS, len(ACCEnv.AUX_TARGETS))

    def __init__(
        self,
        agent: Any,
        config: ACCConfig,
        shield: ShieldConfig | None = None,
        error: Callable[[float], float] | None = None,
    ) -> None:
        """``error``: the measured error bound of the perception ``agent`` reads through (a
        :class:`PerceivingAgent`'s); the shield assumes the larger of it and ``shield``'s."""
        if not self.fits(agent):
            raise ValueError(
                "the ACC's shield reads the distance its auxiliary head perceives: this ACC has no "
                f"affordance head of {len(ACCEnv.AUX_TARGETS)} outputs (dqn.aux_weight > 0); "
                "acc_shield.enabled=false drives it unshielded"
            )
        self.agent = agent
        shield = shield or ShieldConfig()
        self.clock = CheckClock(config, shield)
        period = config.decision_period
        bound = shield.error if error is None else lambda d: max(shield.error(d), error(d))
        lag = (shield.frames - 1) / 2 * config.world.dynamics.dt  # the frames' middle instant, before now
        self.shield = PerceivedDistanceShield(config.accelerations, period, shield, self.check, bound, lag)
        self.frames = shield.frames

    @property
    def check(self) -> float:
        """Seconds between the shield's checks."""
        return self.clock.check

    @property
    def ticks(self) -> int:
        """The shield's checks per decision of the Q-network."""
        return self.clock.ticks

    def env_config(self, config: ACCConfig) -> ACCConfig:
        """``config`` (the ACC's own) with a step per check, its info carrying the frames the shield
        reads: the env this ACC drives through its shield."""
        return replace(self.clock.env_config(config), shield_frames=self.frames)

    def reset(self) -> None:
        self.shield.reset()
        self.clock.reset()

    def act(self, obs: Mapping[str, Any], time: float | None = None) -> int:
        """The shielded action; ``time`` (the world's clock) tells the shield of a gap in its control."""
        q_values, aux = self.agent.q_and_aux(obs)
        return self.decide(q_values, aux, float(obs["speed"][0]), time)

    def decide(self, q_values: np.ndarray, aux: np.ndarray, speed: float, time: float | None = None) -> int:
        """The shielded action from the agent's own Q-values and affordances (computed for many drives in
        one batch, say): the shield reads the distance and brake lights they perceive."""
        lights = self.brake_lights(aux)
        return self.decide_on(q_values, self.perceived_distance(aux), lights, speed, time)

    def decide_on(
        self, q_values: np.ndarray, distance: float, lights: bool | None, speed: float, time: float | None
    ) -> int:
        """The shielded action on a ``distance`` and brake ``lights`` however read (the true ones, for a
        ceiling). A check that is not one ``check`` after the last (a new episode, a driver who drove) is
        a decision of the Q-network."""
        held = self.keep_held(distance, lights, speed, time)
        return held if held is not None else self.rank(q_values)

    def keep_held(self, distance: float, lights: bool | None, speed: float, time: float | None) -> int | None:
        """A check's first half, before any Q-value: the action held where this check falls between the
        Q-network's decisions and that action is still safe (the check is then done); else None, and
        :meth:`rank` on this check's Q-values completes it. A campaign asks the Q-network only then."""
        between = not self.clock.tick(time)
        self.shield.observe(distance, speed, time, lights)
        return self.clock.hold(self.clock.held) if between and self.shield.keeps(self.clock.held) else None

    def rank(self, q_values: np.ndarray) -> int:
        """The check :meth:`keep_held` left open, on its Q-values: the best-ranked safe action."""
        ranking = self.clock.held_first(np.asarray(q_values, dtype=np.float64))
        return self.clock.hold(self.shield.pick(ranking))

    @classmethod
    def perceived_distance(cls, aux: np.ndarray) -> float:
        """The distance (m) the affordance head reads in the frame: its target is distance / 50 m."""
        return float(aux[cls._DISTANCE]) * 50.0

    @classmethod
    def brake_lights(cls, aux: np.ndarray) -> bool | None:
        """Whether the affordance head sees the lead's brake lights lit (True), surely dark (False), or
        cannot tell (None: between ``DARK_BELOW`` and ``LIT_ABOVE`` of ``BRAKE_LIGHT_TARGET``, as the
        image of a far lead reads). An ACC trained before that output always may see them lit (True)."""
        if len(aux) <= cls._LIGHTS:
            return True
        reading = float(aux[cls._LIGHTS]) / BRAKE_LIGHT_TARGET
        return True if reading > LIT_ABOVE else False if reading < DARK_BELOW else None

    def __call__(self, obs: Mapping[str, Any], info: Mapping[str, Any]) -> int:
        return self.act(seen_in(obs, info), float(info["time"]))  # the env of :meth:`env_config`


class RuledClassicalACC:
    """The true-state classical controller on the ACC's discrete actions (``DiscreteClassicalACC``, once
    per decision period) through the shield's rule, checked as a learned ACC's is, fed the true distance
    and brake lights: what the rule itself costs a controller that perceives perfectly — the ceiling of a
    learned ACC through its shield. Drives the env of :meth:`env_config` (a step per check) as
    ``policy(obs, info)``; the rule starts afresh with each drive's clock."""

    def __init__(self, config: ACCConfig, shield: ShieldConfig | None = None) -> None:
        shield = shield or ShieldConfig()
        period = config.decision_period
        self.clock = CheckClock(config, shield)
        self.classical = DiscreteClassicalACC(config.accelerations, period=period)
        self.shield = PerceivedDistanceShield(config.accelerations, period, shield, self.clock.check)
        self._accelerations = np.asarray(config.accelerations, dtype=np.float64)
        self._wanted = 0

    def env_config(self, config: ACCConfig) -> ACCConfig:
        return self.clock.env_config(config)

    def __call__(self, obs: Mapping[str, Any], info: Mapping[str, Any]) -> int:
        speed, time = float(obs["speed"][0]), float(info["time"])
        if self.clock.tick(time):
            self._wanted = self.classical.act(obs, info)
        # the rule keeps the controller's action when it is safe, else the safe one nearest to it
        ranking = self.clock.held_first(-np.abs(self._accelerations - self._accelerations[self._wanted]))
        lights = bool(info["lead_braking"])
        return self.clock.hold(self.shield.choose(ranking, info["distance"], speed, time, lights))


class LearnedACC:
    """A trained ACC: greedy actions of a DQN checkpoint, one per ACC decision period, on its pixels,
    through its safety shield unless ``shield.enabled`` is false."""

    def __init__(
        self,
        checkpoint_path: str,
        acc_env: ACCEnv,
        gap_range: tuple[float, float] | None = None,
        shield: ShieldConfig | None = None,
    ) -> None:
        from dqn_btom.dqn import DQNAgent, DQNConfig, NetworkConfig, checkpoint

        state = checkpoint.load(checkpoint_path, required=("agent",))
        check_fits(state.get("env_config"), acc_env.config, gap_range, checkpoint_path)
        saved = dict(state["agent"]["config"])
        saved["network"] = presets.build(NetworkConfig, saved["network"], "acc_checkpoint.network")
        config = presets.build(DQNConfig, saved, "acc_checkpoint")
        self.agent = DQNAgent(
            acc_env.observation_space,
            acc_env.action_space,
            config,
            total_timesteps=1,
            aux_outputs=int(state["agent"].get("aux_outputs", 0)),
        )
        try:
            self.agent.load_policy(state["agent"])
        except RuntimeError as error:
            first = str(error).splitlines()[1].strip() if len(str(error).splitlines()) > 1 else str(error)
            raise ValueError(
                f"acc_checkpoint {checkpoint_path} does not fit this ACC env ({first})"
            ) from None
        shield = shield or ShieldConfig()
        # the shield reads the perception trained in the ACC's run where there is one, else the ACC's head
        self.sees, self.perception = self.agent, None  # what the shield reads through
        if shield.enabled:
            seen = perceiving(self.agent, checkpoint_path, acc_env.config, shield.frames)
            self.sees, self.perception = seen
            acc_env.world.remember(shield.frames - 1)  # the frames before each decision, for the shield
        self.shielded = (
            ShieldedACC(self.sees, acc_env.config, shield, self.error_bound) if shield.enabled else None
        )
        # the ACC acts once per decision period, through its shield once per check (ShieldedACC), a frame
        # captured at each check: a frame-stacked ACC's stack then skips the checks between its frames
        every = acc_env.config.decision_period if self.shielded is None else self.shielded.check
        if self.shielded is not None and acc_env.config.frame_stack > 1:
            acc_env.restack(self.shielded.ticks)
        self._period = round(every / acc_env.config.world.dynamics.dt)
        self._accelerations = acc_env.config.accelerations
        self._steps, self._accel, self._time = 0, 0.0, None
        self._dt = acc_env.config.world.dynamics.dt
        self._decider: Any = self.agent

    @property
    def error_bound(self) -> Callable[[float], float] | None:
        """The measured error bound of the shield's own perception (None: it reads the ACC's head)."""
        return None if self.perception is None else self.perception.error

    def decide_through(self, perception: Any) -> None:
        """Take decisions through ``perception`` — an object with the agent's ``q_and_aux`` and greedy
        ``act``, e.g. a ``LockstepPerception`` batching many envs' decisions of :attr:`sees` — not the
        agent alone."""
        self._decider = perception
        if self.shielded is not None:
            self.shielded.agent = perception

    def reset(self) -> None:
        self._steps, self._time = 0, None
        if self.shielded is not None:
            self.shielded.reset()

    def acceleration(self, acc_env: ACCEnv) -> float:
        """The acceleration for this physics step. Called only while the ACC is in control: after a gap in
        the world's clock (a driver drove) it decides at once on a fresh frame stack, rather than hold
        what it chose before the takeover until its decision grid comes round."""
        time = acc_env.world.time
        handed_back = self._time is not None and abs(time - self._time - self._dt) > 1e-6
        self._time = time
        if handed_back:
            self._steps = 0
        if self._steps % self._period == 0:
            acc_env.capture_frame()
            if handed_back:
                acc_env.restart_stack()
            obs = acc_env.observation()
            if self.shielded is None:
                action = self._decider.act(obs, eval_mode=True)
            else:
                obs = with_view(obs, acc_env, self.shielded.frames)
                action = self.shielded.act(obs, acc_env.world.time)
            self._accel = self._accelerations[action]
        self._steps += 1
        return self._accel
