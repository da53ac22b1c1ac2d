"""The change detector's threshold, chosen on training drivers (issue 13), never on the held-out ones.

Belief-greedy drives the population's *training* drivers on the population grid's own cars (its
weathers, its seeds' learned ACCs, its belief), steady and with an unannounced change of driver, with
the detector recording only (a threshold no drive reaches). Every observation's log predictive ratio
(``BeliefFilter.last_log_ratio``, the CUSUM's increment) is kept, interval by interval, and replayed
through Page's CUSUM at each candidate threshold (:func:`replay_flags`, the filter's own rule). Up to a
drive's first flag the replay is exact — a flag is the only thing a threshold changes — so a change's
delay is exact wherever no false alarm came before it; after a false alarm on a steady drive the
replay goes on without swapping the belief (the restarted belief it would take has seen that same
driver), an approximation the grid's own held-out drives then check.

The rule (:func:`choose`): the lowest threshold whose false alarms on the training drivers stay within a
budget in every weather (by default half the issue's "at most one per 10 hours"), the margin for
drivers and ACCs not seen here.

    python -m dqn_btom.pipeline.population.detector_calibration --grid grids/population.yaml
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from joblib import Parallel, delayed

from dqn_btom.drivers.belief import BeliefConfig, page_step
from dqn_btom.drivers.model import NONE
from dqn_btom.envs.acca import ACCAConfig, ACCAEnv
from dqn_btom.pipeline import cli, launch, machine, runs
from dqn_btom.pipeline.cli import one_line
from dqn_btom.pipeline.population.cell import belief_variant, change_pairs, training_drives
from dqn_btom.pipeline.population.evaluate import Change, Drive
from dqn_btom.pipeline.population.grid import PopulationGrid, load_for_calibration

Event = tuple[float, bool]  # an observation's log predictive ratio, and whether the driver intervened at it
RECORD_ONLY = 1.0e9  # nats: a threshold no drive reaches, so the detector records and never flags
THRESHOLDS = (6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 16.0)
SIDE_BY_SIDE = 24  # drives at a time (the grid's held-out set is as many)


def _cusum(
    intervals: Sequence[Sequence[float]], threshold: float, allowance: float
) -> Iterator[tuple[int, bool]]:
    """(interval, flagged) for every observation, by the filter's own rule (``page_step``)."""
    statistic = 0.0
    for interval, ratios in enumerate(intervals):
        for ratio in ratios:
            statistic, flagged = page_step(statistic, ratio, threshold, allowance)
            yield interval, flagged


def replay_flags(ratios: Sequence[Sequence[float]], threshold: float, allowance: float = 0.0) -> list[int]:
    """The flags the detector at ``threshold`` raises in each interval, from the intervals' log
    predictive ratios."""
    flags = [0] * len(ratios)
    for interval, flagged in _cusum(ratios, threshold, allowance):
        flags[interval] += flagged
    return flags


def flag_delay(
    events: Sequence[Sequence[Event]], after: int, threshold: float, allowance: float = 0.0
) -> float:
    """The new driver's interventions until the change at interval ``after`` is flagged (inf:
    never), up to the observation that flagged it (``evaluate.change_metrics``'s count); the
    statistic runs from the drive's start, as the filter's does."""
    interventions = (intervened for observations in events for _, intervened in observations)
    count = 0
    for (interval, flagged), intervened in zip(
        _cusum(ratios_of(events), threshold, allowance), interventions, strict=True
    ):
        count += intervened and interval >= after
        if flagged and interval >= after:
            return float(count)
    return float("inf")


