"""The population results: ``summary.json``, the page (``README.md``) written from it, and two figures
(success against each held-out driver's preferred gap; one drive with an unannounced change of driver)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom.pipeline import runs
from dqn_btom.pipeline.paper import verdict
from dqn_btom.pipeline.population import bars

PAPER_RESULTS = Path("results/summary.json")  # the paper grid's per-driver assistants, where it exists


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values))


def _share(values: Sequence[float], bound: float) -> float:
    return float(np.mean([v <= bound for v in values]))


def _median(values: Sequence[float]) -> float:
    return float(np.median(values)) if values else math.nan


def _counts(rows: Sequence[dict[str, Any]], key: str) -> list[float]:
    """A count per row, where JSON's null is what ``runs.finite`` made of inf (never)."""
    return [math.inf if r[key] is None else float(r[key]) for r in rows]


def _assistant(name: str, mine: Sequence[dict[str, Any]], success: dict[str, np.ndarray]) -> dict[str, Any]:
    """One assistant in one weather: ``success`` holds each assistant's (seeds x drivers) success."""
    rows = [m for c in mine for m in c["steady"][name]]
    drivers = [d["name"] for d in mine[0]["drivers"]]
    oracle = success["oracle"].mean(axis=0)
    mean, std = _mean_std(success[name].mean(axis=1))
    served = oracle > 0  # a driver even the oracle cannot serve has no ratio
    ratio = np.full(len(drivers), np.inf)
    ratio[served] = success[name].mean(axis=0)[served] / oracle[served]
    settle = _counts(rows, "settle_interventions")
    belief_settle = _counts(rows, "belief_settle_interventions")
    return {
        "weather": mine[0]["weather"],
        "assistant": name,
        "success_rate": mean,
        "success_rate_std": std,
        "of_oracle": mean / max(float(success["oracle"].mean()), 1e-9),
        "worst_of_oracle": float(ratio.min()),
        "worst_driver": drivers[int(ratio.argmin())],
        "interventions_per_hour": float(np.mean([m["interventions_per_hour"] for m in rows])),
        "settle_median": _median(settle),
        "settle_within_5": _share(settle, 5),
        "settle_minutes_median": _median(_counts(rows, "settle_minutes")),
        "belief_settle_median": _median(belief_settle),
        "belief_settle_within_5": _share(belief_settle, 5),
        "credible_coverage": float(np.mean([m["credible_coverage"] for m in rows])),
        "false_alarms_per_10h": 10 * sum(m["false_alarms"] for m in rows) / sum(m["hours"] for m in rows),
        "collision_rate": float(np.mean([m["collision_rate"] for m in rows])),
    }


def _change(variant: str, mine: Sequence[dict[str, Any]], steady: dict[str, Any]) -> dict[str, Any]:
    """One belief (and assistant) on the changes of driver in one weather."""
    rows = [r for c in mine for r in c["changes"][variant]]
    flags, settle = _counts(rows, "flag_interventions"), _counts(rows, "settle_interventions")
    return {
        "weather": mine[0]["weather"],
        "variant": variant,
        "flag_within_2": _share(flags, 2),
        "flag_median": _median(flags),
        "settle_within_5": _share(settle, 5),
        "settle_median": _median(settle),
        "false_alarms_per_10h": steady["false_alarms_per_10h"],
    }


def acc_of(meta: dict[str, Any]) -> str:
    """The ACC the grid drove: ``learned`` or ``classical`` (a grid from before the ``acc`` key drove
    the classical one)."""
    return "classical" if meta.get("grid", {}).get("acc", "classical") == "classical" else "learned"


