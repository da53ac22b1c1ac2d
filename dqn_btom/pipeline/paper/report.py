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

import numpy as np

from dqn_btom.controllers import BASELINES
from dqn_btom.pipeline import runs
from dqn_btom.pipeline.paper import campaign, figures, moving_traffic, page, safety, tracking
from dqn_btom.pipeline.paper.grid import Grid, acc_dir, acca_dir, accs, baselines_path, ceiling_path

# Table 1 of the paper (clear weather only).
PAPER_TABLE1 = {
    "aggressive": {"success_rate": 0.6191, "mean_gap_success": 1.25, "fail_rate": 0.3809,
                   "mean_gap_failure": 2.57, "gap_difference": 1.32},
    "conservative": {"success_rate": 0.6346, "mean_gap_success": 4.31, "fail_rate": 0.3654,
                     "mean_gap_failure": 6.07, "gap_difference": 1.76},
}  # fmt: skip
TABLE1_FIELDS = ("success_rate", "mean_gap_success", "fail_rate", "mean_gap_failure", "gap_difference")
ASSISTANTS = ("fixed", "oracle", "belief_greedy", "dqn_pixels", "dqn_belief")
# on the classical ACC only the assistant with the belief is trained (the extension, not the paper)
ASSISTANTS_ON = {"learned": ASSISTANTS, "classical": (*BASELINES, "dqn_belief")}
LABELS = {
    "fixed": "fixed 5 s gap",
    "oracle": "oracle (knows θ)",
    "belief_greedy": "belief-greedy",
    "dqn_pixels": "DQN, pixels only (the paper)",
    "dqn_belief": "DQN, pixels + belief",
}
TARGET_RATIO = 0.95  # the DQN assistant with the belief against the oracle's success rate
ORACLE_RATIO = 0.90  # the oracle on the learned ACC against the oracle on the classical ACC


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run the reproduction (without --report-only) first")
    return json.loads(path.read_text())


def _mean_std(values: list[float | None]) -> tuple[float, float]:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return math.nan, math.nan
    return float(np.mean(finite)), float(np.std(finite))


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
    """Mean and std over seeds of each field (undefined values left out)."""
    out = {}
    for key in fields:
        mean, std = _mean_std([m.get(key) for m in metrics.values()])
        out[key], out[f"{key}_std"] = mean, std
    return out


