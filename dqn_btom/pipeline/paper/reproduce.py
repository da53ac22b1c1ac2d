"""``dqn-btom-reproduce``: the paper's grid from scratch — train, evaluate, report (``make reproduce``).

Stages, each a plain command a user could type:

1. ``dqn-btom-train -m agent=acc``: the ACC in every weather and seed, through the grid's launcher
   (:mod:`dqn_btom.pipeline.launch`: joblib here by default, as many runs at a time as the cores allow);
2. ``dqn-btom-train -m agent=acca``, once per weather: both drivers, pixels only and pixels + belief, each
   on the trained ACC of its weather and seed; then (``classical_acc``) pixels + belief on the classical
   ACC, which holds any set gap: what the assistant learns where the ACC can follow it;
3. the baseline assistants (fixed gap, oracle, belief-greedy) on the same envs, evaluated exactly as the
   DQN runs are (same episodes, same seeds), and the ACC's control ceiling (the true-state classical
   controller on the ACC's own actions) through the ACC's evaluation;
4. the safety campaign (:mod:`dqn_btom.pipeline.paper.campaign`): every lead preset, both weathers, every
   seed's learned ACC through its shield beside the classical controller, ``safety_drives`` drives per
   lead and weather; then Table 1 in moving traffic (:mod:`dqn_btom.pipeline.paper.moving_traffic`);
5. :mod:`dqn_btom.pipeline.paper.report`: figures, tables and ``summary.json`` in the results folder,
   and the verdict against the published results (:mod:`dqn_btom.pipeline.paper.verdict`).

Run folders are ``<runs>/<grid>/acc/<weather>-seed<k>`` and
``<runs>/<grid>/acca/<driver>-<weather>-belief_<True|False>[-classical]-seed<k>``. Every run is started with
``reuse=true``: a finished run of the same resolved config is kept, an interrupted one resumes; ``--force``
retrains everything. One grid at a time holds a runs folder (a second is refused in one line); a grid
killed at any point (kill -9 included: its sweeps die with it) and started again finishes with the
numbers of an uninterrupted one.
"""

from __future__ import annotations

import json
import shlex
import time
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from joblib import Parallel, delayed

from dqn_btom.controllers import BASELINES, DiscreteClassicalACC
from dqn_btom.envs.acc_policies import RuledClassicalACC
from dqn_btom.pipeline import cli, launch, machine, runs
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.cli import explained, sweep_combinations, task_overrides
from dqn_btom.pipeline.evaluate import SEEDS, evaluate_baselines_on, moving_lead_tracking
from dqn_btom.pipeline.paper import campaign, moving_traffic, verdict
from dqn_btom.pipeline.paper.grid import (
    ACC_RUN,
    ACCA_RUN,
    IN_SWEEP,
    USE_BELIEF,
    Grid,
    acc_dir,
    acc_suffix,
    acca_dir,
    accs,
    baselines_path,
    ceiling_path,
    seeds_of,
)
from dqn_btom.pipeline.progress import GridProgress, stage_of
from dqn_btom.pipeline.tasks import acc_driving


def _csv(values: Sequence[Any]) -> str:
    return ",".join(str(v) for v in values)


def default_launch(grid: Grid) -> launch.Launch:
    """The grid's jobs on this machine through joblib: as many as the cores allow, at most the grid's."""
    return launch.plan("local", grid.threads, grid.jobs)


