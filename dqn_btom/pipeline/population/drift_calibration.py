"""The belief's drift per weather, chosen on training drivers (issue 13), never on the held-out ones.

The belief's random walk (``belief.drift``, s per interval) sets how wide its 90% credible interval
stays between a driver's rare interventions: too little and it misses the preferred gap, too much and
it holds it always. Belief-greedy (the grid's belief, detector and set action) drives the population's
first *training* drivers on the population grid's own cars (its weathers, its seeds' learned ACCs) at
each candidate drift, 25 minutes each from drives seeded from ``SEEDS.calibration``; the share of
intervals whose interval covers the driver's preferred gap is averaged over drivers and seeds.

The rule (:func:`choose`): per weather, the drift whose coverage lies nearest the target (0.9 by
default, the middle of the issue's 85–95%); the grid then sets it (``weather_overrides``).

    python -m dqn_btom.pipeline.population.drift_calibration --grid grids/population.yaml
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from dqn_btom.pipeline import cli, launch, machine, runs
from dqn_btom.pipeline.cli import one_line
from dqn_btom.pipeline.population.cell import training_drives
from dqn_btom.pipeline.population.evaluate import Drive, drive_metrics
from dqn_btom.pipeline.population.grid import PopulationGrid, load_for_calibration

DRIFTS = (0.0175, 0.02, 0.0225, 0.025, 0.035)  # s per interval; the paper grid's is 0.02


def cover_cell(
    grid: PopulationGrid, runs_root: Path, weather: str, seed: int, drift: float, drivers: int, threads: int
) -> dict[str, Any]:
    """The first ``drivers`` training drivers of one weather and seed's car, driven by belief-greedy
    with the belief's drift at ``drift``: the interval's coverage, the success, the false alarms."""
    car = training_drives(
        grid, runs_root, weather, seed, drivers, threads, lambda _, belief: replace(belief, drift=drift)
    )
    config, training = car.config, car.drivers
    drives = [Drive(d, grid.eval_episodes, car.start + i) for i, d in enumerate(training)]
    metrics = [
        drive_metrics(records, config.interval, config.gap_floor, config.gap_max)
        for _, chunk in car.run(drives)
        for records in chunk
    ]
    return {
        "weather": weather,
        "seed": seed,
        "drift": drift,
        "drivers": len(training),
        "coverage": float(np.mean([m["credible_coverage"] for m in metrics])),
        "success": float(np.mean([m["success_rate"] for m in metrics])),
        "false_alarms": int(sum(m["false_alarms"] for m in metrics)),
    }


def summarise(cells: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Per weather and drift, over its seeds: the mean coverage and success, each seed's coverage."""
    out: dict[str, list[dict[str, Any]]] = {}
    for weather in dict.fromkeys(c["weather"] for c in cells):
        rows = []
        for drift in dict.fromkeys(c["drift"] for c in cells if c["weather"] == weather):
            mine = [c for c in cells if c["weather"] == weather and c["drift"] == drift]
            rows.append(
                {
                    "drift": drift,
                    "coverage": float(np.mean([c["coverage"] for c in mine])),
                    "coverage_by_seed": [c["coverage"] for c in mine],
                    "success": float(np.mean([c["success"] for c in mine])),
                    "false_alarms": sum(c["false_alarms"] for c in mine),
                }
            )
        out[weather] = rows
    return out


def choose(summary: dict[str, list[dict[str, Any]]], target: float) -> dict[str, float]:
    """Per weather, the drift whose mean coverage lies nearest ``target`` (a tie: the smaller drift)."""
    return {
        weather: min(rows, key=lambda row: (abs(row["coverage"] - target), row["drift"]))["drift"]
        for weather, rows in summary.items()
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(
        prog="python -m dqn_btom.pipeline.population.drift_calibration", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--grid", default="grids/population.yaml", help="the population grid YAML")
    parser.add_argument("--runs", default="runs/reproduce", help="where the acc grid's runs are")
    parser.add_argument("--drivers", type=int, default=24, help="training drivers per weather and seed")
    parser.add_argument("--target", type=float, default=0.9, help="the coverage to come nearest")
    parser.add_argument("--drifts", type=float, nargs="+", default=list(DRIFTS), help="s per interval")
    parser.add_argument(
        "--out",
        help="the JSON written (default: RUNS/calibration/drift-STAMP.json; the docs cite "
        "results/population/drift_calibration.json)",
    )
    args = parser.parse_args(argv)
    try:
        if not 0 < args.target < 1:
            raise ValueError(f"--target must lie strictly between 0 and 1, got {args.target}")
        bad = [d for d in args.drifts if not (math.isfinite(d) and d >= 0)]
        if bad:
            raise ValueError(f"--drifts must be finite numbers >= 0, got {bad[0]}")
        grid = load_for_calibration(args.grid, Path(args.runs), args.drivers)
    except (ValueError, TypeError) as error:
        parser.exit(2, f"{parser.prog}: error: {one_line(error)}\n")
    started = time.perf_counter()
    cells = Parallel(n_jobs=launch.local_jobs(grid.jobs, grid.threads))(
        delayed(cover_cell)(grid, Path(args.runs), w, s, d, args.drivers, grid.threads)
        for w in grid.weathers
        for d in args.drifts
        for s in grid.seeds
    )
    summary = summarise(cells)
    out = {
        "grid": args.grid,
        "drivers": args.drivers,
        "target": args.target,
        "chosen": choose(summary, args.target),
        "summary": summary,
        "cells": cells,
    }
    path = args.out or runs.stamped(Path(args.runs) / "calibration", "drift")
    out = machine.write_record(path, out, started)
    for weather, rows in summary.items():
        print(f"{weather}: drift, coverage of the preferred gap (mean; by seed), belief-greedy's success")
        for row in rows:
            by_seed = " / ".join(f"{c:.1%}" for c in row["coverage_by_seed"])
            print(f"  {row['drift']:.4f}  {row['coverage']:.1%} ({by_seed})  {row['success']:.1%}")
    chosen = ", ".join(f"{w} {d:g}" for w, d in out["chosen"].items())
    print(f"drift nearest {args.target:.0%} coverage: {chosen}; written to {path}")


if __name__ == "__main__":
    main()
