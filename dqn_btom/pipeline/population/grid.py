"""The population grid (``grids/population.yaml``): what ``make reproduce-population`` runs, checked
whole before anything runs, and the overrides of each of its runs."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from dqn_btom import presets
from dqn_btom.drivers.belief import BeliefConfig
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.paper.grid import Grid, acc_dir, check_seeds, load_grid_file

# the keys every run's overrides set from the grid's own (``run_overrides``): no override may set them
GRID_SET = {
    "agent": "which the grid sets (agent=acca)",
    "driver": "which the grid sets (driver=population)",
    "experiment": "which the grid's experiment key sets",
    "experiment.episodes": "which the grid's episodes key sets",
    "weather": "which the grid's weathers key sets",
    "seed": "which the grid's seeds key sets",
    "agent.use_belief": "which the grid sets (true)",
    "agent.acc_checkpoint": "which the grid's acc key sets",
}


@dataclass(frozen=True)
class PopulationGrid:
    """What ``make reproduce-population`` runs: ``grids/population.yaml``."""

    name: str = "population"
    experiment: str = "paper"
    seeds: tuple[int, ...] = (0, 1, 2)
    weathers: tuple[str, ...] = ("clear_noon", "wet_sunset")
    episodes: int = 400  # the assistant's training episodes (of 15 intervals)
    eval_episodes: int = 10  # per held-out driver: 150 intervals, 25 minutes of driving
    change_after: int = 45  # intervals before the second driver takes over
    change_episodes: int = 6  # the change drive: 90 intervals
    fixed_steps: tuple[float, ...] = (1.1, 1.25, 1.35, 1.45, 1.5, 1.75, 1.8, 2.1, 2.25, 2.8)
    beliefs: dict[str, dict[str, float]] = field(default_factory=dict)  # name -> BeliefConfig keys
    overrides: tuple[str, ...] = ()  # every run and evaluation
    # one weather's runs and evaluations only, after ``overrides`` (a later override of a key wins)
    weather_overrides: dict[str, tuple[str, ...]] = field(default_factory=dict)
    # the ACC in the car: "classical", or a grid file whose ACC stage trained it (the ACC of the run's
    # weather and seed drives; that stage runs first, and reuses what that grid already trained)
    acc: str = "grids/paper.yaml"
    jobs: int | None = None  # at most this many side by side (None: as the cores allow; pipeline/launch.py)
    threads: int = 1

    def __post_init__(self) -> None:
        presets.require_finite(self, "population grid")
        if not self.seeds or not self.weathers or not self.fixed_steps:
            raise ValueError("population grid: seeds, weathers and fixed_steps must not be empty")
        check_seeds(self.seeds, "population grid: seeds")
        for key in ("episodes", "eval_episodes", "change_after", "change_episodes", "jobs", "threads"):
            if key == "jobs" and self.jobs is None:
                continue
            if getattr(self, key) < 1:
                raise ValueError(f"population grid: {key} must be >= 1, got {getattr(self, key)}")
        if self.change_after >= self.change_episodes * 15:
            raise ValueError("population grid: change_after must come before the change drive ends")
        for override in (*self.overrides, *(o for extra in self.weather_overrides.values() for o in extra)):
            key = override.split("=", 1)[0].lstrip("+~")
            if key in GRID_SET:
                raise ValueError(f"population grid: the override {override!r} sets {key}, {GRID_SET[key]}")
        unknown = [w for w in self.weather_overrides if w not in self.weathers]
        if unknown:
            raise ValueError(
                f"population grid: weather_overrides names {', '.join(unknown)}, not among the weathers "
                f"{', '.join(self.weathers)}"
            )
        for name, keys in self.beliefs.items():
            presets.build(BeliefConfig, keys, f"population grid: beliefs.{name}")
        acc_grid = self.acc_grid
        if acc_grid is not None:
            missing = [w for w in self.weathers if w not in acc_grid.weathers]
            if missing:
                raise ValueError(
                    f"population grid: acc grid {self.acc} trains no ACC for {', '.join(missing)}"
                )

    @property
    def acc_grid(self) -> Grid | None:
        """The grid whose ACC stage trains the car's ACC, on this grid's seeds (each ACC run is keyed by
        its own seed: what another seed list trained is reused); None for the classical ACC."""
        return None if self.acc == "classical" else replace(Grid.load(self.acc), seeds=self.seeds)

    def acc_checkpoint(self, runs_root: Path, weather: str, seed: int | str) -> str:
        """The ``agent.acc_checkpoint`` of a run: the learned ACC of its weather and seed, or null."""
        acc_grid = self.acc_grid
        if acc_grid is None:
            return "null"
        return str(acc_dir((runs_root / acc_grid.name).resolve(), weather, seed) / "checkpoints" / "best.pt")

    @classmethod
    def load(cls, path: str | Path) -> PopulationGrid:
        return load_grid_file(cls, path, "grids/population.yaml", "population grid")

    def run_overrides(self, weather: str, seed: int | str, runs_root: Path | None = None) -> list[str]:
        """One run's overrides; without ``runs_root``, on the classical ACC (to check them before the
        learned ACC exists)."""
        checkpoint = "null" if runs_root is None else self.acc_checkpoint(runs_root, weather, seed)
        return [
            "agent=acca",
            "driver=population",
            f"experiment={self.experiment}",
            f"experiment.episodes={self.episodes}",
            f"weather={weather}",
            f"seed={seed}",
            "agent.use_belief=true",
            f"agent.acc_checkpoint={checkpoint}",
            *self.overrides,
            *self.weather_overrides.get(weather, ()),
        ]


def load_checked(path: str | Path) -> tuple[PopulationGrid, int]:
    """The grid, with every weather's run overrides composed (checked before anything runs), and how
    many training drivers its population holds."""
    grid = PopulationGrid.load(path)
    for weather in grid.weathers:
        _, plan = builder.compose_plan(grid.run_overrides(weather, grid.seeds[0]))
    return grid, len(plan.env_config.driver.training_drivers())


def load_for_calibration(path: str | Path, runs_root: Path, drivers: int) -> PopulationGrid:
    """``load_checked``'s grid for a calibration on its first ``drivers`` training drivers, driven on
    the learned ACCs under ``runs_root`` (a ValueError, in one line, where either is missing)."""
    grid, pool = load_checked(path)
    if not 1 <= drivers <= pool:
        raise ValueError(f"--drivers must lie in [1, {pool}] (the training drivers), got {drivers}")
    for weather in grid.weathers:
        for seed in grid.seeds:
            checkpoint = grid.acc_checkpoint(runs_root, weather, seed)
            if checkpoint != "null" and not Path(checkpoint).is_file():
                raise ValueError(f"no ACC at {checkpoint}: run make reproduce first")
    return grid
