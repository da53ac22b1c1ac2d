"""A person in the browser (issue 45): headless Chromium, driven by Playwright, on the page that
``dqn-btom-drive`` serves. A scripted person reads the gap off the page and holds the keys; then fills
in the questionnaire. Needs a Chromium on the PATH (Debian: ``apt-get install chromium``; ``.ci/run``
installs it, and there a missing browser fails the test instead of skipping it)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dqn_btom.drive import questionnaire, report
from dqn_btom.drive.session import LOG_FILE

from .scripted import ScriptedPerson, interventions_to_settle

BROWSER = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
if BROWSER is None and os.environ.get("DQN_BTOM_REQUIRE_BROWSER"):
    raise RuntimeError(
        "no Chromium on the PATH, and DQN_BTOM_REQUIRE_BROWSER is set (apt-get install chromium)"
    )
pytestmark = pytest.mark.skipif(BROWSER is None, reason="no Chromium on the PATH (apt-get install chromium)")

KEYS = {"accelerate": "ArrowUp", "brake": "ArrowDown"}
ANSWERS = [1, 2, 5, 1, 2, 4, 1, 5, 3]  # mostly positive, item 9 neutral
# At 8 world seconds a wall second, the default 3 m/s² brake stops the ego from 8 m/s in a third of a
# wall second: on a loaded machine, a tenth of a second between the page's gap and the key let go
# revealed gaps of 4-9 s (seen on CI). Gentle keys keep the person's timing a person's.
GENTLE = ["drive.brake=-1.0", "drive.accelerate=0.5"]
POPULATION_SETTLED_WITHIN = 5  # results/population: 90% of simulated drivers settled within 5 interventions


def _serve(tmp_path: Path, overrides: list[str]) -> tuple[subprocess.Popen, str, Path]:
    """``dqn-btom-drive`` with ``overrides``, sessions in ``tmp_path``: the server, its URL, the session."""
    command = [sys.executable, "-m", "dqn_btom.drive.cli", f"drive.out={tmp_path}", *overrides]
    server = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    url = line.split("drive at ", 1)[1].split()[0]
    return server, url, Path(line.rsplit("session ", 1)[1].strip())


def _drive(page, person: ScriptedPerson) -> int:
    """Hold and release keys by the person's rule until the drive is over; the key events sent."""
    held, sent = None, 0
    while not page.is_visible("#questionnaire"):
        value = page.eval_on_selector("#gap", "el => el.dataset.value")
        key = person.decide(float(value) if value else None, held)
        if key == "release":
            page.keyboard.up(KEYS[held])
            held, sent = None, sent + 1
        elif key is not None:
            page.keyboard.down(KEYS[key])
            held, sent = key, sent + 1
        page.wait_for_timeout(10)
    return sent


@pytest.mark.slow(minutes=0.6)
def test_a_person_in_the_browser_drives_the_assistant_learns_their_gap_and_they_answer(tmp_path):
    from playwright.sync_api import sync_playwright

    server, url, folder = _serve(
        tmp_path, ["drive.minutes=2.5", "drive.speed=8", "drive.linger=60", "seed=7", *GENTLE]
    )
    person = ScriptedPerson(preferred=2.4, tolerance=0.5)
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=BROWSER, args=["--no-sandbox"])
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function("window.driveStats.firstFrameAt !== null", timeout=5000)
            first_frame_ms = page.evaluate("window.driveStats.firstFrameAt")
            sent = _drive(page, person)
            frames, first, last = page.evaluate(
                "[window.driveStats.frames, window.driveStats.arrivals[0], window.driveStats.arrivals.at(-1)]"
            )
            for number, answer in enumerate(ANSWERS, start=1):
                page.check(f"input[name=item{number}][value='{answer}']")
            page.fill("#comment", "the gap felt right after a minute")
            page.click("#submit")
            page.wait_for_selector("#scores:has-text('Usefulness')")
            browser.close()
        assert server.wait(30) == 0
    finally:
        if server.poll() is None:
            server.kill()
    assert first_frame_ms < 2000  # a frame within 2 s of loading the page
    rate = (frames - 1) / ((last - first) / 1000.0)
    assert rate >= 0.75 * 20, rate  # the physics rate, 20 frames a second, kept (up to a loaded machine)
    lines = [json.loads(x) for x in (folder / LOG_FILE).read_text().splitlines()]
    assert sum(x["kind"] == "key" for x in lines) == sent  # every key event the page sent is logged
    summary = json.loads((folder / report.SUMMARY).read_text())
    to_settle = interventions_to_settle(lines, person)
    assert to_settle is not None and 1 <= to_settle <= POPULATION_SETTLED_WITHIN, (to_settle, summary)
    answers = json.loads((folder / report.ANSWERS).read_text())
    assert [i["answer"] for i in answers["items"]] == ANSWERS
    assert {k: answers[k] for k in ("usefulness", "satisfying")} == questionnaire.score(ANSWERS)
    assert summary["usefulness"] == answers["usefulness"] and (folder / report.FIGURE).is_file()


@pytest.mark.slow
def test_the_buttons_drive_as_the_keys_do_and_a_closed_tab_lets_go(tmp_path):
    from playwright.sync_api import sync_playwright

    server, url, folder = _serve(tmp_path, ["drive.minutes=0.5", "drive.speed=2", "drive.linger=0"])
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=BROWSER, args=["--no-sandbox"])
            page = browser.new_page(has_touch=True)
            page.goto(url)
            page.wait_for_function("window.driveStats.frames > 2")
            page.hover("#brake")
            page.mouse.down()  # a pointer held on the button: braking
            page.wait_for_function(
                "document.getElementById('researcher').textContent.includes('interventions 1')"
            )
            page.mouse.up()
            page.wait_for_timeout(500)
            page.hover("#accelerate")
            page.mouse.down()
            page.wait_for_function(
                "document.getElementById('researcher').textContent.includes('interventions 2')"
            )
            page.close()  # the tab goes with the key still held
            browser.close()
        server.wait(60)
    finally:
        if server.poll() is None:
            server.kill()
    lines = [json.loads(x) for x in (folder / LOG_FILE).read_text().splitlines()]
    keys = [x["key"] for x in lines if x["kind"] == "key"]
    assert keys[:3] == ["brake", "release", "accelerate"] and keys[-1] == "release"
    assert [x["direction"] for x in lines if x["kind"] == "intervention"][:2] == ["brake", "accelerate"]
    assert sum(x["kind"] == "revealed" for x in lines) >= 2  # each let-go a hand-back, the closed tab's too
