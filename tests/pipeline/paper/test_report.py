import math

import pytest

from dqn_btom.pipeline.paper.grid import Grid
from dqn_btom.pipeline.paper.report import (
    ASSISTANTS_ON,
    PAPER_TABLE1,
    ablation_rows,
    aggregate,
    table1_rows,
    targets,
    wall_time_targets,
)

GRID = Grid("g", "quick", (0, 1), ("clear_noon", "wet_sunset"), ("aggressive", "conservative"))


def acca_metrics(success: float) -> dict[str, float]:
    return {
        "success_rate": success,
        "fail_rate": 1 - success,
        "mean_gap_success": 1.3 if success > 0 else math.nan,
        "mean_gap_failure": 2.5,
        "gap_difference": 1.2 if success > 0 else math.nan,
        "mean_set_gap": 2.0,
        "interventions_per_minute": 1.0,
        "collision_rate": 0.0,
    }


def fake_data(
    dqn_belief: float, oracle: float = 0.9, acc_collisions: float = 0.0, dqn_pixels: float = 0.5
) -> dict:
    success = {
        "fixed": 0.0,
        "oracle": oracle,
        "belief_greedy": 0.85,
        "dqn_pixels": dqn_pixels,
        "dqn_belief": dqn_belief,
    }
    acca = {
        kind: {
            w: {
                d: {a: {s: acca_metrics(success[a]) for s in GRID.seeds} for a in names} for d in GRID.drivers
            }
            for w in GRID.weathers
        }
        for kind, names in ASSISTANTS_ON.items()
    }
    acca["classical"]["clear_noon"]["aggressive"]["dqn_belief"][0]["success_rate"] = 0.0  # not the target
    acc = {w: {s: {"collision_rate": acc_collisions} for s in GRID.seeds} for w in GRID.weathers}
    return {"acc": acc, "acca": acca}


def test_aggregate_is_the_mean_over_seeds_and_its_interval_leaving_undefined_values_out():
    out = aggregate({0: {"x": 1.0}, 1: {"x": 3.0}, 2: {"x": None}, 3: {"x": math.nan}}, ("x",))
    assert out == {"x": pytest.approx(2.0), "x_low": pytest.approx(1.0), "x_high": pytest.approx(3.0)}
    assert math.isnan(aggregate({0: {"x": None}}, ("x",))["x"])


def test_table1_puts_the_papers_clear_weather_rows_beside_ours():
    rows = table1_rows(GRID, fake_data(0.88))
    paper = [r for r in rows if r["source"] == "paper"]
    assert [(r["weather"], r["driver"]) for r in paper] == [
        ("clear_noon", "aggressive"),
        ("clear_noon", "conservative"),
    ]
    assert paper[0]["success_rate"] == PAPER_TABLE1["aggressive"]["success_rate"] == 0.6191
    ours = [r for r in rows if r["source"] != "paper"]
    assert len(ours) == 2 * 2 * 3  # pixels only, pixels + belief, pixels + belief on the classical ACC
    assert {r["success_rate"] for r in ours} == {0.5, 0.88, 0.88 / 2}


@pytest.mark.parametrize(("dqn", "met"), [(0.86, True), (0.85, False)])  # 0.95 * 0.9 = 0.855
def test_the_oracle_target_is_met_only_at_95_percent_in_every_cell(dqn, met):
    data = fake_data(dqn)
    result = targets(GRID, ablation_rows(GRID, data), data)
    assert result["dqn_belief_at_least_95pct_of_oracle"] is met
    assert result["dqn_belief_of_oracle"]["aggressive/wet_sunset"] == pytest.approx(dqn / 0.9)
    assert (
        result["dqn_belief_of_oracle_on_the_classical_acc"]["aggressive/clear_noon"] < 0.6
    )  # reported apart


