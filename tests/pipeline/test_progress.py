from pathlib import Path

import pytest

from dqn_btom.pipeline.paper.grid import Grid
from dqn_btom.pipeline.paper.reproduce import headline, train_commands
from dqn_btom.pipeline.progress import ENV_STEP_COST, GridProgress, Stage, is_run_end, stage_of

GRIDS = Path(__file__).resolve().parents[2] / "grids"


def test_each_sweep_of_the_paper_grid_counts_its_runs_and_their_updates():
    grid = Grid.load(GRIDS / "paper.yaml")
    stages = [stage_of(args) for args in train_commands(grid, Path("/tmp/runs"), force=False)]
    assert [s.runs for s in stages] == [6, 12, 12, 12]  # ACCs; ACCAs per weather; on the classical ACC
    # the ACC: 13,500 env steps, learning from step 400, an update every second step
    assert (stages[0].updates, stages[0].env_steps) == ((13500 - 400) // 2, 13500)
    assert (stages[1].updates, stages[1].env_steps) == (1500 - 200, 1500)  # the ACCA: every step
    # evaluations: the ACC every 1,000 steps and its final weights (14 of ten 15-step episodes); the
    # ACCA every 300 steps, the last on its final weights (5)
    assert (stages[0].eval_steps, stages[1].eval_steps) == (14 * 10 * 15, 5 * 10 * 15)
    assert stages[0].weight == pytest.approx(6550 + ENV_STEP_COST["acc", False] * 13500)
    # the assistants on the classical ACC skip the learned ACC's decisions: another plan, and cheaper
    assert [(s.agent, s.learned_acc) for s in stages] == [
        ("acc", False),
        ("acca", True),
        ("acca", True),
        ("acca", False),
    ]
    assert stages[1].plan == stages[2].plan != stages[3].plan
    assert stages[0].weight > stages[1].weight > stages[3].weight > stages[3].updates


def test_the_overall_line_counts_runs_and_estimates_the_time_left_from_what_they_cost(monkeypatch):
    clock = iter([0.0, 60.0, 120.0, 120.0])
    monkeypatch.setattr("dqn_btom.pipeline.progress.time.perf_counter", lambda: next(clock))
    progress = GridProgress([Stage(2, 3, 0), Stage(2, 1, 0)], jobs=1)
    assert progress.total == 4
    # one expensive run took a minute: one more like it, and two planned a third as costly (20 s each)
    assert progress.run_ended(0, "run acc/clear_noon-seed0 finished in 60 s: ...") == (
        "[1/4 runs, 1.0 min elapsed, about 1.7 min of training left]"
    )
    # a reused run costs no time: the estimate still comes from the runs that trained
    line = progress.run_ended(0, "run acc/clear_noon-seed1 reused")
    assert line == "[2/4 runs, 2.0 min elapsed, about 0.7 min of training left]"


def test_a_stage_is_estimated_from_its_own_runs_or_a_stage_planned_alike_once_they_end(monkeypatch):
    clock = iter([0.0, 40.0, 70.0])
    monkeypatch.setattr("dqn_btom.pipeline.progress.time.perf_counter", lambda: next(clock))
    stages = [Stage(1, 4, 0, "acc"), Stage(2, 1, 0, "acca", True), Stage(2, 1, 0, "acca", True)]
    progress = GridProgress([*stages, Stage(1, 1, 0, "acca")])
    # by the plans alone the other five runs take a quarter of the first one's 40 s each
    line = progress.run_ended(0, "run acc/a finished in 40 s: ...")
    assert line == "[1/6 runs, 0.7 min elapsed, about 0.8 min of training left]"
    # a run of the second stage took 30 s, three times its plan: its last run and the third stage's two
    # (planned alike) are expected to take as long; the fourth, another plan, 70 s per 5 planned units
    line = progress.run_ended(1, "run acca/b finished in 30 s: ...")
    assert line == "[2/6 runs, 1.2 min elapsed, about 1.7 min of training left]"


def test_the_runs_seconds_left_are_shared_among_the_jobs_that_run_side_by_side(monkeypatch):
    clock = iter([0.0, 60.0, 62.0, 140.0])
    monkeypatch.setattr("dqn_btom.pipeline.progress.time.perf_counter", lambda: next(clock))
    progress = GridProgress([Stage(6, 1, 0)], jobs=2)
    # one run ended after 60 s, its partner still running: five more of 60 s, two at a time
    assert progress.run_ended(0, "run a finished in 60 s: ...") == (
        "[1/6 runs, 1.0 min elapsed, about 2.5 min of training left]"
    )
    line = progress.run_ended(0, "run b finished in 60 s: ...")
    assert line == "[2/6 runs, 1.0 min elapsed, about 2.0 min of training left]"
    # a slower run (a busy hour) raises the mean the rest are expected to take: 200 s / 3
    line = progress.run_ended(0, "run c finished in 80 s: ...")
    assert line == "[3/6 runs, 2.3 min elapsed, about 1.7 min of training left]"


def test_only_the_lines_a_run_prints_as_it_ends_count():
    assert is_run_end("run acca/x-seed0 finished in 12 s: success 80%, set gap 4.40 s\n")
    assert is_run_end("run acc/clear_noon-seed0 reused\n")
    assert not is_run_end("$ dqn-btom-train -m agent=acc\n") and not is_run_end("running finished in\n")


def test_the_end_shows_table_1s_clear_weather_success_beside_the_papers():
    summary = {
        "table1": [
            {"weather": "clear_noon", "driver": "aggressive", "source": "paper", "success_rate": 0.6191},
            {"weather": "clear_noon", "driver": "aggressive", "source": "ours: DQN", "success_rate": 0.7},
            {"weather": "wet_sunset", "driver": "aggressive", "source": "ours: DQN", "success_rate": 0.1},
        ]
    }
    assert headline(summary) == ["  aggressive, DQN: 70% success (paper 62%)"]
