"""The learned ACC's part of the results: how it holds stepped set gaps (``acc_tracking.png`` and its
table) beside the true-state classical controller on the same actions, its collisions behind braking
leads, and the targets they are held to. Reads only what the runs and the baseline stage wrote.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom.pipeline.evaluate import MOVING_ABOVE
from dqn_btom.pipeline.intervals import Interval, over_seeds
from dqn_btom.pipeline.paper import braking_trace
from dqn_btom.pipeline.paper.grid import Grid, acc_dir

# The bounds on the mean |held - set| after a 1 s step: tight up to 4.4 s, looser at 5.1 and 6 s,
# where even the true-state classical controller on these actions is 0.4 s off.
TRACKING_BOUND_NEAR, TRACKING_BOUND_FAR, FAR_FROM = 0.3, 0.45, 5.0
DRIVER_TOLERANCE = 0.6  # s: the paper presets' tolerance, drawn as the band drivers accept
# behind a moving lead the issue asks for no more than this times the true-state classical controller's
# error on the same actions (issue 41): the DQN alone against the controller, the ACC through its shield
# against the controller through the same rule (docs/results/learned_acc.md, "Moving leads")
MOVING_FACTOR = 1.25


def _number(value: float | None) -> float:
    """A value read back from JSON: null (a drive cut short by a collision) is NaN."""
    return math.nan if value is None else float(value)


def tracking_bound(set_gap: float) -> float:
    return TRACKING_BOUND_FAR if set_gap > FAR_FROM else TRACKING_BOUND_NEAR


def tracking_rows(grid: Grid, data: dict[str, Any], ceilings: dict[str, Any]) -> list[dict[str, Any]]:
    """Per weather and set gap: the learned ACC's held gap and error (mean ± std over seeds), the
    classical controller's, and the bound."""
    rows = []
    for weather in grid.weathers:
        per_seed = [data["acc"][weather][s]["tracking"]["rows"] for s in grid.seeds]
        for i, ceiling in enumerate(ceilings[weather]["tracking"]["rows"]):
            held = [_number(seed_rows[i]["held"]) for seed_rows in per_seed]
            error = [_number(seed_rows[i]["error"]) for seed_rows in per_seed]
            goal, judged = ceiling["set_gap"], over_seeds(error)
            rows.append(
                {
                    "weather": weather,
                    "set_gap": goal,
                    "held": float(np.mean(held)),
                    "held_std": float(np.std(held)),
                    "error": judged.point,
                    "error_low": judged.low,
                    "error_high": judged.high,
                    "error_per_seed": error,
                    "collisions": sum(seed_rows[i]["collision"] for seed_rows in per_seed),
                    "classical_held": _number(ceiling["held"]),
                    "classical_error": _number(ceiling["error"]),
                    "bound": tracking_bound(goal),
                }
            )
    return rows


def _mean_error(run: dict[str, Any], key: str, lead: str) -> tuple[float, bool]:
    """A run's mean tracking error behind ``lead`` and whether a drive collided (NaN: not measured)."""
    measured = run.get(key, {}).get(lead)
    if measured is None:
        return math.nan, False
    return _number(measured["mean_error"]), any(row["collision"] for row in measured["rows"])


def moving_rows(grid: Grid, data: dict[str, Any], ceilings: dict[str, Any]) -> list[dict[str, Any]]:
    """Per weather and moving lead: each seed's mean error after the set-gap steps alone and through the
    shield, as the ACC drives in the ACCA; the classical controller's, alone and through the shield's
    rule on the true state; the bounds each is held to."""
    rows = []
    for weather in grid.weathers:
        for lead, ceiling in ceilings[weather].get("tracking_moving", {}).items():
            runs = [data["acc"][weather][s] for s in grid.seeds]
            deployed = [_mean_error(run, "tracking_moving_shielded", lead) for run in runs]
            classical = _number(ceiling["mean_error"])
            ruled = _number(
                ceilings[weather].get("tracking_moving_ruled", {}).get(lead, {}).get("mean_error")
            )
            rows.append(
                {
                    "weather": weather,
                    "lead": lead,
                    "error_per_seed": [error for error, _ in deployed],
                    "dqn_alone_error_per_seed": [_mean_error(r, "tracking_moving", lead)[0] for r in runs],
                    "collisions": sum(collided for _, collided in deployed),
                    "classical_error": classical,
                    "classical_ruled_error": ruled,
                    "bound": MOVING_FACTOR * classical,
                    "bound_shielded": MOVING_FACTOR * ruled,
                }
            )
    return rows


