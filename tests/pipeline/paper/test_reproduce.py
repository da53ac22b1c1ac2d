"""The reproduction pipeline: its grid files, the commands it runs, and (slow) the quick grid end to end."""

import csv
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import pytest

from dqn_btom import presets
from dqn_btom.pipeline.paper.grid import Grid, acc_dir, acca_dir, seeds_of
from dqn_btom.pipeline.paper.report import LABELS
from dqn_btom.pipeline.paper.reproduce import evaluate_baselines, main, run_dirs, train_commands

from ..one_line import refused
from ..summaries import numbers

GRIDS = Path(__file__).resolve().parents[3] / "grids"


VARIANTS = sorted(p.stem for p in GRIDS.glob("paper_*.yaml"))


@pytest.mark.parametrize("name", ["paper", "quick", *VARIANTS])
def test_the_shipped_grids_load(name):
    grid = Grid.load(GRIDS / f"{name}.yaml")
    assert grid.name == name and grid.experiment == name.split("_")[0]
    assert set(grid.weathers) == {"clear_noon", "wet_sunset"} and set(grid.drivers) == {
        "aggressive",
        "conservative",
    }


def test_the_paper_grid_is_the_issues_grid():
    grid = Grid.load(GRIDS / "paper.yaml")
    assert grid.seeds == (0, 1, 2)


@pytest.mark.parametrize("name", VARIANTS)
def test_a_variant_grid_is_the_paper_grid_and_what_its_name_says(name):
    """A variant runs every run of the paper grid with its own change on top: it keeps every override
    of every stage (it fell out of step once, comparing a 600-episode ACC with the 900-episode one) and
    adds only keys the paper grid leaves alone."""
    paper, variant = Grid.load(GRIDS / "paper.yaml"), Grid.load(GRIDS / f"{name}.yaml")
    assert (variant.seeds, variant.weathers, variant.drivers) == (paper.seeds, paper.weathers, paper.drivers)
    for stage in ("overrides", "acc", "acca"):
        ours, theirs = list(getattr(paper, stage)), list(getattr(variant, stage))
        assert theirs[: len(ours)] == ours, (name, stage)
        keys = {o.split("=")[0] for o in ours}
        assert not {o.split("=")[0] for o in theirs[len(ours) :]} & keys, (name, stage)


def test_the_paper_grids_acc_and_assistant_see_through_one_camera():
    grid = Grid.load(GRIDS / "paper.yaml")
    acc = {o.split("camera.")[1] for o in grid.acc if ".world.camera." in o}
    acca = {o.split("camera.")[1] for o in grid.acca if ".world.camera." in o}
    assert acc == acca == {"height=36", "width=64", "fov_deg=40"}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: x\nexperiment: paper\nseeds: []\nweathers: [clear_noon]\ndrivers: [aggressive]\n", "seeds"),
        ("name: x\nexperiment: paper\nseeds: [0]\nweathers: [a]\ndrivers: [b]\njobz: 2\n", "unknown key"),
        ("name: x\nexperiment: paper\nseeds: [0]\nweathers: [a]\ndrivers: [b]\njobs: 0\n", "jobs"),
    ],
)
def test_a_bad_grid_fails_in_one_line(tmp_path, text, message):
    path = tmp_path / "grid.yaml"
    path.write_text(text)
    with pytest.raises((ValueError, TypeError), match=message):
        Grid.load(path)


def test_seeds_given_on_the_command_line_replace_the_grids_and_keep_its_run_folders(tmp_path, capsys):
    grid = Grid.load(GRIDS / "paper.yaml")
    ten = replace(grid, seeds=seeds_of("0,1,2,3,4,5,6,7,8,9"))
    assert set(run_dirs(grid, tmp_path)) < set(run_dirs(ten, tmp_path))  # seeds 0-2: the same runs, reused
    for bad, message in (("0,x", "comma-separated integers, got '0,x'"), ("1,1", "distinct integers")):
        with pytest.raises(SystemExit) as exit_info:
            main(["--grid", str(GRIDS / "quick.yaml"), "--runs", str(tmp_path / "runs"), "--seeds", bad])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("content", "message"), [("{not json", "are not JSON"), ("[1]", "no list of claims")]
)
def test_a_published_file_that_is_not_one_is_refused_before_any_work(tmp_path, capsys, content, message):
    (tmp_path / "published").mkdir()
    (tmp_path / "published" / "x.json").write_text(content)
    with pytest.raises(SystemExit) as exit_info:
        args = ["--grid", str(GRIDS / "quick.yaml"), "--runs", str(tmp_path / "runs")]
        main([*args, "--published", str(tmp_path / "published")])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and message in err and "x.json" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()


