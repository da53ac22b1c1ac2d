"""``dqn-btom-population``: one assistant for every driver (``make reproduce-population``).

1. ``dqn-btom-train -m agent=acca driver=population``: one ACCA (DQN, pixels + belief) per weather and
   seed, trained on drivers drawn from the population's training pool (a new driver every
   ``acca.episodes_per_driver`` episodes);
2. every held-out driver (none met in training) driven by that assistant, the oracle, belief-greedy and
   production ACCs' fixed steps; then unannounced changes of driver, with the plain filter, hazard-rate
   forgetting and the change detector (:mod:`dqn_btom.pipeline.population_cell`);
3. :mod:`dqn_btom.pipeline.population_report`: the table, two figures and ``summary.json``.

The ACC in the car is the paper grid's learned pixel ACC of the run's weather and seed (``acc``; that
grid's ACC stage runs first and reuses what ``make reproduce`` trained), or, with ``acc: classical``,
the constant-time-gap controller. With a learned ACC the held-out drives of one assistant run side by
side and the ACC's decisions are batched across them (``population_eval.drive_many``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dqn_btom import presets
from dqn_btom.drivers.belief import BeliefConfig
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline import machine, reproduce
from dqn_btom.pipeline.cli import one_line
from dqn_btom.pipeline.grid import Grid, acc_dir
from dqn_btom.pipeline.population_cell import RUN, evaluate_cells
from dqn_btom.pipeline.progress import GridProgress, stage_of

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
    """What ``make reproduce-population`` runs: ``experiments/population.yaml``."""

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
    acc: str = "experiments/paper.yaml"
    jobs: int = 2
    threads: int = 1

    def __post_init__(self) -> None:
        if not self.seeds or not self.weathers or not self.fixed_steps:
            raise ValueError("population grid: seeds, weathers and fixed_steps must not be empty")
        for key in ("episodes", "eval_episodes", "change_after", "change_episodes", "jobs", "threads"):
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
            missing += [str(s) for s in self.seeds if s not in acc_grid.seeds]
            if missing:
                raise ValueError(
                    f"population grid: acc grid {self.acc} trains no ACC for {', '.join(missing)}"
                )

    @property
    def acc_grid(self) -> Grid | None:
        """The grid whose ACC stage trains the car's ACC; None for the classical ACC."""
        return None if self.acc == "classical" else Grid.load(self.acc)

    def acc_checkpoint(self, runs_root: Path, weather: str, seed: int | str) -> str:
        """The ``agent.acc_checkpoint`` of a run: the learned ACC of its weather and seed, or null."""
        acc_grid = self.acc_grid
        if acc_grid is None:
            return "null"
        return str(acc_dir((runs_root / acc_grid.name).resolve(), weather, seed) / "checkpoints" / "best.pt")

    @classmethod
    def load(cls, path: str | Path) -> PopulationGrid:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"grid file {path} not found (the population's is experiments/population.yaml)")
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as error:
            raise ValueError(f"grid file {path} is not valid YAML: {' '.join(str(error).split())}") from None
        if not isinstance(data, dict):
            raise ValueError(f"grid file {path} must be a mapping of keys")
        data = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return presets.build(cls, data, "population grid")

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


