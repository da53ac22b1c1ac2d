"""A drive session (dqn_btom/drive/session.py) with a scripted person, and its log."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from dqn_btom.drive import cli, report
from dqn_btom.drive.session import LOG_FILE, DriveSession

from .scripted import ScriptedPerson, interventions_to_settle

POPULATION_SETTLED_WITHIN = 5  # results/population: 90% of simulated drivers settled within 5 interventions


def drive_scripted(session: DriveSession, person: ScriptedPerson) -> int:
    """Drive ``session`` to its end with ``person`` at the keys; the keys sent."""
    runner = threading.Thread(target=session.run)
    runner.start()
    held, sent = None, 0
    while runner.is_alive():
        key = person.decide(session.state()["gap"], held)
        if key == "release":
            session.release()
            held, sent = None, sent + 1
        elif key is not None:
            session.press(key)
            held, sent = key, sent + 1
        time.sleep(0.004)
    runner.join()
    return sent


def test_a_scripted_person_gets_a_set_gap_within_their_tolerance_within_the_populations_interventions(
    tmp_path,
):
    prepared = cli.prepare(["drive.minutes=3", "drive.speed=30", "seed=4", "drive.wait_for_page=false"])
    session = DriveSession(prepared.env, prepared.act, prepared.drive, tmp_path, prepared.seed)
    person = ScriptedPerson(preferred=2.4, tolerance=0.5)
    sent = drive_scripted(session, person)
    session.log.close()
    summary = report.report(tmp_path)
    lines = [json.loads(x) for x in (tmp_path / LOG_FILE).read_text().splitlines()]
    to_settle = interventions_to_settle(lines, person)
    assert to_settle is not None and 1 <= to_settle <= POPULATION_SETTLED_WITHIN, (to_settle, summary)
    assert sum(x["kind"] == "key" for x in lines) == sent  # every key event, in the order applied
    assert sum(x["kind"] == "second" for x in lines) == 180
    assert lines[0]["kind"] == "start" and lines[-1]["kind"] == "end"


def test_a_killed_server_leaves_a_log_up_to_its_last_second_and_a_report_of_it(tmp_path):
    command = [
        sys.executable,
        "-m",
        "dqn_btom.drive.cli",
        f"drive.out={tmp_path}",
        "drive.speed=4",
        "drive.minutes=5",
        "drive.wait_for_page=false",
    ]
    server = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        folder = Path(server.stdout.readline().rsplit("session ", 1)[1].strip())
        time.sleep(3.0)  # about 12 s of driving
        os.killpg(server.pid, signal.SIGKILL)
        server.wait(10)
    finally:
        if server.poll() is None:
            os.killpg(server.pid, signal.SIGKILL)
    seconds = [json.loads(x) for x in (folder / LOG_FILE).read_text().splitlines() if '"second"' in x]
    assert len(seconds) >= 8  # flushed as it went: at most the last second of the ~12 lost
    assert [s["time"] for s in seconds] == [float(t) for t in range(1, len(seconds) + 1)]
    summary = report.report(folder)
    assert not summary["finished"] and summary["minutes_driven"] == len(seconds) / 60.0


def test_the_drive_waits_for_the_page_and_shows_it_a_first_frame(tmp_path):
    prepared = cli.prepare(["drive.minutes=0.1", "drive.speed=30"])
    session = DriveSession(prepared.env, prepared.act, prepared.drive, tmp_path, prepared.seed)
    runner = threading.Thread(target=session.run)
    runner.start()
    first = session.frame_after(0, timeout=5.0)
    time.sleep(0.5)
    assert first is not None and first.state["time"] == 0.0 and session.steps == 0
    assert (tmp_path / LOG_FILE).read_text() == ""  # nothing driven, nothing logged
    session.begin()
    runner.join(10)
    assert session.done.is_set() and session.steps == 120  # 6 s at dt = 0.05


def test_a_release_and_a_press_arriving_together_are_a_hand_back_then_an_intervention(tmp_path):
    prepared = cli.prepare(["drive.minutes=0.2", "drive.wait_for_page=false"])
    session = DriveSession(prepared.env, prepared.act, prepared.drive, tmp_path, prepared.seed)
    session.press("accelerate")
    for _ in range(20):
        session._physics_step()
    session.release()
    session.press("brake")  # before the next physics step
    for _ in range(3):
        session._physics_step()
    session.log.close()
    kinds = [json.loads(x)["kind"] for x in (tmp_path / LOG_FILE).read_text().splitlines()]
    assert [k for k in kinds if k in ("intervention", "revealed")] == [
        "intervention",
        "revealed",
        "intervention",
    ]
