"""``dqn-btom-drive``'s doors (dqn_btom/drive/cli.py): the dqn assistant from a checkpoint, a user's own
lead, and what it refuses before a port or a folder is taken. The one-line cases of every entry point
are in tests/test_entry_points.py."""

import socket
import subprocess
import sys
import threading

import numpy as np
import pytest
import yaml

from dqn_btom.drive import cli
from dqn_btom.drive.session import DriveSession
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.train import load_agent

from ..pipeline.one_line import refused

TINY = ["agent=acca", "experiment=quick", "experiment.episodes=2", "experiment.max_steps=2",
        "experiment.learning_starts=2", "experiment.eval_episodes=1", "agent.env.set_to=belief",
        "driver=population", "threads=1"]  # fmt: skip


@pytest.fixture(scope="module")
def assistant(tmp_path_factory):
    """A tiny trained assistant: its run folder (config.yaml beside checkpoints/)."""
    run = tmp_path_factory.mktemp("acca")
    subprocess.run([sys.executable, "-m", "dqn_btom.pipeline.train", *TINY, f"hydra.run.dir={run}"],
                   check=True, capture_output=True)  # fmt: skip
    return run


def test_the_dqn_assistant_drives_with_its_checkpoints_greedy_choices_on_its_own_env(assistant, tmp_path):
    best = assistant / "checkpoints" / "best.pt"
    prepared = cli.prepare(["drive.assistant=dqn", f"drive.checkpoint={best}", "drive.minutes=0.5",
                            "drive.speed=60", "drive.wait_for_page=false"])  # fmt: skip
    _, plan = builder.compose_plan(TINY)
    reference = load_agent(best, plan)
    env = prepared.env
    assert env.action_space.n == 4 and env.config.set_to == "belief"  # the run's env, not the drive's
    obs, info = env.reset(seed=1)
    for action in (0, 3, 1):
        assert prepared.act(obs, info) == reference.act(obs, eval_mode=True)
        obs, _, _, _, info = env.step(action)
    session = DriveSession(env, prepared.act, prepared.drive, tmp_path, prepared.seed)
    runner = threading.Thread(target=session.run)
    runner.start()
    runner.join(60)
    assert session.done.is_set() and session.interval == 3  # 30 s of driving in 10 s intervals


def test_a_checkpoint_of_another_kind_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    acc = tmp_path / "acc-run"
    (acc / "checkpoints").mkdir(parents=True)
    (acc / "checkpoints" / "best.pt").write_bytes(b"not read")
    (acc / "config.yaml").write_text(yaml.safe_dump({"overrides": [], "config": {"agent": {"name": "acc"}}}))
    monkeypatch.chdir(tmp_path)
    error = refused(cli.main, ["drive.assistant=dqn", f"drive.checkpoint={acc}/checkpoints/best.pt"], capsys)
    assert "is not an assistant's (agent=acca) checkpoint" in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["acc-run"]


def test_a_port_taken_is_refused_in_one_line_before_a_session_folder_exists(tmp_path, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        error = refused(cli.main, [f"drive.port={port}", f"drive.out={tmp_path / 'sessions'}"], capsys)
    assert "Address already in use" in error and not (tmp_path / "sessions").exists()


def test_a_users_own_lead_drives_and_a_malformed_one_is_one_line(tmp_path, capsys):
    (tmp_path / "lead").mkdir()
    (tmp_path / "lead" / "mine.yaml").write_text("initial_speed: 12.0\ninitial_distance: 30.0\n")
    (tmp_path / "lead" / "broken.yaml").write_text("initial_speed: [12\n")
    prepared = cli.prepare(["--config-dir", str(tmp_path), "lead=mine"])
    prepared.env.reset(seed=0)
    assert prepared.env.world.lead.initial_speed == 12.0
    assert np.isclose(prepared.env.world.lead_speed, 12.0)
    error = refused(cli.main, ["--config-dir", str(tmp_path), "lead=broken"], capsys)
    assert "broken" in error
