"""The paper grid's claims: each target cell's seeds, its bar and the side the interval must lie on."""

import math

import pytest

from dqn_btom.pipeline.paper.claims import (
    BELIEF_OF_ORACLE,
    ORACLE_OF_CLASSICAL,
    PAPER_TABLE1,
    TABLE1_CLEAR,
    assistant_claims,
    points,
    table1_claims,
    tracking_claims,
)
from dqn_btom.pipeline.paper.grid import Grid

GRID = Grid("g", "quick", (0, 1, 2), ("clear_noon",), ("aggressive",))


def cell(**success: list[float]) -> dict:
    return {name: {s: {"success_rate": v} for s, v in enumerate(values)} for name, values in success.items()}


def acca(dqn: list[float], oracle: list[float], classical_oracle: list[float]) -> dict:
    learned = cell(dqn_belief=dqn, oracle=oracle, dqn_pixels=dqn)
    return {
        "learned": {"clear_noon": {"aggressive": learned}},
        "classical": {"clear_noon": {"aggressive": cell(oracle=classical_oracle)}},
    }


def test_the_assistant_is_held_to_its_own_seeds_oracle():
    found = assistant_claims(GRID, acca([0.9, 0.8, 0.0], [0.9, 0.8, 0.0], [0.9, 0.9, 0.9]))
    belief = next(c for c in found if c.target == BELIEF_OF_ORACLE)
    assert belief.per_seed[:2] == (1.0, 1.0) and math.isnan(belief.per_seed[2])  # an oracle at 0: no ratio
    assert not belief.met
    oracle = next(c for c in found if c.target == ORACLE_OF_CLASSICAL)
    assert oracle.per_seed == pytest.approx((1.0, 0.8 / 0.9, 0.0)) and oracle.bar == 0.9 and not oracle.met


def test_the_oracle_claim_needs_the_classical_acc():
    data = acca([0.9] * 3, [0.9] * 3, [0.9] * 3)
    del data["classical"]
    assert {c.target for c in assistant_claims(GRID, data)} == {BELIEF_OF_ORACLE}


def test_table1s_claims_are_each_seeds_clear_weather_success_against_the_papers():
    found = table1_claims(GRID, acca([0.7, 0.65, 0.63], [0.9] * 3, [0.9] * 3))
    assert len(found) == 2 and all(c.target == TABLE1_CLEAR for c in found)
    assert found[0].bar == PAPER_TABLE1["aggressive"]["success_rate"] and found[0].at_least
    assert found[0].met  # every seed at or above 61.9%
    assert points(found, TABLE1_CLEAR)["aggressive/ours: DQN, pixels only (the paper)"] == pytest.approx(0.66)
    assert table1_claims(Grid("g", "quick", (0, 1), ("wet_sunset",), ("aggressive",)), {}) == []


def test_tracking_claims_hold_each_set_gap_within_its_bound():
    rows = [{"weather": "clear_noon", "set_gap": 1.2, "error_per_seed": [0.1, 0.2, None], "bound": 0.3}]
    (found,) = tracking_claims(rows)
    assert found.cell == "clear_noon/1.2" and not found.at_least and not found.met  # a collided seed
