"""The results folder of a reproduction, from what its runs wrote (nothing is recomputed here).

``figure4.png`` (the ACC's return per episode, clear noon against wet sunset), ``figure5.png`` (the
ACCA's, aggressive against conservative, per weather), ``table1.md`` / ``table1.csv`` (Table 1's fields
beside the paper's), ``ablations.md`` (every assistant against the oracle, and the ACC's evaluation) and
``summary.json`` (all of it, per run and aggregated, with the targets and whether they were met).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from dqn_btom.controllers import BASELINES
from dqn_btom.pipeline import runs
from dqn_btom.pipeline.intervals import Claim, all_met, over_seeds
from dqn_btom.pipeline.paper import campaign, figures, moving_traffic, page, safety, spread, tracking, verdict
from dqn_btom.pipeline.paper.claims import (
    ASSISTANTS_ON,
    BELIEF_OF_ORACLE,
    LABELS,
    ORACLE_OF_CLASSICAL,
    PAPER_TABLE1,
    TABLE1_CLEAR,
    assistant_claims,
    of,
    points,
    seed_ratios,
    table1_claims,
    tracking_claims,
)
from dqn_btom.pipeline.paper.grid import Grid, acc_dir, acca_dir, accs, baselines_path, ceiling_path

TABLE1_FIELDS = ("success_rate", "mean_gap_success", "fail_rate", "mean_gap_failure", "gap_difference")

# what a summary records of the run that measured it: --report-only keeps them from the last one
MEASURED_ON = ("commands", "wall_time_s", "force", "machine", "cpu", "numerics", "finished_at")


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run the reproduction (without --report-only) first")
    return json.loads(path.read_text())


def collect(grid: Grid, root: Path) -> dict[str, Any]:
    """Every run's metrics: ``acc[weather][seed]`` and ``acca[acc][weather][driver][assistant][seed]``
    (``acc``: the learned ACC or the classical one that drove the ACCA)."""

    acc_runs = {
        w: {s: _read_json(acc_dir(root, w, s) / "metrics.json") for s in grid.seeds} for w in grid.weathers
    }
    acca: dict[str, Any] = {}
    for acc in accs(grid):
        for w in grid.weathers:
            for d in grid.drivers:
                cell = acca.setdefault(acc, {}).setdefault(w, {}).setdefault(d, {})
                for name in ASSISTANTS_ON[acc]:
                    cell[name] = {}
                for s in grid.seeds:
                    baselines = _read_json(baselines_path(root, d, w, s, acc))
                    for name in BASELINES:
                        cell[name][s] = baselines[name]
                    for name, use_belief in (("dqn_pixels", False), ("dqn_belief", True)):
                        if name in cell:
                            path = acca_dir(root, d, w, use_belief, s, acc) / "metrics.json"
                            cell[name][s] = _read_json(path)
    return {"acc": acc_runs, "acca": acca}


def aggregate(metrics: dict[int, dict[str, Any]], fields: tuple[str, ...]) -> dict[str, float]:
    """The mean over seeds of each field with its 95% interval (``key_low``, ``key_high``; undefined
    values, such as the gap when an assistant never succeeded, left out)."""
    out = {}
    for key in fields:
        finite = [v for v in (m.get(key) for m in metrics.values()) if v is not None and math.isfinite(v)]
        found = over_seeds(finite)
        out[key], out[f"{key}_low"], out[f"{key}_high"] = found.point, found.low, found.high
    return out


# ------------------------------------------------------------------------------ tables
def _pct(value: float) -> str:
    return f"{value:.1%}" if math.isfinite(value) else "—"


def _pct_interval(key: str) -> Callable[[dict[str, Any]], str]:
    """A row's rate with its 95% interval over seeds where it has one (the paper's rows have none)."""

    def cell(row: dict[str, Any]) -> str:
        low, high = row.get(f"{key}_low", math.nan), row.get(f"{key}_high", math.nan)
        if not (math.isfinite(row[key]) and math.isfinite(low)):
            return _pct(row[key])
        return f"{row[key]:.1%} [{low:.1%}, {high:.1%}]"

    return cell


def _markdown(
    columns: list[tuple[str, Callable[[dict[str, Any]], str]]], rows: list[dict[str, Any]]
) -> list[str]:
    """A Markdown table: one (header, cell formatter) per column, one line per row."""
    lines = ["| " + " | ".join(h for h, _ in columns) + " |", "|" + "---|" * len(columns)]
    return lines + ["| " + " | ".join(cell(r) for _, cell in columns) + " |" for r in rows]


def _field(key: str, fmt: Callable[[float], str]) -> Callable[[dict[str, Any]], str]:
    return lambda r: fmt(r[key])


def _num(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "—"


def table1_rows(grid: Grid, data: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for weather in grid.weathers:
        for driver in grid.drivers:
            if weather == "clear_noon" and driver in PAPER_TABLE1:
                rows.append({"weather": weather, "driver": driver, "source": "paper", **PAPER_TABLE1[driver]})
            for name in ("dqn_pixels", "dqn_belief"):
                agg = aggregate(data["acca"]["learned"][weather][driver][name], TABLE1_FIELDS)
                rows.append({"weather": weather, "driver": driver, "source": f"ours: {LABELS[name]}", **agg})
            if "classical" in data["acca"]:
                agg = aggregate(data["acca"]["classical"][weather][driver]["dqn_belief"], TABLE1_FIELDS)
                source = f"ours: {LABELS['dqn_belief']}, on the classical ACC"
                rows.append({"weather": weather, "driver": driver, "source": source, **agg})
    return rows


def write_table1(rows: list[dict[str, Any]], grid: Grid, results: Path, more: Sequence[str] = ()) -> None:
    with open(results / "table1.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, ["weather", "driver", "source", *TABLE1_FIELDS], extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "# Table 1: success and fail rate, and the mean set gap in each case",
        "",
        f"Ours: mean over seeds {list(grid.seeds)} with its 95% bootstrap interval (with three seeds, "
        "their range); each seed is one evaluation run of "
        "`experiment.eval_episodes` episodes from the initial 5 s set gap. The paper reports clear "
        "weather only. Gaps in s; difference = gap when failed − gap when successful.",
        "",
    ]
    columns = [
        ("weather", _field("weather", str)),
        ("driver", _field("driver", str)),
        ("source", _field("source", str)),
        ("success rate [95% interval]", _pct_interval("success_rate")),
        ("gap when successful", _field("mean_gap_success", _num)),
        ("fail rate", _field("fail_rate", _pct)),
        ("gap when failed", _field("mean_gap_failure", _num)),
        ("difference", _field("gap_difference", _num)),
    ]
    lines += [*_markdown(columns, rows), *more]
    (results / "table1.md").write_text("\n".join(lines) + "\n")


def ablation_rows(grid: Grid, data: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    fields = ("success_rate", "mean_set_gap", "interventions_per_minute", "collision_rate")
    for acc, by_weather in data["acca"].items():
        for weather in grid.weathers:
            for driver in grid.drivers:
                cell = by_weather[weather][driver]
                for name in ASSISTANTS_ON[acc]:
                    ratio = over_seeds(seed_ratios(cell, name, grid.seeds))  # each seed on its own ACC
                    rows.append({"acc": acc, "weather": weather, "driver": driver, "assistant": name,
                                 **aggregate(cell[name], fields), "of_oracle": ratio.point,
                                 "of_oracle_low": ratio.low, "of_oracle_high": ratio.high})  # fmt: skip
    return rows


def acc_rows(grid: Grid, data: dict[str, Any]) -> list[dict[str, Any]]:
    fields = ("mean_return", "collision_rate", "rms_gap_error", "time_in_red", "time_in_green")
    return [{"weather": w, **aggregate(data["acc"][w], fields)} for w in grid.weathers]


def write_ablations(
    ablations: list[dict[str, Any]], accs: list[dict[str, Any]], grid: Grid, results: Path
) -> None:
    lines = [
        "# Ablations: which assistant suits the driver",
        "",
        "Success rate (intervals without an intervention), mean over seeds "
        f"{list(grid.seeds)} with its 95% bootstrap interval, every "
        "assistant evaluated on the same env (weather, driver, and the ACC: *learned* = the trained ACC "
        "of that weather and seed, as in the paper; *classical* = the constant-time-gap controller, which "
        "holds any set gap) with the same evaluation seeds. *of oracle* = each seed's success rate / the "
        "oracle's on the same seed's ACC, averaged over seeds.",
        "",
    ]
    lines += _markdown(
        [
            ("ACC", _field("acc", str)),
            ("weather", _field("weather", str)),
            ("driver", _field("driver", str)),
            ("assistant", lambda r: LABELS[r["assistant"]]),
            ("success rate [95% interval]", _pct_interval("success_rate")),
            ("of oracle [95% interval]", _pct_interval("of_oracle")),
            ("mean set gap (s)", _field("mean_set_gap", _num)),
            ("interventions / min", _field("interventions_per_minute", _num)),
            ("collisions / interval", _field("collision_rate", _num)),
        ],
        ablations,
    )
    lines += [
        "",
        "## The ACC (greedy evaluation on episodes drawn as it trained)",
        "",
        "Set gaps and starts as in its training (`agent=acc`: half the set gaps at the 1.2 s floor, half the "
        "episodes starting near the set gap), so these numbers change with the training distribution; the "
        "tracking protocol (`acc_tracking.md`) compares ACCs.",
        "",
    ]
    lines += _markdown(
        [
            ("weather", _field("weather", str)),
            ("mean return", _field("mean_return", _num)),
            ("collisions / episode", _field("collision_rate", _num)),
            ("RMS gap error (s)", _field("rms_gap_error", _num)),
            ("decisions in red", _field("time_in_red", _pct)),
            ("decisions in green", _field("time_in_green", _pct)),
        ],
        accs,
    )
    (results / "ablations.md").write_text("\n".join(lines) + "\n")


def targets(grid: Grid, ablations: list[dict[str, Any]], data: dict[str, Any]) -> dict[str, Any]:
    """The ACCA's targets, each judged by its cells' intervals over seeds (:mod:`.claims`), and the
    learned ACC's collisions in its evaluation episodes (counted: any one fails it)."""
    collisions = {w: [data["acc"][w][s]["collision_rate"] for s in grid.seeds] for w in grid.weathers}
    assistants, table1 = assistant_claims(grid, data["acca"]), table1_claims(grid, data["acca"])
    out = {
        BELIEF_OF_ORACLE: points(assistants, BELIEF_OF_ORACLE),  # on each seed's own trained ACC
        "dqn_belief_at_least_95pct_of_oracle": all_met(of(assistants, BELIEF_OF_ORACLE)),
        "dqn_belief_of_oracle_on_the_classical_acc": {
            f"{r['driver']}/{r['weather']}": r["of_oracle"]
            for r in ablations
            if r["assistant"] == "dqn_belief" and r["acc"] == "classical"
        },
        "acc_collision_rate_per_seed": collisions,
        "acc_no_collision": all(c == 0 for cs in collisions.values() for c in cs),
    }
    if "classical" in data["acca"]:
        out[ORACLE_OF_CLASSICAL] = points(assistants, ORACLE_OF_CLASSICAL)
        out["oracle_on_learned_at_least_90pct"] = all_met(of(assistants, ORACLE_OF_CLASSICAL))
    out[TABLE1_CLEAR] = points(table1, TABLE1_CLEAR)
    out["table1_clear_at_or_above_the_paper"] = all_met(table1)
    return out


