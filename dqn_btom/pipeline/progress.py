"""Progress a person can follow while a grid trains: one line per finished run (printed by the run
itself), and after each an overall line — runs done of the total, elapsed time, an estimate of the
time left from what the finished runs cost, weighted by each run's planned updates and env steps."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TextIO

from dqn_btom.pipeline.cli import sweep_combinations, task_overrides
from dqn_btom.pipeline.config import compose_config

FINISHED, REUSED = " finished in ", " reused"  # what a run prints when it ends (pipeline/train.py)
# an env step against an update, in time: rendering, the driver and (ACCA) the ACC's own forward passes
ENV_STEP_COST = 0.3


@dataclass(frozen=True)
class Stage:
    """One sweep: how many runs, and the updates and env steps of each."""

    runs: int
    updates: int
    env_steps: int

    @property
    def weight(self) -> float:
        """What one run costs, in update-equivalents."""
        return self.updates + ENV_STEP_COST * self.env_steps


def stage_of(args: Sequence[str]) -> Stage:
    """The runs of one ``dqn-btom-train -m`` command and the cost of each (from its first run's config)."""
    combos = sweep_combinations(task_overrides(args))
    cfg = compose_config(combos[0])
    exp, dqn = cfg.experiment, cfg.agent.dqn
    steps = exp.total_timesteps or exp.episodes * exp.max_steps
    # the trainer updates at the steps past learning_starts that train_freq divides
    updates = max(0, steps // dqn.train_freq - exp.learning_starts // dqn.train_freq) * dqn.gradient_steps
    return Stage(len(combos), updates, steps)


def is_run_end(line: str) -> bool:
    return line.startswith("run ") and (FINISHED in line or line.rstrip().endswith(REUSED))


class GridProgress:
    """Counts the runs of a grid's stages as they end and prints the overall line after each."""

    def __init__(self, stages: Sequence[Stage], out: TextIO = sys.stdout) -> None:
        self.stages, self.out = list(stages), out
        self.total = sum(s.runs for s in self.stages)
        self.total_weight = sum(s.runs * s.weight for s in self.stages)
        self.done = 0
        self.done_weight = 0.0  # of every run that ended
        self.trained_weight = 0.0  # of the runs that trained (a reused run costs nothing)
        self.started = time.perf_counter()
        self._lock = threading.Lock()  # sweeps side by side count their runs from their own threads

    def run_ended(self, stage: int, line: str) -> str:
        """Count one run of ``stages[stage]`` that printed ``line``; returns the overall line."""
        weight = self.stages[stage].weight
        with self._lock:
            self.done += 1
            self.done_weight += weight
            if FINISHED in line:
                self.trained_weight += weight
            return self.status()

    def status(self) -> str:
        elapsed = time.perf_counter() - self.started
        text = f"[{self.done}/{self.total} runs, {elapsed / 60:.1f} min elapsed"
        if self.trained_weight > 0:
            left = (self.total_weight - self.done_weight) * elapsed / self.trained_weight
            text += f", about {left / 60:.1f} min of training left"
        return text + "]"
