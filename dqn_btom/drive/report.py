"""A drive's figure and summary, from its ``session.jsonl``; a study's table and figure over several.

- interventions per hour of driving;
- the settled gap: the set gap at the end;
- the time to settle: the world time of the decision from which the set gap stays within one
  ``gap_step`` of where it ends; 0 when it never lay farther than that;
- the revealed gaps, and the belief's mean and 90% interval at the end.

A person's preferred gap is not known, so there is no success against it here: the questionnaire
(``questionnaire.json``) is the person's own verdict, and its two scales join the summary.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom.drive.session import LOG_FILE
from dqn_btom.pipeline.runs import write_atomic

SUMMARY, FIGURE, ANSWERS = "summary.json", "drive.png", "questionnaire.json"


def read_log(folder: Path) -> list[dict[str, Any]]:
    """The session's lines; a last line cut off by a killed server is left out."""
    path = folder / LOG_FILE
    if not path.is_file():
        raise ValueError(f"{folder} holds no {LOG_FILE}: not a drive session folder")
    lines = []
    for text in path.read_text(encoding="utf-8").splitlines():
        try:
            lines.append(json.loads(text))
        except json.JSONDecodeError:
            break
    if not lines or lines[0].get("kind") != "start" or "gap_step" not in lines[0]:
        raise ValueError(f"{path} does not start with the session's start line")
    return lines


def summarise(lines: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The drive's numbers (see the module's docstring), the gap step the one the start line records."""
    step = lines[0]["gap_step"]
    decisions = [x for x in lines if x["kind"] == "decision"]
    seconds = [x for x in lines if x["kind"] == "second"]
    driven = seconds[-1]["time"] if seconds else 0.0
    interventions = sum(1 for x in lines if x["kind"] == "intervention")
    settled = decisions[-1]["to"] if decisions else None
    away = [i for i, d in enumerate(decisions) if abs(d["to"] - settled) > step + 1e-6]
    time_to_settle = decisions[away[-1] + 1]["time"] if away else 0.0  # the last decision is never away
    last = (decisions or [{}])[-1]
    return {
        "minutes_driven": driven / 60.0,
        "interventions": interventions,
        "interventions_per_hour": interventions / (driven / 3600.0) if driven else None,
        "revealed_gaps": [x["gap"] for x in lines if x["kind"] == "revealed"],
        "settled_gap": settled,
        "time_to_settle_s": time_to_settle,
        "interventions_before_settled": sum(
            1 for x in lines if x["kind"] == "intervention" and x["time"] <= time_to_settle
        ),
        "belief_mean": last.get("belief_mean"),
        "belief_interval": [last.get("belief_low"), last.get("belief_high")],
        "keys": sum(1 for x in lines if x["kind"] == "key"),
        "finished": any(x["kind"] == "end" for x in lines),
    }


def report(folder: Path) -> dict[str, Any]:
    """Write ``summary.json`` and ``drive.png`` into a session ``folder``; returns the summary."""
    lines = read_log(folder)
    summary = summarise(lines)
    if (folder / ANSWERS).is_file():
        answers = json.loads((folder / ANSWERS).read_text())
        summary.update({k: answers[k] for k in ("usefulness", "satisfying")})
    figure(lines, folder / FIGURE)
    write_atomic(folder / SUMMARY, json.dumps(summary, indent=2))
    return summary


def _traces(lines: Sequence[dict[str, Any]]) -> dict[str, list[tuple[float, float]]]:
    return {
        "gap": [(x["time"], x["gap"]) for x in lines if x["kind"] == "second" and x["gap"] is not None],
        "set": [(x["time"], x["to"]) for x in lines if x["kind"] == "decision"],
        "belief": [
            (x["time"], x["belief_mean"], x["belief_low"], x["belief_high"])
            for x in lines
            if x["kind"] in ("decision", "revealed")
        ],
        "revealed": [(x["time"], x["gap"]) for x in lines if x["kind"] == "revealed"],
        "interventions": [(x["time"], x["gap"]) for x in lines if x["kind"] == "intervention"],
    }


def figure(lines: Sequence[dict[str, Any]], path: Path) -> None:
    """The held gap, the set gap, the belief's mean and 90% band, interventions and hand-backs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = {
        key: np.array(rows, float).reshape(len(rows), -1 if rows else 4)
        for key, rows in _traces(lines).items()
    }
    minutes = {key: rows[:, 0] / 60.0 for key, rows in t.items()}
    fig, ax = plt.subplots(figsize=(9, 4))
    if len(t["belief"]):
        band = dict(step="post", color="tab:blue", alpha=0.15, label="belief, 90%")
        ax.fill_between(minutes["belief"], t["belief"][:, 2], t["belief"][:, 3], **band)
        ax.step(minutes["belief"], t["belief"][:, 1], where="post", color="tab:blue", label="belief mean")
    if len(t["gap"]):
        ax.plot(minutes["gap"], t["gap"][:, 1], color="0.6", linewidth=0.8, label="gap held")
    if len(t["set"]):
        ax.step(minutes["set"], t["set"][:, 1], where="post", color="k", label="set gap")
    marks = {
        "revealed": ("o", "tab:green", "hand-back (revealed)"),
        "interventions": ("x", "tab:red", "intervention"),
    }
    for key, (marker, colour, label) in marks.items():
        if len(t[key]):
            ax.scatter(minutes[key], t[key][:, 1], marker=marker, color=colour, zorder=3, label=label)
    ax.set(xlabel="minutes driven", ylabel="time gap (s)", ylim=(0, 8))
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def study(folders: Sequence[Path], out: Path) -> str:
    """Every session's report, and ``study.md`` (a row per session) and ``study.png`` in ``out``."""
    rows = [(folder, report(folder)) for folder in folders]
    table = [
        "| session | minutes | interventions / h | settled gap (s) | time to settle (s) | "
        "usefulness | satisfying |",
        "|---|---|---|---|---|---|---|",
    ]
    for folder, s in rows:
        cells = [
            s["minutes_driven"],
            s["interventions_per_hour"],
            s["settled_gap"],
            s["time_to_settle_s"],
            s.get("usefulness"),
            s.get("satisfying"),
        ]
        table.append(
            f"| {folder.name} | " + " | ".join("–" if c is None else f"{c:.2f}" for c in cells) + " |"
        )
    out.mkdir(parents=True, exist_ok=True)
    text = "# Drive sessions\n\n" + "\n".join(table) + "\n\n![every session's set gap](study.png)\n"
    write_atomic(out / "study.md", text)
    _study_figure([(f, read_log(f)) for f, _ in rows], out / "study.png")
    return text


def _study_figure(sessions: Sequence[tuple[Path, list[dict[str, Any]]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    for folder, lines in sessions:
        set_gaps = _traces(lines)["set"]
        ax.step([r[0] / 60.0 for r in set_gaps], [r[1] for r in set_gaps], where="post", label=folder.name)
    ax.set(xlabel="minutes driven", ylabel="set gap (s)", ylim=(0, 8))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
