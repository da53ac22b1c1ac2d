"""Every door of the house refuses bad input the same way (issue 43): one line on stderr, exit status 2,
and no file or folder written — nan, inf, negative, unknown names and malformed YAML on each entry point.
The training command's own cases are in tests/pipeline/test_train.py, the grid files' in
tests/pipeline/paper/test_reproduce.py."""

import sys
from pathlib import Path

import pytest

from dqn_btom import bench, render
from dqn_btom.drive import cli as drive
from dqn_btom.pipeline import perception, train
from dqn_btom.pipeline.paper import reproduce, safety
from dqn_btom.pipeline.population import detector_calibration, drift_calibration
from dqn_btom.pipeline.population import reproduce as population

from .pipeline.one_line import refused

BAD_YAML = "name: [unclosed\n"
PAPER_GRID = str(Path(__file__).resolve().parents[1] / "grids" / "paper.yaml")
POPULATION_GRID = "population.yaml"  # the shipped one on the classical ACC, written beside bad.yaml
POPULATION = (Path(__file__).resolve().parents[1] / "grids" / "population.yaml").read_text()


def _eval_main(argv):
    sys.argv = ["dqn-btom-eval", *argv]
    train.eval_main()


def _train_main(argv):
    sys.argv = ["dqn-btom-train", *argv]
    train.main()


