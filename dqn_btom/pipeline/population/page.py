"""The population's results page (``results/population/README.md``), written from ``summary.json`` only."""

from __future__ import annotations

import math
from typing import Any

from dqn_btom.pipeline.paper import verdict

MAIN = ("oracle", "belief_greedy", "dqn_belief")
NAMES = {
    "oracle": "oracle (knows the preferred gap)",
    "belief_greedy": "belief-greedy (the same belief, no learning)",
    "dqn_belief": "**one DQN assistant for all** (pixels + belief)",
}


def _num(value: float, digits: int = 2, percent: bool = False) -> str:
    if value is None or value == math.inf:
        return "never"  # runs.finite writes inf as null
    if not math.isfinite(value):
        return "—"
    return f"{value:.0%}" if percent else f"{value:.{digits}f}"


INTRO = """One ACCA per weather and seed (DQN, pixels + belief with the change detector) trained on
drivers drawn from the population (`dqn_btom/conf/driver/population.yaml`), evaluated on 24 held-out
drivers it never met, 25 minutes of driving each from the 5 s initial set gap and a uniform belief.
{acc} Success: the share of 10 s intervals
without an intervention, mean ± std over seeds of the held-out mean. Settled: from the first
interval on which the set gap stays within the driver's tolerance of the legal gap nearest their
preference; the belief settled: the same for the belief's mean (what the mental model needs,
whatever the action set allows)."""

CEILING = {
    "none": """The oracle's row is the ceiling the action set allows: the set gap moves 0.2 s per 10 s
interval, so a driver far from the initial 5 s intervenes for minutes whoever knows their preference.""",
    "belief": """**The assistants have a fourth action** (`acca.set_to=belief`, beyond the paper's
+0.2 s / −0.2 s / keep): set the gap at once to the legal gap nearest the belief's mean. Belief-greedy
takes it whenever the mean is more than 0.6 steps from the set gap; the oracle's set action goes to the
driver's true preference (`set_to=truth`), so its row is the ceiling of this action set.""",
}

CHANGES = """Each held-out driver drives 45 intervals, then the held-out driver half the population's
range of preferred gaps away takes over unannounced for 45 more. Flagged: the new driver's
interventions until the belief flags a change (the plain filter and forgetting flag nothing). The
oracle, told at once, is the ceiling for settling again. False alarms: over the steady drives above."""


BARS_RULE = """Each bar is measured on every seed's cell on its own; the claim is their mean with the
95% percentile-bootstrap interval over seeds, and a bar is met only where the whole interval lies on
its side (with three seeds: every seed). `dqn_btom/pipeline/population/bars.py`."""


def _assistant_rows(summary: dict[str, Any]) -> list[str]:
    best = summary["best_fixed"]
    lines = []
    for row in summary["assistants"]:
        name = row["assistant"]
        if name not in MAIN and name != best[row["weather"]]["assistant"]:
            continue
        label = NAMES.get(name, f"best fixed step ({name.removeprefix('fixed_')} s)")
        settle = f"{_num(row['settle_median'], 1)}, {row['settle_within_5']:.0%}"
        belief = f"{_num(row['belief_settle_median'], 1)}, {row['belief_settle_within_5']:.0%}"
        lines.append(
            f"| {row['weather']} | {label} | {row['success_rate']:.1%} ± {row['success_rate_std']:.1%} "
            f"| {row['of_oracle']:.0%} | {row['worst_driver']} ({row['worst_of_oracle']:.0%}) "
            f"| {row['interventions_per_hour']:.1f} | {settle} | {_num(row['settle_minutes_median'], 1)} "
            f"| {belief} | {row['credible_coverage']:.0%} |"
        )
    return lines


ACCS = {
    "learned": "**The ACC in the car is the learned one**: the paper grid's pixel ACC of the same weather "
    "and seed (`make reproduce`), through its shield, trains and serves every assistant here.",
    "classical": "**The ACC in the car is the classical one** (`acc: classical`): how the learned ACC "
    "serves the two paper drivers is in `results/README.md`.",
}


def _change_rows(summary: dict[str, Any]) -> list[str]:
    lines = []
    for row in summary["changes"]:
        flagged = f"{row['flag_within_2']:.0%} | {_num(row['flag_median'], 1)}"
        settled = f"{row['settle_within_5']:.0%} | {_num(row['settle_median'], 1)}"
        alarms = f"{row['false_alarms_per_10h']:.2f}"
        lines.append(f"| {row['weather']} | {row['variant']} | {flagged} | {settled} | {alarms} |")
    return lines


def _paper_grid_rows(summary: dict[str, Any]) -> list[str]:
    if not summary["paper_grid"]:
        return []
    lines = [
        "",
        "## The cost of one assistant for all: the paper grid's per-driver assistants",
        "",
        f"| weather | driver | per-driver DQN (paper grid, {summary.get('acc', 'classical')} ACC) "
        "| one for all | oracle |",
        "|---|---|---|---|---|",
    ]
    for row in summary["paper_grid"]:
        lines.append(
            f"| {row['weather']} | {row['driver']} | {row['per_driver_dqn']:.1%} "
            f"| {row['one_for_all_dqn']:.1%} | {row['oracle']:.1%} |"
        )
    return lines


def page(summary: dict[str, Any]) -> str:
    """The results page, from ``summary.json`` only."""
    wall = summary.get("wall_time_s", math.nan) / 60
    lines = [
        "# One assistant for every driver (issue 13)",
        "",
        "Written by `make reproduce-population` from `summary.json`; do not edit by hand. "
        f"Machine: {summary.get('machine', '?')}; wall time {wall:.1f} min.",
        "",
        *(f"- {verdict.line(v, summary.get('machine'))}." for v in summary.get("verdict", [])),
        *([""] if summary.get("verdict") else []),
        INTRO.format(acc=ACCS[summary.get("acc", "classical")]),
        "",
        "| weather | assistant | success | of the oracle | worst driver (of its oracle) | interventions / h "
        "| interventions to settle: median, ≤ 5 | minutes to settle (median) "
        "| the belief settled: median, ≤ 5 | 90% interval covers |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *_assistant_rows(summary),
        "",
        CEILING[summary.get("set_to", "none")],
        "",
        "## An unannounced change of driver",
        "",
        CHANGES,
        "",
        "| weather | belief (assistant) | flagged within 2 interventions | median | settled within 5 "
        "| median | false alarms / 10 h |",
        "|---|---|---|---|---|---|---|",
        *_change_rows(summary),
        *_paper_grid_rows(summary),
        "",
        "## The issue's bars",
        "",
        BARS_RULE,
        "",
        "| weather | target | measured, 95% interval over seeds | each seed | met |",
        "|---|---|---|---|---|",
    ]
    for row in summary["claims"]:
        met = "yes" if row["met"] else "**no**"
        measured = _num(row["point"])
        if row.get("low") is not None:  # none: one seed, or a summary from before the intervals
            measured += f" [{_num(row['low'])}, {_num(row['high'])}]"
        seeds = ", ".join(_num(v) for v in row.get("per_seed", []))
        lines.append(f"| {row['cell']} | {row['target']} | {measured} | {seeds} | {met} |")
    lines += [
        "",
        "![success against the preferred gap](success_vs_gap.png)",
        "",
        "![a drive with a change of driver](change_trace.png)",
        "",
    ]
    return "\n".join(lines)