def test_a_missing_grid_file_names_the_shipped_one(tmp_path):
    with pytest.raises(ValueError, match="grids/paper.yaml"):
        Grid.load(tmp_path / "nope.yaml")


def test_the_command_line_rejects_a_bad_grid_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--grid", str(tmp_path / "nope.yaml"), "--runs", str(tmp_path / "runs")])
    assert exit_info.value.code == 2
    assert "grid file" in capsys.readouterr().err and not (tmp_path / "runs").exists()


QUICK_GRID = (GRIDS / "quick.yaml").read_text()


@pytest.mark.parametrize(
    ("text", "message"),
    [  # the grid files a new user wrote (issue 43): each refused before any run, naming file and key
        (QUICK_GRID.replace("weathers: [", "weathers: [monsoon, "), "Could not find 'weather/monsoon'"),
        (QUICK_GRID.replace("drivers: [", "drivers: [reckless, "), "Could not find 'driver/reckless'"),
        (QUICK_GRID + "\nacc: [agent.dqn.gamma=nan]\n", "agent.dqn.gamma must be a finite number, got nan"),
        (QUICK_GRID + "\nacca: [agent.dqn.gama=0.9]\n", "did you mean agent.dqn.gamma?"),
        (QUICK_GRID + "\noverrides: [experiment.episodes=abc]\n", "could not be converted to Integer"),
        (QUICK_GRID + "\nacc: [agent.env.set_gap_range=[2.0,1.0]]\n", "set_gap_range"),
        (QUICK_GRID + "\nseeds: [-1]\n", "grid.seeds must be distinct integers in [0, 2147483648), got [-1]"),
        (QUICK_GRID + "\nseeds: [0, 0]\n", "grid.seeds must be distinct integers"),
        (QUICK_GRID + "\nacc: [unclosed\n", "is not valid YAML"),
        ("- a list\n", "must be a mapping, got list"),
    ],
)
def test_a_bad_grid_file_is_refused_in_one_line_before_any_run(tmp_path, capsys, text, message):
    path = tmp_path / "grid.yaml"
    path.write_text(text)
    error = refused(main, ["--grid", str(path), "--runs", str(tmp_path / "runs")], capsys)
    assert message in error and str(path) in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.yaml"]


def test_report_only_names_the_missing_runs_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--grid", str(GRIDS / "quick.yaml"), "--runs", str(tmp_path), "--report-only"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "metrics.json is missing: run the reproduction" in err and len(err.strip().splitlines()) == 1


def test_publish_keeps_a_summarys_claims_for_its_cpu_type_and_a_missing_one_is_one_line(tmp_path, capsys):
    results, published = tmp_path / "results", tmp_path / "published"
    args = ["--results", str(results), "--published", str(published), "--publish"]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2 and not published.exists()
    assert "summary.json is missing: reproduce first" in capsys.readouterr().err
    results.mkdir()
    claim = {"target": "t", "cell": "c", "per_seed": [1.0, 1.0], "point": 1.0, "low": 1.0, "high": 1.0}
    machine = "AMD EPYC, x86_64, AVX2, 2 cores, Python 3.11.7"
    grid = {"name": "paper", "seeds": [0, 1, 2]}
    (results / "summary.json").write_text(json.dumps({"machine": machine, "grid": grid, "claims": [claim]}))
    main(args)
    name = "paper-amd-epyc-x86_64-avx2-seeds-0-1-2.json"
    assert "as " + str(published / name) in capsys.readouterr().out
    assert json.loads((published / name).read_text())["claims"] == [claim]


