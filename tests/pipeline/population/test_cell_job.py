"""One cell of the population grid as a job: it writes its record, reuses it while its key holds and
evaluates again when the assistant changes or when forced."""

import json
from pathlib import Path

import pytest

from dqn_btom.pipeline.population import cell_job

GRID = Path(__file__).resolve().parents[3] / "grids" / "population.yaml"


@pytest.fixture
def counted(monkeypatch):
    calls = []

    def fake_cell(grid, runs_root, weather, seed, threads):
        calls.append((weather, seed))
        rows = [{"success_rate": 0.5 + 0.1 * len(calls)}]
        return {"weather": weather, "seed": seed, "steady": {"dqn_belief": rows, "belief_greedy": rows}}

    monkeypatch.setattr(cell_job, "evaluate_cell", fake_cell)
    return calls


def _assistant(runs: Path, content: bytes) -> None:
    best = runs / "population" / "acca" / "wet_sunset-seed1" / "checkpoints" / "best.pt"
    best.parent.mkdir(parents=True, exist_ok=True)
    best.write_bytes(content)


def test_a_cell_is_written_then_reused_and_evaluated_again_when_its_assistant_changes(
    tmp_path, counted, capsys
):
    _assistant(tmp_path, b"weights one")
    first = cell_job.run_cell(str(GRID), tmp_path, "wet_sunset", 1, 1, force=False)
    record = cell_job.record_path(tmp_path, "population", "wet_sunset", 1)
    assert json.loads(record.read_text())["cell"] == first and counted == [("wet_sunset", 1)]
    assert "cell wet_sunset seed 1 finished in " in capsys.readouterr().out
    again = cell_job.run_cell(str(GRID), tmp_path, "wet_sunset", 1, 1, force=False)
    assert again == first and len(counted) == 1 and capsys.readouterr().out.strip().endswith("reused")
    cell_job.run_cell(str(GRID), tmp_path, "wet_sunset", 1, 1, force=True)
    assert len(counted) == 2
    _assistant(tmp_path, b"weights two")  # a retrained assistant: its cell is stale
    changed = cell_job.run_cell(str(GRID), tmp_path, "wet_sunset", 1, 1, force=False)
    assert len(counted) == 3 and changed != first


def test_the_cells_key_ignores_how_it_runs_but_not_what_it_evaluates(tmp_path):
    from dataclasses import replace

    from dqn_btom.pipeline.population.grid import load_checked

    _assistant(tmp_path, b"weights")
    grid, _ = load_checked(GRID)
    key = cell_job.cell_key(grid, tmp_path, "wet_sunset", 1)
    assert cell_job.cell_key(replace(grid, jobs=7, threads=3), tmp_path, "wet_sunset", 1) == key
    assert cell_job.cell_key(replace(grid, eval_episodes=3), tmp_path, "wet_sunset", 1) != key


def test_a_cells_key_holds_across_seed_lists_unless_it_becomes_the_traced_first_seed(tmp_path):
    from dataclasses import replace

    from dqn_btom.pipeline.population.grid import load_checked

    _assistant(tmp_path, b"weights")
    grid, _ = load_checked(GRID)
    key = cell_job.cell_key(grid, tmp_path, "wet_sunset", 1)
    more = replace(grid, seeds=(*grid.seeds, 7, 8))  # --seeds: the cells it shares are reused
    assert cell_job.cell_key(more, tmp_path, "wet_sunset", 1) == key
    first = replace(grid, seeds=(1, 7))  # seed 1 first: its cell now drives the trace
    assert cell_job.cell_key(first, tmp_path, "wet_sunset", 1) != key
