"""How a grid's jobs run: which Hydra launcher, how many side by side and why, and one grid per runs folder.

The grids (``dqn-btom-reproduce``, ``dqn-btom-population``) send every training sweep, and the
population grid its evaluation cells, through one of the package's launchers (``conf/hydra/launcher/``):
``local`` (joblib on this machine), ``submitit_local`` (submitit's local executor: one process per job,
as a cluster runs them) or ``slurm`` (submitit on SLURM). A launcher's own keys (``partition``,
``timeout_min``, ``mem_gb``...) come from ``--launcher-set key=value``. On this machine the jobs default
to the cores this process may use divided by the grid's torch threads per job; the grid file's ``jobs``
is an upper bound, ``--jobs`` sets it outright.
"""

from __future__ import annotations

import ctypes
import fcntl
import json
import math
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dqn_btom.pipeline import runs
from dqn_btom.pipeline.machine import cores
from dqn_btom.pipeline.progress import GridProgress, is_run_end

LAUNCHERS = ("local", "submitit_local", "slurm")
_ON_THIS_MACHINE = ("local", "submitit_local")
LOCK = ".grid.lock"  # in the grid's runs folder, held while a grid runs there


@dataclass(frozen=True)
class Launch:
    """A grid's launcher, its jobs side by side (a bound for SLURM, which schedules them itself), why so
    many, and the launcher keys the user set."""

    launcher: str = "local"
    jobs: int = 1
    why: str = ""
    settings: tuple[str, ...] = ()

    threads: int = 1

    def overrides(self, jobs: int | None = None) -> list[str]:
        """The ``dqn-btom-train -m`` overrides that launch a sweep this way, ``jobs`` (this plan's by
        default) side by side: joblib's ``n_jobs``, SLURM's ``array_parallelism`` (with a CPU per torch
        thread); submitit's local executor starts every job of a sweep at once."""
        jobs = self.jobs if jobs is None else jobs
        chosen = [f"hydra/launcher={self.launcher}"]
        if self.launcher == "local":
            chosen.append(f"hydra.launcher.n_jobs={jobs}")
        elif self.launcher == "slurm":
            chosen.append(f"hydra.launcher.array_parallelism={jobs}")
            chosen.append(f"hydra.launcher.cpus_per_task={self.threads}")
        return [*chosen, *self.settings]

    @property
    def line(self) -> str:
        """The plan line: how the jobs run and why."""
        if self.launcher == "submitit_local":
            return f"launcher submitit_local: a sweep's jobs all at once, else {self.jobs} ({self.why})"
        return f"launcher {self.launcher}: {self.jobs} jobs side by side ({self.why})"