def train_commands(grid: Grid, root: Path, force: bool, how: launch.Launch | None = None) -> list[list[str]]:
    """The training sweeps, as ``dqn-btom-train`` argument lists: the ACC, then the ACCA per weather on
    that weather's ACCs, then (``classical_acc``) the ACCA with the belief on the classical ACC; each
    launched ``how`` (:func:`default_launch` if not given)."""
    common = [
        f"experiment={grid.experiment}",
        f"threads={grid.threads}",
        "progress=false",
        f"reuse={str(not force).lower()}",
        *(how or default_launch(grid)).overrides(),
        *grid.overrides,
    ]
    acc_subdir = ACC_RUN.format(**IN_SWEEP)
    commands = [
        ["-m", "agent=acc", f"weather={_csv(grid.weathers)}", f"seed={_csv(grid.seeds)}"]
        + [f"hydra.sweep.dir={root / 'acc'}", f"hydra.sweep.subdir={acc_subdir}", *common, *grid.acc]
    ]

    def acca(weathers: Sequence[str], use_belief: Sequence[bool], acc: str) -> list[str]:
        checkpoint = "null"
        if acc == "learned":  # the ACC of this weather and of the run's own seed
            checkpoint = str(acc_dir(root, weathers[0], "${seed}") / "checkpoints" / "best.pt")
        subdir = ACCA_RUN.format(**IN_SWEEP, acc=acc_suffix(acc))
        return [
            "-m",
            "agent=acca",
            f"weather={_csv(weathers)}",
            f"driver={_csv(grid.drivers)}",
            f"agent.use_belief={_csv(str(b).lower() for b in use_belief)}",
            f"seed={_csv(grid.seeds)}",
            f"agent.acc_checkpoint={checkpoint}",
            f"hydra.sweep.dir={root / 'acca'}",
            f"hydra.sweep.subdir={subdir}",
            *common,
            *grid.acca,
        ]

    commands += [acca([weather], USE_BELIEF, "learned") for weather in grid.weathers]
    if grid.classical_acc:
        commands.append(acca(grid.weathers, (True,), "classical"))
    return commands


def check_stages(grid: Grid, root: Path) -> None:
    """Every stage's runs composed and built as ``dqn-btom-train`` will build them, before anything is
    trained: an unknown name, a wrong type or a bad value in the grid's overrides is a ValueError in one
    line naming the stage. One seed stands for all (the grid checks its seeds); an ACC that does not
    exist yet is checked for fit when its ACCA stage starts."""
    for args in train_commands(grid, root, force=False):
        task = []
        for item in task_overrides(args):
            if item.startswith(("hydra.", "hydra/")):
                continue  # where the runs go and how they launch: the package's own
            key = item.partition("=")[0]
            stand_in = {"seed": f"seed={grid.seeds[0]}", "agent.acc_checkpoint": f"{key}=null"}
            task.append(stand_in.get(key, item))
        for combo in sweep_combinations(task):
            try:
                builder.compose_plan(combo)
            except Exception as error:  # noqa: BLE001  (any composition or validation error: one line)
                stage = " ".join(o for o in combo if o.partition("=")[0] in _STAGE_KEYS)
                raise ValueError(f"stage {stage}: {explained(error, combo)}") from None


_STAGE_KEYS = ("agent", "weather", "driver", "agent.use_belief")


# ------------------------------------------------------------------------------ baselines
def _baseline_overrides(grid: Grid, root: Path, driver: str, weather: str, seed: int, acc: str) -> list[str]:
    checkpoint = acc_dir(root, weather, seed) / "checkpoints" / "best.pt" if acc == "learned" else "null"
    return [
        "agent=acca",
        f"experiment={grid.experiment}",
        f"weather={weather}",
        f"driver={driver}",
        f"seed={seed}",
        "agent.use_belief=true",  # the belief-greedy assistant reads the belief; the others ignore it
        f"agent.acc_checkpoint={checkpoint}",
        *grid.overrides,
        *grid.acca,
    ]


def evaluate_baselines(overrides: list[str], out: Path, threads: int) -> dict[str, Any]:
    """Fixed gap, oracle and belief-greedy on one ACCA env, evaluated as the DQN runs are; cached by key."""
    from dqn_btom.dqn.threads import use_threads

    use_threads(threads)
    cfg, plan = builder.compose_plan(overrides)
    config = builder.resolved(cfg)
    key = runs.run_key({**config, "baselines": BASELINES}, runs.inputs_of(config))
    if out.is_file() and json.loads(out.read_text()).get("key") == key:
        return json.loads(out.read_text())
    episodes, seed = cfg.experiment.eval_episodes, cfg.seed + SEEDS.metrics
    record = {"key": key, "overrides": overrides, **evaluate_baselines_on(plan.env_config, episodes, seed)}
    runs.write_atomic(out, json.dumps(runs.finite(record), indent=2))
    return record


