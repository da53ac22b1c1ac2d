import numpy as np
import pytest
import torch

from dqn_btom.dqn import checkpoint


def test_round_trip_keeps_tensors_arrays_and_plain_values(tmp_path):
    payload = {
        "weights": {"w": torch.arange(4.0)},
        "replay": {"frames": np.arange(6, dtype=np.uint8).reshape(2, 3)},
        "rng": np.random.default_rng(1).bit_generator.state,
        "steps": 7,
        "history": [{"step": 1, "r": 0.5}],
    }
    path = tmp_path / "c.pt"
    checkpoint.save(path, payload)
    loaded = checkpoint.load(path, required=("weights", "steps"))
    assert torch.equal(loaded["weights"]["w"], torch.arange(4.0))
    np.testing.assert_array_equal(loaded["replay"]["frames"], payload["replay"]["frames"])
    assert loaded["replay"]["frames"].dtype == np.uint8
    assert (
        loaded["rng"] == payload["rng"] and loaded["steps"] == 7 and loaded["history"] == payload["history"]
    )


def test_saving_is_atomic_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "c.pt"
    checkpoint.save(path, {"steps": 1})

    def explode(*_args, **_kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", explode)
    with pytest.raises(OSError, match="disk full"):
        checkpoint.save(path, {"steps": 2})
    monkeypatch.undo()
    assert checkpoint.load(path)["steps"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]  # no temporary file left behind


@pytest.mark.parametrize("content", [b"", b"not a checkpoint at all", b"PK\x03\x04garbage", b"junk", b"x"])
def test_corrupt_files_fail_with_one_clear_line(tmp_path, content):
    path = tmp_path / "bad.pt"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="is corrupt or not a dqn_btom checkpoint") as info:
        checkpoint.load(path)
    assert "\n" not in str(info.value)


def test_truncated_checkpoint_is_refused(tmp_path):
    path = tmp_path / "c.pt"
    checkpoint.save(path, {"weights": torch.zeros(1000)})
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(ValueError, match="corrupt"):
        checkpoint.load(path)


def test_foreign_or_incomplete_files_are_refused(tmp_path):
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(ValueError, match="not a dqn_btom checkpoint of format"):
        checkpoint.load(foreign)
    partial = tmp_path / "partial.pt"
    checkpoint.save(partial, {"steps": 1})
    with pytest.raises(ValueError, match="lacks agent"):
        checkpoint.load(partial, required=("agent",))
    with pytest.raises(FileNotFoundError, match="does not exist"):
        checkpoint.load(tmp_path / "missing.pt")


def test_pickled_code_is_not_executed(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    path = tmp_path / "evil.pt"
    torch.save({"format_version": checkpoint.FORMAT_VERSION, "x": Evil()}, path)
    with pytest.raises(ValueError, match="corrupt or not a dqn_btom checkpoint"):
        checkpoint.load(path)
