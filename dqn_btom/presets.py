"""Named presets stored as YAML under ``dqn_btom/conf/<group>/`` and strict construction of dataclasses.

Every preset group (``weather``, ``lead``, ...) is a folder of YAML files; a user adds one by dropping a
file there, or passes a path or a mapping instead of a name. Unknown names and unknown keys fail with
one line that lists what is valid.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import types
import typing
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

CONF_DIR = Path(__file__).resolve().parent / "conf"

T = TypeVar("T")


# folders a user added (``add_config_dir``): each holds ``<group>/<name>.yaml`` like ``conf/``, found first
_USER_DIRS: list[Path] = []


def add_config_dir(folder: str | Path) -> None:
    """Find presets by name in ``folder`` too (``folder/weather/dusk.yaml`` is ``weather="dusk"``), before
    the package's own: what ``--config-dir`` does for the command lines, for Python."""
    path = Path(folder).resolve()
    if not path.is_dir():
        raise ValueError(f"config dir {folder} is not a folder")
    if path not in _USER_DIRS:
        _USER_DIRS.insert(0, path)


def _folders(group: str) -> list[Path]:
    return [d / group for d in _USER_DIRS] + [CONF_DIR / group]


def available(group: str) -> list[str]:
    """Names of the presets in one group (the user's folders' and the package's), sorted."""
    return sorted({p.stem for folder in _folders(group) for p in folder.glob("*.yaml")})


def _find(group: str, name_or_path: str, beside: Path | None = None) -> Path:
    """The YAML file of a preset: a path, or a name looked up beside ``beside`` (a ``defaults:`` entry
    names a sibling), then in the user's folders, then in the package's."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        if path.is_file():
            return path
        raise ValueError(f"{group} preset file {path} not found")
    else:
        folders = ([beside] if beside is not None else []) + _folders(group)
        for folder in folders:
            if (folder / f"{name_or_path}.yaml").is_file():
                return folder / f"{name_or_path}.yaml"
    valid = ", ".join(available(group))
    raise ValueError(f"unknown {group} {name_or_path!r}; valid: {valid} (or a path to a .yaml file)")


def load_mapping(group: str, name_or_path: str) -> dict[str, Any]:
    """The mapping of a preset given by name (``clear_noon``) or by a path to a YAML file, its
    ``defaults:`` list resolved as Hydra resolves a group option's: each entry another option of the
    same group, merged in order, the file's own keys at ``_self_`` (last where it is not listed)."""
    return _composed(group, _find(group, name_or_path), ())


def read_mapping(path: Path, what: str) -> dict[str, Any]:
    """A YAML file's top-level mapping; ValueError in one line, naming ``what`` and the file, where it is
    not valid YAML or not a mapping (an empty file is an empty mapping)."""
    try:
        data = copy.deepcopy(_parsed(path.read_text()))
    except yaml.YAMLError as error:
        raise ValueError(f"{what} {path} is not valid YAML: {' '.join(str(error).split())}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{what} {path} must be a mapping, got {type(data).__name__}")
    return data


@functools.lru_cache(maxsize=256)
def _parsed(text: str) -> Any:
    """A YAML text parsed once (callers get copies): an env builds its world from a lead and a weather
    preset, and the safety campaign builds thousands of envs; parsing was most of an env's construction."""
    return yaml.safe_load(text) or {}