def test_each_acca_sweep_drives_with_the_acc_of_its_weather_and_seed(tmp_path):
    grid = Grid(
        "g", "quick", (0, 1), ("clear_noon", "wet_sunset"), ("aggressive",), overrides=("lead=constant",)
    )
    acc, *acca, classical = train_commands(grid, tmp_path, force=False)
    assert "agent=acc" in acc and "seed=0,1" in acc and "weather=clear_noon,wet_sunset" in acc
    assert len(acca) == 2 and all("reuse=true" in c and "lead=constant" in c for c in (acc, *acca, classical))
    assert "agent.acc_checkpoint=null" in classical and "agent.use_belief=true" in classical
    for weather, command in zip(grid.weathers, acca, strict=True):
        (checkpoint,) = [a for a in command if a.startswith("agent.acc_checkpoint=")]
        assert checkpoint.endswith(f"{weather}-seed${{seed}}/checkpoints/best.pt")
        assert f"weather={weather}" in command and "agent.use_belief=false,true" in command
    assert "reuse=false" in train_commands(grid, tmp_path, force=True)[0]
    assert acc_dir(tmp_path, "wet_sunset", 1) == tmp_path / "acc" / "wet_sunset-seed1"
    assert (
        acca_dir(tmp_path, "aggressive", "clear_noon", True, 0).name
        == "aggressive-clear_noon-belief_True-seed0"
    )


