"""The three kinds of run — ``acc``, ``acca``, ``gym`` — described once, for the builder, the trainer's
charts and the evaluation to ask (instead of each branching on the agent's name)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from dqn_btom.dqn import DQNAgent
from dqn_btom.envs import ACCAConfig, ACCAEnv, ACCConfig, ACCEnv
from dqn_btom.envs.acc_policies import ShieldedACC, perceiving
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.pipeline.evaluate import (
    Policy,
    acc_metrics,
    acca_metrics,
    lead_safety,
    moving_lead_tracking,
    set_gap_tracking,
    tracking_score,
)

EnvConfig = ACCConfig | ACCAConfig | None


@dataclass(frozen=True)
class EnvInputs:
    """What the groups built for the env: the world (weather, lead, camera), the experiment's episode
    keys, the agent's own keys and its ``agent.env`` overrides."""

    world: dict[str, Any]
    experiment: Mapping[str, Any]
    agent: Mapping[str, Any]
    overrides: dict[str, Any]
    driver: Any = None


def merged(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``override`` merged into ``base`` key by key, nested mappings recursively: an override such as
    ``agent.env.world.camera.height`` changes that key and keeps the world the groups built around it."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def _acc_mapping(inputs: EnvInputs) -> dict[str, Any]:
    exp = inputs.experiment
    return {"world": inputs.world, "max_steps": exp["max_steps"], "time_limit": exp["time_limit"]}


def _acc_config(inputs: EnvInputs) -> ACCConfig:
    base = {**_acc_mapping(inputs), "frame_stack": inputs.agent["frame_stack"]}
    return ACCConfig.from_mapping(merged(base, inputs.overrides))


def _acca_config(inputs: EnvInputs) -> ACCAConfig:
    exp, agent = inputs.experiment, inputs.agent
    base = {
        "acc": _acc_mapping(inputs),
        "driver": inputs.driver,
        "max_steps": exp["max_steps"],
        "initial_set_gap": exp["initial_set_gap"],
        "use_belief": agent["use_belief"],
        "acc_checkpoint": agent["acc_checkpoint"],
    }
    config = ACCAConfig.from_mapping(merged(base, inputs.overrides))
    ACCAEnv(config)  # fails now, in one line, on a missing or mismatched acc_checkpoint
    return config


def _acc_charts(steps: list[dict[str, Any]], info: dict[str, Any], env: Any) -> dict[str, float]:
    return {"charts/rms_gap_error": acc_metrics(steps, 1)["rms_gap_error"]}


def _acca_charts(steps: list[dict[str, Any]], info: dict[str, Any], env: Any) -> dict[str, float]:
    m = acca_metrics(steps, env.config.interval)
    return {
        "charts/success_rate": m["success_rate"],
        "charts/set_gap": m["mean_set_gap"],
        "charts/interventions": float(sum(i["interventions"] for i in steps)),
        "charts/belief_mean": float(info["belief_mean"]),
    }


def acc_driving(
    config: ACCConfig, act: Policy, episodes: int, seed: int, shielded: ShieldedACC | None = None
) -> dict[str, Any]:
    """Beyond the greedy episodes: how an ACC holds stepped set gaps behind the paper's lead and behind
    moving leads (``MOVING_LEADS``), and whether it collides behind braking leads (the learned ACC and
    the control ceiling alike); for a learned ACC, all again through its safety shield (``shielded``), as
    it drives inside the ACCA."""
    out = {
        "tracking": set_gap_tracking(config, act, seed=seed),
        "tracking_moving": moving_lead_tracking(config, act, seed=seed),
        "lead_safety": lead_safety(config, act, episodes=episodes, seed=seed),
    }
    if shielded is not None:  # a step per check of the shield, the Q-network deciding once per period
        checked = shielded.env_config(config)
        out["tracking_shielded"] = set_gap_tracking(checked, shielded, seed=seed)
        out["tracking_moving_shielded"] = moving_lead_tracking(checked, shielded, seed=seed)
        out["lead_safety_shielded"] = lead_safety(checked, shielded, episodes=episodes, seed=seed)
    return out


def _learned_acc_driving(
    config: ACCConfig, agent: DQNAgent, episodes: int, seed: int, checkpoints: Path
) -> dict[str, Any]:
    """:func:`acc_driving` of a trained ACC, through a shield reading the perception trained beside it
    in ``checkpoints`` (else its own affordance head, where it has one)."""
    greedy = lambda obs, _info: agent.act(obs, eval_mode=True)  # noqa: E731
    shield = ShieldConfig()  # the ACCA's (acca.acc_shield's default)
    sees, perception = perceiving(agent, checkpoints / "best.pt", config, shield.frames)
    shielded = None
    if ShieldedACC.fits(sees):
        shielded = ShieldedACC(sees, config, shield, None if perception is None else perception.error)
    return acc_driving(config, greedy, episodes, seed, shielded)


def _nothing(*_: Any) -> dict[str, Any]:
    return {}


@dataclass(frozen=True)
class Task:
    """One kind of run: how its env is built and what its evaluation and charts add."""

    name: str
    env_config: Callable[[EnvInputs], EnvConfig]
    make_env: Callable[[EnvConfig, Mapping[str, Any]], gym.Env]  # (env config, agent keys)
    charts: Callable[[list[dict[str, Any]], dict[str, Any], Any], dict[str, float]] = _nothing
    # (config, agent, episodes, seed, the run's checkpoints folder)
    evaluate_more: Callable[[Any, DQNAgent, int, int, Path], dict[str, Any]] = _nothing
    best_score: Callable[[Any, Policy], float] | None = None  # None: best.pt by the mean return
    camera: bool = True  # a camera frame in TensorBoard now and then
    headline: Callable[[dict[str, Any]], str] = lambda m: f"mean return {m['mean_return']:.2f}"


def _gym_env(_: EnvConfig, agent: Mapping[str, Any]) -> gym.Env:
    return gym.make(agent["env_id"])


def _no_env_config(inputs: EnvInputs) -> None:
    env_id = inputs.agent["env_id"]
    if not env_id or env_id not in gym.registry:
        raise ValueError(f"agent.env_id {env_id!r} is not a registered Gymnasium env")


def _acc_headline(metrics: dict[str, Any]) -> str:
    """The ACC run's line: its two evaluations, each named (the greedy episodes from random starts and
    the set-gap tracking drives), so a collision in either shows."""
    rows = metrics["tracking"]["rows"]
    collided = sum(bool(r["collision"]) for r in rows)
    return (
        f"greedy episodes: collisions {metrics['collision_rate']:.0%}; set-gap tracking: error "
        f"{metrics['tracking']['mean_error']:.2f} s, {collided} of {len(rows)} set gaps collided"
    )


TASKS = {
    "acc": Task(
        "acc",
        _acc_config,
        lambda config, _: ACCEnv(config),
        charts=_acc_charts,
        evaluate_more=_learned_acc_driving,
        best_score=tracking_score,  # best.pt: the weights that hold the validation set gaps best
        headline=_acc_headline,
    ),
    "acca": Task(
        "acca",
        _acca_config,
        lambda config, _: ACCAEnv(config),
        charts=_acca_charts,
        headline=lambda m: f"success {m['success_rate']:.0%}, set gap {m['mean_set_gap']:.2f} s",
    ),
    "gym": Task("gym", _no_env_config, _gym_env, camera=False),
}
