"""Table 1 in moving traffic: each trained assistant (pixels + belief) and the oracle and belief-greedy
baselines on the ACCA of its run, with the lead drawn anew each episode from the paper's lead and the
moving presets (the ACC env's ``lead_mix``): what the assistant is worth where the lead does not keep
its speed, on the learned ACC against the classical one. Nothing is retrained: every assistant was
trained behind the paper's lead, and is evaluated as its run was (its ten metrics episodes, the same
seed), only the lead differs.

One JSON per run in ``<root>/moving_traffic/``, keyed by the run's own key and the mix, so a finished
cell is kept across an interruption and a retrained run is evaluated again.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from joblib import Parallel, delayed

from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline import launch, runs
from dqn_btom.pipeline.evaluate import MOVING_LEADS, SEEDS, evaluate_baselines_on, evaluate_policy
from dqn_btom.pipeline.paper.grid import Grid, acc_suffix, acca_dir, accs

ASSISTANTS = ("oracle", "belief_greedy", "dqn_belief")  # the fixed gap is the same in any traffic
LEAD_MIX = MOVING_LEADS  # drawn beside the paper's lead, one lead an episode
MIX_OVERRIDE = f"agent.env.acc.lead_mix=[{','.join(LEAD_MIX)}]"


def cell_key(run_dir: Path) -> str:
    """The run's own key (its config and the ACC it drove), the mix and the assistants."""
    keyed = {"run": runs.recorded_key(run_dir), "mix": MIX_OVERRIDE, "assistants": ASSISTANTS}
    return runs.run_key(keyed, {})


def cell_path(root: Path, driver: str, weather: str, seed: int, acc: str) -> Path:
    return root / "moving_traffic" / f"{driver}-{weather}{acc_suffix(acc)}-seed{seed}.json"


def evaluate_cell(run_dir: Path, out: Path, threads: int) -> dict[str, Any]:
    """The success rate and the rest of the env's metrics of each of ``ASSISTANTS`` on ``run_dir``'s
    ACCA with the lead drawn from the mix; cached in ``out`` by the run's key."""
    from dqn_btom.dqn.threads import use_threads
    from dqn_btom.pipeline.train import load_agent

    key = cell_key(run_dir)
    if out.is_file() and json.loads(out.read_text()).get("key") == key:
        return json.loads(out.read_text())
    use_threads(threads)
    best = run_dir / "checkpoints" / "best.pt"
    recorded = runs.checkpoint_record(best, "Table 1 in moving traffic")["overrides"]
    cfg, plan = builder.compose_plan([*recorded, MIX_OVERRIDE])
    episodes, seed = cfg.experiment.eval_episodes, cfg.seed + SEEDS.metrics
    record: dict[str, Any] = {"key": key, "run": str(run_dir), "lead_mix": list(LEAD_MIX)}
    record.update(evaluate_baselines_on(plan.env_config, episodes, seed, ASSISTANTS[:2]))
    agent = load_agent(best, plan)
    greedy = lambda obs, _info: agent.act(obs, eval_mode=True)  # noqa: E731
    record["dqn_belief"] = evaluate_policy(plan.make_env(), greedy, episodes, seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    runs.write_atomic(out, json.dumps(runs.finite(record), indent=2))
    return record


def _cells(grid: Grid) -> list[tuple[str, str, int, str]]:
    return [(d, w, s, a) for a in accs(grid) for d in grid.drivers for w in grid.weathers for s in grid.seeds]


def evaluate(grid: Grid, root: Path, force: bool = False) -> None:
    """Every cell of the grid not evaluated yet (all of them with ``force``), as many at a time as the
    cores allow."""
    jobs = [(acca_dir(root, d, w, True, s, a), cell_path(root, d, w, s, a)) for d, w, s, a in _cells(grid)]
    if force:
        for _, out in jobs:
            out.unlink(missing_ok=True)
    pool = Parallel(n_jobs=launch.local_jobs(grid.jobs, grid.threads))
    pool(delayed(evaluate_cell)(run, out, grid.threads) for run, out in jobs)


def rows(grid: Grid, root: Path, paper: dict[str, Any]) -> list[dict[str, Any]]:
    """Per weather, driver and ACC: each assistant's success rate per seed in moving traffic and, from
    ``paper`` (the report's ``per_run["acca"]``), behind the paper's lead; [] where a cell is missing."""
    out = []
    for weather in grid.weathers:
        for driver in grid.drivers:
            for acc in accs(grid):
                paths = [cell_path(root, driver, weather, s, acc) for s in grid.seeds]
                if not all(p.is_file() for p in paths):
                    return []
                cells = [json.loads(p.read_text()) for p in paths]
                row: dict[str, Any] = {"weather": weather, "driver": driver, "acc": acc}
                for name in ASSISTANTS:
                    behind = paper[acc][weather][driver][name]
                    row[name] = [c[name]["success_rate"] for c in cells]
                    row[f"{name}_paper_lead"] = [behind[s]["success_rate"] for s in grid.seeds]
                out.append(row)
    return out


def _mean(values: list[float]) -> str:
    return f"{sum(values) / len(values):.0%}"


def markdown(table: list[dict[str, Any]]) -> list[str]:
    """The section of results/table1.md: mean success over the seeds, moving traffic (the paper's lead)."""
    if not table:
        return []
    mix = ", ".join(f"`{lead}`" for lead in LEAD_MIX)
    lines = [
        "",
        "## In moving traffic",
        "",
        f"The same assistants, the lead drawn each episode from the paper's, {mix} (the ACC env's "
        "`lead_mix`); nothing retrained. Mean success over the seeds in moving traffic, behind the "
        "paper's lead in brackets; each seed's value in `summary.json` (`table1_moving_traffic`).",
        "",
        "| weather | driver | ACC | oracle | belief-greedy | DQN, pixels + belief |",
        "|---|---|---|---|---|---|",
    ]
    for r in table:
        cells = [f"{_mean(r[n])} ({_mean(r[f'{n}_paper_lead'])})" for n in ASSISTANTS]
        lines.append(f"| {r['weather']} | {r['driver']} | {r['acc']} | " + " | ".join(cells) + " |")
    return lines
