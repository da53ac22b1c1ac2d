"""A drive's summary and figures from its log (dqn_btom/drive/report.py)."""

import json

import pytest

from dqn_btom.drive import report
from dqn_btom.drive.session import LOG_FILE


def _log(folder, lines, tail=""):
    folder.mkdir()
    text = "".join(json.dumps(line) + "\n" for line in lines) + tail
    (folder / LOG_FILE).write_text(text)


def _decision(time, to, mean=2.0):
    return {
        "kind": "decision",
        "time": time,
        "to": to,
        "belief_mean": mean,
        "belief_low": mean - 0.2,
        "belief_high": mean + 0.2,
    }


LINES = [
    {"kind": "start", "gap_step": 0.2},
    _decision(0.0, 4.0),
    {"kind": "intervention", "time": 2.0, "gap": 4.0},
    {"kind": "revealed", "time": 5.0, "gap": 2.1, "belief_mean": 2.1, "belief_low": 1.9, "belief_high": 2.3},
    _decision(10.0, 2.2),
    {"kind": "intervention", "time": 12.0, "gap": 2.5},
    _decision(20.0, 2.0),
    _decision(30.0, 2.0),
    *({"kind": "second", "time": float(t), "gap": 2.0} for t in range(1, 1801)),
    {"kind": "end"},
]


def test_the_summary_counts_interventions_per_hour_and_when_the_set_gap_settled(tmp_path):
    _log(tmp_path / "s", LINES)
    summary = report.report(tmp_path / "s")
    assert summary["minutes_driven"] == 30.0 and summary["interventions"] == 2
    assert summary["interventions_per_hour"] == 4.0
    assert summary["settled_gap"] == 2.0
    assert summary["time_to_settle_s"] == 10.0  # from 2.2 on, within one step of 2.0
    assert summary["interventions_before_settled"] == 1
    assert summary["revealed_gaps"] == [2.1] and summary["finished"]
    assert (tmp_path / "s" / report.FIGURE).stat().st_size > 0
    assert json.loads((tmp_path / "s" / report.SUMMARY).read_text()) == summary


def test_a_log_cut_off_mid_line_is_read_to_its_last_whole_line(tmp_path):
    _log(tmp_path / "s", LINES[:8], tail='{"kind": "second", "ti')
    summary = report.report(tmp_path / "s")
    assert summary["interventions"] == 2 and not summary["finished"]


def test_the_questionnaires_scales_join_the_summary_and_a_study_has_a_row_per_session(tmp_path):
    _log(tmp_path / "a", LINES)
    _log(tmp_path / "b", LINES[:5])
    (tmp_path / "a" / report.ANSWERS).write_text(json.dumps({"usefulness": 1.2, "satisfying": -0.5}))
    text = report.study([tmp_path / "a", tmp_path / "b"], tmp_path / "study")
    rows = [r for r in text.splitlines() if r.startswith("| a") or r.startswith("| b")]
    assert rows[0].endswith("| 1.20 | -0.50 |") and rows[1].endswith("| – | – |")
    assert (tmp_path / "study" / "study.png").is_file()


def test_a_folder_without_a_session_log_is_refused(tmp_path):
    with pytest.raises(ValueError, match="holds no session.jsonl"):
        report.read_log(tmp_path)


def test_the_time_to_settle_counts_in_the_sessions_own_gap_step(tmp_path):
    coarse = [{"kind": "start", "gap_step": 0.5}, *LINES[1:]]  # 2.2 lies within one step of 2.0, 4.0 does not
    _log(tmp_path / "s", coarse)
    assert report.report(tmp_path / "s")["time_to_settle_s"] == 10.0
    wide = [{"kind": "start", "gap_step": 2.5}, *LINES[1:]]  # every set gap within one step of 2.0
    _log(tmp_path / "w", wide)
    assert report.report(tmp_path / "w")["time_to_settle_s"] == 0.0
