"""The population pipeline: its grid refuses bad input in one line before any folder exists, the
measures of a drive (settling, a change flagged) count what they say, and the page reports the rows."""

import json
import math
from pathlib import Path

import pytest

from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.population import bars, page, report, reproduce
from dqn_btom.pipeline.population.evaluate import change_metrics, drive_metrics, settled_at
from dqn_btom.pipeline.population.grid import GRID_SET, PopulationGrid

from .cells import cell


def test_the_shipped_grid_loads_and_every_run_composes():
    grid = PopulationGrid.load("grids/population.yaml")
    drifts = {}
    for weather in grid.weathers:
        _, plan = builder.compose_plan(grid.run_overrides(weather, grid.seeds[0]))
        assert plan.env_config.belief.change_threshold == 11.0
        assert plan.env_config.belief.change_allowance == 0.05
        assert plan.env_config.set_to == "belief"  # the set action, beyond the paper's three
        assert len(plan.env_config.driver.held_out_drivers()) == 24
        drifts[weather] = plan.env_config.belief.drift
    assert drifts == {"clear_noon": 0.0175, "wet_sunset": 0.025}  # the wet's own, after the shared one


def test_a_weather_override_changes_that_weathers_runs_only_and_wins_over_the_shared_ones(tmp_path):
    grid = tmp_path / "grid.yaml"
    grid.write_text(
        "overrides: [agent.env.belief.drift=0.0175, agent.dqn.gamma=0.5]\n"
        "weather_overrides: {wet_sunset: [agent.env.belief.drift=0.03]}\n"
    )
    grid = PopulationGrid.load(grid)
    plans = {w: builder.compose_plan(grid.run_overrides(w, 0))[1] for w in grid.weathers}
    assert plans["wet_sunset"].env_config.belief.drift == 0.03
    assert plans["clear_noon"].env_config.belief.drift == 0.0175
    assert {p.dqn.gamma for p in plans.values()} == {0.5}  # the shared override stays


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
        ("weather_overrides: {foggy: [agent.dqn.gamma=0.5]}", "foggy, not among the weathers"),
        ("weather_overrides: {wet_sunset: [weather=clear_noon]}", "sets weather, which the grid's weathers"),
        ("overrides: [experiment.episodes=600]", "sets experiment.episodes, which the grid's episodes key"),
        ("weather_overrides: {wet_sunset: agent.dqn.gamma=0.5}", "expected a list"),
        ("weather_overrides: {wet_sunset: [agent.env.belief.drift=-1.0]}", "drift"),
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
        reproduce.main(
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
        reproduce.main(["--grid", str(grid), "--runs", str(tmp_path / "runs")])
    assert "tolerance must stay > 0" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def _record(set_gap, preferred=2.0, tolerance=0.5, interventions=0, flagged=0, to_flag=None):
    return {
        "set_gap": set_gap,
        "gap": set_gap,
        "success": interventions == 0,
        "interventions": interventions,
        "interventions_to_flag": interventions if to_flag is None else to_flag,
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
    # flagged at the interval's first intervention: the second, after the flag, does not count
    after[1] = _record(2.2, preferred=5.0, interventions=2, flagged=1, to_flag=1)
    assert change_metrics(before + after, 3, 1.2, 7.0)["flag_interventions"] == 2
    never = change_metrics(before + [_record(2.0, preferred=5.0, interventions=1)] * 2, 3, 1.2, 7.0)
    assert never["flag_interventions"] == math.inf and never["settle_interventions"] == math.inf


def test_the_summary_compares_with_the_oracle_and_the_best_fixed_step():
    summary = report.summarise([cell(0, 0.6), cell(1, 0.8)])
    rows = {r["assistant"]: r for r in summary["assistants"]}
    assert rows["dqn_belief"]["success_rate"] == pytest.approx(0.7)
    assert rows["dqn_belief"]["success_rate_std"] == pytest.approx(0.1)
    assert rows["dqn_belief"]["of_oracle"] == pytest.approx(0.7 / 0.8)
    assert summary["best_fixed"]["clear_noon"]["assistant"] == "fixed_2.8"  # fewest interventions
    change = summary["changes"][0]
    assert change["flag_within_2"] == 1.0 and change["settle_within_5"] == 0.0  # null is never
    summary["claims"] = bars.claims(summary)
    met = {t["target"]: t["met"] for t in summary["claims"]}
    assert met["interventions per hour <= half the best fixed step's"]  # 15 against 40
    assert not met["success >= 95% of the oracle's (held-out mean)"]
    text = page.page({**summary, "machine": "m", "wall_time_s": 60.0})
    assert "best fixed step (2.8 s)" in text and "fixed_1.5" not in text
    assert summary["set_to"] == "none" and "moves 0.2 s per 10 s" in text  # the paper's three actions


def test_the_page_says_when_the_assistants_had_the_set_action():
    summary = report.summarise([{**cell(0, 0.6), "set_to": "belief"}])
    text = page.page({**summary, "claims": [], "machine": "m", "wall_time_s": 60.0})
    assert summary["set_to"] == "belief"
    assert "fourth action" in text and "moves 0.2 s per 10 s" not in text


# ------------------------------------------------------------------------------ the learned ACC
def test_each_run_drives_the_acc_grids_learned_acc_of_its_own_weather_and_seed(tmp_path):
    grid = PopulationGrid.load("grids/population.yaml")
    assert grid.acc == "grids/paper.yaml"
    runs_root = tmp_path / "runs"
    sweeps = reproduce.train_commands(grid, runs_root, force=False)
    assert len(sweeps) == len(grid.weathers)  # a sweep per weather: the checkpoint names the weather
    for weather, sweep in zip(grid.weathers, sweeps, strict=True):
        (checkpoint,) = [a for a in sweep if a.startswith("agent.acc_checkpoint=")]
        expected = (
            runs_root.resolve() / "paper" / "acc" / f"{weather}-seed${{seed}}" / "checkpoints" / "best.pt"
        )
        assert checkpoint == f"agent.acc_checkpoint={expected}"
        assert "hydra.launcher.n_jobs=1" in sweep  # side by side: the two jobs shared between them
    acc = reproduce.acc_command(grid, runs_root)
    assert "agent=acc" in acc and "reuse=true" in acc  # the paper grid's ACC stage, never retrained here
    assert f"hydra.sweep.dir={runs_root.resolve() / 'paper' / 'acc'}" in acc
    classical = PopulationGrid(acc="classical")
    assert reproduce.acc_command(classical, runs_root) is None
    assert "agent.acc_checkpoint=null" in classical.run_overrides("clear_noon", 0, runs_root)


@pytest.mark.parametrize(
    ("acc", "message"),
    [("grids/nothing.yaml", "grid file grids/nothing.yaml not found"), ("quick", "not found")],
)
def test_an_acc_grid_that_is_not_there_fails_in_one_line(acc, message):
    with pytest.raises(ValueError, match=message):
        PopulationGrid(acc=acc)


def test_an_acc_grid_without_the_weather_fails_in_one_line_and_trains_the_populations_seeds(tmp_path):
    paper = tmp_path / "paper.yaml"
    paper.write_text(
        "name: p\nexperiment: paper\nseeds: [0]\nweathers: [clear_noon]\ndrivers: [aggressive]\n"
    )
    with pytest.raises(ValueError, match="trains no ACC for wet_sunset$"):
        PopulationGrid(acc=str(paper))
    # its ACC stage trains the seeds the population needs, not the ones its own file lists
    assert PopulationGrid(acc=str(paper), weathers=("clear_noon",), seeds=(4, 5)).acc_grid.seeds == (4, 5)


def test_seeds_from_the_command_line_train_evaluate_and_record_those_seeds(tmp_path):
    from dataclasses import replace

    from dqn_btom.pipeline import launch

    grid = replace(PopulationGrid.load("grids/population.yaml"), seeds=(0, 3))
    runs_root = tmp_path / "runs"
    assert all("seed=0,3" in sweep for sweep in reproduce.train_commands(grid, runs_root, force=False))
    assert "seed=0,3" in reproduce.acc_command(grid, runs_root)  # the ACCs of seed 3 too
    cells = reproduce.cell_command("grids/population.yaml", grid, runs_root, False, launch.plan("local", 1))
    assert "cell.seed=0,3" in cells and "seeds=[0,3]" in cells  # the list whose first seed is traced
    three = reproduce.cells_path(runs_root, (0, 1, 2))
    assert reproduce.cells_path(runs_root, (0, 3)) != three  # each seed list's record beside the other's


@pytest.mark.parametrize(
    ("seeds", "message"),
    [("0,x", "comma-separated integers"), ("1,1", "distinct integers"), ("-1", "distinct integers")],
)
def test_bad_seeds_fail_in_one_line_before_any_folder_exists(tmp_path, capsys, seeds, message):
    args = ["--seeds", seeds, "--runs", str(tmp_path / "runs"), "--results", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as exit_:
        reproduce.main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "out").exists()


def test_report_only_for_seeds_never_evaluated_names_their_record(tmp_path, capsys):
    args = ["--seeds", "0,3", "--runs", str(tmp_path / "runs"), "--report-only"]
    with pytest.raises(SystemExit) as exit_:
        reproduce.main(args)
    assert exit_.value.code == 2 and "cells-seeds-0-3.json not found" in capsys.readouterr().err


def test_drives_side_by_side_on_a_learned_acc_are_the_drives_one_after_another_in_batched_rounds(tmp_path):
    from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, train
    from dqn_btom.drivers import DriverConfig
    from dqn_btom.envs import ACCEnv
    from dqn_btom.envs.acca import ACCAConfig, ACCAEnv
    from dqn_btom.pipeline.population.evaluate import Drive, drive_many, envs_for

    train(
        ACCEnv,
        DQNConfig(batch_size=4, learning_starts=20, aux_weight=1.0, network=NetworkConfig(width=8)),
        TrainConfig(total_timesteps=40, eval_episodes=1, threads=1),
        tmp_path,
    )
    for shield in (True, False):  # the shield perceives, the unshielded ACC acts: both batched
        config = ACCAConfig.from_mapping(
            {
                "acc_checkpoint": str(tmp_path / "checkpoints" / "last.pt"),
                "acc_shield": {"enabled": shield},
                "interval": 4.0,
                "max_steps": 2,
            }
        )
        drivers = [DriverConfig(name=f"d{k}", preferred_gap=1.5 + k) for k in range(3)]
        drives = [Drive(d, 1 + k % 2, 10 + k) for k, d in enumerate(drivers)]
        envs = envs_for(config, len(drives))
        assert len(envs) == 3 and len(envs_for(ACCAConfig(), 3)) == 1  # one env where the ACC is classical
        together = drive_many(envs, lambda obs, info: 2, drives)
        lockstep = envs[0].acc._decider
        assert 0 < lockstep.rounds < lockstep.requests  # decisions were taken in batches
        alone = [drive_many([ACCAEnv(config)], lambda obs, info: 2, [d])[0] for d in drives]
        assert together == alone


@pytest.mark.parametrize("acc", ["learned", "classical"])
def test_the_per_driver_assistants_compared_are_the_paper_grids_on_the_same_acc(tmp_path, monkeypatch, acc):
    paper = tmp_path / "summary.json"
    rows = [
        {"acc": a, "assistant": "dqn_belief", "weather": "clear_noon", "driver": "a", "success_rate": rate}
        for a, rate in (("learned", 0.61), ("classical", 0.73))
    ]
    paper.write_text(json.dumps({"ablations": rows}))
    monkeypatch.setattr(report, "PAPER_RESULTS", paper)
    meta = {"grid": {"acc": "grids/paper.yaml" if acc == "learned" else "classical"}}
    summary = report.summarise([cell(0, 0.6)], report.acc_of(meta))
    (row,) = summary["paper_grid"]
    assert row["per_driver_dqn"] == (0.61 if acc == "learned" else 0.73)
    text = page.page({**summary, "claims": [], "machine": "m", "wall_time_s": 60.0})
    assert f"The ACC in the car is the {acc} one" in text
    assert f"per-driver DQN (paper grid, {acc} ACC)" in text
    assert report.acc_of({}) == "classical"  # a grid from before the acc key


def test_the_shipped_detector_threshold_and_drifts_are_what_the_calibrations_on_training_drivers_chose():
    grid = PopulationGrid.load("grids/population.yaml")
    detector = json.loads(Path("results/population/detector_calibration.json").read_text())
    drift = json.loads(Path("results/population/drift_calibration.json").read_text())
    for weather in grid.weathers:
        belief = builder.compose_plan(grid.run_overrides(weather, grid.seeds[0]))[1].env_config.belief
        assert belief.change_threshold == detector["chosen"]
        assert belief.change_allowance == detector["allowance"]
        assert belief.drift == drift["chosen"][weather]


def test_the_keys_no_override_may_set_are_exactly_those_the_grid_sets_itself():
    grid = PopulationGrid(acc="classical")
    own = {o.split("=", 1)[0] for o in grid.run_overrides("clear_noon", 0)}
    assert own == set(GRID_SET)  # a key run_overrides gains must be refused in overrides too


# ------------------------------------------------------------------------------ the verdict
def _written(tmp_path, monkeypatch, dqn_success: float, published, at: str):
    from dqn_btom.pipeline.population import figures

    monkeypatch.setattr(figures, "success_against_gap", lambda *a: None)  # the bars, not the figures
    monkeypatch.setattr(figures, "change_trace", lambda *a: None)
    monkeypatch.setattr(report, "PAPER_RESULTS", tmp_path / "no-paper-grid.json")
    machine = "AMD EPYC, x86_64, AVX2, 2 cores, Python 3.11.7"
    meta = {"grid": {"name": "population", "seeds": [0, 1, 2]}, "machine": machine, "finished_at": at}
    cells = [cell(s, dqn_success + 0.01 * s) for s in range(3)]
    return report.write(meta, cells, tmp_path / f"results-{at}", published)


def test_a_population_run_is_set_against_the_published_runs_of_its_own_grid_only(tmp_path, monkeypatch):
    from dqn_btom.pipeline.paper import verdict

    published = tmp_path / "published"
    ours = _written(tmp_path, monkeypatch, 0.78, None, "first")
    assert {c["cell"] for c in ours["claims"]} == {"clear_noon"} and len(ours["claims"]) == len(bars.BARS)
    path = verdict.publish(ours, published)
    assert path.name == "population-amd-epyc-x86_64-avx2-seeds-0-1-2.json"
    paper = {**ours, "grid": {"name": "paper", "seeds": [0, 1, 2]}}
    verdict.publish(paper, published)  # another grid's file beside it: not compared
    same = _written(tmp_path, monkeypatch, 0.78, published, "second")
    (found,) = same["verdict"]
    assert found["agree"] == found["of"] == len(bars.BARS) and not found["this_run"]
    worse = _written(tmp_path, monkeypatch, 0.40, published, "third")  # the DQN's bars move apart
    assert worse["verdict"][0]["agree"] < len(bars.BARS)
    text = (tmp_path / "results-third" / "README.md").read_text()
    assert f"agrees with the published results on {worse['verdict'][0]['agree']} of" in text


def test_population_publish_writes_the_bars_and_a_bad_published_file_stops_before_any_work(tmp_path, capsys):
    results, published = tmp_path / "results", tmp_path / "published"
    with pytest.raises(SystemExit) as exit_:
        reproduce.main(["--results", str(results), "--published", str(published), "--publish"])
    assert exit_.value.code == 2 and "summary.json is missing" in capsys.readouterr().err
    published.mkdir()
    (published / "population-x.json").write_text("{not json")
    with pytest.raises(SystemExit) as exit_:
        reproduce.main(["--runs", str(tmp_path / "runs"), "--published", str(published)])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "are not JSON" in err and "\n" not in err
    assert not (tmp_path / "runs").exists()
