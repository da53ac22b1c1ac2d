"""The population pipeline: its grid refuses bad input in one line before any folder exists, the
measures of a drive (settling, a change flagged) count what they say, and the page reports the rows."""

import math

import pytest

from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline import population, population_page, population_report
from dqn_btom.pipeline.population import PopulationGrid
from dqn_btom.pipeline.population_eval import change_metrics, drive_metrics, settled_at


def test_the_shipped_grid_loads_and_every_run_composes():
    grid = PopulationGrid.load("experiments/population.yaml")
    for weather in grid.weathers:
        _, plan = builder.compose_plan(grid.run_overrides(weather, grid.seeds[0]))
        assert plan.env_config.belief.change_threshold == 12.0
        assert len(plan.env_config.driver.held_out_drivers()) == 24


def test_a_nested_population_override_changes_only_what_it_names():
    _, plan = builder.compose_plan(
        ["agent=acca", "driver=population", "driver.population.tolerance=[0.5,0.7]"]
    )
    population_ = plan.env_config.driver
    assert population_.tolerance == (0.5, 0.7)
    assert population_.preferred_gap == (1.0, 6.5) and population_.pool == 200  # the preset's other keys


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("seeds: []", "must not be empty"),
        ("episodes: 0", "episodes must be >= 1"),
        ("change_after: 200", "change_after must come before"),
        ("beliefs: {x: {hazard: 1.5}}", "hazard must lie in"),
        ("beliefs: {x: {hazrd: 0.1}}", "unknown key"),
        ("fixed_steps: [1.5, .nan]", "finite"),
        ("episodes: many", "expected an integer"),
        ("seeds: [0, 1", "not valid YAML"),
        ("- 1", "must be a mapping"),
    ],
)
def test_a_bad_grid_fails_in_one_line_before_any_folder_exists(tmp_path, capsys, text, message):
    grid = tmp_path / "grid.yaml"
    grid.write_text(text + "\n")
    with pytest.raises(SystemExit) as exit_:
        population.main(
            ["--grid", str(grid), "--runs", str(tmp_path / "runs"), "--results", str(tmp_path / "out")]
        )
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "out").exists()


def test_a_bad_override_in_the_grid_fails_before_anything_runs(tmp_path, capsys):
    grid = tmp_path / "grid.yaml"
    grid.write_text("overrides: ['driver.population.tolerance=[0.0,0.5]']\n")
    with pytest.raises(SystemExit):
        population.main(["--grid", str(grid), "--runs", str(tmp_path / "runs")])
    assert "tolerance must stay > 0" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def _record(set_gap, preferred=2.0, tolerance=0.5, interventions=0, flagged=0):
    return {
        "set_gap": set_gap,
        "gap": set_gap,
        "success": interventions == 0,
        "interventions": interventions,
        "collision": False,
        "preferred_gap": preferred,
        "tolerance": tolerance,
        "belief_mean": preferred,
        "belief_std": 0.1,
        "credible": (preferred - 0.2, preferred + 0.2),
        "changes_flagged": flagged,
    }


def test_settling_is_the_first_interval_from_which_the_set_gap_stays_within_tolerance():
    gaps = [5.0, 4.0, 2.4, 3.0, 2.4, 2.2, 2.0]  # within 0.5 s of 2 s from index 4 on (2.4 at 2 left again)
    records = [_record(g, interventions=1 if g > 2.5 else 0) for g in gaps]
    assert settled_at(records, 1.2, 7.0) == 4
    metrics = drive_metrics(records, 10.0, 1.2, 7.0)
    assert metrics["settle_interventions"] == 3 and metrics["settle_minutes"] == pytest.approx(4 * 10 / 60)
    assert metrics["interventions_per_hour"] == pytest.approx(3 / (7 * 10 / 3600))
    assert metrics["belief_settle_interventions"] == 1  # the belief was right after the first interval
    assert settled_at([*records, _record(4.0)], 1.2, 7.0) is None  # not there at the end: never
    # a driver preferring less than the floor is served by the floor
    assert settled_at([_record(1.2, preferred=0.5, tolerance=0.3)], 1.2, 7.0) == 0


def test_a_change_counts_the_new_drivers_interventions_until_it_is_flagged():
    before = [_record(2.0) for _ in range(3)]
    after = [
        _record(2.0, preferred=5.0, interventions=1),
        _record(2.2, preferred=5.0, interventions=2, flagged=1),
        *[_record(5.0, preferred=5.0, flagged=1) for _ in range(2)],
    ]
    row = change_metrics(before + after, 3, 1.2, 7.0)
    assert row["flag_interventions"] == 3 and row["settle_interventions"] == 3
    assert row["false_alarms_before"] == 0
    never = change_metrics(before + [_record(2.0, preferred=5.0, interventions=1)] * 2, 3, 1.2, 7.0)
    assert never["flag_interventions"] == math.inf and never["settle_interventions"] == math.inf


def _cell(seed, dqn_success):
    drivers = [{"name": n, "preferred_here": g} for n, g in (("a", 1.0), ("b", 4.0))]
    steady = lambda rate, ivh: [  # noqa: E731
        {
            "success_rate": rate,
            "interventions_per_hour": ivh,
            "collision_rate": 0.0,
            "mean_set_gap": 3.0,
            "settle_interventions": 2.0,
            "settle_minutes": 1.0,
            "belief_settle_interventions": 1.0,
            "credible_coverage": 0.9,
            "false_alarms": 0,
            "hours": 0.5,
        }
        for _ in drivers
    ]
    change = [
        {
            "driver": "a",
            "then": "b",
            "flag_interventions": 1.0,
            "settle_interventions": None,
            "false_alarms_before": 0,
        }
    ]
    return {
        "weather": "clear_noon",
        "seed": seed,
        "drivers": drivers,
        "steady": {
            "oracle": steady(0.8, 10.0),
            "belief_greedy": steady(0.7, 20.0),
            "dqn_belief": steady(dqn_success, 15.0),
            "fixed_1.5": steady(0.2, 60.0),
            "fixed_2.8": steady(0.3, 40.0),
        },
        "changes": {"dqn_belief": change},
    }


def test_the_summary_compares_with_the_oracle_and_the_best_fixed_step():
    summary = population_report.summarise([_cell(0, 0.6), _cell(1, 0.8)])
    rows = {r["assistant"]: r for r in summary["assistants"]}
    assert rows["dqn_belief"]["success_rate"] == pytest.approx(0.7)
    assert rows["dqn_belief"]["success_rate_std"] == pytest.approx(0.1)
    assert rows["dqn_belief"]["of_oracle"] == pytest.approx(0.7 / 0.8)
    assert summary["best_fixed"]["clear_noon"]["assistant"] == "fixed_2.8"  # fewest interventions
    change = summary["changes"][0]
    assert change["flag_within_2"] == 1.0 and change["settle_within_5"] == 0.0  # null is never
    summary["targets"] = population_report.targets(summary)
    met = {t["target"]: t["met"] for t in summary["targets"]}
    assert met["interventions per hour <= half the best fixed step's"]  # 15 against 40
    assert not met["success >= 95% of the oracle's (held-out mean)"]
    page = population_page.page({**summary, "machine": "m", "wall_time_s": 60.0})
    assert "best fixed step (2.8 s)" in page and "fixed_1.5" not in page
