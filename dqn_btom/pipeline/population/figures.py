"""The population's two figures, drawn from ``summary.json`` and the recorded trace (nothing recomputed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

STYLE = {
    "oracle": ("oracle", "k", "o"),
    "belief_greedy": ("belief-greedy", "tab:blue", "s"),
    "dqn_belief": ("one DQN for all", "tab:red", "^"),
}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def success_against_gap(summary: dict[str, Any], out: Path) -> None:
    """Each held-out driver's success (mean over seeds) against their preferred gap, per assistant."""
    plt = _pyplot()
    weathers = list(summary["per_driver"])
    fig, axes = plt.subplots(1, len(weathers), figsize=(6 * len(weathers), 4), sharey=True, squeeze=False)
    for ax, weather in zip(axes[0], weathers, strict=True):
        here = summary["per_driver"][weather]
        gaps = np.array(here["preferred"])
        best = summary["best_fixed"][weather]["assistant"]
        styles = {**STYLE, best: (f"best fixed step ({best.removeprefix('fixed_')} s)", "tab:gray", "x")}
        for name, (label, color, marker) in styles.items():
            ax.scatter(gaps, here["success"][name], label=label, color=color, marker=marker, s=28, alpha=0.8)
        ax.axvline(1.2, color="0.6", lw=0.8, ls=":")  # the legal floor
        ax.set_title(weather)
        ax.set_xlabel("the held-out driver's preferred gap here (s)")
        ax.set_ylim(-0.02, 1.02)
    axes[0][0].set_ylabel("success (intervals without an intervention)")
    axes[0][0].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def change_trace(traces: Sequence[dict[str, Any]], weathers: Sequence[str], out: Path) -> None:
    """One drive with an unannounced change of driver: set gap, gap held, the driver's tolerance band,
    the interventions and the belief (mean ± std), per weather."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(traces), 1, figsize=(9, 3.4 * len(traces)), sharex=True, squeeze=False)
    for ax, trace, weather in zip(axes[:, 0], traces, weathers, strict=True):
        records = trace["records"]
        minutes = np.arange(1, len(records) + 1) * 10.0 / 60.0
        preferred = np.array([r["preferred_gap"] for r in records])
        tolerance = np.array([r["tolerance"] for r in records])
        mean = np.array([r["belief_mean"] for r in records])
        std = np.array([r["belief_std"] for r in records])
        ax.fill_between(
            minutes,
            preferred - tolerance,
            preferred + tolerance,
            color="tab:green",
            alpha=0.15,
            step="mid",
            label="the driver's tolerance band",
        )
        ax.fill_between(
            minutes, mean - std, mean + std, color="tab:purple", alpha=0.25, label="belief mean ± std"
        )
        ax.plot(minutes, mean, color="tab:purple", lw=1)
        ax.step(minutes, [r["set_gap"] for r in records], where="mid", color="tab:red", label="set gap")
        ax.plot(
            minutes, [r["gap"] for r in records], ".", color="0.3", ms=3, label="gap held (end of interval)"
        )
        hit = [m for m, r in zip(minutes, records, strict=True) if r["interventions"]]
        ax.plot(hit, np.full(len(hit), 0.3), "|", color="tab:orange", ms=8, label="an intervention")
        change = trace["after"] * 10.0 / 60.0
        ax.axvline(change, color="k", lw=1, ls="--", label=f"{trace['then']} takes over")
        before = records[trace["after"] - 1]["changes_flagged"]
        flagged = [
            m for m, r in zip(minutes, records, strict=True) if r["changes_flagged"] > before and m > change
        ]
        if flagged:
            ax.axvline(flagged[0], color="tab:purple", lw=1, ls=":", label="change flagged")
        ax.set_title(f"{weather}: {trace['driver']}, then {trace['then']} (one DQN for all)")
        ax.set_ylabel("time gap (s)")
        ax.set_ylim(0, 8)
    axes[-1][0].set_xlabel("minutes of driving")
    axes[0][0].legend(fontsize=7, ncol=3, loc="upper right")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