def plan(
    launcher: str = "local",
    threads: int = 1,
    grid_jobs: int | None = None,
    jobs: int | None = None,
    settings: Sequence[str] = (),
    available: int | None = None,
) -> Launch:
    """The launch of a grid whose jobs use ``threads`` torch threads each. ``jobs`` (the CLI's) wins;
    else on this machine the ``available`` cores (``os.sched_getaffinity``) over ``threads``, at most
    the grid file's ``grid_jobs``; on SLURM the grid file's ``grid_jobs`` or one array of every job.
    ValueError in one line for an unknown launcher, a bad count or a setting that is not ``key=value``."""
    if launcher not in LAUNCHERS:
        raise ValueError(f"unknown launcher {launcher!r}: one of {', '.join(LAUNCHERS)}")
    for name, value in (("jobs", jobs), ("grid jobs", grid_jobs)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    for item in settings:
        key, eq, _ = item.partition("=")
        if not eq or not key or key.startswith(("hydra", "/")) or not key.replace("_", "").isalnum():
            raise ValueError(f"--launcher-set takes the launcher's key=value (partition=cpu), got {item!r}")
    overrides = tuple(f"hydra.launcher.{item}" for item in settings)
    if jobs is not None:
        return Launch(launcher, jobs, "--jobs", overrides, threads)
    if launcher not in _ON_THIS_MACHINE:
        if grid_jobs is not None:
            return Launch(launcher, grid_jobs, "the grid file's jobs", overrides, threads)
        return Launch(launcher, 256, "the cluster schedules them, at most 256 at once", overrides, threads)
    have = cores() if available is None else available
    fit = max(1, have // threads)
    why = f"{have} cores / {threads} threads per job"
    if grid_jobs is not None and grid_jobs < fit:
        why = f"the grid file's jobs; {why} would allow {fit}"
        return Launch(launcher, grid_jobs, why, overrides, threads)
    return Launch(launcher, fit, why, overrides, threads)


def share(launch: Launch, parts: int) -> int:
    """The jobs each of ``parts`` sweeps running side by side gets (at least one)."""
    return max(1, math.floor(launch.jobs / max(parts, 1)))


class GridBusyError(RuntimeError):
    """Another grid holds this runs folder."""


@contextmanager
def exclusive(root: Path, command: str) -> Iterator[None]:
    """Hold ``root``'s grid lock while the block runs; GridBusyError in one line if another process holds it.
    The lock is the kernel's (``flock``): a grid killed with kill -9 frees it at once."""
    root.mkdir(parents=True, exist_ok=True)
    path = root / LOCK
    with open(path, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise GridBusyError(
                f"{root} is in use by {holder}: wait for it to finish, or give another --runs"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{command} (pid {os.getpid()})")
        handle.flush()
        try:
            yield
        finally:
            handle.seek(0)
            handle.truncate()


JOB_RECORD = "job.json"  # in a run folder started by submitit: where its job's log is


def record_job(run_dir: Path) -> None:
    """Under submitit (SLURM or its local executor), write where this job's log goes into its run folder,
    so a grid whose job failed or was pre-empted can name that log."""
    if not os.environ.get("SUBMITIT_EXECUTOR"):
        return
    import submitit

    env = submitit.JobEnvironment()
    record = {"job_id": env.job_id, "stdout": str(env.paths.stdout), "stderr": str(env.paths.stderr)}
    runs.write_atomic(run_dir / JOB_RECORD, json.dumps(record))


def unfinished(run_dirs: Sequence[Path], marker: str = "metrics.json") -> list[str]:
    """One line per job folder that holds no finished job (no ``marker``: a run's ``metrics.json``), with
    its log where submitit recorded one."""
    lines = []
    for run_dir in run_dirs:
        if (run_dir / marker).is_file():
            continue
        record = run_dir / JOB_RECORD
        if record.is_file():
            where = f"its log: {json.loads(record.read_text())['stderr']}"
        elif run_dir.is_dir():
            where = "its output is above"
        else:
            where = "not started"
        lines.append(f"  {run_dir} did not finish ({where})")
    return lines


def add_arguments(parser: Any) -> None:
    """The grids' launch options, the same on every grid command."""
    parser.add_argument(
        "--launcher",
        default="local",
        choices=LAUNCHERS,
        help="how the jobs run: joblib here (local), submitit's local executor, or SLURM (default local)",
    )
    parser.add_argument(
        "--launcher-set",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="the launcher's own keys, e.g. partition=cpu timeout_min=90 mem_gb=8 (conf/hydra/launcher/)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="jobs side by side (default: cores / threads, at most the grid file's jobs)",
    )


def from_arguments(args: Any, threads: int, grid_jobs: int | None) -> Launch:
    """The launch the grid command's options ask for, its launcher keys composed as a sweep will compose
    them (ValueError in one line: an unknown key, a wrong type)."""
    from dqn_btom.pipeline.config import compose_config

    how = plan(args.launcher, threads, grid_jobs, args.jobs, args.launcher_set)
    try:
        compose_config(["agent=acc", *how.overrides()])
    except Exception as error:  # noqa: BLE001  (Hydra's composition errors: one line)
        first = str(error).strip().splitlines()[0]
        raise ValueError(f"--launcher {how.launcher} --launcher-set: {first}") from None
    return how


def local_jobs(jobs: int | None, threads: int) -> int:
    """Processes for work a grid does here, in its own process pool: the cores over ``threads``, at most
    ``jobs`` (a grid file's, or the launch's)."""
    return plan("local", threads, jobs).jobs


class SweepFailedError(RuntimeError):
    """A sweep failed: the message names every job that did not finish and its log."""


def watched(
    job_dirs: Sequence[Path], run: Callable[..., None], *args: Any, marker: str = "metrics.json"
) -> None:
    """``run(*args)``, a sweep that raises CalledProcessError if it fails; then SweepFailedError naming
    every job of ``job_dirs`` that did not finish (no ``marker`` in its folder), and its log."""
    try:
        run(*args)
    except subprocess.CalledProcessError as error:
        left = unfinished(job_dirs, marker)
        jobs = f"{len(left)} job{'s' if len(left) != 1 else ''}"
        raise SweepFailedError(
            f"a sweep failed (exit {error.returncode}); {jobs} did not finish:\n" + "\n".join(left)
        ) from None


# ------------------------------------------------------------------------------ a grid killed with kill -9
WITH_GRID = "DQN_BTOM_WITH_GRID"  # set in a grid's sweeps: their jobs die with them
try:  # loaded here, not in a forked child, where another thread may hold the loader's lock
    _PRCTL = ctypes.CDLL("libc.so.6", use_errno=True).prctl
except OSError:  # not Linux: a killed grid's jobs run on to their end
    _PRCTL = None


def die_with_parent() -> None:
    """Ask the kernel to kill this process when the one that started it dies (Linux's PR_SET_PDEATHSIG):
    a grid's process killed with kill -9 runs no cleanup, and its sweep must not train on beside the rerun."""
    if _PRCTL is not None:
        _PRCTL(1, signal.SIGKILL)


def follow_grid() -> None:
    """In a job of a grid's sweep (joblib's worker, say): die with the sweep that started it, as the sweep
    dies with the grid. A run started by hand is left alone: its shell may well exit first."""
    if os.environ.get(WITH_GRID) == "1" and os.environ.get("SUBMITIT_EXECUTOR") is None:
        die_with_parent()


# ------------------------------------------------------------------------------ running sweeps
def run_sweep(
    args: Sequence[str],
    on_run_end: Callable[[str], str],
    module: str = "dqn_btom.pipeline.train",
    is_end: Callable[[str], bool] = is_run_end,
) -> None:
    """Run one ``-m`` sweep of ``module`` (``dqn-btom-train``'s by default), passing its output through;
    after each line a job prints as it ends (``is_end``), the overall progress line; the sweep and
    its jobs die with this process (:func:`die_with_parent`). Raises
    CalledProcessError if the sweep fails."""
    command = [sys.executable, "-m", module, *args]
    env = {**os.environ, WITH_GRID: "1"}  # its runs die with it too (follow_grid)
    with subprocess.Popen(
        command, stdout=subprocess.PIPE, text=True, bufsize=1, env=env, preexec_fn=die_with_parent
    ) as child:
        for line in child.stdout:
            print(line, end="", flush=True)
            if is_end(line):
                print(on_run_end(line), flush=True)
    if child.returncode:
        raise subprocess.CalledProcessError(child.returncode, command)


def run_sweeps_side_by_side(sweeps: Sequence[Sequence[str]], progress: GridProgress) -> None:
    """Run the sweeps at once, each through :func:`_run_sweep` in a thread; the first failure is
    raised once all have stopped."""
    errors: list[BaseException] = []

    def one(stage: int, args: Sequence[str]) -> None:
        try:
            run_sweep(args, lambda line: progress.run_ended(stage, line))
        except subprocess.CalledProcessError as error:
            errors.append(error)

    threads = [threading.Thread(target=one, args=(i, a)) for i, a in enumerate(sweeps)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise errors[0]
