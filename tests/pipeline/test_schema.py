"""The Hydra schema types every key a user can set, and bad values for any of them fail in one line."""

import dataclasses
import math
import typing

import pytest
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict
from omegaconf.errors import ValidationError
from omegaconf.nodes import AnyNode, FloatNode, IntegerNode

from dqn_btom.dqn import DQNConfig
from dqn_btom.envs import ACCAConfig, ACCConfig
from dqn_btom.pipeline import config, schema
from dqn_btom.pipeline.schema import AGENTS, UNTYPED, unknown_key_hint

GROUPS = ["weather=wet_sunset", "lead=hard_braking", "driver=aggressive"]


def _composed(agent: str, *overrides: str) -> DictConfig:
    cfg, _ = config.compose_plan([f"agent={agent}", *GROUPS, *overrides])
    return cfg


def _leaves(node: DictConfig | ListConfig, path: str = ""):
    """(dotted key, node) of every leaf a user can set (Hydra's own node left out)."""
    for key in node.keys() if isinstance(node, DictConfig) else []:
        if not path and key == "hydra":
            continue
        child, dotted = node._get_node(key), f"{path}{key}"
        if isinstance(child, DictConfig) and not child._is_none():
            yield from _leaves(child, f"{dotted}.")
        else:
            yield dotted, child


def _untyped(cfg: DictConfig) -> list[str]:
    bad = []
    for key, node in _leaves(cfg):
        if isinstance(node, ListConfig):
            untyped = node._metadata.element_type is typing.Any
        else:
            untyped = isinstance(node, AnyNode)
        if untyped and key not in UNTYPED:
            bad.append(key)
    return bad


@pytest.mark.parametrize("agent", AGENTS)
def test_every_key_a_user_can_set_is_typed(agent):
    assert _untyped(_composed(agent)) == []


def test_the_typed_check_finds_a_key_that_is_not_typed():
    assert _untyped(_composed("acc", "+surprise=1")) == ["surprise"]


def test_the_learners_schema_mirrors_its_config_so_they_cannot_drift():
    twin = {f.name for f in dataclasses.fields(schema.DQNSchema)}
    assert twin == {f.name for f in dataclasses.fields(DQNConfig)} - {
        "network",
        "learning_starts",
        "buffer_size",
    }


def _paths(cls: type, prefix: str = "") -> set[str]:
    out = set()
    for f in dataclasses.fields(cls):
        hint = typing.get_type_hints(cls)[f.name]
        if dataclasses.is_dataclass(hint):
            out |= _paths(hint, f"{prefix}{f.name}.")
        else:
            out.add(f"{prefix}{f.name}")
    return out


@pytest.mark.parametrize(
    ("code", "twin", "set_elsewhere"),
    [
        (ACCConfig, schema.ACCEnvSchema, {"world.weather", "world.lead"}),
        (
            ACCAConfig,
            schema.ACCAEnvSchema,
            {"driver", "acc_checkpoint", "use_belief", "acc.world.weather", "acc.world.lead"},
        ),
    ],
)
def test_the_env_schemas_hold_every_key_of_the_env_configs(code, twin, set_elsewhere):
    assert _paths(twin) == _paths(code) - set_elsewhere


@pytest.mark.parametrize(
    ("overrides", "check"),
    [  # the two commands a new user tried (issue 12): each trains the weather and lead it names
        (
            ["agent=acc", "weather=wet_sunset", "lead=stop_and_go", "+agent.env.world.camera.height=144"],
            lambda p: p.env_config.world.camera.height == 144,
        ),
        (
            ["agent=acc", "weather=wet_sunset", "lead=stop_and_go", "agent.env.world.camera.height=144"],
            lambda p: p.env_config.world.camera.height == 144,
        ),
        (
            ["agent=acca", "weather=wet_sunset", "lead=stop_and_go", "agent.env.acc.set_gap_range=[1.0,7.5]"],
            lambda p: p.env_config.acc.set_gap_range == (1.0, 7.5) and p.env_config.max_steps == 15,
        ),
    ],
)
def test_the_commands_under_why_train_what_they_name(overrides, check):
    _, plan = config.compose_plan(overrides)
    acc = plan.env_config if plan.agent == "acc" else plan.env_config.acc
    assert acc.world.weather["name"] == "wet_sunset" and acc.world.lead["name"] == "stop_and_go"
    assert acc.max_steps == 15 and check(plan)


