"""One trained network deciding for many independent rollouts at once, in batches.

Each rollout (a job) runs in its own thread and asks for decisions one observation at a time, exactly as
it would alone; a round is answered when every job still running is waiting, by one batched forward pass
(``DQNAgent.q_and_aux_many``). The point is batching, not parallelism: only one thread runs Python at a
time, but a forward pass of the small backbones at batch 1 is call overhead (dqn/acting.py), so 24
decisions in one batch cost about an eighth of 24 single ones (docs/notebook/performance.md).

Which requests share a round does not depend on thread scheduling: every running job waits exactly once
per round, so round ``r`` holds the ``r``-th request of every job that has made ``r`` of them, stacked in
job order. The same jobs give the same numbers every run. A batched forward pass agrees with a single
one up to float rounding, not bit for bit.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")


class _AbandonedError(Exception):
    """Raised in the jobs still waiting once another job failed: the run is lost, stop early."""


class LockstepPerception:
    """``q_and_aux`` and ``act`` of ``agent`` for the jobs of :meth:`run`, answered in batched rounds;
    called from any other thread they answer at once, one observation at a time."""

    def __init__(self, agent: Any) -> None:
        self.agent = agent
        self.rounds = 0  # batched forward passes so far
        self.requests = 0  # observations answered in them
        self._cond = threading.Condition()
        self._local = threading.local()
        self._live = 0
        self._failed = False
        self._waiting: dict[int, Any] = {}
        self._answers: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}

    def run(self, jobs: Sequence[Callable[[], T]]) -> list[T]:
        """Run every job to its end, each in a thread, their requests batched; their results in order.
        The first failing job's exception is raised once every thread has stopped."""
        if self._live:
            raise RuntimeError("LockstepPerception.run is already running")
        results: list[Any] = [None] * len(jobs)
        errors: list[tuple[int, BaseException]] = []
        self._live, self._failed = len(jobs), False

        def work(slot: int, job: Callable[[], T]) -> None:
            self._local.slot = slot
            try:
                results[slot] = job()
            except _AbandonedError:
                pass
            except BaseException as error:  # noqa: BLE001 - re-raised in the caller's thread
                errors.append((slot, error))
                self._failed = True
            finally:
                with self._cond:
                    self._live -= 1
                    self._answer_if_all_waiting()
                    self._cond.notify_all()

        threads = [threading.Thread(target=work, args=(i, job), daemon=True) for i, job in enumerate(jobs)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        self._waiting.clear()
        self._answers.clear()
        if errors:
            raise min(errors, key=lambda e: e[0])[1]
        return results

    def q_and_aux(self, obs: Any) -> tuple[np.ndarray, np.ndarray | None]:
        """Q(obs, .) and the auxiliary prediction, as ``DQNAgent.q_and_aux``."""
        slot = getattr(self._local, "slot", None)
        if slot is None:
            return self.agent.q_and_aux(obs)
        with self._cond:
            if self._failed:
                raise _AbandonedError
            self._waiting[slot] = obs
            self._answer_if_all_waiting()
            while slot not in self._answers:
                if self._failed:
                    self._waiting.pop(slot, None)
                    raise _AbandonedError
                self._cond.wait()
            return self._answers.pop(slot)

    def act(self, obs: Any, eval_mode: bool = True) -> int:
        """The greedy action (lockstep decisions are greedy: exploration is the agent's own ``act``)."""
        if not eval_mode:
            raise ValueError("LockstepPerception acts greedily only (eval_mode=True)")
        return int(np.argmax(self.q_and_aux(obs)[0]))

    def _answer_if_all_waiting(self) -> None:
        """With the lock held: once every running job waits, answer them all in one forward pass."""
        if not self._waiting or len(self._waiting) < self._live:
            return
        slots = sorted(self._waiting)
        answers = self.agent.q_and_aux_many([self._waiting[s] for s in slots])
        self._answers.update(zip(slots, answers, strict=True))
        self._waiting.clear()
        self.rounds += 1
        self.requests += len(slots)
        self._cond.notify_all()
