"""How a grid's jobs run: the launcher's overrides, the jobs the machine allows, one grid per runs folder,
and the jobs a failed sweep left unfinished named with their logs."""

import json
import subprocess
import sys
import textwrap

import pytest

from dqn_btom.pipeline import launch

from .summaries import numbers


def test_on_this_machine_the_jobs_are_the_cores_over_the_threads_at_most_the_grid_files():
    assert launch.plan("local", threads=1, available=16).jobs == 16
    assert launch.plan("local", threads=2, available=16).jobs == 8
    assert launch.plan("local", threads=4, available=2).jobs == 1  # never none
    capped = launch.plan("local", threads=1, grid_jobs=2, available=16)
    assert capped.jobs == 2 and "grid file" in capped.line and "would allow 16" in capped.line
    assert launch.plan("local", threads=1, grid_jobs=32, available=16).jobs == 16  # a bound, not a demand
    assert launch.plan("local", threads=1, grid_jobs=2, jobs=5, available=16).jobs == 5  # --jobs wins
    assert "16 cores / 1 threads per job" in launch.plan("local", available=16).line


def test_each_launcher_names_its_own_keys_and_the_users_settings_come_last():
    assert launch.plan("local", jobs=3).overrides() == ["hydra/launcher=local", "hydra.launcher.n_jobs=3"]
    slurm = launch.plan("slurm", threads=2, settings=["partition=cpu", "timeout_min=90"])
    assert slurm.overrides(4) == [
        "hydra/launcher=slurm",
        "hydra.launcher.array_parallelism=4",
        "hydra.launcher.cpus_per_task=2",
        "hydra.launcher.partition=cpu",
        "hydra.launcher.timeout_min=90",
    ]
    assert launch.plan("submitit_local").overrides() == ["hydra/launcher=submitit_local"]
    assert (
        launch.share(launch.plan("local", jobs=5), 2) == 2
        and launch.share(launch.plan("local", jobs=1), 2) == 1
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"launcher": "pbs"}, "unknown launcher 'pbs'"),
        ({"jobs": 0}, "jobs must be an integer >= 1"),
        ({"grid_jobs": -1}, "grid jobs must be an integer >= 1"),
        ({"settings": ["partition"]}, "key=value"),
        ({"settings": ["hydra.run.dir=x"]}, "key=value"),
    ],
)
def test_a_bad_launch_is_refused_in_one_line(kwargs, message):
    with pytest.raises(ValueError, match=message) as error:
        launch.plan(**kwargs)
    assert "\n" not in str(error.value)