def _composed(group: str, path: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    if path.resolve() in seen:
        raise ValueError(
            f"{group} preset {path}: its defaults extend it again ({' -> '.join(map(str, seen))})"
        )
    data = read_mapping(path, f"{group} preset")
    defaults = data.pop("defaults", None) or []
    how = "a list of names of other " + group + " presets and _self_, e.g. [clear_noon, _self_]"
    if not isinstance(defaults, list) or not all(isinstance(d, str) for d in defaults):
        raise ValueError(f"{group} preset {path}: defaults must be {how}, got {defaults!r}")
    if "_self_" not in defaults:
        defaults = [*defaults, "_self_"]
    out: dict[str, Any] = {}
    for entry in defaults:
        if entry == "_self_":
            out = _merged(out, data)
        elif "/" in entry or entry.startswith(("override ", "optional ")):
            raise ValueError(f"{group} preset {path}: defaults entry {entry!r} is not supported; write {how}")
        else:
            parent = _find(group, entry, beside=path.parent)
            out = _merged(out, _composed(group, parent, (*seen, path.resolve())))
    return out


def _merged(base: dict[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """``update`` over ``base``, nested mappings key by key (OmegaConf's merge of two configs)."""
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merged(dict(out[key]), value)
        else:
            out[key] = value
    return out


def load(cls: type[T], group: str, spec: Any, **overrides: Any) -> T:
    """An instance of ``cls`` from a preset name, a YAML path, a mapping or an instance of ``cls``.

    A preset's name (or file stem) becomes its ``name``; a mapping without one is ``custom``.
    ``overrides`` replace single fields.
    """
    if isinstance(spec, cls):
        if not overrides:
            return spec
        mapping: dict[str, Any] = {f.name: getattr(spec, f.name) for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    elif isinstance(spec, str):
        mapping = {"name": Path(spec).stem, **load_mapping(group, spec)}
    elif isinstance(spec, Mapping):
        mapping = {"name": "custom", **spec}
    else:
        raise TypeError(
            f"{group} must be a preset name, a mapping or a {cls.__name__}, got {type(spec).__name__}"
        )
    mapping.update(overrides)
    return build(cls, mapping, f"{group} {mapping['name']!r}")


def build(cls: type[T], mapping: Mapping[str, Any], what: str) -> T:
    """Construct dataclass ``cls`` from ``mapping``, rejecting unknown keys and wrong scalar types."""
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ValueError(f"{what}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(sorted(fields))}")
    hints = _hints(cls)
    kwargs = {key: _coerce(value, hints[key], f"{what}.{key}") for key, value in mapping.items()}
    return cls(**kwargs)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """``cls``'s resolved type hints, resolved once: an env builds a dozen configs, a campaign thousands."""
    return typing.get_type_hints(cls)


def require_finite(instance: Any, where: str) -> None:
    """Refuse, in one line, a float field of dataclass ``instance`` (or a float in a tuple or mapping
    field) that is nan or infinite: configs built in Python skip :func:`build`'s checks, and nan passes
    every range check written as ``x <= 0``. Call it first in ``__post_init__``."""
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        if isinstance(value, Mapping):
            values = tuple(value.values())
        else:
            values = value if isinstance(value, tuple) else (value,)
        if any(isinstance(v, float) and not math.isfinite(v) for v in values):
            raise ValueError(f"{where}.{f.name} must be finite, got {value!r}")


def non_finite(data: Any, where: str = "") -> Iterator[tuple[str, float]]:
    """(dotted key, value) of every nan or infinite float in nested plain data (mappings and lists)."""
    if isinstance(data, Mapping):
        for key, value in data.items():
            yield from non_finite(value, f"{where}.{key}" if where else str(key))
    elif isinstance(data, (list, tuple)):
        for index, value in enumerate(data):
            yield from non_finite(value, f"{where}[{index}]")
    elif isinstance(data, float) and not math.isfinite(data):
        yield where, data


def _coerce(value: Any, hint: Any, where: str) -> Any:
    """Check ``value`` against a simple type hint; lists become tuples for frozen dataclasses."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in (o for o in options if o is not type(None)):  # the first that fits, in order
            if dataclasses.is_dataclass(option) and isinstance(value, option):
                return value
            try:
                return _coerce(value, option, where)
            except TypeError as error:
                errors.append(error)
        raise errors[0]
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise TypeError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], where) for v in value)
        if len(args) != len(value):
            raise TypeError(f"{where}: expected {len(args)} values, got {len(value)}: {value!r}")
        return tuple(_coerce(v, a, where) for v, a in zip(value, args, strict=True))
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise TypeError(f"{where}: expected a mapping, got {type(value).__name__} {value!r}")
        key_hint, value_hint = typing.get_args(hint) or (Any, Any)
        return {_coerce(k, key_hint, where): _coerce(v, value_hint, f"{where}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
        return build(hint, value, where)  # a nested config, built as strictly as its parent
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TypeError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):  # nan and inf slip through every range check written as x <= 0
            raise ValueError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"{where}: expected an integer, got {type(value).__name__} {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise TypeError(f"{where}: expected true or false, got {type(value).__name__} {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"{where}: expected a string, got {type(value).__name__} {value!r}")
        return value
    return value