# ------------------------------------------------------------------------------ tables
def _pct(value: float, std: float | None = None) -> str:
    if not math.isfinite(value):
        return "—"
    return f"{value:.1%}" + (f" ± {std:.1%}" if std is not None and math.isfinite(std) else "")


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
        f"Ours: mean ± std over seeds {list(grid.seeds)}; each seed is one evaluation run of "
        "`experiment.eval_episodes` episodes from the initial 5 s set gap. The paper reports clear "
        "weather only. Gaps in s; difference = gap when failed − gap when successful.",
        "",
    ]
    columns = [
        ("weather", _field("weather", str)),
        ("driver", _field("driver", str)),
        ("source", _field("source", str)),
        ("success rate", lambda r: _pct(r["success_rate"], r.get("success_rate_std"))),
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
                oracle = aggregate(cell["oracle"], ("success_rate",))["success_rate"]
                for name in ASSISTANTS_ON[acc]:
                    agg = aggregate(cell[name], fields)
                    ratio = agg["success_rate"] / oracle if oracle > 0 else math.nan
                    rows.append({"acc": acc, "weather": weather, "driver": driver, "assistant": name, **agg,
                                 "of_oracle": ratio})  # fmt: skip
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
        f"Success rate (intervals without an intervention), mean ± std over seeds {list(grid.seeds)}, every "
        "assistant evaluated on the same env (weather, driver, and the ACC: *learned* = the trained ACC "
        "of that weather and seed, as in the paper; *classical* = the constant-time-gap controller, which "
        "holds any set gap) with the same evaluation seeds. *of oracle* = success rate / the oracle's.",
        "",
    ]
    lines += _markdown(
        [
            ("ACC", _field("acc", str)),
            ("weather", _field("weather", str)),
            ("driver", _field("driver", str)),
            ("assistant", lambda r: LABELS[r["assistant"]]),
            ("success rate", lambda r: _pct(r["success_rate"], r["success_rate_std"])),
            ("of oracle", _field("of_oracle", _pct)),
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


def targets(
    grid: Grid, ablations: list[dict[str, Any]], table1: list[dict[str, Any]], data: dict[str, Any]
) -> dict[str, Any]:
    def ratios(acc: str) -> dict[str, float]:
        return {
            f"{r['driver']}/{r['weather']}": r["of_oracle"]
            for r in ablations
            if r["assistant"] == "dqn_belief" and r["acc"] == acc
        }

    collisions = {w: [data["acc"][w][s]["collision_rate"] for s in grid.seeds] for w in grid.weathers}
    learned = ratios("learned")
    out = {
        "dqn_belief_of_oracle": learned,  # the target: on the trained ACC of each weather and seed
        "dqn_belief_at_least_95pct_of_oracle": all(
            math.isfinite(v) and v >= TARGET_RATIO for v in learned.values()
        ),
        "dqn_belief_of_oracle_on_the_classical_acc": ratios("classical"),
        "acc_collision_rate_per_seed": collisions,
        "acc_no_collision": all(c == 0 for cs in collisions.values() for c in cs),
    }
    if "classical" in data["acca"]:  # can the learned ACC carry out what the oracle suggests?
        oracle = {
            acc: {
                f"{r['driver']}/{r['weather']}": r["success_rate"]
                for r in ablations
                if r["assistant"] == "oracle" and r["acc"] == acc
            }
            for acc in ("learned", "classical")
        }
        on_classical = oracle["classical"]
        share = {
            k: v / on_classical[k] if on_classical[k] > 0 else math.nan for k, v in oracle["learned"].items()
        }
        out["oracle_on_learned_of_classical"] = share
        out["oracle_on_learned_at_least_90pct"] = all(
            math.isfinite(v) and v >= ORACLE_RATIO for v in share.values()
        )
    learned_sources = {f"ours: {LABELS[n]}" for n in ("dqn_pixels", "dqn_belief")}
    paper_rows = {
        f"{r['driver']}/{r['source']}": r["success_rate"]
        for r in table1
        if r["weather"] == "clear_noon" and r["source"] in learned_sources
    }
    out["table1_clear_learned_acc_success"] = paper_rows
    out["table1_clear_at_or_above_the_paper"] = all(
        v >= PAPER_TABLE1[key.split("/")[0]]["success_rate"] for key, v in paper_rows.items()
    )
    return out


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


def write(grid: Grid, root: Path, results: Path, meta: dict[str, Any]) -> dict[str, Any]:
    """Write the results folder; returns the summary (its paths relative to the working directory)."""
    meta = runs.portable(meta)
    data = collect(grid, root)
    results.mkdir(parents=True, exist_ok=True)
    previous = results / "summary.json"
    if "wall_time_s" not in meta and previous.is_file():  # --report-only keeps the measured wall time
        old = json.loads(previous.read_text())
        meta = {
            **{k: old[k] for k in ("commands", "wall_time_s", "force", "machine", "finished_at") if k in old},
            **meta,
        }
    figures.figure4(grid, root, results / "figure4.png")
    figures.figure5(grid, root, results / "figure5.png")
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
    campaign_part = safety.report(root, results)
    tracking.write_page(grid, root, results, held, moving, lead_rows)
    summary = {
        **meta,
        "targets": {
            **targets(grid, ablations, table1, data),
            **tracking.acc_targets(held, moving, lead_rows),
            **campaign.targets(campaign_part),
            **wall_time_targets(meta),
        },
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
    runs.write_atomic(results / "summary.json", json.dumps(runs.finite(summary), indent=2, default=str))
    page.write(summary, results / "README.md")
    return summary