def summarise(cells: Sequence[dict[str, Any]], acc: str = "classical") -> dict[str, Any]:
    """Per weather and assistant: the held-out drivers' mean (over seeds: mean ± std), and the rest; and
    each seed's own rows, that the bars are judged on (``bars.claims``)."""
    weathers = sorted({c["weather"] for c in cells}, key=[c["weather"] for c in cells].index)
    assistants, changes, per_driver, best_fixed, per_seed = [], [], {}, {}, {}
    for weather in weathers:
        mine = [c for c in cells if c["weather"] == weather]
        names = list(mine[0]["steady"])
        success = {n: np.array([[m["success_rate"] for m in c["steady"][n]] for c in mine]) for n in names}
        per_driver[weather] = {
            "drivers": [d["name"] for d in mine[0]["drivers"]],
            "preferred": [d["preferred_here"] for d in mine[0]["drivers"]],
            "success": {n: success[n].mean(axis=0).tolist() for n in names},
        }
        here = {name: _assistant(name, mine, success) for name in names}
        assistants += here.values()
        best = min(
            (a for n, a in here.items() if n.startswith("fixed_")), key=lambda a: a["interventions_per_hour"]
        )
        best_fixed[weather] = {k: best[k] for k in ("assistant", "interventions_per_hour")}
        changes += [_change(variant, mine, here[variant]) for variant in mine[0]["changes"]]
        per_seed[weather] = _per_seed(mine, success, (*bars.NEEDED, best["assistant"]))
    return {
        "assistants": assistants,
        "best_fixed": best_fixed,
        "changes": changes,
        "per_driver": per_driver,
        "acc": acc,
        "set_to": cells[0].get("set_to", "none"),  # the assistants' set action (none: the paper's three)
        "paper_grid": _paper_grid(per_driver, acc),
        "per_seed": per_seed,
    }


def _per_seed(cells: Sequence[dict[str, Any]], success: dict[str, np.ndarray], names: Sequence[str]) -> dict:
    """Each seed's cell summarised on its own as the seeds together are (the rows ``bars`` reads): its
    assistants ``names`` and the DQN's changes of driver."""
    out: dict[str, Any] = {"seeds": [c["seed"] for c in cells], "assistants": [], "changes": []}
    for i, cell in enumerate(cells):
        mine = {n: _assistant(n, [cell], {k: v[i : i + 1] for k, v in success.items()}) for n in names}
        out["assistants"].append(mine)
        out["changes"].append(_change("dqn_belief", [cell], mine["dqn_belief"]))
    return out


def _paper_grid(per_driver: dict[str, Any], acc: str) -> list[dict[str, Any]]:
    """The paper grid's per-driver assistants on the same ACC (``learned``: each on the learned ACC of
    its weather and seed, as here) beside the one for all, where the paper grid's
    ``results/summary.json`` is there."""
    if not PAPER_RESULTS.is_file():
        return []
    ablations = json.loads(PAPER_RESULTS.read_text()).get("ablations", [])
    out = []
    for row in ablations:
        if row["acc"] != acc or row["assistant"] != "dqn_belief" or row["weather"] not in per_driver:
            continue
        here = per_driver[row["weather"]]
        if row["driver"] in here["drivers"]:
            i = here["drivers"].index(row["driver"])
            out.append(
                {
                    "weather": row["weather"],
                    "driver": row["driver"],
                    "per_driver_dqn": row["success_rate"],
                    "one_for_all_dqn": here["success"]["dqn_belief"][i],
                    "oracle": here["success"]["oracle"][i],
                }
            )
    return out


def write(
    meta: dict[str, Any], cells: Sequence[dict[str, Any]], results: Path, published: Path | None = None
) -> dict[str, Any]:
    """``summary.json``, the page and the figures; the bars set against every run of this grid
    published in ``published`` (none: no verdict)."""
    results.mkdir(parents=True, exist_ok=True)
    meta = runs.portable(meta)  # paths relative to the working directory: the commands rerun from a clone
    summary = {**meta, **summarise(cells, acc_of(meta))}
    summary["claims"] = bars.claims(summary)
    summary["verdict"] = verdict.verdicts(summary, published)
    summary["held_out"] = {c["weather"]: c["drivers"] for c in cells if c["seed"] == cells[0]["seed"]}
    runs.write_atomic(results / "summary.json", json.dumps(runs.finite(summary), indent=2))
    from dqn_btom.pipeline.population import figures, page

    figures.success_against_gap(summary, results / "success_vs_gap.png")
    traces = [c["trace"] for c in cells if "trace" in c]
    figures.change_trace(traces, [c["weather"] for c in cells if "trace" in c], results / "change_trace.png")
    (results / "README.md").write_text(page.page(summary))
    return summary


def headline(summary: dict[str, Any]) -> list[str]:
    """One line per weather: the one assistant for all against the oracle."""
    return [
        f"  {r['weather']}: one assistant for all {r['success_rate']:.0%} success "
        f"({r['of_oracle']:.0%} of the oracle), {r['interventions_per_hour']:.0f} interventions / h"
        for r in summary["assistants"]
        if r["assistant"] == "dqn_belief"
    ]