def test_a_second_grid_on_the_same_runs_folder_is_refused_and_a_killed_one_frees_it(tmp_path):
    holder = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        from dqn_btom.pipeline import launch
        with launch.exclusive(Path({str(tmp_path)!r}), "the first grid"):
            print("held", flush=True)
            time.sleep(60)
    """)
    first = subprocess.Popen([sys.executable, "-c", holder], stdout=subprocess.PIPE, text=True)
    try:
        assert first.stdout.readline().strip() == "held"
        second = launch.exclusive(tmp_path, "a second grid")
        with pytest.raises(launch.GridBusyError, match="in use by the first grid \\(pid") as busy, second:
            pass
        assert "\n" not in str(busy.value)
    finally:
        first.kill()  # kill -9: no cleanup runs, yet the kernel drops the lock
        first.wait()
    with launch.exclusive(tmp_path, "after the kill"):
        assert "after the kill" in (tmp_path / launch.LOCK).read_text()


def test_the_jobs_a_failed_sweep_left_are_named_with_their_logs(tmp_path):
    done, logged, started, never = (tmp_path / n for n in ("done", "logged", "started", "never"))
    for folder in (done, logged, started):
        folder.mkdir()
    (done / "metrics.json").write_text("{}")
    (logged / launch.JOB_RECORD).write_text(
        json.dumps({"job_id": "7", "stdout": "o", "stderr": "/x/7_0_log.err"})
    )
    lines = launch.unfinished([done, logged, started, never])
    assert lines == [
        f"  {logged} did not finish (its log: /x/7_0_log.err)",
        f"  {started} did not finish (its output is above)",
        f"  {never} did not finish (not started)",
    ]
    assert launch.unfinished([done], marker="cell.json") == [f"  {done} did not finish (its output is above)"]


def test_a_failed_sweep_is_reported_with_the_jobs_it_left_and_a_finished_one_passes(tmp_path):
    done, left = tmp_path / "done", tmp_path / "left"
    done.mkdir()
    (done / "metrics.json").write_text("{}")

    def fails(code):
        raise subprocess.CalledProcessError(code, ["sweep"])

    with pytest.raises(launch.SweepFailedError) as error:
        launch.watched([done, left], fails, 3)
    assert (
        str(error.value)
        == f"a sweep failed (exit 3); 1 job did not finish:\n  {left} did not finish (not started)"
    )
    launch.watched([done, left], lambda: None)  # a sweep that ends well raises nothing


def test_sweeps_side_by_side_all_run_and_the_first_failure_is_raised_after_they_stop(monkeypatch):
    import threading

    from dqn_btom.pipeline.progress import GridProgress, Stage

    both = threading.Barrier(2, timeout=10)  # each sweep waits for the other: they must run at once
    finished = []

    def sweep(args, on_run_end):
        both.wait()
        if args[0] == "bad":
            raise subprocess.CalledProcessError(3, args)
        threading.Event().wait(0.05)  # ends after the bad one failed
        on_run_end("run x finished in 1 s")
        finished.append(args[0])

    monkeypatch.setattr(launch, "run_sweep", sweep)
    progress = GridProgress([Stage(1, 1, 1), Stage(1, 1, 1)])
    with pytest.raises(subprocess.CalledProcessError) as error:
        launch.run_sweeps_side_by_side([["bad"], ["good"]], progress)
    assert error.value.returncode == 3
    assert finished == ["good"] and progress.done == 1  # the good sweep ran to its end


# ------------------------------------------------------------------------------ the grids end to end (slow)
GRIDS = __import__("pathlib").Path(__file__).resolve().parents[2] / "grids"
MINI = (  # the quick grid on one weather and driver: every stage, the campaign too, in about a minute
    (GRIDS / "quick.yaml")
    .read_text()
    .replace("name: quick", "name: mini")
    .replace("weathers: [clear_noon, wet_sunset]", "weathers: [clear_noon]")
    .replace("drivers: [aggressive, conservative]", "drivers: [aggressive]")
    .replace("safety_drives: 8", "safety_drives: 4")
)


def _grid(cwd, *args, check=True):
    command = [sys.executable, "-m", "dqn_btom.pipeline.paper.reproduce", "--grid", str(cwd / "mini.yaml")]
    command += ["--runs", "runs", "--results", "results", *args]
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=900)
    assert not check or result.returncode == 0, result.stderr[-3000:]
    return result


def _left_running(cwd, wait=15.0):
    """The processes still working in ``cwd`` after up to ``wait`` seconds."""
    import os
    import time

    deadline = time.monotonic() + wait
    while True:
        left = []
        for proc in __import__("pathlib").Path("/proc").iterdir():
            try:
                if proc.name.isdigit() and os.readlink(proc / "cwd") == str(cwd):
                    left.append(int(proc.name))
            except OSError:
                continue
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.5)


def _summary(cwd):
    return numbers(json.loads((cwd / "results" / "summary.json").read_text()))


def _checkouts(tmp_path, grid_file, text, *names):
    """A folder per name under ``tmp_path``, each holding the grid file ``grid_file`` with ``text``."""
    folders = [tmp_path / name for name in names]
    for folder in folders:
        folder.mkdir()
        (folder / grid_file).write_text(text)
    return folders


@pytest.mark.slow(minutes=3)
def test_a_grid_killed_with_kill_9_and_run_again_gives_the_numbers_of_an_uninterrupted_one(tmp_path):
    # (the same grid through submitit_local: the quick grid's test, tests/pipeline/paper/test_reproduce.py)
    local, killed = _checkouts(tmp_path, "mini.yaml", MINI, "local", "killed")
    first = _grid(local)
    assert f"launcher local: {launch.local_jobs(None, 1)} jobs side by side (" in first.stdout  # the cores
    # kill -9 of the grid as the first assistant run ends, its partner still training, then a rerun
    command = [sys.executable, "-m", "dqn_btom.pipeline.paper.reproduce", "--grid", "mini.yaml"]
    command += ["--runs", "runs", "--results", "results"]
    grid = subprocess.Popen(command, cwd=killed, stdout=subprocess.PIPE, text=True)
    ended = 0
    for line in grid.stdout:
        ended += " finished in " in line
        if ended == 2:  # the ACC, then one of the two assistants trained side by side
            break
    grid.kill()
    grid.wait()
    assert ended == 2 and not (killed / "results" / "summary.json").exists()
    assert _left_running(killed) == []  # the sweep and its workers died with the grid
    again = _grid(killed)
    assert " reused" in again.stdout
    assert _summary(killed) == _summary(local)


def test_a_second_grid_started_on_the_same_runs_folder_is_refused_in_one_line(tmp_path):
    (tmp_path / "mini.yaml").write_text(MINI)
    command = [sys.executable, "-m", "dqn_btom.pipeline.paper.reproduce", "--grid", "mini.yaml"]
    command += ["--runs", "runs", "--results", "results"]
    first = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    try:
        assert "runs in 3 sweeps; launcher local" in first.stdout.readline()  # it holds the folder now
        busy = _grid(tmp_path, check=False)
    finally:
        first.kill()
        first.wait()
    assert busy.returncode == 2 and busy.stderr.count("\n") == 1
    assert "runs/mini is in use by dqn-btom-reproduce (pid " in busy.stderr
    assert not (tmp_path / "results").exists()  # the second wrote nothing


POPULATION_MINI = """
name: popmini
experiment: quick
seeds: [0, 1]
weathers: [clear_noon]
episodes: 4
eval_episodes: 1
change_after: 5
change_episodes: 1
fixed_steps: [1.5]
beliefs: {plain: {}}
acc: classical
"""


def _population(cwd, *args):
    command = [sys.executable, "-m", "dqn_btom.pipeline.population.reproduce", "--grid", "popmini.yaml"]
    command += ["--runs", "runs", "--results", "results", *args]
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    return result


@pytest.mark.slow(minutes=3)
def test_the_population_grid_gives_the_same_numbers_through_submitit_its_cells_jobs_of_their_own(tmp_path):
    local, submitit = _checkouts(tmp_path, "popmini.yaml", POPULATION_MINI, "local", "submitit")
    first = _population(local)
    assert first.stdout.count("cell clear_noon seed ") == 2 and "[2/2 cells, " in first.stdout
    _population(submitit, "--launcher", "submitit_local")
    assert _summary(submitit) == _summary(local)
    cells = submitit / "runs" / "popmini" / "cells"
    assert len(list(cells.glob(".submitit/*/*_log.out"))) == 2  # each cell a job, logged there
    assert sorted(p.parent.name for p in cells.glob("*/cell.json")) == [
        "clear_noon-seed0",
        "clear_noon-seed1",
    ]
    again = _population(local)  # a rerun trains and evaluates nothing again
    assert again.stdout.count(" reused") == 2 + 2 and _summary(local) == _summary(submitit)