def _alone_met(row: dict[str, Any]) -> bool:
    """The DQN without its shield, a diagnostic (the ACC never drives without it): a seed whose drive
    collided has no error (NaN), and fails this mark."""
    return all(e <= row["bound"] for e in row["dqn_alone_error_per_seed"])


def _moving_met(row: dict[str, Any]) -> bool:
    """The target (issue 41): the learned ACC as it drives, through its shield, every seed within its
    bound and no collision."""
    return row["collisions"] == 0 and all(e <= row["bound_shielded"] for e in row["error_per_seed"])


def safety_rows(grid: Grid, data: dict[str, Any], ceilings: dict[str, Any]) -> list[dict[str, Any]]:
    """Per weather and lead profile: collisions per episode of the learned ACC as it drives inside the
    ACCA — through its safety shield where the run measured one — and of the DQN alone (each seed), and
    the classical controller's."""
    rows = []
    for weather in grid.weathers:
        for lead, ceiling in ceilings[weather]["lead_safety"].items():
            runs = [data["acc"][weather][s] for s in grid.seeds]
            alone = [run["lead_safety"][lead]["collision_rate"] for run in runs]
            deployed = [
                run.get("lead_safety_shielded", run["lead_safety"])[lead]["collision_rate"] for run in runs
            ]
            rows.append(
                {
                    "weather": weather,
                    "lead": lead,
                    "collision_rate_per_seed": deployed,
                    "dqn_alone_collision_rate_per_seed": alone,
                    "classical_collision_rate": ceiling["collision_rate"],
                }
            )
    return rows


def _met(row: dict[str, Any]) -> bool:
    """The seeds' interval within the bound, and no drive collided (False for NaN too)."""
    return row["error_high"] <= row["bound"] and row["collisions"] == 0


def acc_targets(
    tracking: list[dict[str, Any]], moving: list[dict[str, Any]], safety: list[dict[str, Any]]
) -> dict[str, Any]:
    return {
        "acc_tracking_error": {f"{r['weather']}/{r['set_gap']:g}": r["error"] for r in tracking},
        "acc_tracking_met": bool(tracking) and all(_met(r) for r in tracking),
        "acc_tracking_moving_error_per_seed": {
            f"{r['weather']}/{r['lead']}": r["error_per_seed"] for r in moving
        },
        "acc_tracking_moving_met": bool(moving) and all(_moving_met(r) for r in moving),
        "acc_lead_collision_rate_per_seed": {
            f"{r['weather']}/{r['lead']}": r["collision_rate_per_seed"] for r in safety
        },
        "acc_lead_collision_rate_per_seed_dqn_alone": {
            f"{r['weather']}/{r['lead']}": r["dqn_alone_collision_rate_per_seed"] for r in safety
        },
        "acc_no_collision_behind_any_lead": all(c == 0 for r in safety for c in r["collision_rate_per_seed"]),
    }


