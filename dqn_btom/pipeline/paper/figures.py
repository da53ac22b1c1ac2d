"""Figures 4 and 5 of a reproduction: the training returns its runs logged to TensorBoard, mean ± std
over seeds (nothing is recomputed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dqn_btom.pipeline.paper.grid import Grid, acc_dir, acca_dir


def scalars(run_dir: Path, key: str) -> list[tuple[int, float]]:
    """(step, value) of one scalar key in ``run_dir/tensorboard``, in step order."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run_dir / "tensorboard"), size_guidance={"scalars": 0})
    events.Reload()
    return sorted(((e.step, e.value) for e in events.Scalars(key)), key=lambda pair: pair[0])


def _curves(run_dirs: list[Path]) -> np.ndarray:
    """Per-episode training returns of several runs, cut to the shortest (seeds x episodes)."""
    returns = [[v for _, v in scalars(d, "charts/episodic_return")] for d in run_dirs]
    length = min(len(r) for r in returns)
    return np.array([r[:length] for r in returns])


def _return_label(run_dir: Path, equation: str) -> str:
    """The y-axis label, with the reward scale the run was trained with (from its config.yaml)."""
    config = yaml.safe_load((run_dir / "config.yaml").read_text())["config"]
    scale = ((config["agent"].get("env") or {}).get("reward") or {}).get("scale", 1.0)
    return f"training return (eq. {equation}" + (f" × {scale:g})" if scale != 1.0 else ")")


def _band(ax: Any, curves: np.ndarray, label: str, style: str = "-", color: str | None = None) -> None:
    episodes = np.arange(1, curves.shape[1] + 1)
    mean, std = curves.mean(axis=0), curves.std(axis=0)
    (line,) = ax.plot(episodes, mean, style, label=label, color=color, linewidth=1.4)
    ax.fill_between(episodes, mean - std, mean + std, alpha=0.18, color=line.get_color())


def figure4(grid: Grid, root: Path, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for weather in grid.weathers:
        _band(ax, _curves([acc_dir(root, weather, s) for s in grid.seeds]), weather.replace("_", " "))
    ax.set(
        xlabel="training episode", ylabel=_return_label(acc_dir(root, grid.weathers[0], grid.seeds[0]), "3")
    )
    ax.set_title(f"Figure 4: ACC, mean ± std over seeds {list(grid.seeds)}", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure5(grid: Grid, root: Path, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(grid.weathers), figsize=(6 * len(grid.weathers), 4), squeeze=False)
    colors = {d: f"C{i}" for i, d in enumerate(grid.drivers)}
    for ax, weather in zip(axes[0], grid.weathers, strict=True):
        for driver in grid.drivers:
            variants = [(True, "learned", "-", "pixels + belief"), (False, "learned", "--", "pixels only")]
            if grid.classical_acc:
                variants.append((True, "classical", ":", "pixels + belief, classical ACC"))
            for use_belief, acc, style, what in variants:
                dirs = [acca_dir(root, driver, weather, use_belief, s, acc) for s in grid.seeds]
                _band(ax, _curves(dirs), f"{driver}, {what}", style, colors[driver])
        ylabel = _return_label(acca_dir(root, grid.drivers[0], weather, True, grid.seeds[0]), "4")
        ax.set(xlabel="training episode", ylabel=ylabel, title=weather.replace("_", " "))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Figure 5: ACCA, mean ± std over seeds {list(grid.seeds)}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
