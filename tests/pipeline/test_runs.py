import math

import pytest
import yaml

from dqn_btom.pipeline import runs

CONFIG = {"seed": 0, "threads": 2, "progress": True, "agent": {"name": "acc", "acc_checkpoint": None}}


def write_run(run_dir, key, finished=False, checkpoint=False):
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"key": key}))
    if finished:
        (run_dir / "metrics.json").write_text("{}")
    if checkpoint:
        (run_dir / "checkpoints").mkdir()
        (run_dir / "checkpoints" / "last.pt").write_bytes(b"x")


def test_the_key_ignores_threads_and_progress_but_not_what_the_run_computes():
    key = runs.run_key(CONFIG, {})
    assert runs.run_key({**CONFIG, "threads": 1, "progress": False, "resume": True}, {}) == key
    assert runs.run_key({**CONFIG, "seed": 1}, {}) != key
    assert runs.run_key(CONFIG, {"acc_checkpoint_sha256": "abc"}) != key


def test_the_inputs_follow_the_acc_checkpoints_content(tmp_path):
    path = tmp_path / "best.pt"
    path.write_bytes(b"first")
    config = {**CONFIG, "agent": {"acc_checkpoint": str(path)}}
    first = runs.inputs_of(config)
    assert runs.inputs_of(config) == first
    path.write_bytes(b"second")
    assert runs.inputs_of(config) != first
    assert runs.inputs_of(CONFIG) == {}


@pytest.mark.parametrize(
    ("recorded", "finished", "checkpoint", "state"),
    [
        (None, False, False, runs.RunState.NEW),
        ("same", True, True, runs.RunState.FINISHED),
        ("same", False, True, runs.RunState.PARTIAL),
        ("same", False, False, runs.RunState.NEW),
        ("other", True, True, runs.RunState.NEW),  # another config's run is stale, whatever it holds
    ],
)
def test_a_run_folder_is_new_partial_or_finished_for_a_key(tmp_path, recorded, finished, checkpoint, state):
    run_dir = tmp_path / "run"
    if recorded is not None:
        write_run(run_dir, recorded, finished, checkpoint)
    assert runs.state_of(run_dir, "same") is state


def test_clear_removes_only_a_runs_own_outputs(tmp_path):
    write_run(tmp_path, "k", finished=True, checkpoint=True)
    (tmp_path / "tensorboard").mkdir()
    (tmp_path / "notes.txt").write_text("mine")
    runs.clear(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_finite_turns_undefined_numbers_into_null_at_any_depth():
    value = {"a": math.nan, "b": [1.0, math.inf, {"c": -math.inf}], "d": "x", "e": 2}
    assert runs.finite(value) == {"a": None, "b": [1.0, None, {"c": None}], "d": "x", "e": 2}


def test_portable_writes_paths_under_the_checkout_relative_to_it_and_leaves_others(tmp_path):
    checkout = tmp_path / "clone"
    record = {
        "runs": str(checkout),
        "commands": [f"dqn-btom-train hydra.sweep.dir={checkout}/runs/acc 'x={checkout}/runs/a/best.pt'"],
        "elsewhere": ["/data/runs", 3, None],
    }
    assert runs.portable(record, checkout) == {
        "runs": ".",
        "commands": ["dqn-btom-train hydra.sweep.dir=runs/acc 'x=runs/a/best.pt'"],
        "elsewhere": ["/data/runs", 3, None],
    }
    assert runs.portable(f"{checkout}2/x", checkout) == f"{checkout}2/x"  # a sibling is not inside it
