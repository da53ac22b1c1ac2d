"""The command line of ``dqn-btom-train`` and ``dqn-btom-eval``: Hydra's flags told apart from the
overrides, and every run a command asks for validated before Hydra launches any of them."""

from __future__ import annotations

import argparse
import itertools
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.schema import unknown_key_hint


def one_line(error: BaseException) -> str:
    """The gist of a Hydra, OmegaConf or validation error on one line."""
    text = str(error)
    if error.__cause__ is not None and str(error.__cause__):
        text = f"{text}: {error.__cause__}"
    text = " ".join(text.split())
    for noise in (" full_key:", " Set the environment variable", " Config search path:"):
        text = text.split(noise)[0]
    return text[:1500]  # a value named whole (a camera's every key), not a traceback's worth


def sweep_combinations(overrides: Sequence[str]) -> list[list[str]]:
    """Every combination of a basic sweep's comma-separated values (the first 64)."""
    choices = []
    for item in overrides:
        key, sep, value = item.partition("=")
        if sep and "," in value and not value.startswith(("[", "{", "'", '"')):
            choices.append([f"{key}={v}" for v in value.split(",")])
        else:
            choices.append([item])
    return [list(combo) for combo in itertools.islice(itertools.product(*choices), 64)]


# Hydra's own flags that take a value (``--cfg job``, ``-cn config``): the value is not an override
_FLAG_VALUES = {"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn",
                "--config-dir", "-cd", "--experimental-rerun"}  # fmt: skip
_INFO_TOPICS = {"all", "config", "defaults", "defaults-tree", "plugins", "searchpath"}  # ``--info [topic]``


# Hydra's mutually exclusive modes, by their flags
_MODES = {"-r": "run", "--run": "run", "-m": "multirun", "--multirun": "multirun", "-c": "cfg",
          "--cfg": "cfg", "-i": "info", "--info": "info", "-sc": "shell",
          "--shell-completion": "shell"}  # fmt: skip


def task_overrides(argv: Sequence[str]) -> list[str]:
    """The overrides of a Hydra command line: everything but its flags and the flags' values."""
    task, skip = [], False
    for i, arg in enumerate(argv):
        if skip:
            skip = False
        elif arg.startswith("-"):
            topic = argv[i + 1] if i + 1 < len(argv) else None
            skip = arg in _FLAG_VALUES or (arg in ("--info", "-i") and topic in _INFO_TOPICS)
        else:
            task.append(arg)
    return task


def config_dirs(argv: Sequence[str]) -> list[str]:
    """The folders ``--config-dir`` / ``-cd`` add to Hydra's search path (a user's own groups)."""
    dirs = []
    for i, arg in enumerate(argv):
        if arg in ("--config-dir", "-cd") and i + 1 < len(argv):
            dirs.append(argv[i + 1])
        elif arg.startswith("--config-dir="):
            dirs.append(arg.split("=", 1)[1])
    return dirs


def with_config_dirs(task: Sequence[str], dirs: Sequence[str]) -> list[str]:
    """``task`` with the ``--config-dir`` folders as ``hydra.searchpath`` (unless it sets one itself), so a
    composition outside the Hydra app finds the user's own groups as the app does."""
    if not dirs or any(o.startswith("hydra.searchpath=") for o in task):
        return list(task)
    return [*task, f"hydra.searchpath=[{','.join(f'file://{Path(d).resolve()}' for d in dirs)}]"]


def validate(argv: Sequence[str], prog: str) -> None:
    """Compose and build every run the command line asks for; exit 2 with one line on the first error.

    A ``--config-dir`` reaches the composition as ``hydra.searchpath``, so the user's own driver, weather
    or lead options validate as Hydra will then find them."""
    modes = [a for a in argv if a in _MODES]
    if len({_MODES[a] for a in modes}) > 1:  # Hydra itself raises a traceback here
        print(
            f"{prog}: error: only one of --run, --multirun, --cfg, --info and --shell-completion",
            file=sys.stderr,
        )
        raise SystemExit(2)
    task = with_config_dirs(task_overrides(argv), config_dirs(argv))
    for combo in sweep_combinations(task):
        try:
            builder.compose_plan(combo)
        except Exception as error:  # noqa: BLE001  (any composition or validation error: one line, exit 2)
            print(f"{prog}: error: {explained(error, combo)}", file=sys.stderr)
            raise SystemExit(2) from None


def explained(error: BaseException, combo: Sequence[str]) -> str:
    """The error in one line; for a key no schema has, the nearest valid key or where the key belongs."""
    match = re.match(r"Could not (?:override|append to config)\W+'?([\w.]+)", str(error))
    if match:
        agents = [o.split("=", 1)[1] for o in combo if o.startswith("agent=")]
        hint = unknown_key_hint(match.group(1), agents[-1] if agents else "acc")
        if hint:
            return hint
    return one_line(error)


class Parser(argparse.ArgumentParser):
    """argparse, but a bad option is one line on stderr and exit status 2 (no usage block above it)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (--help lists the options)\n")
