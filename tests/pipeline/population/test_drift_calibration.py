"""The drift's calibration on training drivers: its rule picks the coverage nearest the target per
weather, its drives use the drift they name, and bad input fails in one line with nothing written."""

import json

import pytest

from dqn_btom.pipeline.population import drift_calibration as calibration
from dqn_btom.pipeline.population.grid import PopulationGrid
from tests.pipeline.one_line import refused


def _cell(weather, drift, seed, coverage):
    return {
        "weather": weather,
        "drift": drift,
        "seed": seed,
        "coverage": coverage,
        "success": 0.8,
        "false_alarms": seed,
    }


def test_the_summary_averages_each_weather_and_drift_over_its_seeds():
    cells = [_cell("clear_noon", 0.02, s, c) for s, c in enumerate((0.8, 0.9, 1.0))]
    cells += [_cell("wet_sunset", 0.02, s, 0.5) for s in range(3)]
    summary = calibration.summarise(cells)
    clear = summary["clear_noon"][0]
    assert clear["coverage"] == pytest.approx(0.9) and clear["coverage_by_seed"] == [0.8, 0.9, 1.0]
    assert clear["false_alarms"] == 3 and summary["wet_sunset"][0]["coverage"] == pytest.approx(0.5)


def test_the_chosen_drift_is_each_weathers_nearest_the_target():
    rows = lambda coverages: [  # noqa: E731
        {"drift": d, "coverage": c} for d, c in zip((0.0175, 0.02, 0.025), coverages, strict=True)
    ]
    summary = {"clear_noon": rows((0.90, 0.93, 0.96)), "wet_sunset": rows((0.78, 0.86, 0.905))}
    assert calibration.choose(summary, target=0.9) == {"clear_noon": 0.0175, "wet_sunset": 0.025}
    assert calibration.choose(summary, target=0.86) == {"clear_noon": 0.0175, "wet_sunset": 0.02}
    tie = {"clear_noon": rows((0.88, 0.92, 0.99))}  # 0.02 off either way: the smaller drift
    assert calibration.choose(tie, target=0.9) == {"clear_noon": 0.0175}


def test_a_wider_drift_widens_the_interval_on_the_same_drivers(tmp_path):
    grid = PopulationGrid(acc="classical", eval_episodes=2, overrides=("agent.env.set_to=belief",))
    narrow, wide = (
        calibration.cover_cell(grid, tmp_path, "clear_noon", 0, drift, drivers=3, threads=1)
        for drift in (0.0, 0.1)
    )
    assert narrow["drivers"] == wide["drivers"] == 3 and (narrow["drift"], wide["drift"]) == (0.0, 0.1)
    assert wide["coverage"] > narrow["coverage"] + 0.2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--drivers", "0"], "--drivers must lie in [1, 181] (the training drivers), got 0"),
        (["--target", "1.0"], "--target must lie strictly between 0 and 1, got 1.0"),
        (["--target", "nan"], "--target must lie strictly between 0 and 1, got nan"),
        (["--drifts", "0.02", "-0.01"], "--drifts must be finite numbers >= 0, got -0.01"),
        (["--drifts", "inf"], "--drifts must be finite numbers >= 0, got inf"),
        (["--grid", "nowhere.yaml"], "grid file nowhere.yaml not found"),
    ],
)
def test_bad_input_fails_in_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "calibration" / "out.json"
    error = refused(calibration.main, [*args, "--runs", str(tmp_path / "runs"), "--out", str(out)], capsys)
    assert message in error and not (tmp_path / "calibration").exists()


def test_without_the_acc_grids_acc_it_says_to_run_make_reproduce_first(tmp_path, capsys):
    args = ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out.json")]
    assert refused(calibration.main, args, capsys).endswith("run make reproduce first")
    assert not (tmp_path / "out.json").exists()


def test_by_default_it_writes_a_new_record_under_the_runs_folder_and_no_tracked_file(tmp_path, monkeypatch):
    grid = tmp_path / "grid.yaml"
    grid.write_text(
        "name: tiny\nexperiment: quick\nseeds: [0]\nweathers: [clear_noon]\nacc: classical\n"
        "eval_episodes: 1\noverrides: [agent.env.set_to=belief]\njobs: 1\n"
    )
    monkeypatch.chdir(tmp_path)
    calibration.main(["--grid", str(grid), "--drivers", "2", "--drifts", "0.0"])
    (record,) = (tmp_path / "runs" / "reproduce" / "calibration").glob("drift-*.json")
    assert json.loads(record.read_text())["drivers"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.yaml", "runs"]  # no results/
