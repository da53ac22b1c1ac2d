"""What the paper grid's report claims, cell by cell: each seed's value, the bar, and the interval over
the seeds the bar is judged by (:mod:`dqn_btom.pipeline.intervals`: an "at least" bar is met where the
interval's lower bound reaches it). A ratio is taken seed by seed — each seed's assistant against the
oracle on its own ACC, each seed's learned ACC against the classical ACC of the same evaluation seeds —
so one collapsed seed shows as itself instead of vanishing into a mean."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from dqn_btom.controllers import BASELINES
from dqn_btom.pipeline.intervals import Claim, claim
from dqn_btom.pipeline.paper.grid import Grid

# Table 1 of the paper (clear weather only).
PAPER_TABLE1 = {
    "aggressive": {"success_rate": 0.6191, "mean_gap_success": 1.25, "fail_rate": 0.3809,
                   "mean_gap_failure": 2.57, "gap_difference": 1.32},
    "conservative": {"success_rate": 0.6346, "mean_gap_success": 4.31, "fail_rate": 0.3654,
                     "mean_gap_failure": 6.07, "gap_difference": 1.76},
}  # fmt: skip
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

BELIEF_OF_ORACLE = "dqn_belief_of_oracle"
ORACLE_OF_CLASSICAL = "oracle_on_learned_of_classical"
TABLE1_CLEAR = "table1_clear_learned_acc_success"
TRACKING = "acc_tracking_error"


def _success(by_seed: Mapping[int, Mapping[str, Any]], seed: int) -> float:
    value = by_seed[seed].get("success_rate")
    return math.nan if value is None else float(value)


def _ratio(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator > 0 else math.nan  # an oracle that never succeeds: none


def seed_ratios(cell: Mapping[str, Any], assistant: str, seeds: tuple[int, ...]) -> list[float]:
    """Each seed's success rate of ``assistant`` against the oracle's in one cell (the same ACC)."""
    return [_ratio(_success(cell[assistant], s), _success(cell["oracle"], s)) for s in seeds]


def table1_cell(driver: str, assistant: str) -> str:
    return f"{driver}/ours: {LABELS[assistant]}"


def assistant_claims(grid: Grid, acca: Mapping[str, Any]) -> list[Claim]:
    """Per driver and weather: the DQN with the belief against the oracle on the learned ACC (≥ 95%),
    and the oracle on the learned ACC against the oracle on the classical ACC (≥ 90%), seed by seed."""
    out = []
    for weather in grid.weathers:
        for driver in grid.drivers:
            cell, where = acca["learned"][weather][driver], f"{driver}/{weather}"
            ratios = [
                _ratio(_success(cell["dqn_belief"], s), _success(cell["oracle"], s)) for s in grid.seeds
            ]
            out.append(claim(BELIEF_OF_ORACLE, where, ratios, TARGET_RATIO, at_least=True))
    if "classical" in acca:  # can the learned ACC carry out what the oracle suggests?
        for weather in grid.weathers:
            for driver in grid.drivers:
                learned = acca["learned"][weather][driver]["oracle"]
                classical = acca["classical"][weather][driver]["oracle"]
                ratios = [_ratio(_success(learned, s), _success(classical, s)) for s in grid.seeds]
                out.append(claim(ORACLE_OF_CLASSICAL, f"{driver}/{weather}", ratios, ORACLE_RATIO, True))
    return out


def table1_claims(grid: Grid, acca: Mapping[str, Any]) -> list[Claim]:
    """Table 1's learned-ACC rows in clear weather, each seed's success rate, against the paper's."""
    if "clear_noon" not in grid.weathers:
        return []
    return [
        claim(
            TABLE1_CLEAR,
            table1_cell(driver, name),
            [_success(acca["learned"]["clear_noon"][driver][name], s) for s in grid.seeds],
            PAPER_TABLE1[driver]["success_rate"],
            at_least=True,
        )
        for driver in grid.drivers
        if driver in PAPER_TABLE1
        for name in ("dqn_pixels", "dqn_belief")
    ]


def tracking_claims(rows: list[dict[str, Any]]) -> list[Claim]:
    """The stepped set gaps behind the paper's lead: each seed's mean error, at most the bound."""
    return [
        claim(TRACKING, f"{r['weather']}/{r['set_gap']:g}", r["error_per_seed"], r["bound"], at_least=False)
        for r in rows
    ]


def of(claims: list[Claim], target: str) -> list[Claim]:
    return [c for c in claims if c.target == target]


def points(claims: list[Claim], target: str) -> dict[str, float]:
    """One target's cells and their point estimates (the mean over seeds)."""
    return {c.cell: c.interval.point for c in of(claims, target)}
