"""The learned ACC's results: tracking rows beside the classical controller, the bounds, the targets."""

import math

import pytest

from dqn_btom.pipeline.paper.grid import Grid
from dqn_btom.pipeline.paper.tracking import acc_targets, markdown, safety_rows, tracking_bound, tracking_rows

GRID = Grid("g", "quick", (0, 1), ("clear_noon",), ("aggressive",))
GAPS = (1.2, 4.4, 6.0)
LEADS = ("constant", "hard_braking")


def run(errors: tuple[float | None, ...], collisions: dict[str, float] | None = None) -> dict:
    rows = [
        {"set_gap": g, "held": None if e is None else g + e, "error": e, "collision": e is None}
        for g, e in zip(GAPS, errors, strict=True)
    ]
    safety = {lead: {"collision_rate": (collisions or {}).get(lead, 0.0)} for lead in LEADS}
    return {"tracking": {"rows": rows}, "lead_safety": safety}


CEILINGS = {"clear_noon": run((0.05, 0.07, 0.45))}


def data(seed0: tuple, seed1: tuple, collisions: dict | None = None) -> dict:
    return {"acc": {"clear_noon": {0: run(seed0, collisions), 1: run(seed1)}}}


def test_the_bound_is_looser_beyond_5_s():
    assert [tracking_bound(g) for g in (1.2, 4.4, 5.1, 6.0)] == [0.3, 0.3, 0.45, 0.45]


def test_tracking_is_met_when_every_set_gaps_mean_error_is_within_its_bound():
    rows = tracking_rows(GRID, data((0.2, 0.1, 0.5), (0.3, 0.2, 0.3)), CEILINGS)
    assert [r["error"] for r in rows] == pytest.approx([0.25, 0.15, 0.4])
    assert rows[0]["classical_held"] == pytest.approx(1.25) and rows[2]["bound"] == 0.45
    assert acc_targets(rows, [])["acc_tracking_met"] is True
    worse = tracking_rows(GRID, data((0.2, 0.1, 0.5), (0.5, 0.2, 0.3)), CEILINGS)  # 1.2 s: 0.35 > 0.3
    assert acc_targets(worse, [])["acc_tracking_met"] is False


def test_a_collided_drive_fails_tracking_and_shows_as_undefined():
    rows = tracking_rows(GRID, data((None, 0.1, 0.1), (0.1, 0.1, 0.1)), CEILINGS)
    assert math.isnan(rows[0]["error"]) and rows[0]["collisions"] == 1
    assert acc_targets(rows, [])["acc_tracking_met"] is False
    assert "—" in markdown(rows, [])[2] and "✗" in markdown(rows, [])[2]


def test_one_collision_behind_any_lead_fails_the_safety_target():
    ceilings = {"clear_noon": run((0.1, 0.1, 0.1))}
    safe = safety_rows(GRID, data((0.1,) * 3, (0.1,) * 3), ceilings)
    assert acc_targets([], safe)["acc_no_collision_behind_any_lead"] is True
    unsafe = safety_rows(GRID, data((0.1,) * 3, (0.1,) * 3, {"hard_braking": 0.1}), ceilings)
    assert acc_targets([], unsafe)["acc_lead_collision_rate_per_seed"]["clear_noon/hard_braking"] == [
        0.1,
        0.0,
    ]
    assert acc_targets([], unsafe)["acc_no_collision_behind_any_lead"] is False


def test_the_safety_target_reads_the_shielded_acc_and_the_table_shows_the_dqn_alone_beside_it():
    ceilings = {"clear_noon": run((0.1, 0.1, 0.1))}
    runs = data((0.1,) * 3, (0.1,) * 3, {"hard_braking": 0.5})  # the DQN alone collides on seed 0
    for record in runs["acc"]["clear_noon"].values():
        record["lead_safety_shielded"] = {lead: {"collision_rate": 0.0} for lead in LEADS}
    rows = safety_rows(GRID, runs, ceilings)
    targets = acc_targets([], rows)
    assert targets["acc_no_collision_behind_any_lead"] is True
    assert targets["acc_lead_collision_rate_per_seed_dqn_alone"]["clear_noon/hard_braking"] == [0.5, 0.0]
    assert "| clear_noon | hard_braking | 0% / 0% | 50% / 0% | 0% |" in markdown([], rows)
    runs["acc"]["clear_noon"][1]["lead_safety_shielded"]["hard_braking"]["collision_rate"] = 0.1
    assert acc_targets([], safety_rows(GRID, runs, ceilings))["acc_no_collision_behind_any_lead"] is False
