"""Hydra configuration: the schema in Hydra's ConfigStore, and the one place a composed config becomes the
package's validated dataclasses (envs, learner, training loop).

Hydra types the root, the agent, the experiment and the backbone against the schema below; the
weather, lead and driver groups go through the same strict builders as their presets (unknown keys,
wrong types and out-of-range values fail in one line). :func:`build_plan` has no side effects, so an
entry point can validate everything before it writes anything.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from dqn_btom import presets
from dqn_btom.dqn import DQNConfig, HeadConfig, NetworkConfig, TrainConfig
from dqn_btom.drivers import DriverConfig, load_driver
from dqn_btom.envs import ACCAConfig, ACCAEnv, ACCConfig, ACCEnv
from dqn_btom.world import Weather, load_lead_profile, load_weather

AGENTS = ("acc", "acca", "gym")


def _schema_of(cls: type, name: str, exclude: tuple[str, ...] = ()) -> type:
    """A mutable twin of one of the package's frozen config dataclasses, for Hydra to type-check against:
    the same fields, types and defaults, so the schema can never drift from the code."""
    hints = typing.get_type_hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        if f.name in exclude:
            continue
        default = {"default": f.default} if f.default is not dataclasses.MISSING else {}
        if f.default_factory is not dataclasses.MISSING:
            default = {"default_factory": f.default_factory}
        specs.append((f.name, hints[f.name], field(**default) if default else field()))
    schema = dataclasses.make_dataclass(name, specs)
    schema.__module__ = __name__  # picklable by name, so joblib's workers find it
    return schema


# the network comes from the backbone group; learning_starts and buffer_size from the experiment
DQNSchema = _schema_of(DQNConfig, "DQNSchema", exclude=("network", "learning_starts", "buffer_size"))
BackboneSchema = _schema_of(NetworkConfig, "BackboneSchema", exclude=("head",))  # the head: the agent's
HeadSchema = _schema_of(HeadConfig, "HeadSchema")
WeatherSchema = _schema_of(Weather, "WeatherSchema", exclude=("name",))  # the name is the option chosen
DriverSchema = _schema_of(DriverConfig, "DriverSchema", exclude=("name",))


@dataclass
class AgentSchema:
    name: str = "acc"
    frame_stack: int = 1
    env_id: str | None = None  # gym only
    acc_checkpoint: str | None = None  # acca only: a trained ACC; null = the classical ACC
    use_belief: bool = False  # acca only
    env: dict[str, Any] = field(default_factory=dict)  # extra ACCConfig / ACCAConfig keys
    dqn: DQNSchema = field(default_factory=DQNSchema)  # type: ignore[valid-type]  (network: the backbone)
    head: HeadSchema = field(default_factory=HeadSchema)  # type: ignore[valid-type]


@dataclass
class ExperimentSchema:
    name: str = "paper"
    episodes: int = 100
    total_timesteps: int | None = None  # default: episodes * max_steps
    max_steps: int = 15
    time_limit: float = 30.0
    initial_set_gap: float = 5.0
    learning_starts: int = 200
    buffer_size: int = 10_000
    eval_episodes: int = 10
    eval_interval: int = 0  # env steps between evaluations that may replace best.pt; 0: only at the end
    checkpoint_interval: int = 300
    frame_every: int = 10  # episodes between camera frames in TensorBoard


@dataclass
class RootSchema:
    agent: AgentSchema = field(default_factory=AgentSchema)
    experiment: ExperimentSchema = field(default_factory=ExperimentSchema)
    backbone: BackboneSchema = field(default_factory=BackboneSchema)  # type: ignore[valid-type]
    weather: WeatherSchema | None = None  # type: ignore[valid-type]
    lead: Any = None  # LeadProfile's schedule (pairs) is beyond OmegaConf's types: checked by build_plan
    driver: DriverSchema | None = None  # type: ignore[valid-type]
    camera_size: list[int] | None = None
    seed: int = 0
    progress: bool = True
    resume: bool = False
    reuse: bool = False
    threads: int = 2
    checkpoint: str | None = None
    episodes: int = 20


ConfigStore.instance().store(name="schema", node=RootSchema)


@dataclass(frozen=True)
class Plan:
    """What one run needs, validated: how to make its env, the learner and the loop."""

    agent: str
    make_env: Callable[[], gym.Env]
    env_config: ACCConfig | ACCAConfig | None
    dqn: DQNConfig
    train: TrainConfig
    frame_every: int


def _named(group: str, node: Any, choices: dict[str, str]) -> dict[str, Any]:
    mapping = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else dict(node or {})
    return {"name": choices.get(group, group), **mapping}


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


def build_plan(cfg: DictConfig, choices: dict[str, str]) -> Plan:
    """Turn a composed config into validated dataclasses; raises ValueError/TypeError in one line."""
    agent, exp = cfg.agent, cfg.experiment
    if agent.name not in AGENTS:
        raise ValueError(f"agent.name must be one of {', '.join(AGENTS)}, got {agent.name!r}")
    if exp.episodes < 1 or exp.max_steps < 1 or exp.eval_episodes < 1 or exp.frame_every < 1:
        raise ValueError("experiment.episodes, max_steps, eval_episodes and frame_every must be >= 1")
    network = presets.build(
        NetworkConfig,
        {**OmegaConf.to_container(cfg.backbone, resolve=True), "head": OmegaConf.to_container(agent.head)},
        "backbone",
    )
    dqn_keys = {"learning_starts": exp.learning_starts, "buffer_size": exp.buffer_size}
    dqn_keys.update(OmegaConf.to_container(agent.dqn, resolve=True))
    dqn = replace(presets.build(DQNConfig, dqn_keys, "agent.dqn"), network=network)
    total = exp.total_timesteps or exp.episodes * exp.max_steps
    train = TrainConfig(
        total_timesteps=total,
        seed=cfg.seed,
        threads=cfg.threads,
        frame_stack=agent.frame_stack if agent.name == "acc" else 1,
        eval_episodes=exp.eval_episodes,
        eval_interval=exp.eval_interval,
        checkpoint_interval=exp.checkpoint_interval,
        log_interval=max(1, min(100, total // 20)),
        progress=cfg.progress,
    )
    driver = load_driver(_named("driver", cfg.driver, choices))  # checked even where unused
    env_config: ACCConfig | ACCAConfig | None = None
    if agent.name == "gym":
        env_id = agent.env_id
        if not env_id or env_id not in gym.registry:
            raise ValueError(f"agent.env_id {env_id!r} is not a registered Gymnasium env")
        make_env: Callable[[], gym.Env] = lambda: gym.make(env_id)  # noqa: E731
    else:
        weather = _named("weather", cfg.weather, choices)
        lead = _named("lead", cfg.lead, choices)
        load_weather(weather)  # validate now, in one line each
        load_lead_profile(lead)
        world: dict[str, Any] = {"weather": weather, "lead": lead}
        if cfg.camera_size is not None:
            if len(cfg.camera_size) != 2:
                raise ValueError(f"camera_size must be [height, width], got {list(cfg.camera_size)}")
            world["camera"] = {"height": cfg.camera_size[0], "width": cfg.camera_size[1]}
        acc = {"world": world, "max_steps": exp.max_steps, "time_limit": exp.time_limit}
        extra = OmegaConf.to_container(agent.env, resolve=True)
        if agent.name == "acc":
            env_config = ACCConfig.from_mapping(merged({**acc, "frame_stack": agent.frame_stack}, extra))
            make_env = lambda: ACCEnv(env_config)  # noqa: E731
        else:
            acca = {
                "acc": acc,
                "driver": driver,
                "max_steps": exp.max_steps,
                "initial_set_gap": exp.initial_set_gap,
                "use_belief": agent.use_belief,
                "acc_checkpoint": agent.acc_checkpoint,
            }
            env_config = ACCAConfig.from_mapping(merged(acca, extra))
            ACCAEnv(env_config)  # fails now on a missing or mismatched acc_checkpoint
            make_env = lambda: ACCAEnv(env_config)  # noqa: E731
    return Plan(agent.name, make_env, env_config, dqn, train, exp.frame_every)


def compose_plan(overrides: Sequence[str]) -> tuple[DictConfig, Plan]:
    """Compose the package's config with ``overrides`` outside a Hydra app, and build its plan."""
    with initialize_config_module("dqn_btom.conf", version_base="1.3"):
        cfg = compose("config", overrides=list(overrides), return_hydra_config=True)
    return cfg, build_plan(cfg, dict(cfg.hydra.runtime.choices))


def resolved(cfg: DictConfig) -> dict[str, Any]:
    """A composed config as plain data, without Hydra's own node (which resolves only inside an app)."""
    return OmegaConf.to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]), resolve=True)
