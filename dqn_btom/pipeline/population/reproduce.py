"""``dqn-btom-population``: one assistant for every driver (``make reproduce-population``).

1. ``dqn-btom-train -m agent=acca driver=population``: one ACCA (DQN, pixels + belief) per weather and
   seed, trained on drivers drawn from the population's training pool (a new driver every
   ``acca.episodes_per_driver`` episodes);
2. every held-out driver (none met in training) driven by that assistant, the oracle, belief-greedy and
   production ACCs' fixed steps; then unannounced changes of driver, with the plain filter, hazard-rate
   forgetting and the change detector (:mod:`dqn_btom.pipeline.population.cell`);
3. :mod:`dqn_btom.pipeline.population.report`: the table, two figures and ``summary.json``.

The ACC in the car is the paper grid's learned pixel ACC of the run's weather and seed (``acc``; that
grid's ACC stage runs first and reuses what ``make reproduce`` trained), or, with ``acc: classical``,
the constant-time-gap controller. With a learned ACC the held-out drives of one assistant run side by
side and the ACC's decisions are batched across them (``evaluate.drive_many``).
"""

from __future__ import annotations

import json
import shlex
import time
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from dqn_btom.pipeline import cli, launch, machine, runs
from dqn_btom.pipeline.cli import one_line
from dqn_btom.pipeline.paper import reproduce, verdict
from dqn_btom.pipeline.paper.grid import acc_dir, seeds_of
from dqn_btom.pipeline.population import cell_job
from dqn_btom.pipeline.population.cell import RUN
from dqn_btom.pipeline.population.grid import PopulationGrid, load_checked
from dqn_btom.pipeline.progress import GridProgress, stage_of


def default_launch(grid: PopulationGrid) -> launch.Launch:
    """The grid's jobs on this machine through joblib: as many as the cores allow, at most the grid's."""
    return launch.plan("local", grid.threads, grid.jobs)


def train_commands(
    grid: PopulationGrid, runs_root: Path, force: bool, how: launch.Launch | None = None
) -> list[list[str]]:
    """The training sweeps, as ``dqn-btom-train`` arguments: one per weather (a learned ACC's checkpoint
    is the weather's own, which a sweep over weathers cannot name), run side by side with a share of the
    jobs each, launched ``how``. The ACC stage of the ``acc`` grid, if any, comes before them (always
    ``reuse=true``: it is that grid's, retrained by its own ``--force``)."""
    root = (runs_root / grid.name).resolve()
    how = how or default_launch(grid)
    jobs = launch.share(how, len(grid.weathers))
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
                *how.overrides(jobs),
                f"hydra.sweep.dir={root / 'acca'}",
                "hydra.sweep.subdir=" + RUN.format(weather=weather, seed="${seed}"),
            ]
        )
    return commands


def acc_command(grid: PopulationGrid, runs_root: Path, how: launch.Launch | None = None) -> list[str] | None:
    """The ``acc`` grid's ACC sweep (None for the classical ACC), launched ``how``."""
    acc_grid = grid.acc_grid
    if acc_grid is None:
        return None
    how = how or default_launch(grid)
    return reproduce.train_commands(acc_grid, (runs_root / acc_grid.name).resolve(), False, how)[0]


def cell_command(
    grid_file: str, grid: PopulationGrid, runs_root: Path, force: bool, how: launch.Launch
) -> list[str]:
    """The evaluation cells as one sweep of :mod:`dqn_btom.pipeline.population.cell_job`, every weather x
    seed a job, launched ``how``."""
    root = (runs_root / grid.name).resolve()
    return [
        "-m",
        f"grid={Path(grid_file).resolve()}",
        f"runs={runs_root.resolve()}",
        f"cell.weather={','.join(grid.weathers)}",
        f"cell.seed={','.join(str(s) for s in grid.seeds)}",
        f"threads={grid.threads}",
        f"force={str(force).lower()}",
        f"seeds=[{','.join(str(s) for s in grid.seeds)}]",  # a list, not swept: the seeds of this run
        *how.overrides(),
        f"hydra.sweep.dir={root / 'cells'}",
    ]


# ------------------------------------------------------------------------------ the pipeline
def reproduce_population(
    grid: PopulationGrid,
    runs_root: Path,
    results: Path,
    force: bool,
    how: launch.Launch | None = None,
    grid_file: str = "grids/population.yaml",
    published: Path | None = None,
) -> dict[str, Any]:
    """Train what is not trained yet, evaluate every cell, write ``results`` with the verdict against
    the runs of this grid in ``published``; one grid per runs folder."""
    root = (runs_root / grid.name).resolve()
    how = how or default_launch(grid)
    with launch.exclusive(root, "dqn-btom-population"):
        grid = replace(grid, jobs=how.jobs)
        return _reproduce(grid, grid_file, runs_root, results, force, how, published)


