"""The learned ACC's results: tracking rows beside the classical controller, the bounds, the targets."""

import math

import pytest

from dqn_btom.pipeline.paper.grid import Grid
from dqn_btom.pipeline.paper.tracking import (
    acc_targets,
    markdown,
    moving_rows,
    safety_rows,
    tracking_bound,
    tracking_rows,
)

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


def test_tracking_is_met_when_every_set_gaps_interval_over_seeds_lies_within_its_bound():
    rows = tracking_rows(GRID, data((0.2, 0.1, 0.4), (0.3, 0.2, 0.3)), CEILINGS)
    assert [r["error"] for r in rows] == pytest.approx([0.25, 0.15, 0.35])
    assert [r["error_high"] for r in rows] == pytest.approx([0.3, 0.2, 0.4])  # two seeds: the worse one
    assert rows[0]["classical_held"] == pytest.approx(1.25) and rows[2]["bound"] == 0.45
    assert acc_targets(rows, [], [])["acc_tracking_met"] is True
    worse = tracking_rows(GRID, data((0.2, 0.1, 0.5), (0.5, 0.2, 0.3)), CEILINGS)  # 1.2 s: 0.35 > 0.3
    assert acc_targets(worse, [], [])["acc_tracking_met"] is False


def test_a_mean_within_the_bound_does_not_meet_it_while_one_seed_lies_beyond():
    rows = tracking_rows(GRID, data((0.1, 0.1, 0.5), (0.1, 0.1, 0.3)), CEILINGS)  # 6 s: mean 0.4 <= 0.45
    assert rows[2]["error"] == pytest.approx(0.4) and rows[2]["error_high"] == pytest.approx(0.5)
    assert acc_targets(rows, [], [])["acc_tracking_met"] is False
    assert "0.40 [0.30, 0.50] ✗" in markdown(rows, [], [])[4]


def test_a_collided_drive_fails_tracking_and_shows_as_undefined():
    rows = tracking_rows(GRID, data((None, 0.1, 0.1), (0.1, 0.1, 0.1)), CEILINGS)
    assert math.isnan(rows[0]["error"]) and rows[0]["collisions"] == 1
    assert acc_targets(rows, [], [])["acc_tracking_met"] is False
    assert "—" in markdown(rows, [], [])[2] and "✗" in markdown(rows, [], [])[2]


def test_one_collision_behind_any_lead_fails_the_safety_target():
    ceilings = {"clear_noon": run((0.1, 0.1, 0.1))}
    safe = safety_rows(GRID, data((0.1,) * 3, (0.1,) * 3), ceilings)
    assert acc_targets([], [], safe)["acc_no_collision_behind_any_lead"] is True
    unsafe = safety_rows(GRID, data((0.1,) * 3, (0.1,) * 3, {"hard_braking": 0.1}), ceilings)
    assert acc_targets([], [], unsafe)["acc_lead_collision_rate_per_seed"]["clear_noon/hard_braking"] == [
        0.1,
        0.0,
    ]
    assert acc_targets([], [], unsafe)["acc_no_collision_behind_any_lead"] is False


def test_the_safety_target_reads_the_shielded_acc_and_the_table_shows_the_dqn_alone_beside_it():
    ceilings = {"clear_noon": run((0.1, 0.1, 0.1))}
    runs = data((0.1,) * 3, (0.1,) * 3, {"hard_braking": 0.5})  # the DQN alone collides on seed 0
    for record in runs["acc"]["clear_noon"].values():
        record["lead_safety_shielded"] = {lead: {"collision_rate": 0.0} for lead in LEADS}
    rows = safety_rows(GRID, runs, ceilings)
    targets = acc_targets([], [], rows)
    assert targets["acc_no_collision_behind_any_lead"] is True
    assert targets["acc_lead_collision_rate_per_seed_dqn_alone"]["clear_noon/hard_braking"] == [0.5, 0.0]
    assert "| clear_noon | hard_braking | 0% / 0% | 50% / 0% | 0% |" in markdown([], [], rows)
    runs["acc"]["clear_noon"][1]["lead_safety_shielded"]["hard_braking"]["collision_rate"] = 0.1
    assert acc_targets([], [], safety_rows(GRID, runs, ceilings))["acc_no_collision_behind_any_lead"] is False


