"""One cell of the population grid as a job: ``python -m dqn_btom.pipeline.population.cell_job -m
grid=FILE runs=DIR cell.weather=W1,W2 cell.seed=0,1,2 hydra/launcher=NAME``. Each job evaluates one
weather and seed (:func:`dqn_btom.pipeline.population.cell.evaluate_cell`) and writes its record to
``<runs>/<grid name>/cells/<weather>-seed<seed>/cell.json``, reused while its key holds (the grid's
evaluation settings and the assistant's checkpoint by content): ``dqn-btom-population`` sends the cells
through the grid's launcher, so on a cluster nothing heavy runs on the submitting node."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig

from dqn_btom.pipeline import launch, runs
from dqn_btom.pipeline.population.cell import RUN, evaluate_cell
from dqn_btom.pipeline.population.grid import PopulationGrid, load_checked

# how a cell runs, not what it computes; of the seed list only whether the cell is its first (the one
# whose drive with a change of driver is traced, cell.py) changes a cell
_NOT_KEYED = ("jobs", "threads", "seeds")


def record_path(runs_root: Path, grid_name: str, weather: str, seed: int) -> Path:
    """Where one cell's record goes."""
    return (runs_root / grid_name).resolve() / "cells" / RUN.format(weather=weather, seed=seed) / "cell.json"


def cell_key(grid: PopulationGrid, runs_root: Path, weather: str, seed: int) -> str:
    """What a cell's numbers depend on: the grid's evaluation settings, the cell, its assistant's weights."""
    from dataclasses import asdict

    settings = {k: v for k, v in asdict(grid).items() if k not in _NOT_KEYED}
    best = (runs_root / grid.name).resolve() / "acca" / RUN.format(weather=weather, seed=seed)
    inputs = {"assistant_sha256": runs.file_digest(best / "checkpoints" / "best.pt")}
    traced = seed == grid.seeds[0]
    return runs.run_key({"grid": settings, "weather": weather, "seed": seed, "traced": traced}, inputs)


def run_cell(
    grid_file: str,
    runs_root: Path,
    weather: str,
    seed: int,
    threads: int,
    force: bool,
    seeds: Sequence[int] | None = None,
) -> dict[str, Any]:
    """One cell's record: read if up to date, else evaluated and written (atomically); ``seeds``: the
    grid's seed list, where it is not its file's (``dqn-btom-population --seeds``)."""
    grid, _ = load_checked(grid_file)
    if seeds is not None:
        grid = replace(grid, seeds=tuple(seeds))
    path = record_path(runs_root, grid.name, weather, seed)
    key = cell_key(grid, runs_root, weather, seed)
    if not force and path.is_file():
        saved = json.loads(path.read_text())
        if saved.get("key") == key:
            print(f"cell {weather} seed {seed} reused", flush=True)
            return saved["cell"]
    started = time.perf_counter()
    cell = evaluate_cell(grid, runs_root, weather, seed, threads)
    runs.write_atomic(path, json.dumps({"key": key, "cell": cell}))
    rates = {
        name: sum(r["success_rate"] for r in rows) / len(rows)
        for name, rows in cell["steady"].items()
        if name in ("dqn_belief", "belief_greedy")
    }
    success = ", ".join(f"{name} {rate:.1%}" for name, rate in rates.items())
    print(
        f"cell {weather} seed {seed} finished in {time.perf_counter() - started:.0f} s: {success}", flush=True
    )
    return cell


@contextmanager
def _outside_the_app() -> Iterator[None]:
    """The cell composes the package's config as ``dqn-btom-train`` would (``initialize_config_module``),
    which Hydra refuses inside an app: its global state is set aside meanwhile, then put back."""
    from hydra.core.global_hydra import GlobalHydra

    app = GlobalHydra.instance().hydra
    GlobalHydra.instance().clear()
    try:
        yield
    finally:
        GlobalHydra.instance().clear()
        if app is not None:
            GlobalHydra.instance().initialize(app)


@hydra.main(version_base=None, config_path="../../conf", config_name="cell_job")
def main(cfg: DictConfig) -> None:
    launch.follow_grid()
    with _outside_the_app():
        run_cell(
            str(cfg.grid),
            Path(str(cfg.runs)),
            str(cfg.cell.weather),
            int(cfg.cell.seed),
            int(cfg.threads),
            bool(cfg.force),
            None if cfg.seeds is None else [int(s) for s in cfg.seeds],
        )


if __name__ == "__main__":
    main()
