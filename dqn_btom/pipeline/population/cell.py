"""One cell of the population grid (:mod:`dqn_btom.pipeline.population.reproduce`): every held-out driver in
one weather driven by one seed's assistant, the oracle, belief-greedy and production ACCs' fixed steps,
then unannounced changes of driver with each belief variant (:mod:`dqn_btom.pipeline.population.evaluate`
drives them), each a job of :mod:`dqn_btom.pipeline.population.cell_job`; and the calibrations' car, the
same cell's belief-greedy on training drivers (:func:`training_drives`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Protocol

from dqn_btom.controllers import BeliefGreedyAssistant, FixedGapAssistant, OracleAssistant
from dqn_btom.drivers.belief import BeliefConfig
from dqn_btom.envs.acca import ACCAConfig, ACCAEnv
from dqn_btom.envs.acca_config import baseline_env_config
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline import runs
from dqn_btom.pipeline.evaluate import SEEDS
from dqn_btom.pipeline.population.evaluate import (
    Change,
    Drive,
    Policy,
    change_metrics,
    drive,
    drive_many,
    drive_metrics,
    envs_for,
)

RUN = "{weather}-seed{seed}"  # a run's folder under the grid's acca/
TRACE = ("conservative", "aggressive")  # the drive the trace figure shows: who drives, who takes over
SIDE_BY_SIDE = 24  # a calibration's drives at a time (the grid's held-out set is as many)


class CellGrid(Protocol):
    """What a cell reads of its grid (``dqn_btom.pipeline.population.grid.PopulationGrid``, which imports
    this module)."""

    name: str
    seeds: tuple[int, ...]
    eval_episodes: int
    change_after: int
    change_episodes: int
    fixed_steps: tuple[float, ...]
    beliefs: dict[str, dict[str, float]]
    jobs: int
    threads: int

    def run_overrides(self, weather: str, seed: int | str, runs_root: Path | None = None) -> list[str]: ...


def evaluate_cell(grid: CellGrid, runs_root: Path, weather: str, seed: int, threads: int) -> dict[str, Any]:
    """Every held-out driver in one weather, for the assistant of one seed and the baselines."""
    from dqn_btom.dqn.threads import use_threads
    from dqn_btom.pipeline.train import load_agent

    use_threads(threads)
    root = (runs_root / grid.name).resolve()
    _, plan = builder.compose_plan(grid.run_overrides(weather, seed, runs_root))
    config = plan.env_config
    floor, ceiling = config.gap_floor, config.gap_max
    agent = load_agent(
        root / "acca" / RUN.format(weather=weather, seed=seed) / "checkpoints" / "best.pt", plan
    )
    assistants = {**baselines(config), "dqn_belief": lambda obs, _i: agent.act(obs, eval_mode=True)}
    held = config.driver.held_out_drivers()
    start = seed + SEEDS.metrics
    steady = [Drive(d, grid.eval_episodes, start + i) for i, d in enumerate(held)]

    def metrics(envs: list[ACCAEnv], act: Any) -> list[dict[str, Any]]:
        rows = drive_many(envs, act, steady)
        return [
            {"driver": d.name, **drive_metrics(r, config.interval, floor, ceiling)}
            for d, r in zip(held, rows, strict=True)
        ]

    configs = env_configs(config)
    base = configs["belief_greedy"]
    envs = envs_for(base, len(held))
    envs_of = {name: envs if c is base else envs_for(c, len(held)) for name, c in configs.items()}
    oracle_envs, dqn_envs = envs_of["oracle"], envs_of["dqn_belief"]
    out: dict[str, Any] = {"weather": weather, "seed": seed, "set_to": config.set_to}
    out["drivers"] = _describe(envs[0], held)
    out["steady"] = {name: metrics(envs_of[name], act) for name, act in assistants.items()}
    keep = FixedGapAssistant().act
    for gap in grid.fixed_steps:  # a production ACC's step: set once, never changed
        fixed = envs_for(replace(base, initial_set_gap=min(max(gap, floor), ceiling)), len(held))
        out["steady"][f"fixed_{gap:g}"] = metrics(fixed, keep)

    variants = {
        name: envs_for(replace(base, belief=belief_variant(config.belief, keys)), len(held))
        for name, keys in grid.beliefs.items()
    }
    greedy = assistants["belief_greedy"]
    for name, variant in variants.items():
        out["steady"][f"belief_greedy:{name}"] = metrics(variant, greedy)
    drives = {
        **{f"belief_greedy:{n}": (v, greedy) for n, v in variants.items()},
        "oracle": (oracle_envs, assistants["oracle"]),  # told of the change at once: the ceiling
        "dqn_belief": (dqn_envs, assistants["dqn_belief"]),
    }
    out["changes"] = {n: _change_drives(grid, held, e, act, start + 1000) for n, (e, act) in drives.items()}
    if seed == grid.seeds[0]:
        out["trace"] = _trace(grid, dqn_envs[0], held, assistants["dqn_belief"], start + 5000)
    return runs.finite(out)


def belief_variant(belief: BeliefConfig, keys: dict[str, float]) -> BeliefConfig:
    """The assistant's belief (its grid and drift) with its change model off, then ``keys`` applied: a
    variant names its own change model (``hazard``, ``change_threshold``), if any."""
    return replace(belief, **{"hazard": 0.0, "change_threshold": 0.0, **keys})


def baselines(config: ACCAConfig) -> dict[str, Any]:
    """The oracle and belief-greedy, with the set action where the assistant has it."""
    bounds, can_set = (config.gap_floor, config.gap_max, config.gap_step), config.set_to == "belief"
    return {
        "oracle": OracleAssistant(*bounds, can_set).act,
        "belief_greedy": BeliefGreedyAssistant(*bounds, can_set).act,
    }


def env_configs(config: ACCAConfig) -> dict[str, ACCAConfig]:
    """The env each assistant drives (oracle, belief-greedy, the DQN): the baselines speak the actions
    with keep (``baseline_env_config``; the fixed steps and belief variants drive belief-greedy's env),
    the oracle's set action goes to the truth, the DQN drives the actions it learned with."""
    base = baseline_env_config(config)
    oracle = replace(base, set_to="truth") if config.set_to != "none" else base
    return {"oracle": oracle, "belief_greedy": base, "dqn_belief": config}


@dataclass(frozen=True)
class TrainingDrives:
    """A calibration's car (one weather and seed of the grid) and the training drivers it drives:
    belief-greedy with the calibration's belief, ``SIDE_BY_SIDE`` drives at a time on a learned ACC."""

    config: ACCAConfig  # the assistant's env config, as the grid composes it
    envs: list[ACCAEnv]  # belief-greedy's, with the calibration's belief
    act: Policy
    drivers: list[Any]  # the first ``drivers`` of the population's training pool
    start: int  # the first drive's seed

    def run(self, drives: Sequence[Drive]) -> Iterator[tuple[int, list[list[dict[str, Any]]]]]:
        """``drive_many`` over ``drives``, as many at a time as there are envs: per chunk, how many
        envs drove and their records."""
        for begin in range(0, len(drives), len(self.envs)):
            chunk = drives[begin : begin + len(self.envs)]
            yield len(chunk), drive_many(self.envs[: len(chunk)], self.act, chunk)


def training_drives(
    grid: CellGrid,
    runs_root: Path,
    weather: str,
    seed: int,
    drivers: int,
    threads: int,
    belief: Callable[[ACCAConfig, BeliefConfig], BeliefConfig],
) -> TrainingDrives:
    """The calibrations' set-up: the grid's car of ``weather`` and ``seed`` on ``threads`` threads, its
    first ``drivers`` training drivers, and belief-greedy's envs with the belief ``belief(assistant's
    config, belief-greedy's belief)`` returns."""
    from dqn_btom.dqn.threads import use_threads

    use_threads(threads)
    _, plan = builder.compose_plan(grid.run_overrides(weather, seed, runs_root))
    config = plan.env_config
    base = env_configs(config)["belief_greedy"]
    driving = replace(base, belief=belief(config, base.belief))
    training = config.driver.training_drivers()[:drivers]
    envs = envs_for(driving, min(SIDE_BY_SIDE, len(training)))
    act = baselines(config)["belief_greedy"]
    return TrainingDrives(config, envs, act, training, seed + SEEDS.calibration)


def _trace(grid: CellGrid, env: ACCAEnv, held: Sequence[Any], act: Any, seed: int) -> dict[str, Any]:
    """The drive the trace figure shows: ``TRACE[0]`` drives, ``TRACE[1]`` takes over unannounced."""
    first, second = (next(d for d in held if d.name == n) for n in TRACE)
    records = drive(env, act, first, grid.change_episodes, seed, Change(second, grid.change_after))
    return {"driver": TRACE[0], "then": TRACE[1], "after": grid.change_after, "records": records}


def _change_drives(
    grid: CellGrid, held: Sequence[Any], envs: list[ACCAEnv], act: Any, seed: int
) -> list[dict[str, Any]]:
    """Each held-out driver, then (unannounced) the one half the range of preferred gaps away."""
    pairs = change_pairs(envs[0], held)
    drives = [
        Drive(held[first], grid.change_episodes, seed + first, Change(held[second], grid.change_after))
        for first, second in pairs
    ]
    config = envs[0].config
    rows = []
    for (first, second), records in zip(pairs, drive_many(envs, act, drives), strict=True):
        row = change_metrics(records, grid.change_after, config.gap_floor, config.gap_max)
        rows.append({"driver": held[first].name, "then": held[second].name, **row})
    return rows


def change_pairs(env: ACCAEnv, drivers: Sequence[Any]) -> list[tuple[int, int]]:
    """(who drives, who takes over) as indices into ``drivers``: each driver, then the one half the
    range of preferred gaps (in ``env``'s weather) away."""
    by_gap = sorted(range(len(drivers)), key=lambda i: env.driver_preference(drivers[i]))
    return [(first, by_gap[(k + len(by_gap) // 2) % len(by_gap)]) for k, first in enumerate(by_gap)]


def _describe(env: ACCAEnv, drivers: Sequence[Any]) -> list[dict[str, Any]]:
    """Each held-out driver's parameters and preferred gap in this weather."""
    return [{**asdict(d), "preferred_here": env.driver_preference(d)} for d in drivers]
