"""``results/README.md``: the results page, written from ``summary.json`` and the tables beside it, so that
no number on it is copied by hand."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from dqn_btom.pipeline.intervals import Interval
from dqn_btom.pipeline.paper import verdict

# (summary key, what it says, the key whose values back it up)
TARGETS = (
    ("acc_tracking_met", "learned ACC holds stepped set gaps: mean error ≤ 0.3 s (1.2–4.4 s), "
     "≤ 0.45 s (5.1, 6 s), no collision, both weathers", "acc_tracking_error"),
    ("acc_tracking_moving_met", "learned ACC behind moving leads (sinusoidal; stop_and_go while faster "
     "than 3 m/s), every seed through its shield: after a 1 s step the mean error ≤ 1.25× the classical "
     "controller's through the same rule; no collision",
     "acc_tracking_moving_error_per_seed"),
    ("acc_no_collision", "learned ACC: no collision in its evaluation episodes",
     "acc_collision_rate_per_seed"),
    ("acc_no_collision_behind_any_lead", "learned ACC (with its safety shield, as in the ACCA): no "
     "collision behind the paper's lead, follow_leading_vehicle and hard_braking",
     "acc_lead_collision_rate_per_seed"),
    ("safety_no_collision_behind_every_lead", "learned ACC through its shield: no collision in ≥ 1,000 "
     "drives per lead preset and weather (95% upper bound ≤ 0.3%), or no more than the classical controller",
     "safety_learned_collisions"),
    ("oracle_on_learned_at_least_90pct", "oracle on the learned ACC ≥ 90% of the oracle on the classical "
     "ACC, every cell", "oracle_on_learned_of_classical"),
    ("dqn_belief_at_least_95pct_of_oracle", "DQN with the belief ≥ 95% of the oracle on the learned ACC, "
     "every cell", "dqn_belief_of_oracle"),
    ("table1_clear_at_or_above_the_paper", "Table 1, learned-ACC rows in clear weather ≥ the paper's "
     "61.9% / 63.5%", "table1_clear_learned_acc_success"),
    ("reproduce_within_30_min", "`make reproduce FORCE=1` from nothing in ≤ 30 min on this machine",
     "reproduce_wall_time_min"),
)  # fmt: skip


def _value(value: Any) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k}: {_value(v)}" for k, v in value.items())
    if isinstance(value, list):
        return "/".join(_value(v) for v in value)
    if isinstance(value, float):
        return f"{value:.2f}" if math.isfinite(value) else "—"
    return "—" if value is None else str(value)


def _section(path: Path, title: str) -> list[str]:
    """A generated table file's body under our own heading (its first line is its title)."""
    if not path.is_file():
        return []
    body = path.read_text().splitlines()[1:]
    return ["", f"## {title}", *body]


BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


def _wall_line(wall: Any, force: bool) -> str:
    if not isinstance(wall, (int, float)):
        return "- Wall time: not measured here."
    what = (
        "`dqn-btom-reproduce --force` from nothing to the results"
        if force
        else ("this `dqn-btom-reproduce`, which reused finished runs")
    )
    return f"- Wall time of {what}: {wall / 60:.1f} min."


RULE = (
    "A bar on a mean over seeds is judged by the mean's 95% interval (percentile bootstrap over seeds): "
    "met only where the whole interval clears it — with three seeds, the seeds' range, so every seed. "
    "Each seed's value is in `summary.json` (`claims`). Collisions are counted, never averaged."
)


def _measured(summary: dict[str, Any], detail: str) -> str:
    """A target's values: its cells with their intervals where it is judged by them, else as recorded."""
    cells = [c for c in summary.get("claims", []) if c["target"] == detail]
    if cells:
        return ", ".join(f"{c['cell']}: {Interval.from_dict(c)}" for c in cells)
    return _value(summary.get("targets", {}).get(detail))


def _numerics(summary: dict[str, Any]) -> str:
    """The CPU's family and its numerics' hashes, where the summary has them: the same seed gives the
    same runs only on machines whose hashes agree (dqn_btom/pipeline/fingerprint.py)."""
    numerics = summary.get("numerics")
    if not numerics:
        return ""
    hashes = " / ".join(f"{k} `{v}`" for k, v in numerics.items())
    return f" ({summary.get('cpu', 'CPU unknown')}; numerics {hashes})"


def headline(summary: dict[str, Any]) -> list[str]:
    """Where and how long it ran, how it compares with the published results, and every target with
    its verdict and measured values."""
    wall, machine = summary.get("wall_time_s"), summary.get("machine", "—")
    lines = [
        f"- Grid: `{summary.get('grid', {}).get('name', '—')}`; runs in `{summary.get('runs', '—')}`.",
        f"- Machine: {machine}{_numerics(summary)}; finished {summary.get('finished_at', '—')}.",
        _wall_line(wall, bool(summary.get("force"))),
        *(f"- {verdict.line(v, machine)}." for v in summary.get("verdict", [])),
        "",
        "| target | met | measured |",
        "|---|---|---|",
    ]
    found = summary.get("targets", {})
    for key, what, detail in TARGETS:
        if key in found:
            met = "yes" if found[key] else "**no**"
            lines.append(f"| {what} | {met} | {_measured(summary, detail)} |")
    return [*lines, "", RULE]


def _yes(flag: bool) -> str:
    return "yes" if flag else "**no**"


def _against_published(summary: dict[str, Any]) -> list[str]:
    """Per published reproduction, every quantity both claim: the two intervals and whether they overlap."""
    lines = []
    for found in summary.get("verdict", []):
        heading = f"## Against the published results: {found['published']}{verdict.seed_count(found)}"
        lines += ["", heading, ""]
        lines += ["| target | cell | yours | published | overlap |", "|---|---|---|---|---|"]
        lines += [
            f"| {r['target']} | {r['cell']} | {r['yours']} | {r['published']} | {_yes(r['agree'])} |"
            for r in found["rows"]
        ]
    return lines


def update_readme(summary: dict[str, Any], readme: Path) -> bool:
    """Rewrite the block between the results markers of a README; False where it has none."""
    text = readme.read_text() if readme.is_file() else ""
    if BEGIN not in text or END not in text:
        return False
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    note = "<!-- written by dqn_btom.pipeline.paper.report from results/summary.json: do not edit by hand -->"
    readme.write_text(head + "\n".join([BEGIN, note, *headline(summary), END]) + tail)
    return True


def write(summary: dict[str, Any], path: Path) -> None:
    results = path.parent
    lines = [
        "# Results",
        "",
        "Written by `dqn_btom.pipeline.paper.report` from `summary.json`; do not edit by hand.",
        "",
    ]
    lines += headline(summary)
    lines += [
        "",
        "![ACC tracking](acc_tracking.png)",
        "",
        "![Figure 4](figure4.png)",
        "",
        "![Figure 5](figure5.png)",
        "",
        "![Every assistant: each seed, the mean and its 95% interval](assistants.png)",
        "",
        "![The DQN assistants' performance profile](profile.png)",
    ]
    lines += _section(results / "acc_tracking.md", "The learned ACC: set-gap steps and braking leads")
    lines += _section(results / "safety.md", "The safety campaign: every lead preset")
    lines += _section(results / "table1.md", "Table 1")
    lines += _section(results / "ablations.md", "Every assistant against the oracle")
    lines += _against_published(summary)
    path.write_text("\n".join(lines) + "\n")
