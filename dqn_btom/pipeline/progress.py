"""Progress a person can follow while a grid trains: one line per finished run (printed by the run
itself), and after each an overall line — runs done of the total, elapsed time, an estimate of the
time left from what the finished runs took: a stage's own runs once one has ended (or those of a stage
planned alike), before that the planned updates and env steps at the rate the finished runs ran; the
runs' seconds left shared among the jobs that run side by side."""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

from dqn_btom.pipeline.cli import sweep_combinations, task_overrides
from dqn_btom.pipeline.config import compose_config

FINISHED, REUSED = " finished in ", " reused"  # what a run prints when it ends (pipeline/train.py)
_SECONDS = re.compile(re.escape(FINISHED) + r"(\d+(?:\.\d+)?) s")  # the run's wall time in that line
# An env step against an update, in time, by what the run trains. An ACC's step renders and drives 1 s;
# an assistant's drives ten 1 s decisions of the ACC with the driver watching, and on a learned ACC
# each decision is also a forward pass. The weights are fitted to recorded paper grids' wall times
# (docs/notebook/performance.md, "The time-left estimate's first lines", has the grids and the fit).
ENV_STEP_COST = {("acc", False): 0.3, ("acca", False): 0.6, ("acca", True): 1.0}
OTHER_ENV_STEP_COST = 0.3  # an agent the table does not know (the gym agents)


@dataclass(frozen=True)
class Stage:
    """One sweep: how many runs, the updates and env steps of each, and what its runs train (the agent,
    and for an assistant whether it drives a learned ACC, whose decisions cost it time)."""

    runs: int
    updates: int
    env_steps: int
    agent: str = ""
    learned_acc: bool = False
    eval_steps: int = 0  # at most, in its greedy evaluations (every eval_interval, and of the final weights)

    @property
    def plan(self) -> tuple[int, int, int, str, bool]:
        """What decides a run's cost: sweeps with the same plan take alike."""
        return self.updates, self.env_steps, self.eval_steps, self.agent, self.learned_acc

    @property
    def weight(self) -> float:
        """What one run costs, in update-equivalents."""
        cost = ENV_STEP_COST.get((self.agent, self.learned_acc), OTHER_ENV_STEP_COST)
        return self.updates + cost * self.env_steps


def stage_of(args: Sequence[str]) -> Stage:
    """The runs of one ``dqn-btom-train -m`` command and the cost of each (from its first run's config)."""
    combos = sweep_combinations(task_overrides(args))
    cfg = compose_config(combos[0])
    exp, dqn = cfg.experiment, cfg.agent.dqn
    steps = exp.total_timesteps or exp.episodes * exp.max_steps
    # the trainer updates at the steps past learning_starts that train_freq divides
    updates = max(0, steps // dqn.train_freq - exp.learning_starts // dqn.train_freq) * dqn.gradient_steps
    # one evaluation per eval_interval, and one of the final weights unless the last fell on them
    # (without an interval, train.py's of the final weights)
    evaluations = steps // exp.eval_interval + bool(steps % exp.eval_interval) if exp.eval_interval else 1
    learned = bool(cfg.agent.get("acc_checkpoint"))
    eval_steps = evaluations * exp.eval_episodes * exp.max_steps
    return Stage(len(combos), updates, steps, cfg.agent.name, learned, eval_steps)


def is_run_end(line: str) -> bool:
    return line.startswith("run ") and (FINISHED in line or line.rstrip().endswith(REUSED))


class GridProgress:
    """Counts the runs of a grid's stages as they end and prints the overall line after each.

    The planned weights are a stage's estimate only until one of its runs (or of a stage planned alike)
    has ended: they are fitted across machines, a stage's own runs are this machine's. The runs' seconds
    left are shared among the ``jobs`` that run side by side. The elapsed time per second the finished
    runs reported is no measure of that: while the partners of the runs that ended still run, it is
    up to ``jobs`` times too large.
    """

    def __init__(self, stages: Sequence[Stage], jobs: int = 1) -> None:
        self.stages, self.jobs = list(stages), jobs
        self.total = sum(s.runs for s in self.stages)
        self.done = 0
        self.left = [s.runs for s in self.stages]  # runs not yet ended, per stage
        self.trained = [0] * len(self.stages)  # runs that trained, per stage (a reused run costs nothing)
        self.seconds = [0.0] * len(self.stages)  # their wall times, as they printed them
        self.started = time.perf_counter()
        self._lock = threading.Lock()  # sweeps side by side count their runs from their own threads

    def run_ended(self, stage: int, line: str) -> str:
        """Count one run of ``stages[stage]`` that printed ``line``; returns the overall line."""
        with self._lock:
            self.done += 1
            self.left[stage] -= 1
            took = _SECONDS.search(line)
            if took is not None:
                self.trained[stage] += 1
                self.seconds[stage] += float(took[1])
            return self.status()

    def _run_seconds(self, stage: int) -> float:
        """What one more run of ``stages[stage]`` should take: the mean of its own finished runs, else
        of the stages planned alike, else its weight at the finished runs' seconds per weight."""
        plan = self.stages[stage]
        alike = [i for i, s in enumerate(self.stages) if s.plan == plan.plan]
        for group in ([stage], alike):
            runs = sum(self.trained[i] for i in group)
            if runs:
                return sum(self.seconds[i] for i in group) / runs
        weight_done = sum(n * s.weight for n, s in zip(self.trained, self.stages, strict=True))
        return plan.weight * sum(self.seconds) / weight_done if weight_done > 0 else 0.0

    def status(self) -> str:
        elapsed = time.perf_counter() - self.started
        text = f"[{self.done}/{self.total} runs, {elapsed / 60:.1f} min elapsed"
        run_seconds = sum(self.seconds)
        if run_seconds > 0:
            ahead = sum(self.left[i] * self._run_seconds(i) for i in range(len(self.stages)))
            text += f", about {ahead / self.jobs / 60:.1f} min of training left"
        return text + "]"