def claims(grid: Grid, data: dict[str, Any], held: list[dict[str, Any]]) -> list[Claim]:
    """Every cell the targets judge by an interval, with each seed's value: what a reproduction
    elsewhere is compared on (:mod:`.verdict`)."""
    acca = data["acca"]
    return [*tracking_claims(held), *assistant_claims(grid, acca), *table1_claims(grid, acca)]


WALL_TIME_LIMIT_MIN = 30.0  # issue 10: `make reproduce FORCE=1` on 2 cores


def wall_time_targets(meta: dict[str, Any]) -> dict[str, Any]:
    """Whether a run of the grid from nothing (``force``) fitted its time; nothing for a run that reused."""
    wall = meta.get("wall_time_s")
    if not isinstance(wall, (int, float)) or not meta.get("force"):
        return {}
    return {
        "reproduce_wall_time_min": wall / 60.0,
        "reproduce_within_30_min": wall / 60.0 <= WALL_TIME_LIMIT_MIN,
    }


def write(
    grid: Grid, root: Path, results: Path, meta: dict[str, Any], published: Path | None = None
) -> dict[str, Any]:
    """Write the results folder, set against the published results in ``published`` where given;
    returns the summary (its paths relative to the working directory)."""
    meta = runs.portable(meta)
    data = collect(grid, root)
    results.mkdir(parents=True, exist_ok=True)
    previous = results / "summary.json"
    if "wall_time_s" not in meta and previous.is_file():  # --report-only keeps the measured wall time
        old = json.loads(previous.read_text())
        meta = {
            **{k: old[k] for k in MEASURED_ON if k in old},
            **meta,
        }
    figures.figure4(grid, root, results / "figure4.png")
    figures.figure5(grid, root, results / "figure5.png")
    spread.figure_assistants(grid, data["acca"], results / "assistants.png")
    profiles = spread.figure_profile(grid, data["acca"], results / "profile.png")
    table1 = table1_rows(grid, data)
    traffic = moving_traffic.rows(grid, root, data["acca"])
    write_table1(table1, grid, results, moving_traffic.markdown(traffic))
    ablations = ablation_rows(grid, data)
    accs = acc_rows(grid, data)
    write_ablations(ablations, accs, grid, results)
    ceilings = {w: _read_json(ceiling_path(root, w)) for w in grid.weathers}
    held = tracking.tracking_rows(grid, data, ceilings)
    moving = tracking.moving_rows(grid, data, ceilings)
    lead_rows = tracking.safety_rows(grid, data, ceilings)
    campaign_part = safety.report(root, results, grid.seeds)
    tracking.write_page(grid, root, results, held, moving, lead_rows)
    summary = {
        **meta,
        "targets": {
            **targets(grid, ablations, data),
            **tracking.acc_targets(held, moving, lead_rows),
            **campaign.targets(campaign_part),
            **wall_time_targets(meta),
        },
        "claims": [c.as_dict() for c in claims(grid, data, held)],
        "profiles": profiles,
        "table1": table1,
        "table1_moving_traffic": traffic,
        "ablations": ablations,
        "acc": accs,
        "acc_tracking": held,
        "acc_tracking_moving": moving,
        "acc_lead_safety": lead_rows,
        "safety_campaign": campaign_part,
        "control_ceiling": ceilings,
        "per_run": data,
    }
    summary["verdict"] = verdict.verdicts(summary, published)
    runs.write_atomic(results / "summary.json", json.dumps(runs.finite(summary), indent=2, default=str))
    page.write(summary, results / "README.md")
    return summary
