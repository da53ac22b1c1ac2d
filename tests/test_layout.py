"""The package's layout is its data flow: world -> drivers -> envs -> dqn -> pipeline -> drive, no import
cycles.

Imports are read from the source (every ``import`` statement, also those inside functions), so a lazy
import that closes a cycle is caught as well.
"""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "dqn_btom"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in ROOT.rglob("*.py")}


def _imports(name: str) -> set[str]:
    """The package modules ``name`` imports; ``from pkg import sub`` counts as importing ``pkg.sub``."""
    found = set()
    for node in ast.walk(ast.parse(MODULES[name].read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                found.add(sub if sub in MODULES else node.module)
    return {m for m in found if m in MODULES and m != name}


GRAPH = {name: _imports(name) for name in MODULES}


def _cycle() -> list[str] | None:
    """One import cycle as a list of modules, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(GRAPH[node]):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt] if nxt in path else [node, nxt]
            if nxt not in state and (found := visit(nxt, [*path, nxt])):
                return found
        state[node] = 2
        return None

    for start in sorted(GRAPH):
        if start not in state and (found := visit(start, [start])):
            return found
    return None


def test_no_module_imports_itself_back_through_others():
    assert _cycle() is None, " -> ".join(_cycle() or [])


def test_the_walker_finds_a_cycle_where_there_is_one(monkeypatch):
    monkeypatch.setitem(GRAPH, "dqn_btom.world.world", {*GRAPH["dqn_btom.world.world"], "dqn_btom.envs.acc"})
    assert _cycle() is not None


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


# what each layer may import besides itself and the leaf helpers (presets)
ALLOWED = {
    "world": set(),
    "drivers": {"world", "controllers"},  # a driver closing in on a gap by hand is a controller
    "controllers": set(),
    "envs": {"world", "drivers", "controllers"},
    "dqn": set(),  # the learner knows nothing of driving: it also learns CartPole
    "pipeline": {"world", "drivers", "controllers", "envs", "dqn"},
    "drive": {"world", "drivers", "controllers", "envs", "dqn", "pipeline"},  # a person at the wheel
}
# the narrow doors from the envs to the learner: a trained ACC inside the ACCA, its shield's perception
LEARNER_DOORS = {"dqn_btom.envs.acc_policies", "dqn_btom.envs.shield_perception"}


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_each_layer_imports_only_what_lies_upstream_of_it(layer):
    wrong = {}
    for module, imported in GRAPH.items():
        if _layer(module) != layer:
            continue
        allowed = ALLOWED[layer] | {layer, "presets", ""}
        if module in LEARNER_DOORS:
            allowed = allowed | {"dqn"}
        bad = {m for m in imported if _layer(m) not in allowed}
        if bad:
            wrong[module] = sorted(bad)
    assert wrong == {}


def _study(module: str) -> str:
    """``pipeline`` for the modules that run one config, ``paper`` / ``population`` for the two studies."""
    parts = module.split(".")
    return parts[2] if len(parts) > 3 and parts[1] == "pipeline" else "pipeline"


# inside pipeline/: running one config knows no study; the population study drives the paper grid's ACCs
STUDIES = {"pipeline": set(), "paper": {"pipeline"}, "population": {"pipeline", "paper"}}


@pytest.mark.parametrize("study", sorted(STUDIES))
def test_inside_the_pipeline_each_study_imports_only_what_runs_one_config_and_the_studies_before_it(study):
    wrong = {}
    for module, imported in GRAPH.items():
        if _layer(module) != "pipeline" or _study(module) != study:
            continue
        bad = {m for m in imported if _layer(m) == "pipeline" and _study(m) not in STUDIES[study] | {study}}
        if bad:
            wrong[module] = sorted(bad)
    assert wrong == {}


def test_the_two_studies_are_subpackages_that_read_alike():
    for study in ("paper", "population"):
        names = {p.stem for p in (ROOT / "pipeline" / study).glob("*.py")}
        assert {"__init__", "grid", "reproduce", "report", "page", "figures"} <= names, study


def test_the_study_layer_check_sees_an_import_against_the_flow(monkeypatch):
    core = "dqn_btom.pipeline.train"
    monkeypatch.setitem(GRAPH, core, {*GRAPH[core], "dqn_btom.pipeline.paper.report"})
    with pytest.raises(AssertionError):
        test_inside_the_pipeline_each_study_imports_only_what_runs_one_config_and_the_studies_before_it(
            "pipeline"
        )


LONGEST_FUNCTION, LONGEST_FILE = 60, 360  # lines; beyond them a module does more than one job


def test_no_function_or_module_grows_past_one_screen_of_reading():
    long = {}
    for name, path in MODULES.items():
        source = path.read_text()
        if len(source.splitlines()) > LONGEST_FILE:
            long[name] = len(source.splitlines())
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = node.end_lineno - node.lineno + 1
                if length > LONGEST_FUNCTION:
                    long[f"{name}.{node.name}"] = length
    assert long == {}


# a path the package's docstrings and comments cite: docs/..., dqn_btom/..., tests/..., grids/...
CITED = re.compile(r"\b((?:docs|dqn_btom|tests|grids|tools|results)/[\w/-]*\.[a-z]+)\b")


def test_every_file_a_docstring_or_comment_cites_exists():
    missing = set()
    for path in [*MODULES.values(), *ROOT.rglob("*.yaml")]:
        for cited in CITED.findall(path.read_text()):
            if not (ROOT.parent / cited).exists() and "<" not in cited:
                missing.add(f"{path.relative_to(ROOT.parent)}: {cited}")
    assert missing == set()