def reproduce(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    command = [
        sys.executable,
        "-m",
        "dqn_btom.pipeline.paper.reproduce",
        "--grid",
        str(GRIDS / "quick.yaml"),
        *args,
    ]
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    return result


@pytest.mark.slow(minutes=6)
def test_the_quick_reproduction_writes_every_output_and_a_rerun_reuses_its_runs(tmp_path):
    reproduce(tmp_path, "--runs", "runs", "--results", "results")
    results = tmp_path / "results"
    for figure in ("figure4.png", "figure5.png", "braking_trace.png", "acc_tracking.png"):
        image = cv2.imread(str(results / figure))
        assert image is not None and image.shape[0] > 200 and image.shape[1] > 400
    with open(results / "table1.csv") as f:
        rows = list(csv.DictReader(f))
    paper = [r for r in rows if r["source"] == "paper"]
    assert {(r["driver"], r["weather"]) for r in paper} == {
        ("aggressive", "clear_noon"),
        ("conservative", "clear_noon"),
    }
    assert len(rows) == 2 + 2 * 2 * 3  # the paper's rows, then ours (3 variants) per weather and driver
    assert all(0.0 <= float(r["success_rate"]) <= 1.0 for r in rows)
    assert "61.9%" in (results / "table1.md").read_text()
    ablations = (results / "ablations.md").read_text()
    for label in LABELS.values():
        on_both = label in ("fixed 5 s gap", "oracle (knows θ)", "belief-greedy", "DQN, pixels + belief")
        assert ablations.count(f"| {label} |") == 4 * (2 if on_both else 1), label  # per weather, driver, ACC
    summary = json.loads((results / "summary.json").read_text())
    assert summary["wall_time_s"] > 0 and len(summary["commands"]) == 4
    # every path recorded relative to the checkout it ran in: the commands rerun from any clone
    assert str(tmp_path.resolve()) not in json.dumps(summary) and summary["runs"] == "runs/quick"
    first = summary["commands"][0]
    assert first.startswith("dqn-btom-train -m agent=acc ") and "hydra.sweep.dir=runs/quick/acc " in first
    # the safety campaign: every lead preset, both weathers, its verdict in the targets
    cells = summary["safety_campaign"]["cells"]
    assert set(cells) == {
        f"{lead}/{w}" for lead in presets.available("lead") for w in ("clear_noon", "wet_sunset")
    }
    assert all(row["learned"]["drives"] == row["classical"]["drives"] == 8 for row in cells.values())
    assert "safety_no_collision_behind_every_lead" in summary["targets"] and (results / "safety.md").is_file()
    (campaign,) = (tmp_path / "runs" / "quick" / "safety").glob("campaign-seeds-*.json")
    campaign_stamp = campaign.stat().st_mtime_ns
    assert set(summary["targets"]["dqn_belief_of_oracle"]) == {
        f"{d}/{w}" for d in ("aggressive", "conservative") for w in ("clear_noon", "wet_sunset")
    }
    # Table 1 in moving traffic: every weather, driver and ACC, each seed beside the paper's lead
    traffic = summary["table1_moving_traffic"]
    assert len(traffic) == 2 * 2 * 2 and all(len(r["oracle"]) == len(r["oracle_paper_lead"]) for r in traffic)
    assert "## In moving traffic" in (results / "table1.md").read_text()
    traffic_cells = sorted((tmp_path / "runs" / "quick" / "moving_traffic").glob("*.json"))
    cell_stamps = [p.stat().st_mtime_ns for p in traffic_cells]
    # a rerun trains nothing: every run is reused, and the results are the same
    metrics = sorted((tmp_path / "runs").rglob("metrics.json"))
    stamps = [p.stat().st_mtime_ns for p in metrics]
    table = (results / "table1.csv").read_text()
    again = reproduce(tmp_path, "--runs", "runs", "--results", "results")
    assert again.stdout.count("reused") == len(metrics) == 2 + 8 + 4
    assert [p.stat().st_mtime_ns for p in metrics] == stamps
    assert campaign.stat().st_mtime_ns == campaign_stamp  # nothing it drove changed: reused
    assert len(traffic_cells) == 8 and [p.stat().st_mtime_ns for p in traffic_cells] == cell_stamps
    assert (results / "table1.csv").read_text() == table
    # --report-only rewrites the folder and keeps what it cannot measure (issue 43): the wall time, the
    # machine, the commands of the run that measured them
    measured = json.loads((results / "summary.json").read_text())
    reproduce(tmp_path, "--runs", "runs", "--results", "results", "--report-only")
    kept = json.loads((results / "summary.json").read_text())
    assert {k: kept[k] for k in ("wall_time_s", "machine", "commands", "finished_at")} == {
        k: measured[k] for k in ("wall_time_s", "machine", "commands", "finished_at")
    }
    # the verdict (issue 42): nothing published here yet, then this run published and compared with
    assert "no published results of grid quick in results/published/" in again.stdout
    reproduce(tmp_path, "--publish")
    compared = reproduce(tmp_path, "--runs", "runs", "--results", "results", "--report-only").stdout
    count = len(kept["claims"])  # one seed: no interval, so no quantity can agree
    assert count > 0 and f"agrees with the published results on 0 of {count} quantities" in compared
    assert "the published run is this one" in (results / "README.md").read_text()
    # the same grid through submitit's local executor (issue 44: `make reproduce-quick
    # LAUNCHER=submitit_local`): one process per job, logged as on a cluster, the same numbers
    (tmp_path / "submitit").mkdir()
    reproduce(tmp_path / "submitit", "--runs", "runs", "--results", "results", "--launcher", "submitit_local")
    through = json.loads((tmp_path / "submitit" / "results" / "summary.json").read_text())
    assert numbers(through) == numbers(measured)
    assert "hydra/launcher=submitit_local" in through["commands"][0]
    assert list((tmp_path / "submitit" / "runs" / "quick" / "acc").glob(".submitit/*/*_log.out"))


def test_the_baselines_keep_their_keep_action_where_the_learner_sets_in_its_place(tmp_path):
    overrides = ["agent=acca", "agent.use_belief=true", "agent.env.set_to=belief", "experiment=paper"]
    keepless = evaluate_baselines([*overrides, "agent.env.keep_action=false"], tmp_path / "a.json", 1)
    kept = evaluate_baselines(overrides, tmp_path / "b.json", 1)
    assert keepless["fixed"]["mean_set_gap"] == 5.0  # the fixed gap kept, not set to the belief
    for name in ("fixed", "oracle", "belief_greedy"):  # the same drives as with keep
        assert keepless[name]["success_rate"] == kept[name]["success_rate"]