def _reproduce(
    grid: PopulationGrid,
    grid_file: str,
    runs_root: Path,
    results: Path,
    force: bool,
    how: launch.Launch,
    published: Path | None,
) -> dict[str, Any]:
    from dqn_btom.pipeline.population import report

    root = (runs_root / grid.name).resolve()
    started = time.perf_counter()
    commands = []
    print(how.line, flush=True)
    acc = acc_command(grid, runs_root, how)
    if acc is not None:
        commands.append("dqn-btom-train " + shlex.join(acc))
        progress = GridProgress([stage_of(acc)], jobs=how.jobs)
        print(f"the ACC ({grid.acc}'s, reused where trained): {progress.total} runs\n$ {commands[-1]}")
        acc_grid = grid.acc_grid
        acc_runs = [
            acc_dir((runs_root / acc_grid.name).resolve(), w, s) for w in grid.weathers for s in grid.seeds
        ]
        launch.watched(acc_runs, launch.run_sweep, acc, lambda line: progress.run_ended(0, line))
    sweeps = train_commands(grid, runs_root, force, how)
    commands += ["dqn-btom-train " + shlex.join(args) for args in sweeps]
    progress = GridProgress([stage_of(args) for args in sweeps], jobs=how.jobs)
    print(f"\nthe assistants: {progress.total} runs", flush=True)
    print("\n".join(f"$ {command}" for command in commands[-len(sweeps) :]), flush=True)
    assistants = [root / "acca" / RUN.format(weather=w, seed=s) for w in grid.weathers for s in grid.seeds]
    launch.watched(assistants, launch.run_sweeps_side_by_side, sweeps, progress)
    results_cells = _evaluate_cells(grid, grid_file, runs_root, force, how, commands)
    meta = machine.stamped({"grid": asdict(grid), "runs": str(root), "commands": commands}, started)
    wall = meta["wall_time_s"]
    runs.write_atomic(cells_path(root, grid.seeds), json.dumps({"meta": meta, "cells": results_cells}))
    summary = report.write(meta, results_cells, results, published)
    print(f"\nresults in {results}/ (wall time {wall / 60:.1f} min)", flush=True)
    print("\n".join(report.headline(summary)), flush=True)
    for text in verdict.lines(summary, published):
        print(text, flush=True)
    return summary


def _evaluate_cells(
    grid: PopulationGrid,
    grid_file: str,
    runs_root: Path,
    force: bool,
    how: launch.Launch,
    commands: list[str],
) -> list[dict[str, Any]]:
    """Every weather and seed's cell through the cell jobs (the command added to ``commands``), reusing
    those up to date; their records, in the grid's order."""
    cells = [(w, s) for w in grid.weathers for s in grid.seeds]
    print(f"\nevaluating {len(cells)} assistants on the held-out drivers, with the baselines", flush=True)
    args = cell_command(grid_file, grid, runs_root, force, how)
    commands.append(f"python -m {CELL_JOB} " + shlex.join(args))
    print(f"$ {commands[-1]}", flush=True)
    done = iter(range(1, len(cells) + 1))
    started = time.perf_counter()

    def cell_ended(line: str) -> str:
        k = next(done)
        elapsed = time.perf_counter() - started
        left = elapsed * (len(cells) - k) / k
        return f"[{k}/{len(cells)} cells, {elapsed / 60:.1f} min elapsed, about {left / 60:.1f} min left]"

    records = [cell_job.record_path(runs_root, grid.name, w, s) for w, s in cells]
    jobs = [p.parent for p in records]
    launch.watched(jobs, launch.run_sweep, args, cell_ended, CELL_JOB, _is_cell_end, marker="cell.json")
    return [json.loads(p.read_text())["cell"] for p in records]


CELL_JOB = "dqn_btom.pipeline.population.cell_job"


def cells_path(root: Path, seeds: Sequence[int]) -> Path:
    """The record of the evaluated cells of these seeds, which ``--report-only`` rewrites the results from:
    a run with other seeds (``--seeds``) keeps its own beside it; the cells themselves are shared."""
    return root / f"cells-seeds-{'-'.join(map(str, seeds))}.json"


def _is_cell_end(line: str) -> bool:
    return line.startswith("cell ") and (" finished in " in line or line.rstrip().endswith(" reused"))


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(prog="dqn-btom-population", description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="grids/population.yaml", help="the grid YAML file")
    parser.add_argument("--runs", default="runs/reproduce", help="where the run folders go")
    parser.add_argument("--results", default="results/population", help="where the table and figures go")
    parser.add_argument(
        "--force",
        action="store_true",
        help="retrain every assistant (the ACCs are the acc grid's: its own --force retrains them)",
    )
    parser.add_argument(
        "--seeds",
        help="comma-separated seeds instead of the grid's (the runs and cells of seeds it shares are reused)",
    )
    parser.add_argument("--report-only", action="store_true", help="rewrite the results from the last cells")
    verdict.add_arguments(parser)
    launch.add_arguments(parser)
    args = parser.parse_args(argv)
    if args.publish:
        verdict.publish_from(args, parser)
        return
    try:
        grid, _ = load_checked(args.grid)
        if args.seeds is not None:
            grid = replace(grid, seeds=seeds_of(args.seeds))
        how = launch.from_arguments(args, grid.threads, grid.jobs)
        verdict.load_published(published := Path(args.published))
    except (ValueError, TypeError) as error:
        parser.exit(2, f"dqn-btom-population: error: {one_line(error)}\n")
    if args.report_only:
        from dqn_btom.pipeline.population import report

        cells = cells_path(Path(args.runs) / grid.name, grid.seeds)
        if not cells.is_file():
            parser.exit(
                2, f"dqn-btom-population: error: {cells} not found: run without --report-only first\n"
            )
        saved = json.loads(cells.read_text())
        summary = report.write(saved["meta"], saved["cells"], Path(args.results), published)
        print("\n".join(verdict.lines(summary, published)), flush=True)
        return
    try:
        reproduce_population(grid, Path(args.runs), Path(args.results), args.force, how, args.grid, published)
    except launch.GridBusyError as error:
        parser.exit(2, f"dqn-btom-population: error: {error}\n")
    except launch.SweepFailedError as error:
        parser.exit(1, f"dqn-btom-population: {error}\nrerun to resume: what finished is reused\n")


if __name__ == "__main__":
    main()