def train_commands(grid: PopulationGrid, runs_root: Path, force: bool) -> list[list[str]]:
    """The training sweeps, as ``dqn-btom-train`` arguments: one per weather (a learned ACC's checkpoint
    is the weather's own, which a sweep over weathers cannot name), run side by side with a share of the
    jobs each. The ACC stage of the ``acc`` grid, if any, comes before them (always ``reuse=true``: it
    is that grid's, retrained by its own ``--force``)."""
    root = (runs_root / grid.name).resolve()
    jobs = max(1, grid.jobs // len(grid.weathers))
    commands = []
    for weather in grid.weathers:
        base = [o for o in grid.run_overrides(weather, "${seed}", runs_root) if not o.startswith("seed=")]
        commands.append(
            [
                "-m",
                *base,
                f"seed={','.join(str(s) for s in grid.seeds)}",
                f"threads={grid.threads}",
                "progress=false",
                f"reuse={str(not force).lower()}",
                "hydra/launcher=local",
                f"hydra.launcher.n_jobs={jobs}",
                f"hydra.sweep.dir={root / 'acca'}",
                "hydra.sweep.subdir=" + RUN.format(weather=weather, seed="${seed}"),
            ]
        )
    return commands


def acc_command(grid: PopulationGrid, runs_root: Path) -> list[str] | None:
    """The ``acc`` grid's ACC sweep (None for the classical ACC)."""
    acc_grid = grid.acc_grid
    if acc_grid is None:
        return None
    return reproduce.train_commands(acc_grid, (runs_root / acc_grid.name).resolve(), force=False)[0]


# ------------------------------------------------------------------------------ the pipeline
def reproduce_population(grid: PopulationGrid, runs_root: Path, results: Path, force: bool) -> dict[str, Any]:
    from dqn_btom.pipeline import population_report

    root = (runs_root / grid.name).resolve()
    started = time.perf_counter()
    commands = []
    acc = acc_command(grid, runs_root)
    if acc is not None:
        commands.append("dqn-btom-train " + shlex.join(acc))
        progress = GridProgress([stage_of(acc)], jobs=grid.acc_grid.jobs)
        print(f"the ACC ({grid.acc}'s, reused where trained): {progress.total} runs\n$ {commands[-1]}")
        reproduce._run_sweep(acc, lambda line: progress.run_ended(0, line))
    sweeps = train_commands(grid, runs_root, force)
    commands += ["dqn-btom-train " + shlex.join(args) for args in sweeps]
    progress = GridProgress([stage_of(args) for args in sweeps], jobs=grid.jobs)
    print(f"\nthe assistants: {progress.total} runs, {grid.jobs} at a time", flush=True)
    print("\n".join(f"$ {command}" for command in commands[-len(sweeps) :]), flush=True)
    reproduce.run_sweeps_side_by_side(sweeps, progress)
    cells = [(w, s) for w in grid.weathers for s in grid.seeds]
    print(f"\nevaluating {len(cells)} assistants on the held-out drivers, with the baselines", flush=True)
    results_cells = evaluate_cells(grid, runs_root, cells)
    wall = time.perf_counter() - started
    meta = {
        "grid": asdict(grid),
        "runs": str(root),
        "commands": commands,
        "wall_time_s": wall,
        "machine": machine.describe(),
        "finished_at": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    (root / "cells.json").write_text(json.dumps({"meta": meta, "cells": results_cells}))
    summary = population_report.write(meta, results_cells, results)
    print(f"\nresults in {results}/ (wall time {wall / 60:.1f} min)", flush=True)
    print("\n".join(population_report.headline(summary)), flush=True)
    return summary


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="dqn-btom-population", description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="experiments/population.yaml", help="the grid YAML file")
    parser.add_argument("--runs", default="runs/reproduce", help="where the run folders go")
    parser.add_argument("--results", default="results/population", help="where the table and figures go")
    parser.add_argument(
        "--force",
        action="store_true",
        help="retrain every assistant (the ACCs are the acc grid's: its own --force retrains them)",
    )
    parser.add_argument("--report-only", action="store_true", help="rewrite the results from the last cells")
    args = parser.parse_args(argv)
    try:
        grid, _ = load_checked(args.grid)
    except (ValueError, TypeError) as error:
        parser.exit(2, f"dqn-btom-population: error: {one_line(error)}\n")
    if args.report_only:
        from dqn_btom.pipeline import population_report

        cells = Path(args.runs) / grid.name / "cells.json"
        if not cells.is_file():
            parser.exit(
                2, f"dqn-btom-population: error: {cells} not found: run without --report-only first\n"
            )
        saved = json.loads(cells.read_text())
        population_report.write(saved["meta"], saved["cells"], Path(args.results))
        return
    try:
        reproduce_population(grid, Path(args.runs), Path(args.results), force=args.force)
    except subprocess.CalledProcessError as error:
        parser.exit(1, f"dqn-btom-population: training failed (exit {error.returncode}); rerun to resume\n")


if __name__ == "__main__":
    main()
