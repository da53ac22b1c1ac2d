"""A reproduction grid (one YAML file in ``grids/``) and where its runs live: the layout that
:mod:`dqn_btom.pipeline.paper.reproduce` writes and :mod:`dqn_btom.pipeline.paper.report` reads."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from dqn_btom import presets
from dqn_btom.dqn.trainer import SEED_LIMIT

T = TypeVar("T")

USE_BELIEF = (False, True)  # the paper's pixels-only assistant, and ours with the belief
ACCS = ("learned", "classical")  # the ACC that drives in the ACCA: the grid's trained one, or the controller


@dataclass(frozen=True)
class Grid:
    """What ``make reproduce`` runs: one YAML file in ``grids/``."""

    name: str
    experiment: str
    seeds: tuple[int, ...]
    weathers: tuple[str, ...]
    drivers: tuple[str, ...]
    overrides: tuple[str, ...] = ()  # every run
    acc: tuple[str, ...] = ()  # ACC runs only
    acca: tuple[str, ...] = ()  # ACCA runs (and the baselines' envs) only
    jobs: int | None = None  # at most this many side by side (None: as the cores allow; pipeline/launch.py)
    threads: int = 1
    classical_acc: bool = True  # also: the assistant with the belief on the classical ACC (beyond the paper)
    safety_drives: int = 1000  # the safety campaign's drives per lead and weather (pipeline/paper/safety.py)

    def __post_init__(self) -> None:
        for key in ("seeds", "weathers", "drivers"):
            if not getattr(self, key):
                raise ValueError(f"grid.{key} must not be empty")
        check_seeds(self.seeds, "grid.seeds")
        if (self.jobs is not None and self.jobs < 1) or self.threads < 1:
            raise ValueError("grid.jobs and grid.threads must be >= 1")
        if self.safety_drives < len(self.seeds):
            raise ValueError(f"grid.safety_drives must be at least one per seed, got {self.safety_drives}")

    @classmethod
    def load(cls, path: str | Path) -> Grid:
        return load_grid_file(cls, path, "grids/paper.yaml", "grid")


def load_grid_file(cls: type[T], path: str | Path, example: str, label: str) -> T:
    """A grid file as ``cls`` (lists as tuples); ValueError or TypeError in one line naming the file where
    it is missing, not YAML, not a mapping or a key is bad (``example``: the shipped grid to copy)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"grid file {path} not found (the shipped one is {example})")
    data = presets.read_mapping(path, "grid file")
    data = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    try:
        return presets.build(cls, data, label)
    except (ValueError, TypeError) as error:
        raise type(error)(f"grid file {path}: {error}") from None


def check_seeds(seeds: tuple[int, ...], label: str) -> None:
    """ValueError in one line unless ``seeds`` are distinct integers a run accepts (``label``: what they
    are, for the message)."""
    bad = [s for s in seeds if not (isinstance(s, int) and 0 <= s < SEED_LIMIT)]
    if bad or len(set(seeds)) < len(seeds):
        raise ValueError(f"{label} must be distinct integers in [0, {SEED_LIMIT}), got {list(seeds)}")


def seeds_of(text: str) -> tuple[int, ...]:
    """Seeds given on a command line: "0,1,2" as (0, 1, 2); ValueError in one line for anything else."""
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError:
        raise ValueError(f"--seeds must be comma-separated integers, got {text!r}") from None


# Run-folder names; the sweeps fill the same templates with Hydra interpolations, so they cannot drift.
ACC_RUN = "{weather}-seed{seed}"
ACCA_RUN = "{driver}-{weather}-belief_{use_belief}{acc}-seed{seed}"
IN_SWEEP = {
    "weather": "${hydra:runtime.choices.weather}",
    "driver": "${hydra:runtime.choices.driver}",
    "use_belief": "${agent.use_belief}",
    "seed": "${seed}",
}


def acc_suffix(acc: str) -> str:
    return "-classical" if acc == "classical" else ""


def acc_dir(root: Path, weather: Any, seed: Any) -> Path:
    return root / "acc" / ACC_RUN.format(weather=weather, seed=seed)


def acca_dir(
    root: Path, driver: str, weather: str, use_belief: bool, seed: int, acc: str = "learned"
) -> Path:
    name = ACCA_RUN.format(
        driver=driver, weather=weather, use_belief=use_belief, acc=acc_suffix(acc), seed=seed
    )
    return root / "acca" / name


def baselines_path(root: Path, driver: str, weather: str, seed: int, acc: str = "learned") -> Path:
    return root / "baselines" / f"{driver}-{weather}{acc_suffix(acc)}-seed{seed}.json"


def ceiling_path(root: Path, weather: str) -> Path:
    """The true-state classical controller on the learned ACC's actions, through the ACC's evaluation."""
    return root / "baselines" / f"acc-classical-{weather}.json"


def accs(grid: Grid) -> tuple[str, ...]:
    return ACCS if grid.classical_acc else ACCS[:1]
