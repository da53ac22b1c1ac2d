import dataclasses
import importlib
import math
import pkgutil
import typing
from dataclasses import dataclass

import pytest

import dqn_btom
from dqn_btom import presets


@dataclass(frozen=True)
class Sample:
    rate: float
    count: int = 1
    flag: bool = False
    pair: tuple[float, float] = (0.0, 1.0)
    label: str | None = None


def test_build_accepts_valid_data_and_turns_lists_into_tuples():
    built = presets.build(Sample, {"rate": 1, "pair": [2, 3], "label": None}, "sample")
    assert built == Sample(rate=1.0, pair=(2.0, 3.0))
    assert isinstance(built.rate, float)


@pytest.mark.parametrize(
    ("data", "error"),
    [
        ({"rate": 1.0, "rat": 2}, "sample: unknown key\\(s\\) rat; valid: count, flag, label, pair, rate"),
        ({"rate": "fast"}, "sample.rate: expected a number"),
        ({"rate": 1.0, "count": 1.5}, "sample.count: expected an integer"),
        ({"rate": 1.0, "flag": 1}, "sample.flag: expected true or false"),
        ({"rate": 1.0, "pair": [1.0]}, "sample.pair: expected 2 values"),
        ({"rate": True}, "sample.rate: expected a number"),
        ({"rate": float("nan")}, "sample.rate: expected a finite number, got nan"),
        ({"rate": 1.0, "pair": [1.0, float("-inf")]}, "sample.pair: expected a finite number, got -inf"),
    ],
)
def test_build_rejects_bad_data_with_one_line(data, error):
    with pytest.raises((TypeError, ValueError), match=error) as info:
        presets.build(Sample, data, "sample")
    assert "\n" not in str(info.value)


def test_unknown_preset_names_the_group_and_the_choices():
    with pytest.raises(ValueError, match="unknown lead 'x'; valid: .*constant"):
        presets.load_mapping("lead", "x")


def test_load_names_presets_and_mappings_and_applies_overrides():
    from dqn_btom.drivers import DriverConfig

    named = presets.load(DriverConfig, "driver", "aggressive", tolerance=0.3)
    assert (named.name, named.tolerance) == ("aggressive", 0.3)
    assert presets.load(DriverConfig, "driver", {"preferred_gap": 2.0}).name == "custom"
    assert presets.load(DriverConfig, "driver", named) is named
    with pytest.raises(TypeError, match="driver must be a preset name, a mapping or a DriverConfig, got int"):
        presets.load(DriverConfig, "driver", 3)


def test_require_finite_names_the_first_field_holding_nan_or_inf_and_ignores_other_types():
    @dataclass(frozen=True)
    class Example:
        name: str = "x"
        count: int = 3
        gain: float = 1.0
        bounds: tuple[float, float] = (0.0, 1.0)
        optional: float | None = None

    presets.require_finite(Example(), "example")  # finite floats, an int, a string and a None pass
    with pytest.raises(ValueError, match=r"^example.gain must be finite, got nan$"):
        presets.require_finite(Example(gain=math.nan), "example")
    with pytest.raises(ValueError, match=r"^example.bounds must be finite, got \(0.0, inf\)$"):
        presets.require_finite(Example(bounds=(0.0, math.inf)), "example")
    with pytest.raises(ValueError, match=r"^example.offsets must be finite, got \{'wet': nan\}$"):

        @dataclass(frozen=True)
        class WithMapping:
            offsets: dict[str, float]

        presets.require_finite(WithMapping({"wet": math.nan}), "example")


NOT_CONFIGS = {"Tick"}  # what happened at one physics step: a record, not anyone's input
# the Hydra schema mirrors the configs for OmegaConf's type checks; the builder refuses non-finite values
# (tests/pipeline/test_schema.py), the schema's dataclasses are never built with user values
NOT_MODULES = {"dqn_btom.pipeline.schema"}


def _package_configs() -> list[type]:
    """Every dataclass defined in dqn_btom that builds from its defaults and has a float field."""

    found = []
    for module_info in pkgutil.walk_packages(dqn_btom.__path__, "dqn_btom."):
        if module_info.name in NOT_MODULES:
            continue
        module = importlib.import_module(module_info.name)
        for value in vars(module).values():
            if (
                not (isinstance(value, type) and dataclasses.is_dataclass(value))
                or value.__module__ != module.__name__
                or value.__name__ in NOT_CONFIGS
            ):
                continue
            hints = typing.get_type_hints(value)
            if not any(
                float in (hints[f.name], *typing.get_args(hints[f.name])) for f in dataclasses.fields(value)
            ):
                continue
            try:
                value()
            except TypeError:  # required fields: not a config with defaults
                continue
            found.append(value)
    return found


def test_every_config_in_the_package_refuses_nan_and_inf_in_any_float_field_in_one_line():

    configs = _package_configs()
    assert len(configs) >= 10  # the walk finds the package's configs (DQN, ACC, ACCA, driver, world, ...)
    for config in configs:
        hints = typing.get_type_hints(config)
        for f in dataclasses.fields(config):
            if float not in (hints[f.name], *typing.get_args(hints[f.name])):
                continue
            for bad in (math.nan, math.inf):
                with pytest.raises(ValueError, match=rf"\b{f.name}\b.*finite") as error:
                    config(**{f.name: bad})
                assert "\n" not in str(error.value), (config.__name__, f.name)