def evaluate_control_ceiling(grid: Grid, weather: str, out: Path) -> dict[str, Any]:
    """What the ACC's action set allows: the true-state ``DiscreteClassicalACC`` on the same ten actions
    and 1 s holds, evaluated exactly as the learned ACC is (set-gap steps, braking leads); and behind
    moving leads what the shield's rule allows (the same controller through the rule on the truth)."""
    cfg, plan = builder.compose_plan(
        ["agent=acc", f"experiment={grid.experiment}", f"weather={weather}", *grid.overrides, *grid.acc]
    )
    config = plan.env_config
    policy = DiscreteClassicalACC(config.accelerations, period=config.decision_period)
    seed = grid.seeds[0] + SEEDS.metrics
    record = acc_driving(config, policy.act, cfg.experiment.eval_episodes, seed)
    ruled = RuledClassicalACC(config)  # the shield every ACC run is evaluated through (tasks.py)
    record["tracking_moving_ruled"] = moving_lead_tracking(ruled.env_config(config), ruled, seed)
    runs.write_atomic(out, json.dumps(runs.finite(record), indent=2))
    return record


# ------------------------------------------------------------------------------ the pipeline
def run_dirs(grid: Grid, root: Path) -> list[Path]:
    """Every run folder the training sweeps fill."""
    dirs = [acc_dir(root, w, s) for w in grid.weathers for s in grid.seeds]
    for acc in accs(grid):
        beliefs = USE_BELIEF if acc == "learned" else (True,)
        dirs += [
            acca_dir(root, d, w, b, s, acc)
            for d in grid.drivers
            for w in grid.weathers
            for b in beliefs
            for s in grid.seeds
        ]
    return dirs


def reproduce(
    grid: Grid,
    runs_root: Path,
    results: Path,
    force: bool = False,
    how: launch.Launch | None = None,
    published: Path | None = None,
) -> dict[str, Any]:
    """Train what is not trained yet, evaluate, write ``results`` (set against the published results in
    ``published``); one grid at a time per runs folder."""
    root = (runs_root / grid.name).resolve()
    how = how or default_launch(grid)
    with launch.exclusive(root, "dqn-btom-reproduce"):
        return _reproduce(replace(grid, jobs=how.jobs), root, results, force, how, published)


def _reproduce(
    grid: Grid, root: Path, results: Path, force: bool, how: launch.Launch, published: Path | None
) -> dict[str, Any]:
    from dqn_btom.pipeline.paper import report

    started = time.perf_counter()
    commands = []
    sweeps, dirs = train_commands(grid, root, force, how), run_dirs(grid, root)
    progress = GridProgress([stage_of(args) for args in sweeps], jobs=grid.jobs)
    print(f"{progress.total} runs in {len(sweeps)} sweeps; {how.line}", flush=True)
    for index, args in enumerate(sweeps):
        commands.append("dqn-btom-train " + shlex.join(args))
        print(f"\n$ {commands[-1]}", flush=True)
        launch.watched(dirs, launch.run_sweep, args, lambda line, i=index: progress.run_ended(i, line))
    jobs = [
        (_baseline_overrides(grid, root, d, w, s, acc), baselines_path(root, d, w, s, acc))
        for acc in accs(grid)
        for d in grid.drivers
        for w in grid.weathers
        for s in grid.seeds
    ]
    print(f"\nbaselines: {', '.join(BASELINES)} on {len(jobs)} envs", flush=True)
    if force:
        for _, out in jobs:
            out.unlink(missing_ok=True)
    pool = Parallel(n_jobs=launch.local_jobs(grid.jobs, grid.threads))
    pool(delayed(evaluate_baselines)(o, out, grid.threads) for o, out in jobs)
    for weather in grid.weathers:
        evaluate_control_ceiling(grid, weather, ceiling_path(root, weather))
    print(f"\nthe safety campaign: {grid.safety_drives} drives per lead and weather", flush=True)
    campaign.run_campaign(grid, root, campaign.Campaign(campaign.leads(), grid.safety_drives), force)
    print("\nTable 1 in moving traffic: the assistants with the lead drawn from the presets", flush=True)
    moving_traffic.evaluate(grid, root, force)
    record = {"grid": asdict(grid), "runs": str(root), "commands": commands, "force": force}
    meta = machine.stamped(record, started)
    wall = meta["wall_time_s"]
    summary = report.write(grid, root, results, meta, published)
    _update_readme(summary, results)
    print(f"\nresults in {results}/ (wall time {wall / 60:.1f} min); Table 1, clear weather:")
    print("\n".join(headline(summary)), flush=True)
    for text in verdict.lines(summary, published):
        print(text, flush=True)
    return summary


