"""LockstepPerception: jobs in threads, their requests answered in batched rounds of every running job,
in job order, each job its own answer; a failure stops the others and is raised."""

import threading

import numpy as np
import pytest

from dqn_btom.dqn.lockstep import LockstepPerception


class Doubling:
    """Q = (2x, -x) for an observation x; remembers every batch it was asked."""

    def __init__(self) -> None:
        self.batches: list[list[float]] = []

    def q_and_aux(self, obs):
        return np.array([2.0 * obs, -obs]), None

    def q_and_aux_many(self, observations):
        self.batches.append(list(observations))
        return [self.q_and_aux(o) for o in observations]


def asking(lockstep, job, count):
    """A job that asks ``count`` times, observation job*100 + k, and returns what it was told."""
    return lambda: [float(lockstep.q_and_aux(job * 100.0 + k)[0][0]) for k in range(count)]


def test_every_running_job_shares_each_round_in_job_order_and_gets_its_own_answer():
    agent = Doubling()
    lockstep = LockstepPerception(agent)
    counts = [3, 1, 4, 0, 2]
    results = lockstep.run([asking(lockstep, j, n) for j, n in enumerate(counts)])
    assert results == [[2.0 * (j * 100 + k) for k in range(n)] for j, n in enumerate(counts)]
    # round r holds the r-th request of every job that makes r of them, in job order
    expected = [[j * 100.0 + r for j, n in enumerate(counts) if n > r] for r in range(max(counts))]
    assert agent.batches == expected
    assert lockstep.rounds == 4 and lockstep.requests == sum(counts)


def test_the_rounds_do_not_depend_on_how_long_a_job_works_between_requests():
    agent = Doubling()
    lockstep = LockstepPerception(agent)

    def slow(job):
        def work():
            out = []
            for k in range(3):
                threading.Event().wait(0.002 * job)  # the later jobs take longer between requests
                out.append(lockstep.q_and_aux(job * 100.0 + k)[0][0])
            return out

        return work

    lockstep.run([slow(j) for j in range(4)])
    assert agent.batches == [[j * 100.0 + r for j in range(4)] for r in range(3)]


def test_a_failing_job_stops_the_others_and_its_error_is_raised():
    agent = Doubling()
    lockstep = LockstepPerception(agent)

    def failing():
        lockstep.q_and_aux(1.0)
        threading.Event().wait(0.05)  # the others are waiting for the next round when it breaks
        raise RuntimeError("the drive broke")

    def slow():  # between two requests when the drive breaks: the round cannot close yet
        while True:
            lockstep.q_and_aux(3.0)
            threading.Event().wait(0.1)

    endless = lambda: [lockstep.q_and_aux(2.0) for _ in iter(int, 1)]  # noqa: E731 - never ends alone
    with pytest.raises(RuntimeError, match="the drive broke"):
        lockstep.run([endless, failing, slow])
    assert lockstep.run([asking(lockstep, 0, 2)]) == [[0.0, 2.0]]  # usable again afterwards


def test_outside_a_run_a_request_is_answered_at_once_and_acting_is_greedy_only():
    agent = Doubling()
    lockstep = LockstepPerception(agent)
    assert lockstep.act(3.0) == 0 and lockstep.act(-3.0) == 1
    assert agent.batches == []  # answered one by one, not in a round
    with pytest.raises(ValueError, match=r"^LockstepPerception acts greedily only \(eval_mode=True\)$"):
        lockstep.act(1.0, eval_mode=False)


def test_of_several_failing_jobs_the_first_jobs_error_is_raised():
    lockstep = LockstepPerception(Doubling())

    def late():
        threading.Event().wait(0.05)
        raise ValueError("job 0")

    def early():
        raise KeyError("job 1")  # fails first in time, but is the later job

    with pytest.raises(ValueError, match="job 0"):
        lockstep.run([late, early])


def test_a_run_inside_a_run_is_refused():
    lockstep = LockstepPerception(Doubling())
    with pytest.raises(RuntimeError, match=r"^LockstepPerception.run is already running$"):
        lockstep.run([lambda: lockstep.run([])])