class RatioRecorder:
    """Keeps every observation of one env's belief, one list per ``step`` (an interval): its log
    predictive ratio and whether it was a check at which the driver intervened."""

    def __init__(self, env: ACCAEnv) -> None:
        self.intervals: list[list[Event]] = []
        self._current: list[Event] = []
        update, observe_action, step = env.belief.update, env.observer.observe_action, env.step

        def recorded_update(*args: Any, **kwargs: Any) -> bool:
            flagged = update(*args, **kwargs)
            self._current.append((env.belief.last_log_ratio, False))
            return flagged

        def recorded_action(gap: float, action: int) -> bool:
            flagged = observe_action(gap, action)
            if action != NONE:  # the intervention begins at this check (``Takeover.tick``)
                self._current[-1] = (self._current[-1][0], True)
            return flagged

        def recorded_step(*args: Any, **kwargs: Any) -> Any:
            out = step(*args, **kwargs)
            self.intervals.append(self._current)
            self._current = []
            return out

        env.belief.update, env.observer.observe_action, env.step = (
            recorded_update,
            recorded_action,
            recorded_step,
        )

    def take(self) -> list[list[Event]]:
        """The intervals recorded since the last ``take``."""
        out, self.intervals, self._current = self.intervals, [], []
        return out


def ratios_of(events: Sequence[Sequence[Event]]) -> list[list[float]]:
    return [[ratio for ratio, _ in observations] for observations in events]


def calibrate_cell(
    grid: PopulationGrid,
    runs_root: Path,
    weather: str,
    seed: int,
    drivers: int,
    threads: int,
    allowance: float | None = None,
) -> dict[str, Any]:
    """The first ``drivers`` training drivers of one weather and seed's car, steady and then each with a
    change of driver, recorded with the detector's ``allowance`` (None: the grid's)."""

    def recording(config: ACCAConfig, _: BeliefConfig) -> BeliefConfig:
        kept = config.belief.change_allowance if allowance is None else allowance
        return belief_variant(config.belief, {"change_threshold": RECORD_ONLY, "change_allowance": kept})

    car = training_drives(grid, runs_root, weather, seed, drivers, threads, recording)
    config, training, start = car.config, car.drivers, car.start
    allowance = car.envs[0].config.belief.change_allowance  # the one recorded (the grid's if None)
    recorders = [RatioRecorder(env) for env in car.envs]
    steady = [Drive(d, grid.eval_episodes, start + i) for i, d in enumerate(training)]
    changes = [
        Drive(training[a], grid.change_episodes, start + 1000 + a, Change(training[b], grid.change_after))
        for a, b in change_pairs(car.envs[0], training)
    ]

    def recorded(drives: list[Drive]) -> list[list[list[Event]]]:
        return [recorder.take() for count, _ in car.run(drives) for recorder in recorders[:count]]

    steady_drives, change_drives = recorded(steady), recorded(changes)
    hours = sum(len(events) for events in steady_drives) * config.interval / 3600.0
    rows = [_row(steady_drives, change_drives, grid.change_after, t, allowance) for t in THRESHOLDS]
    return {
        "weather": weather,
        "seed": seed,
        "allowance": allowance,
        "drivers": len(training),
        "hours": hours,
        "rows": rows,
    }


def _row(
    steady: Sequence[Sequence[Sequence[Event]]],
    changes: Sequence[Sequence[Sequence[Event]]],
    after: int,
    threshold: float,
    allowance: float,
) -> dict[str, Any]:
    """What the detector at ``threshold`` would have done on the recorded drives."""
    delays = [flag_delay(e, after, threshold, allowance) for e in changes]
    return {
        "threshold": threshold,
        "false_alarms": sum(sum(replay_flags(ratios_of(e), threshold, allowance)) for e in steady),
        "within_2": sum(d <= 2 for d in delays),
        "flagged": sum(d < float("inf") for d in delays),
        "changes": len(delays),
    }