def headline(summary: dict[str, Any]) -> list[str]:
    """Table 1's clear-weather success rates beside the paper's, one line per driver and assistant."""
    rows = [r for r in summary.get("table1", []) if r["weather"] == "clear_noon"]
    paper = {r["driver"]: r["success_rate"] for r in rows if r["source"] == "paper"}
    return [
        f"  {r['driver']}, {r['source'].removeprefix('ours: ')}: {r['success_rate']:.0%} success"
        f" (paper {paper[r['driver']]:.0%})"
        for r in rows
        if r["source"] != "paper" and r["driver"] in paper
    ]


def _update_readme(summary: dict[str, Any], results: Path) -> None:
    """The project's own results (``results/``) also rewrite the README's results block."""
    from dqn_btom.pipeline.paper import page

    if results.resolve() == Path("results").resolve():
        page.update_readme(summary, Path("README.md"))


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(prog="dqn-btom-reproduce", description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="grids/paper.yaml", help="the grid YAML file")
    parser.add_argument("--runs", default="runs/reproduce", help="where the run folders go")
    parser.add_argument("--results", default="results", help="where figures, tables and summary go")
    parser.add_argument("--force", action="store_true", help="retrain every run")
    parser.add_argument(
        "--seeds", help="comma-separated seeds instead of the grid's (the runs of seeds it shares are reused)"
    )
    parser.add_argument("--report-only", action="store_true", help="only rewrite the results folder")
    verdict.add_arguments(parser)
    launch.add_arguments(parser)
    args = parser.parse_args(argv)
    if args.publish:
        verdict.publish_from(args, parser)
        return
    try:
        grid = Grid.load(args.grid)
        if args.seeds is not None:
            grid = replace(grid, seeds=seeds_of(args.seeds))
        how = launch.from_arguments(args, grid.threads, grid.jobs)
        verdict.load_published(published := Path(args.published))
    except (ValueError, TypeError) as error:
        parser.exit(2, f"dqn-btom-reproduce: error: {error}\n")
    root = (Path(args.runs) / grid.name).resolve()
    try:
        check_stages(grid, root)
    except ValueError as error:
        parser.exit(2, f"dqn-btom-reproduce: error: grid file {args.grid}, {error}\n")
    try:
        if args.report_only:
            _report_only(grid, root, Path(args.results), published)
            return
        reproduce(grid, Path(args.runs), Path(args.results), force=args.force, how=how, published=published)
    except launch.GridBusyError as error:
        parser.exit(2, f"dqn-btom-reproduce: error: {error}\n")
    except FileNotFoundError as error:
        parser.exit(2, f"dqn-btom-reproduce: error: {error}\n")
    except launch.SweepFailedError as error:
        parser.exit(1, f"dqn-btom-reproduce: {error}\nrerun to resume: the finished runs are reused\n")


def _report_only(grid: Grid, root: Path, results: Path, published: Path | None = None) -> None:
    """Rewrite ``results`` from the runs there are (FileNotFoundError naming the first one missing)."""
    from dqn_btom.pipeline.paper import report

    held = launch.exclusive(root, "dqn-btom-reproduce --report-only") if root.is_dir() else nullcontext()
    with held:  # no runs folder: report.write names the first run missing, and no folder is made
        summary = report.write(grid, root, results, {"grid": asdict(grid), "runs": str(root)}, published)
    _update_readme(summary, results)
    for text in verdict.lines(summary, published):
        print(text, flush=True)


if __name__ == "__main__":
    main()