CASES = [
    # dqn-btom-train (validated whole before Hydra starts)
    (_train_main, ["seed=-1"], "seed must be an integer in [0, 2147483648), got -1"),
    (_train_main, ["agent.dqn.gamma=nan"], "agent.dqn.gamma must be a finite number, got nan"),
    (_train_main, ["weather=monsoon"], "Could not find 'weather/monsoon'"),
    # dqn-btom-eval
    (_eval_main, ["episodes=2"], "checkpoint=PATH is required"),
    (_eval_main, ["checkpoint=nowhere/checkpoints/best.pt"], "config.yaml not found"),
    (_eval_main, ["checkpoint=x.pt", "episodes=abc"], "could not be converted to Integer"),
    # dqn-btom-reproduce
    (reproduce.main, ["--grid", "nowhere.yaml"], "grid file nowhere.yaml not found"),
    (reproduce.main, ["--grid", "bad.yaml"], "grid file bad.yaml is not valid YAML"),
    (reproduce.main, ["--grid", PAPER_GRID, "--launcher", "pbs"], "invalid choice: 'pbs'"),
    (reproduce.main, ["--grid", PAPER_GRID, "--jobs", "0"], "jobs must be an integer >= 1, got 0"),
    (reproduce.main, ["--grid", PAPER_GRID, "--jobs", "nan"], "--jobs: invalid int value: 'nan'"),
    (reproduce.main, ["--grid", PAPER_GRID, "--launcher-set", "partition"], "key=value"),
    (
        reproduce.main,
        ["--grid", PAPER_GRID, "--launcher", "slurm", "--launcher-set", "partiton=cpu"],
        "--launcher slurm --launcher-set: Could not override 'hydra.launcher.partiton'",
    ),
    (reproduce.main, ["--grid", PAPER_GRID, "--launcher-set", "n_jobs=abc"], "hydra.launcher.n_jobs=abc"),
    (reproduce.main, ["--grid", PAPER_GRID, "--seeds", "0,1.5"], "--seeds must be comma-separated integers"),
    (reproduce.main, ["--grid", PAPER_GRID, "--seeds", "0,-1"], "seeds must be distinct integers"),
    (reproduce.main, ["--publish", "--results", "nowhere"], "nowhere/summary.json is missing"),
    # dqn-btom-population
    (population.main, ["--grid", "nowhere.yaml"], "grid file nowhere.yaml not found"),
    (population.main, ["--grid", "bad.yaml"], "grid file bad.yaml is not valid YAML"),
    (
        population.main,
        ["--grid", POPULATION_GRID, "--launcher", "slurm", "--jobs", "-2"],
        "jobs must be an integer >= 1",
    ),
    (population.main, ["--grid", POPULATION_GRID, "--launcher-set", "hydra.run.dir=x"], "key=value"),
    # dqn-btom-safety
    (safety.main, ["--grid", "bad.yaml"], "grid file bad.yaml is not valid YAML"),
    (safety.main, ["--grid", PAPER_GRID, "--drives", "-5"], "--drives"),
    (safety.main, ["--grid", PAPER_GRID, "--shield", "margin=nan"], "--shield.margin: expected a number"),
    (
        safety.main,
        ["--grid", PAPER_GRID, "--shield", "margin=.nan"],
        "--shield.margin: expected a finite number, got nan",
    ),
    (safety.main, ["--grid", PAPER_GRID, "--shield", "margn=1"], "margn"),
    (safety.main, ["--grid", PAPER_GRID, "--shield", "frames=9"], "a finite integer in [1, 4]"),
    # python -m dqn_btom.pipeline.perception
    (perception.main, ["nowhere"], "nowhere"),
    (safety.main, ["--grid", PAPER_GRID, "--leads", "nowhere"], "nowhere"),
    # the calibrations
    (detector_calibration.main, ["--budget", "nan"], "--budget"),
    (detector_calibration.main, ["--grid", "bad.yaml"], "grid file bad.yaml is not valid YAML"),
    (drift_calibration.main, ["--target", "inf"], "--target must lie strictly between 0 and 1, got inf"),
    (drift_calibration.main, ["--drifts", "-0.1"], "--drifts must be finite numbers >= 0, got -0.1"),
    # dqn-btom-render
    (render.main, ["--seconds", "nan"], "--seconds must be a finite number > 0, got nan"),
    (render.main, ["--set-gap", "-1"], "--set-gap must be a finite number > 0, got -1.0"),
    (render.main, ["--weather", "monsoon"], "unknown weather 'monsoon'"),
    (render.main, ["--lead", "bad.yaml"], "lead preset bad.yaml is not valid YAML"),
    # dqn-btom-drive (validated whole before a port is bound or a session folder written)
    (drive.main, ["drive.speed=nan"], "drive.speed: expected a finite number, got nan"),
    (drive.main, ["drive.minutes=-1"], "drive.minutes, drive.speed and drive.fps must be positive"),
    (drive.main, ["drive.port=70000"], "drive.port must lie in [0, 65535], got 70000"),
    (drive.main, ["drive.assistnt=dqn"], "unknown key drive.assistnt; did you mean drive.assistant?"),
    (
        drive.main,
        ["drive.assistant=oracle"],
        "drive.assistant must be one of belief_greedy, fixed, dqn, got 'oracle'",
    ),
    (
        drive.main,
        ["drive.assistant=dqn", "drive.checkpoint=nowhere.pt"],
        "drive.checkpoint nowhere.pt not found",
    ),
    (drive.main, ["drive.checkpoint=bad.yaml"], "drive.checkpoint=PATH goes with drive.assistant=dqn"),
    (drive.main, ["weather=monsoon"], "Could not find 'weather/monsoon'"),
    (drive.main, ["agent=acc"], "dqn-btom-drive drives the assistant (agent=acca), not agent=acc"),
    (drive.main, ["agent.env.set_to=truth"], "needs the driver's true preference"),
    (drive.main, ["drive.brake=2"], "person: brake must be < 0"),
    (drive.main, ["--report", "nowhere"], "nowhere holds no session.jsonl"),
    # dqn-btom-bench
    (bench.main, ["--seconds", "nan"], "--seconds must be a finite number > 0, got nan"),
    (bench.main, ["--seconds=-inf"], "--seconds must be a finite number > 0, got -inf"),
]


@pytest.mark.parametrize(
    ("main", "args", "message"), CASES, ids=[f"{m.__module__}:{' '.join(a)}" for m, a, _ in CASES]
)
def test_every_entry_point_refuses_bad_input_in_one_line_and_writes_nothing(
    tmp_path, monkeypatch, capsys, main, args, message
):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", list(sys.argv))  # the mains that read it get it back afterwards
    (tmp_path / "bad.yaml").write_text(BAD_YAML)
    (tmp_path / POPULATION_GRID).write_text(POPULATION.replace("acc: grids/paper.yaml", "acc: classical"))
    error = refused(main, args, capsys)
    assert message in error, error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", POPULATION_GRID]  # nothing written
