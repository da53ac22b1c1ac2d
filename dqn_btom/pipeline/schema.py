"""The Hydra schema: every key a user can set, typed from the package's own config dataclasses.

Hydra types the root, the agent (each task's option with its own ``env`` schema), the experiment, the
backbone, the weather and the driver against the classes below, so a misspelt key or a wrong type fails
while the config is composed; :func:`unknown_key_hint` turns such a failure into one line that names the
nearest valid key, or the task or group the key belongs to.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from dqn_btom.dqn import DQNConfig, HeadConfig, NetworkConfig
from dqn_btom.drivers import DriverConfig
from dqn_btom.drivers.population import DriverPopulation
from dqn_btom.envs import ACCAConfig, ACCConfig
from dqn_btom.world import LeadProfile, Weather

AGENTS = ("acc", "acca", "gym")


def _hydra_type(hint: Any) -> Any:
    """The nearest type OmegaConf can check: unions of several types and tuples of tuples (a lead's
    schedule) become Any, and the builder checks them."""
    if typing.get_origin(hint) is tuple and any(typing.get_origin(a) is tuple for a in typing.get_args(hint)):
        return Any
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(options) == 1 and not dataclasses.is_dataclass(options[0]):
            return typing.Optional[options[0]]  # noqa: UP045  (OmegaConf reads typing.Optional)
        return Any
    return hint


def _twin(cls: type, name: str, exclude: frozenset[str] = frozenset(), unset: bool = False) -> type:
    """A mutable twin of one of the package's frozen config dataclasses, for Hydra to type-check against:
    the same fields and types (as near as OmegaConf can check them), so the schema cannot drift from the
    code. Defaults are the code's; with ``unset`` every value is MISSING until an override sets it and
    nested configs are nested twins, so the builder merges exactly the keys a user named into what the
    groups built (no ``+`` needed). ``exclude``: dotted keys set elsewhere (the option's name, the groups)."""
    hints = typing.get_type_hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        if f.name in exclude:
            continue
        hint = hints[f.name]
        if unset and dataclasses.is_dataclass(hint):
            inner = frozenset(k.split(".", 1)[1] for k in exclude if k.startswith(f"{f.name}."))
            nested = _twin(hint, f"{name}_{f.name}", inner, unset)
            specs.append((f.name, nested, field(default_factory=nested)))
        elif unset:
            specs.append((f.name, _hydra_type(hint), field(default=MISSING)))
        elif f.default_factory is not dataclasses.MISSING:
            specs.append((f.name, hint, field(default_factory=f.default_factory)))
        else:
            specs.append((f.name, hint, field(default=f.default)))
    schema = dataclasses.make_dataclass(name, specs)
    schema.__module__ = __name__  # picklable by name, so joblib's workers find it
    globals()[name] = schema
    return schema


def settable(node: Any) -> dict[str, Any]:
    """The keys of an override schema that were set, as plain data (MISSING keys, empty groups left out)."""
    out = {}
    for key, value in (node or {}).items():
        if isinstance(value, Mapping):
            value = settable(value)
            if not value:
                continue
        elif value == MISSING:
            continue
        out[key] = value
    return out


# the network comes from the backbone group; learning_starts and buffer_size from the experiment
DQNSchema = _twin(DQNConfig, "DQNSchema", frozenset({"network", "learning_starts", "buffer_size"}))
BackboneSchema = _twin(NetworkConfig, "BackboneSchema", frozenset({"head"}))  # the head: the agent's
HeadSchema = _twin(HeadConfig, "HeadSchema")
NAME = frozenset({"name"})  # a preset's name is the option chosen
WeatherSchema = _twin(Weather, "WeatherSchema", NAME)
PopulationSchema = _twin(DriverPopulation, "PopulationSchema", frozenset({"base"}))  # base: the driver's keys
# a driver option: one driver's keys, or (with ``population``) a population whose base driver they are
DriverSchema = dataclasses.make_dataclass(
    "DriverSchema",
    [("population", typing.Optional[PopulationSchema], field(default=None))],  # noqa: UP045
    bases=(_twin(DriverConfig, "DriverFields", NAME),),
)
DriverSchema.__module__ = __name__
LeadSchema = _twin(LeadProfile, "LeadSchema", NAME, unset=True)  # only a preset's own keys reach a run key
# the keys left untyped, and why (the schema test holds the list to this)
UNTYPED = {"lead.schedule": "(time, speed) pairs: OmegaConf types no tuple of tuples; the builder checks it"}
# agent.env: the weather, lead and driver groups set theirs; the ACCA's ACC checkpoint and belief input
# are agent keys (agent.acc_checkpoint, agent.use_belief)
_FROM_GROUPS = frozenset({"world.weather", "world.lead"})
ACCEnvSchema = _twin(ACCConfig, "ACCEnvSchema", _FROM_GROUPS, unset=True)
_ACCA_ELSEWHERE = frozenset({"driver", "acc_checkpoint", "use_belief"} | {f"acc.{k}" for k in _FROM_GROUPS})
ACCAEnvSchema = _twin(ACCAConfig, "ACCAEnvSchema", _ACCA_ELSEWHERE, unset=True)
GymEnvSchema = dataclasses.make_dataclass("GymEnvSchema", [])  # a Gym env takes no agent.env keys


@dataclass
class AgentSchema:
    """What every agent option has. Each option types ``env`` with its task's schema (below); a key that
    belongs to another task keeps its default here and is refused by the builder if set."""

    name: str = "acc"
    frame_stack: int = 1  # acc only
    env_id: str | None = None  # gym only
    acc_checkpoint: str | None = None  # acca only: a trained ACC; null = the classical ACC
    use_belief: bool = False  # acca only
    env: Any = None
    dqn: DQNSchema = field(default_factory=DQNSchema)  # type: ignore[valid-type]  (network: the backbone)
    head: HeadSchema = field(default_factory=HeadSchema)  # type: ignore[valid-type]


@dataclass
class ACCAgentSchema(AgentSchema):
    env: ACCEnvSchema = field(default_factory=ACCEnvSchema)  # type: ignore[valid-type]


@dataclass
class ACCAAgentSchema(AgentSchema):
    env: ACCAEnvSchema = field(default_factory=ACCAEnvSchema)  # type: ignore[valid-type]


@dataclass
class GymAgentSchema(AgentSchema):
    env: GymEnvSchema = field(default_factory=GymEnvSchema)  # type: ignore[valid-type]


AGENT_SCHEMAS = {"acc": ACCAgentSchema, "acca": ACCAAgentSchema, "gym": GymAgentSchema}
# the agent keys that apply to one task only, and their defaults (kept, so run keys keep their shape)
TASK_KEYS = {
    "frame_stack": ("acc", 1),
    "env_id": ("gym", None),
    "acc_checkpoint": ("acca", None),
    "use_belief": ("acca", False),
}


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
    perception_frames: int = 20_000  # the ACC's shield's own perception: frames to train on (as many to
    perception_epochs: int = 20  # test on) and epochs; 0 frames: none, the shield reads the ACC's head


@dataclass
class RootSchema:
    agent: AgentSchema = field(default_factory=AgentSchema)
    experiment: ExperimentSchema = field(default_factory=ExperimentSchema)
    backbone: BackboneSchema = field(default_factory=BackboneSchema)  # type: ignore[valid-type]
    weather: WeatherSchema | None = None  # type: ignore[valid-type]
    lead: LeadSchema | None = None  # type: ignore[valid-type]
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
for _name, _schema in AGENT_SCHEMAS.items():  # each agent option's defaults list starts with its schema
    ConfigStore.instance().store(group="agent_schema", name=_name, node=_schema)


def _fields_at(path: list[str], agent: str) -> dict[str, Any] | None:
    """The fields of the schema node at ``path`` under the given agent; None where ``path`` is a value."""
    node: Any = RootSchema
    for depth, part in enumerate(path):
        if part == "agent" and depth == 0:
            node = AGENT_SCHEMAS.get(agent, AgentSchema)
            continue
        hint = typing.get_type_hints(node).get(part)
        options = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
        if not dataclasses.is_dataclass(options[0]):
            return None
        node = options[0]
    return {f.name: f for f in dataclasses.fields(node)}


def _has(parts: list[str], agent: str) -> bool:
    """Whether the schema of ``agent`` has the whole dotted key."""
    fields = _fields_at(parts[:-1], agent)
    return fields is not None and parts[-1] in fields


GROUPS = ("weather", "lead", "driver")  # under agent.env these are set by their groups instead


def unknown_key_hint(key: str, agent: str) -> str | None:
    """One line for an override of ``key`` that no schema of this task has: the nearest valid key, or
    the task or the group it belongs to. None where every part of ``key`` exists."""
    parts = key.lstrip("+~").split(".")
    for i in range(len(parts)):
        fields = _fields_at(parts[:i], agent)
        if fields is None:
            return f"{'.'.join(parts[:i])} is a value, not a group of keys: {key} does not exist"
        if parts[i] in fields:
            continue
        here = ".".join(parts[: i + 1])
        if parts[:2] == ["agent", "env"] and parts[i] in GROUPS:
            group = parts[i]
            return f"{here} is set by the {group} group: {group}=NAME or {group}.KEY=VALUE"
        others = [a for a in AGENTS if a != agent and _has(parts[: i + 1], a)]
        if parts[0] == "agent" and others:
            inside = ["agent", "env", "acc", *parts[2 : i + 1]]
            if agent == "acca" and parts[1] == "env" and _has(inside, "acca"):  # the ACCA's own ACC
                return f"{here} applies to agent={others[0]}; the ACCA's ACC takes {'.'.join(inside)}"
            return f"{here} applies to agent={others[0]}, not to agent={agent}"
        near = difflib.get_close_matches(parts[i], list(fields), n=1)
        valid = f"did you mean {'.'.join([*parts[:i], near[0]])}?" if near else "valid: " + ", ".join(fields)
        where = f" in agent={agent}'s config" if parts[0] == "agent" else ""
        return f"unknown key {here}{where}; {valid}"
    return None