def moving(errors: dict[str, float], collided: str = "") -> dict:
    """A run's (or the ceiling's) tracking behind moving leads: mean error per lead."""
    return {lead: {"mean_error": e, "rows": [{"collision": lead == collided}]} for lead, e in errors.items()}


def test_behind_moving_leads_the_acc_through_its_shield_is_held_to_the_ruled_classical_the_dqn_alone_marked():
    ceilings = {
        "clear_noon": {
            **run((0.1,) * 3),
            "tracking_moving": moving({"sinusoidal": 0.4}),
            "tracking_moving_ruled": moving({"sinusoidal": 0.6}),  # the classical through the rule
        }
    }
    runs = data((0.1,) * 3, (0.1,) * 3)
    for record, shielded in zip(runs["acc"]["clear_noon"].values(), (0.55, 0.74), strict=True):
        record["tracking_moving"] = moving({"sinusoidal": 0.3})
        record["tracking_moving_shielded"] = moving({"sinusoidal": shielded})
    rows = moving_rows(GRID, runs, ceilings)
    assert rows[0]["bound"] == pytest.approx(0.5) and rows[0]["bound_shielded"] == pytest.approx(0.75)
    assert rows[0]["error_per_seed"] == [0.55, 0.74] and rows[0]["dqn_alone_error_per_seed"] == [0.3, 0.3]
    assert acc_targets([], rows, [])["acc_tracking_moving_met"] is True
    row = "| clear_noon | sinusoidal | 0.30 / 0.30 ✓ | ≤ 0.50 | 0.55 / 0.74 ✓ | ≤ 0.75 | 0.40 / 0.60 |"
    assert row in markdown([], rows, [])
    rows[0]["dqn_alone_error_per_seed"] = [0.3, math.nan]  # the DQN alone collided on one seed
    row = "| clear_noon | sinusoidal | 0.30 / — ✗ | ≤ 0.50 | 0.55 / 0.74 ✓ | ≤ 0.75 | 0.40 / 0.60 |"
    assert row in markdown([], rows, [])  # the DQN alone is marked, not judged: the ACC drives shielded
    assert acc_targets([], rows, [])["acc_tracking_moving_met"] is True

    def met_with(key: str, value: float, collided: str = "") -> bool:
        changed = {**runs["acc"]["clear_noon"][1], key: moving({"sinusoidal": value}, collided)}
        again = {"acc": {"clear_noon": {0: runs["acc"]["clear_noon"][0], 1: changed}}}
        return acc_targets([], moving_rows(GRID, again, ceilings), [])["acc_tracking_moving_met"]

    assert met_with("tracking_moving", 0.51)  # one seed's DQN alone, outside its bound: a diagnostic
    assert not met_with("tracking_moving_shielded", 0.76)  # one seed through its shield
    assert not met_with("tracking_moving_shielded", 0.2, "sinusoidal")  # one collision


def test_a_run_that_did_not_track_moving_leads_fails_that_target_rather_than_passing_it():
    ceilings = {"clear_noon": {**run((0.1,) * 3), "tracking_moving": moving({"stop_and_go": 0.5})}}
    rows = moving_rows(GRID, data((0.1,) * 3, (0.1,) * 3), ceilings)  # runs from before the measurement
    assert all(math.isnan(e) for e in rows[0]["error_per_seed"])
    assert acc_targets([], rows, [])["acc_tracking_moving_met"] is False
    assert acc_targets([], [], [])["acc_tracking_moving_met"] is False  # nothing measured is not met
