"""Figures that show the spread over seeds instead of hiding it (Agarwal et al., 2021): every assistant's
success rate per cell with each seed drawn and the mean's 95% interval (``assistants.png``), and the
DQN assistants' performance profile — the share of runs at or above each success rate, with its
stratified-bootstrap band over the cells (``profile.png``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dqn_btom.pipeline.intervals import over_seeds, stratified
from dqn_btom.pipeline.paper.claims import ASSISTANTS_ON, LABELS
from dqn_btom.pipeline.paper.grid import Grid

PROFILED = (("learned", "dqn_pixels"), ("learned", "dqn_belief"), ("classical", "dqn_belief"))
THRESHOLDS = np.linspace(0.0, 1.0, 41)


def _seeds(acca: dict[str, Any], acc: str, weather: str, driver: str, name: str, grid: Grid) -> list[float]:
    runs = acca[acc][weather][driver][name]
    return [float(runs[s]["success_rate"]) for s in grid.seeds]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_assistants(grid: Grid, acca: dict[str, Any], path: Path) -> None:
    """Per driver and weather, every assistant's success rate on the learned ACC (and the DQN with the
    belief on the classical one): each seed a dot, the mean and its 95% interval a bar."""
    plt = _pyplot()
    cells = [(w, d) for w in grid.weathers for d in grid.drivers]
    shown = [("learned", n) for n in ASSISTANTS_ON["learned"]]
    shown += [("classical", "dqn_belief")] if "classical" in acca else []
    fig, axes = plt.subplots(1, len(cells), figsize=(3.2 * len(cells), 4), sharey=True, squeeze=False)
    for ax, (weather, driver) in zip(axes[0], cells, strict=True):
        for x, (acc, name) in enumerate(shown):
            seeds = _seeds(acca, acc, weather, driver, name, grid)
            found = over_seeds(seeds)
            ax.scatter(
                np.full(len(seeds), x) + np.linspace(-0.15, 0.15, len(seeds)), seeds, s=12, color=f"C{x}"
            )
            if np.isfinite(found.low):
                ax.errorbar(x, found.point, [[found.point - found.low], [found.high - found.point]],
                            fmt="_", color="k", capsize=4, markersize=14)  # fmt: skip
        ax.set_xticks(range(len(shown)))
        labels = [LABELS[n] + (" (classical ACC)" if acc == "classical" else "") for acc, n in shown]
        ax.set_xticklabels(labels, rotation=60, ha="right", fontsize=7)
        ax.set_title(f"{driver}, {weather.replace('_', ' ')}", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_ylabel("success rate")
    fig.suptitle(
        f"Every assistant: seeds {list(grid.seeds)} (dots), mean and 95% interval (bars)", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def profile(grid: Grid, acca: dict[str, Any], acc: str, name: str) -> dict[str, list[float]]:
    """The share of an assistant's runs (cells × seeds) at or above each of ``THRESHOLDS``, each with
    the stratified bootstrap's 95% interval (a cell's seeds resampled within that cell)."""
    cells = [_seeds(acca, acc, w, d, name, grid) for w in grid.weathers for d in grid.drivers]
    found = [stratified([[float(v >= tau) for v in seeds] for seeds in cells]) for tau in THRESHOLDS]
    return {
        "threshold": THRESHOLDS.tolist(),
        "share": [f.point for f in found],
        "low": [f.low for f in found],
        "high": [f.high for f in found],
    }


def figure_profile(grid: Grid, acca: dict[str, Any], path: Path) -> dict[str, Any]:
    """The DQN assistants' performance profiles in one plot; returns them (for ``summary.json``)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    out = {}
    for acc, name in (p for p in PROFILED if p[0] in acca):
        curve = out[f"{acc}/{name}"] = profile(grid, acca, acc, name)
        (line,) = ax.step(
            curve["threshold"], curve["share"], where="post", label=f"{LABELS[name]}, {acc} ACC"
        )
        if np.all(np.isfinite(curve["low"])):
            ax.fill_between(curve["threshold"], curve["low"], curve["high"], step="post", alpha=0.18,
                            color=line.get_color())  # fmt: skip
    ax.set(xlabel="success rate τ", ylabel="share of runs with success ≥ τ", ylim=(0, 1.02))
    ax.set_title(f"Performance profile over every cell and seed {list(grid.seeds)}", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return out