@pytest.mark.parametrize(
    ("key", "agent", "hint"),
    [
        ("agent.env.set_gap_rang", "acc", "did you mean agent.env.set_gap_range?"),
        ("agent.env.gap_floor", "acc", "agent.env.gap_floor applies to agent=acca, not to agent=acc"),
        ("agent.env.set_gap_range", "acca", "the ACCA's ACC takes agent.env.acc.set_gap_range"),
        ("agent.env.set_gap", "gym", "applies to agent=acc, not to agent=gym"),
        ("agent.env.driver.preferred_gap", "acca", "is set by the driver group: driver=NAME"),
        ("agent.env.acc.world.weather.rain", "acca", "is set by the weather group"),
        (
            "driver.preferred_gapp",
            "acc",
            "unknown key driver.preferred_gapp; did you mean driver.preferred_gap?",
        ),
        ("experiment.episode", "acc", "did you mean experiment.episodes?"),
        ("agent.env.set_gap.value", "acc", "agent.env.set_gap is a value, not a group of keys"),
    ],
)
def test_a_key_no_schema_has_gets_the_nearest_valid_key_or_where_it_belongs(key, agent, hint):
    assert hint in unknown_key_hint(key, agent)


def test_a_key_that_exists_gets_no_hint():
    assert unknown_key_hint("agent.env.acc.world.camera.height", "acca") is None


def _numeric_keys(agent: str) -> list[tuple[str, bool]]:
    """(key, is_integer) for every number a user can set under ``agent``."""
    return [
        (k, isinstance(n, IntegerNode))
        for k, n in _leaves(_composed(agent))
        if isinstance(n, (FloatNode, IntegerNode))
    ]


NUMERIC = [(agent, key, integer) for agent in AGENTS for key, integer in _numeric_keys(agent)]
BASE = {agent: _composed(agent) for agent in AGENTS}


def _build_with(agent: str, key: str, value: float) -> None:
    cfg = BASE[agent].copy()
    with open_dict(cfg):
        OmegaConf.update(cfg, key, value, merge=True)
    config.build_plan(cfg, dict(cfg.hydra.runtime.choices))


def _one_line(error: BaseException) -> bool:
    return "\n" not in str(error).strip()


@pytest.mark.parametrize(("agent", "key", "integer"), NUMERIC)
def test_nan_and_infinities_are_refused_and_a_negative_fails_cleanly_for_every_numeric_key(
    agent, key, integer
):
    for bad in (math.nan, math.inf, -math.inf):
        expected = ValidationError if integer else (ValueError, TypeError)  # an integer: Hydra refuses it
        with pytest.raises(expected) as error:
            _build_with(agent, key, bad)
        assert integer or _one_line(error.value), str(error.value)
    try:
        _build_with(agent, key, -1)
    except (ValueError, TypeError) as error:  # a negative may be legal (accel_min); if not, one line
        assert _one_line(error), str(error)


def test_the_driver_schema_holds_a_drivers_keys_and_a_populations_ranges():
    from dqn_btom.drivers import DriverConfig
    from dqn_btom.drivers.population import DriverPopulation

    fields = {f.name for f in dataclasses.fields(schema.DriverSchema)}
    assert fields == {f.name for f in dataclasses.fields(DriverConfig)} - {"name"} | {"population"}
    ranges = {f.name for f in dataclasses.fields(schema.PopulationSchema)}
    assert ranges == {f.name for f in dataclasses.fields(DriverPopulation)} - {"base"}
