import dataclasses
import importlib
import math
import pkgutil
import re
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


# a physics step's record; the package's own seed offsets; a grid's launch (launch.plan checks its numbers);
# the drive's Hydra schema (a mirror, as pipeline/schema.py's below: DriveConfig refuses the values)
NOT_CONFIGS = {"Tick", "EvaluationSeeds", "Launch", "DriveRootSchema"}
# the Hydra schema mirrors the configs for OmegaConf's type checks; the builder refuses non-finite values
# (tests/pipeline/test_schema.py), the schema's dataclasses are never built with user values
NOT_MODULES = {"dqn_btom.pipeline.schema"}


def _package_configs() -> list[type]:
    """Every dataclass defined in dqn_btom that builds from its defaults and has a number field."""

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
            if not any(_number(hints[f.name]) for f in dataclasses.fields(value)):
                continue
            try:
                value()
            except TypeError:  # required fields: not a config with defaults
                continue
            found.append(value)
    return found


def _number(hint: object) -> bool:
    """A float field (or one that may hold a float), or an int one: Python passes nan to either."""
    return hint is int or float in (hint, *typing.get_args(hint))


def test_every_config_in_the_package_refuses_nan_and_inf_in_any_number_field_in_one_line():

    configs = _package_configs()
    assert len(configs) >= 10  # the walk finds the package's configs (DQN, ACC, ACCA, driver, world, ...)
    for config in configs:
        hints = typing.get_type_hints(config)
        for f in dataclasses.fields(config):
            if not _number(hints[f.name]):
                continue
            for bad in (math.nan, math.inf):
                with pytest.raises(ValueError, match=rf"\b{f.name}\b.*finite") as error:
                    config(**{f.name: bad})
                assert "\n" not in str(error.value), (config.__name__, f.name)


# ------------------------------------------------------------------ a user's own presets (issue 43)
DUSK = "defaults:\n  - clear_noon  # extended\n  - _self_\nillumination: 0.5\nvisibility: 0.7\n"


@pytest.fixture
def user_conf(tmp_path, monkeypatch):
    """A user's preset folder: a weather extending the package's, one extending that, a lead; the
    folders ``add_config_dir`` adds are forgotten after the test."""
    monkeypatch.setattr(presets, "_USER_DIRS", [])
    (tmp_path / "weather").mkdir()
    (tmp_path / "weather" / "dusk.yaml").write_text(DUSK)
    (tmp_path / "weather" / "dusk_noisy.yaml").write_text("defaults: [dusk]\nnoise_std: 3.0\n")
    return tmp_path


def test_a_presets_defaults_are_resolved_as_hydra_resolves_them(user_conf):
    from dqn_btom.pipeline import config as builder
    from dqn_btom.world import load_weather

    by_path = presets.load_mapping("weather", str(user_conf / "weather" / "dusk.yaml"))
    cfg = builder.compose_config(["weather=dusk", f"hydra.searchpath=[file://{user_conf}]"])
    by_hydra = builder.resolved(cfg)["weather"]  # with the schema's defaults filled in
    assert load_weather({**by_path, "name": "dusk"}) == load_weather({**by_hydra, "name": "dusk"})
    assert (
        by_path["illumination"] == 0.5
        and by_path["sky_zenith"] == presets.load_mapping("weather", "clear_noon")["sky_zenith"]
    )


def test_a_users_folder_makes_its_names_work_from_python_as_from_the_command_line(user_conf):
    from dqn_btom.envs import ACCEnv
    from dqn_btom.world import load_weather

    with pytest.raises(ValueError, match="unknown weather 'dusk'"):
        load_weather("dusk")
    presets.add_config_dir(user_conf)
    assert "dusk" in presets.available("weather") and "clear_noon" in presets.available("weather")
    noisy = load_weather("dusk_noisy")  # two levels of defaults, the sibling found beside it
    assert (noisy.name, noisy.noise_std, noisy.illumination) == ("dusk_noisy", 3.0, 0.5)
    env = ACCEnv({"world": {"weather": "dusk"}})
    assert env.world.weather.visibility == 0.7


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("defaults:\n  - /weather/clear_noon\n", "defaults entry '/weather/clear_noon' is not supported"),
        ("defaults:\n  - override clear_noon\n", "is not supported; write a list of names of other weather"),
        ("defaults: {clear_noon: true}\n", "defaults must be a list of names of other weather presets"),
        ("defaults: [nowhere]\n", "unknown weather 'nowhere'"),
        ("defaults: [loop]\n", "its defaults extend it again"),
        ("illumination: [unclosed\n", "is not valid YAML"),
    ],
)
def test_a_defaults_list_it_cannot_resolve_is_refused_in_one_line_saying_how_to_write_it(
    user_conf, text, message
):
    (user_conf / "weather" / "loop.yaml").write_text(text)
    with pytest.raises(ValueError, match=re.escape(message)) as error:
        presets.load_mapping("weather", str(user_conf / "weather" / "loop.yaml"))
    assert "\n" not in str(error.value)


def test_a_config_dir_that_is_no_folder_is_refused(tmp_path):
    with pytest.raises(ValueError, match="is not a folder"):
        presets.add_config_dir(tmp_path / "nowhere")


def test_a_preset_path_that_does_not_exist_says_so(tmp_path):
    with pytest.raises(ValueError, match=r"^weather preset file .*none\.yaml not found$"):
        presets.load_mapping("weather", str(tmp_path / "none.yaml"))


def test_a_yaml_file_is_parsed_once_per_version_and_each_reader_gets_its_own_copy(tmp_path):
    path = tmp_path / "lead.yaml"
    path.write_text("initial_speed: 8.0\nphases: [{duration: 5.0}]\n")
    first = presets.read_mapping(path, "lead preset")
    first["phases"][0]["duration"] = -1.0  # a reader that edits what it got
    assert presets.read_mapping(path, "lead preset")["phases"][0]["duration"] == 5.0
    path.write_text("initial_speed: 12.5\n")  # edited on disk: read again
    assert presets.read_mapping(path, "lead preset") == {"initial_speed": 12.5}