def summarise(cells: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Per weather and threshold, over its seeds: false alarms per 10 h, changes flagged within 2."""
    out: dict[str, list[dict[str, Any]]] = {}
    for weather in dict.fromkeys(c["weather"] for c in cells):
        mine = [c for c in cells if c["weather"] == weather]
        hours = sum(c["hours"] for c in mine)
        rows = []
        for k, threshold in enumerate(THRESHOLDS):
            alarms = sum(c["rows"][k]["false_alarms"] for c in mine)
            changes = sum(c["rows"][k]["changes"] for c in mine)
            rows.append(
                {
                    "threshold": threshold,
                    "false_alarms_per_10h": 10.0 * alarms / hours,
                    "flag_within_2": sum(c["rows"][k]["within_2"] for c in mine) / changes,
                    "flagged": sum(c["rows"][k]["flagged"] for c in mine) / changes,
                    "hours": hours,
                    "changes": changes,
                }
            )
        out[weather] = rows
    return out


def choose(summary: dict[str, list[dict[str, Any]]], budget: float) -> float | None:
    """The lowest threshold whose false alarms per 10 h stay within ``budget`` in every weather."""
    for k, threshold in enumerate(THRESHOLDS):
        if all(rows[k]["false_alarms_per_10h"] <= budget for rows in summary.values()):
            return threshold
    return None


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(
        prog="python -m dqn_btom.pipeline.population.detector_calibration",
        description=__doc__.splitlines()[0],
    )
    parser.add_argument("--grid", default="grids/population.yaml", help="the population grid YAML")
    parser.add_argument("--runs", default="runs/reproduce", help="where the acc grid's runs are")
    parser.add_argument("--drivers", type=int, default=48, help="training drivers per weather and seed")
    parser.add_argument("--budget", type=float, default=0.5, help="false alarms per 10 h allowed")
    parser.add_argument(
        "--allowance", type=float, default=None, help="the detector's allowance (nats; default: the grid's)"
    )
    parser.add_argument(
        "--out",
        help="the JSON written (default: RUNS/calibration/detector-STAMP.json; the docs cite "
        "results/population/detector_calibration.json)",
    )
    args = parser.parse_args(argv)
    grid = _checked(parser, args)
    runs_root = Path(args.runs)
    started = time.perf_counter()
    cells = Parallel(n_jobs=launch.local_jobs(grid.jobs, grid.threads))(
        delayed(calibrate_cell)(grid, runs_root, w, s, args.drivers, grid.threads, args.allowance)
        for w in grid.weathers
        for s in grid.seeds
    )
    summary = summarise(cells)
    out = {
        "grid": args.grid,
        "drivers": args.drivers,
        "budget_per_10h": args.budget,
        "allowance": cells[0]["allowance"],
        "chosen": choose(summary, args.budget),
        "summary": summary,
        "cells": cells,
    }
    path = args.out or runs.stamped(Path(args.runs) / "calibration", "detector")
    out = machine.write_record(path, out, started)
    for weather, rows in summary.items():
        print(f"{weather}: threshold, false alarms / 10 h, changes flagged within 2")
        for row in rows:
            print(
                f"  {row['threshold']:5.1f}  {row['false_alarms_per_10h']:5.2f}  {row['flag_within_2']:.1%}"
            )
    print(
        f"allowance {out['allowance']} nats: threshold {out['chosen']} nats chosen "
        f"(budget {args.budget} false alarms / 10 h); written to {path}"
    )


def _checked(parser: argparse.ArgumentParser, args: argparse.Namespace) -> PopulationGrid:
    """The grid, once every argument is checked and the acc grid's ACCs are there (else one line)."""
    try:
        if not 0 <= args.budget < float("inf"):
            raise ValueError(f"--budget must be a finite number >= 0, got {args.budget}")
        if args.allowance is not None and not 0 <= args.allowance < float("inf"):
            raise ValueError(f"--allowance must be a finite number >= 0, got {args.allowance}")
        return load_for_calibration(args.grid, Path(args.runs), args.drivers)
    except (ValueError, TypeError) as error:
        parser.exit(2, f"{parser.prog}: error: {one_line(error)}\n")


if __name__ == "__main__":
    main()