def test_a_single_acc_collision_fails_the_no_collision_target():
    data = fake_data(0.9)
    assert targets(GRID, ablation_rows(GRID, data), data)["acc_no_collision"] is True
    data["acc"]["wet_sunset"][1]["collision_rate"] = 0.1
    assert targets(GRID, ablation_rows(GRID, data), data)["acc_no_collision"] is False


def test_an_oracle_that_never_succeeds_gives_no_ratio_and_no_target():
    data = fake_data(0.0, oracle=0.0)
    result = targets(GRID, ablation_rows(GRID, data), data)
    assert all(math.isnan(v) for v in result["dqn_belief_of_oracle"].values())
    assert result["dqn_belief_at_least_95pct_of_oracle"] is False


@pytest.mark.parametrize(("learned", "met"), [(0.81, True), (0.80, False)])  # 0.9 * 0.9 = 0.81
def test_the_oracle_on_the_learned_acc_is_held_to_90_percent_of_the_oracle_on_the_classical(learned, met):
    data = fake_data(0.9)
    for by_driver in data["acca"]["learned"].values():
        for cell in by_driver.values():
            for metrics in cell["oracle"].values():
                metrics["success_rate"] = learned
    result = targets(GRID, ablation_rows(GRID, data), data)
    assert result["oracle_on_learned_of_classical"]["conservative/wet_sunset"] == pytest.approx(learned / 0.9)
    assert result["oracle_on_learned_at_least_90pct"] is met


@pytest.mark.parametrize(
    ("pixels", "belief", "met"), [(0.64, 0.64, True), (0.60, 0.9, False), (0.9, 0.6, False)]
)
def test_table1s_learned_acc_rows_in_clear_weather_must_reach_the_papers(pixels, belief, met):
    data = fake_data(belief, dqn_pixels=pixels)
    result = targets(GRID, ablation_rows(GRID, data), data)
    assert len(result["table1_clear_learned_acc_success"]) == 4  # two drivers, pixels only and + belief
    assert result["table1_clear_at_or_above_the_paper"] is met


@pytest.mark.parametrize(
    ("meta", "expected"),
    [
        (
            {"wall_time_s": 1962.0, "force": True},
            {"reproduce_wall_time_min": 32.7, "reproduce_within_30_min": False},
        ),
        (
            {"wall_time_s": 1500.0, "force": True},
            {"reproduce_wall_time_min": 25.0, "reproduce_within_30_min": True},
        ),
        ({"wall_time_s": 60.0, "force": False}, {}),  # a run that reused others' results measures nothing
        ({}, {}),
    ],
)
def test_the_wall_time_target_judges_only_a_run_from_nothing(meta, expected):
    found = wall_time_targets(meta)
    assert found.keys() == expected.keys()
    for key, value in expected.items():
        assert found[key] == pytest.approx(value) if isinstance(value, float) else found[key] is value


def test_a_ratio_to_the_oracle_is_taken_seed_by_seed_so_one_collapsed_seed_fails_the_bar():
    data = fake_data(0.9)  # 0.9 / 0.9 on every seed: met
    assert targets(GRID, ablation_rows(GRID, data), data)["dqn_belief_at_least_95pct_of_oracle"] is True
    data["acca"]["learned"]["wet_sunset"]["conservative"]["dqn_belief"][0]["success_rate"] = 0.45
    result = targets(GRID, ablation_rows(GRID, data), data)
    assert result["dqn_belief_of_oracle"]["conservative/wet_sunset"] == pytest.approx(0.75)  # (0.5 + 1) / 2
    assert result["dqn_belief_at_least_95pct_of_oracle"] is False
    rows = [r for r in ablation_rows(GRID, data) if r["assistant"] == "dqn_belief" and r["acc"] == "learned"]
    collapsed = next(r for r in rows if (r["driver"], r["weather"]) == ("conservative", "wet_sunset"))
    assert (collapsed["of_oracle_low"], collapsed["of_oracle_high"]) == pytest.approx((0.5, 1.0))
