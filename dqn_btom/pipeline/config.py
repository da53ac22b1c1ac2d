"""The one builder: a composed Hydra config (typed by ``dqn_btom/pipeline/schema.py``) becomes the
package's validated dataclasses (envs, learner, training loop).

Hydra has checked every key's name and type; the builder adds the checks a type cannot say (ranges,
finiteness, keys for another task) through the same strict constructors the presets use, so every error
is one line. :func:`build_plan` has no side effects: an entry point validates everything before it
writes anything.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
from hydra import compose, initialize_config_module
from omegaconf import DictConfig, OmegaConf

from dqn_btom import presets
from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig
from dqn_btom.dqn.precision import for_training
from dqn_btom.drivers.population import load_drivers
from dqn_btom.envs import ACCAConfig, ACCConfig
from dqn_btom.pipeline.evaluate import SEEDS
from dqn_btom.pipeline.perception import PerceptionConfig
from dqn_btom.pipeline.schema import AGENTS, TASK_KEYS, settable
from dqn_btom.pipeline.tasks import TASKS, EnvInputs, Task
from dqn_btom.world import load_lead_profile, load_weather


@dataclass(frozen=True)
class Plan:
    """What one run needs, validated: its task, how to make its env, the learner and the loop."""

    task: Task
    make_env: Callable[[], gym.Env]
    env_config: ACCConfig | ACCAConfig | None
    dqn: DQNConfig
    train: TrainConfig
    frame_every: int
    perception: PerceptionConfig | None = None  # the ACC's: its shield's own perception

    @property
    def agent(self) -> str:
        return self.task.name


def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node


def _named(group: str, node: Any, choices: dict[str, str]) -> dict[str, Any]:
    """A group's option as a mapping with its name (the option chosen), only the keys that were set."""
    return {"name": choices.get(group, group), **settable(_plain(node))}


def _check_values(cfg: DictConfig) -> None:
    """What the schema's types cannot say: the agent's name, keys of another task, counts, finiteness."""
    agent, exp = cfg.agent, cfg.experiment
    if agent.name not in AGENTS:
        raise ValueError(f"agent.name must be one of {', '.join(AGENTS)}, got {agent.name!r}")
    for key, (task, default) in TASK_KEYS.items():
        if agent.name != task and agent.get(key, default) != default:
            raise ValueError(f"agent.{key} applies to agent={task} only, not to agent={agent.name}")
    if exp.episodes < 1 or exp.max_steps < 1 or exp.eval_episodes < 1 or exp.frame_every < 1:
        raise ValueError("experiment.episodes, max_steps, eval_episodes and frame_every must be >= 1")
    for key, value in presets.non_finite(resolved(cfg)):  # also the keys this task does not read
        raise ValueError(f"{key} must be a finite number, got {value}")


def _learner(cfg: DictConfig) -> tuple[DQNConfig, TrainConfig]:
    agent, exp = cfg.agent, cfg.experiment
    network = presets.build(NetworkConfig, {**_plain(cfg.backbone), "head": _plain(agent.head)}, "backbone")
    dqn_keys = {"learning_starts": exp.learning_starts, "buffer_size": exp.buffer_size, **_plain(agent.dqn)}
    dqn = replace(presets.build(DQNConfig, dqn_keys, "agent.dqn"), network=network)
    for_training(dqn.precision)  # explicit bfloat16 where it is only emulated: one line
    total = exp.total_timesteps or exp.episodes * exp.max_steps
    train = TrainConfig(
        total_timesteps=total,
        seed=cfg.seed,
        threads=cfg.threads,
        frame_stack=agent.frame_stack,  # 1 but for the ACC: no other task may set it
        eval_episodes=exp.eval_episodes,
        eval_interval=exp.eval_interval,
        eval_seed_offset=SEEDS.checkpoint_choice,
        final_evaluation=exp.eval_interval > 0,  # else train.py's evaluation of the final weights is the one
        checkpoint_interval=exp.checkpoint_interval,
        log_interval=max(1, min(100, total // 20)),
        progress=cfg.progress,
    )
    return dqn, train


def _env_inputs(cfg: DictConfig, choices: dict[str, str]) -> EnvInputs:
    """The world the weather, lead and camera-size keys built, and the keys the env reads besides."""
    weather, lead = _named("weather", cfg.weather, choices), _named("lead", cfg.lead, choices)
    load_weather(weather)  # validated even where unused (a Gym run), in one line each
    load_lead_profile(lead)
    driver = load_drivers(_named("driver", cfg.driver, choices))
    world: dict[str, Any] = {"weather": weather, "lead": lead}
    if cfg.camera_size is not None:
        if len(cfg.camera_size) != 2:
            raise ValueError(f"camera_size must be [height, width], got {list(cfg.camera_size)}")
        world["camera"] = {"height": cfg.camera_size[0], "width": cfg.camera_size[1]}
    agent = {k: v for k, v in _plain(cfg.agent).items() if k != "env"}
    overrides = settable(_plain(cfg.agent.env))
    return EnvInputs(world, _plain(cfg.experiment), agent, overrides, driver)


def build_plan(cfg: DictConfig, choices: dict[str, str]) -> Plan:
    """Turn a composed config into validated dataclasses; raises ValueError/TypeError in one line."""
    _check_values(cfg)
    dqn, train = _learner(cfg)
    task = TASKS[cfg.agent.name]
    inputs = _env_inputs(cfg, choices)
    env_config = task.env_config(inputs)
    agent_keys = inputs.agent
    perception = None
    if task.name == "acc" and cfg.experiment.perception_frames:
        exp = cfg.experiment
        perception = PerceptionConfig(exp.perception_frames, exp.perception_frames, exp.perception_epochs)
    return Plan(
        task,
        lambda: task.make_env(env_config, agent_keys),
        env_config,
        dqn,
        train,
        cfg.experiment.frame_every,
        perception,
    )


def compose_config(overrides: Sequence[str]) -> DictConfig:
    """The package's config composed with ``overrides`` outside a Hydra app (Hydra's node included)."""
    with initialize_config_module("dqn_btom.conf", version_base="1.3"):
        return compose("config", overrides=list(overrides), return_hydra_config=True)


def compose_plan(overrides: Sequence[str]) -> tuple[DictConfig, Plan]:
    """Compose the package's config with ``overrides`` outside a Hydra app, and build its plan."""
    cfg = compose_config(overrides)
    return cfg, build_plan(cfg, dict(cfg.hydra.runtime.choices))


def resolved(cfg: DictConfig) -> dict[str, Any]:
    """A composed config as plain data, without Hydra's own node (which resolves only inside an app)."""
    data = OmegaConf.to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]), resolve=True)
    if isinstance(data.get("agent"), dict):  # only the keys that were set: the run key's shape
        data["agent"]["env"] = settable(data["agent"].get("env"))
    if isinstance(data.get("lead"), dict):
        data["lead"] = settable(data["lead"])
    return data
