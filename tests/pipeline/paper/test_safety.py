"""The safety campaign of the grid's learned ACCs: its verdict per lead, its leads, its refusals."""

import pytest

from dqn_btom.envs.shield_perception import PERCEPTION_FILE
from dqn_btom.pipeline.paper import campaign, safety
from dqn_btom.pipeline.paper.grid import Grid, acc_dir
from dqn_btom.pipeline.safety_summary import upper_bound


def _row(learned: int, classical: int, drives: int = 1000) -> dict:
    side = lambda k: {"collisions": k, "drives": drives, "collision_rate_upper95": upper_bound(k, drives)}  # noqa: E731
    return {"learned": side(learned), "classical": side(classical)}


def test_a_cell_is_met_by_no_collision_in_a_thousand_drives_or_no_more_than_the_classical_controller():
    assert campaign.target_met(_row(0, 0))
    assert not campaign.target_met(_row(1, 0))
    assert not campaign.target_met(_row(0, 0, drives=500))  # 0 of 500 bounds the rate at 0.6%, not 0.3%
    assert campaign.target_met(_row(2, 3)) and not campaign.target_met(_row(4, 3))


def test_the_leads_are_every_preset_and_a_users_own_folder(tmp_path):
    (tmp_path / "lead").mkdir()
    (tmp_path / "lead" / "crawl.yaml").write_text("initial_speed: 3.0\ninitial_distance: 10.0\n")
    found = campaign.leads([str(tmp_path)])
    assert {"constant", "follow_leading_vehicle", "hard_braking", "sinusoidal", "stop_and_go"} <= set(found)
    assert found["crawl"] == str(tmp_path / "lead" / "crawl.yaml")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--leads", "nowhere"], "unknown lead 'nowhere'"),
        (["--drives", "2"], "--drives must be at least the grid's 3 seeds"),
        ([], "no learned ACC at"),
    ],
)
def test_bad_input_is_refused_in_one_line_before_anything_is_written(tmp_path, capsys, args, message):
    results = tmp_path / "results"
    with pytest.raises(SystemExit) as exit_:
        safety.main(["--runs", str(tmp_path / "runs"), "--results", str(results), *args])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not results.exists() and not (tmp_path / "runs").exists()


def test_the_page_states_the_bound_each_shield_assumed():
    error = {"knots": [0.0, 3.0], "bounds": [0.25, 1.5], "growth": 0.5}
    trained = {"config": {"test_frames": 20000}}
    stated = {"wet_sunset/1": {"error": error, "dark_below": 0.03, "trained": trained}}
    lines = safety._stated(stated)
    assert "| weather / seed | 0 m | 3 m | growth (m/m) | dark below |" in lines
    assert "| wet_sunset/1 | 0.25 | 1.50 | 0.50 | 0.030 |" in lines
    assert any("20,000 rendered frames it never saw" in line for line in lines)
    assert safety._stated({}) == []


def test_a_new_perception_beside_an_acc_makes_the_campaign_stale(tmp_path):
    grid = Grid.load("grids/quick.yaml")
    for weather in grid.weathers:
        for seed in grid.seeds:
            folder = acc_dir(tmp_path, weather, seed) / "checkpoints"
            folder.mkdir(parents=True)
            (folder / "best.pt").write_bytes(b"weights")
    plan = campaign.Campaign({"constant": "constant"}, 8)
    before = campaign.campaign_key(grid, tmp_path, plan)
    beside = acc_dir(tmp_path, grid.weathers[0], grid.seeds[0]) / "checkpoints" / PERCEPTION_FILE
    beside.write_bytes(b"one perception")
    first = campaign.campaign_key(grid, tmp_path, plan)
    beside.write_bytes(b"another")
    assert len({before, first, campaign.campaign_key(grid, tmp_path, plan)}) == 3


def test_a_grid_run_with_other_seeds_keeps_its_own_campaign_record_and_reports_none_of_anothers(tmp_path):
    three, ten = (campaign.campaign_path(tmp_path, seeds) for seeds in ((0, 1, 2), tuple(range(10))))
    assert three != ten and three.parent == ten.parent
    three.parent.mkdir(parents=True)
    three.write_text("{}")  # another grid's record: reading it would fail
    results = tmp_path / "results"
    results.mkdir()
    (results / "safety.md").write_text("left over")
    assert safety.report(tmp_path, results, tuple(range(10))) is None
    assert not (results / "safety.md").exists()