def figure_tracking(grid: Grid, rows: list[dict[str, Any]], path: Path) -> None:
    """Held gap against set gap per weather: y = x, the drivers' ±0.6 s band, each seed, the classical."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(grid.weathers), figsize=(5.5 * len(grid.weathers), 4.6), squeeze=False)
    for ax, weather in zip(axes[0], grid.weathers, strict=True):
        mine = [r for r in rows if r["weather"] == weather]
        goals = np.array([r["set_gap"] for r in mine])
        line = np.linspace(1.0, 7.0, 2)
        ax.plot(line, line, color="0.3", linewidth=0.8, label="held = set")
        ax.fill_between(line, line - DRIVER_TOLERANCE, line + DRIVER_TOLERANCE, color="0.85",
                        label=f"±{DRIVER_TOLERANCE} s (a driver's tolerance)")  # fmt: skip
        seeds = f"learned ACC, mean ± std of seeds {list(grid.seeds)}"
        ax.errorbar(goals, [r["held"] for r in mine], yerr=[r["held_std"] for r in mine], fmt="o",
                    color="C0", capsize=3, label=seeds)  # fmt: skip
        classical = [r["classical_held"] for r in mine]
        ax.plot(goals, classical, "s", color="C1", markersize=5, label="classical, true state, same actions")
        ax.set(xlabel="set gap (s)", ylabel="held gap, 20–40 s after a 1 s step (s)", xlim=(0.8, 7.0),
               ylim=(0.5, 7.5), title=weather.replace("_", " "))  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("The learned ACC holds the gap it is set to (behind the paper's lead)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(
    tracking: list[dict[str, Any]], moving: list[dict[str, Any]], safety: list[dict[str, Any]]
) -> list[str]:
    """The three tables of ``acc_tracking.md``."""

    def num(value: float) -> str:
        return f"{value:.2f}" if math.isfinite(value) else "—"

    lines = [
        "| weather | set gap (s) | held (s) | mean abs error [95% interval] (s) | per seed | bound "
        "| classical held / error |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in tracking:
        ok, error = "✓" if _met(r) else "✗", Interval(r["error"], r["error_low"], r["error_high"])
        lines.append(
            f"| {r['weather']} | {r['set_gap']:g} | {num(r['held'])} ± {num(r['held_std'])} | "
            f"{error} {ok} | {' / '.join(num(e) for e in r['error_per_seed'])} | "
            f"≤ {r['bound']:g} | {num(r['classical_held'])} / {num(r['classical_error'])} |"
        )
    lines += [
        "",
        "Behind moving leads, the same steps (behind `stop_and_go` only while the ego drives faster than "
        f"{MOVING_ABOVE:g} m/s): mean error, per seed. The DQN alone is held to "
        f"{MOVING_FACTOR:g}× the classical controller's; the ACC through its shield to {MOVING_FACTOR:g}× "
        "the classical controller's through the same rule on the true state (the rule's own price); each "
        "column is marked against its own bound; the target is the ACC through its shield, as it drives. "
        f"—: a drive collided, or never drove faster than {MOVING_ABOVE:g} m/s in the window.",
        "",
        "| weather | lead | DQN alone, per seed | bound | learned ACC + shield, per seed | bound "
        "| classical / through the rule |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in moving:
        deployed, alone = (
            " / ".join(num(e) for e in r[k]) for k in ("error_per_seed", "dqn_alone_error_per_seed")
        )
        ok_alone, ok = ("✓" if met(r) else "✗" for met in (_alone_met, _moving_met))  # each its own bound
        lines.append(
            f"| {r['weather']} | {r['lead']} | {alone} {ok_alone} | ≤ {num(r['bound'])} | {deployed} {ok} | "
            f"≤ {num(r['bound_shielded'])} | {num(r['classical_error'])} / "
            f"{num(r['classical_ruled_error'])} |"
        )
    lines += [
        "",
        "| weather | lead | learned ACC + shield: collisions / episode, per seed | DQN alone | classical |",
        "|---|---|---|---|---|",
    ]
    for r in safety:
        deployed, alone = (
            " / ".join(f"{c:.0%}" for c in r[k])
            for k in ("collision_rate_per_seed", "dqn_alone_collision_rate_per_seed")
        )
        lines.append(
            f"| {r['weather']} | {r['lead']} | {deployed} | {alone} | {r['classical_collision_rate']:.0%} |"
        )
    return lines


INTRO = (
    "The learned ACC (each seed's `best.pt`) after a 1 s step of the set gap from steady following "
    "behind the paper's lead: mean |held − set| over 20–40 s, mean over the seeds with its 95% bootstrap "
    "interval (met where the interval's upper end is within the bound); beside it the "
    "true-state classical controller on the same actions. Then collisions per 30 s episode behind "
    "each lead profile (set gaps drawn from [1.2, 7] s)."
)


def write_page(
    grid: Grid,
    root: Path,
    results: Path,
    held: list[dict[str, Any]],
    moving: list[dict[str, Any]],
    lead_rows: list[dict[str, Any]],
) -> None:
    """``acc_tracking.png``, ``braking_trace.png`` (where the first seed's ACCs are there) and
    ``acc_tracking.md`` in ``results``."""
    figure_tracking(grid, held, results / "acc_tracking.png")
    bests = [acc_dir(root, w, grid.seeds[0]) / "checkpoints" / "best.pt" for w in grid.weathers]
    trace = []
    if all(best.is_file() for best in bests):
        braking_trace.figure(grid, root, results / "braking_trace.png")
        trace = ["", "![One drive behind follow_leading_vehicle: the DQN alone and through its shield]"
                 "(braking_trace.png)"]  # fmt: skip
    lines = ["# The learned ACC", "", INTRO, "", *markdown(held, moving, lead_rows), *trace]
    (results / "acc_tracking.md").write_text("\n".join(lines) + "\n")
