"""The whole grid's cost model for ``dqn-btom-bench``: updates per second of the paper grid's own
networks (the ACC's, the ACCA's) with 2 jobs x 1 thread, as ``make reproduce`` runs them, and the
minutes of updates the grid's sweeps therefore need (docs/performance.md). Updates are most of a grid's
time, so this line can be watched between releases without running the grid."""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

JOBS = 2
PAPER_GRID = Path(__file__).resolve().parent.parent / "experiments" / "paper.yaml"


def _updates_per_second(
    agent_name: str, overrides: list[str], precision: str, seconds: float, queue: Any
) -> None:
    """One job: the grid's network for ``agent_name`` (its camera and settings: the grid's ``overrides``)
    on one thread, updated on replayed env steps."""
    import torch

    from dqn_btom.dqn import DQNAgent, ReplayBuffer, goals
    from dqn_btom.pipeline import config as builder

    torch.set_num_threads(1)
    _, plan = builder.compose_plan(
        [f"agent={agent_name}", "experiment=paper", *overrides, f"agent.dqn.precision={precision}"]
    )
    env, dqn = plan.make_env(), plan.dqn
    extras = goals.replay_extras(env, dqn.aux_weight, dqn.relabel_fraction, 0)
    agent = DQNAgent(
        env.observation_space, env.action_space, dqn, 10_000, aux_outputs=extras.get("aux_targets", 0)
    )
    buffer = ReplayBuffer(1_000, env.observation_space, n_step=dqn.n_step, gamma=dqn.gamma, extras=extras)
    obs, info = env.reset(seed=0)
    buffer.start_episode(obs, {k: info[k] for k in buffer.extra_keys})
    for _ in range(200):
        action = int(env.action_space.sample())
        obs, reward, terminated, truncated, info = env.step(action)
        buffer.add(action, float(reward), obs, terminated, {k: info[k] for k in buffer.extra_keys})
        if terminated or truncated:
            obs, info = env.reset()
            buffer.start_episode(obs, {k: info[k] for k in buffer.extra_keys})
    batches = [buffer.sample(dqn.batch_size) for _ in range(20)]
    for batch in batches[:5]:
        agent.update(batch)
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        agent.update(batches[count % len(batches)])
        count += 1
    queue.put(count / (time.perf_counter() - start))


def bench_grid(seconds: float) -> Iterator[dict[str, Any]]:
    """Aggregate updates/s of ``JOBS`` one-thread jobs per network and precision (bfloat16 where the CPU
    runs it natively), and the grid's minutes of updates at those rates."""
    from dqn_btom.dqn.precision import native_bfloat16
    from dqn_btom.pipeline.grid import Grid
    from dqn_btom.pipeline.progress import stage_of
    from dqn_btom.pipeline.reproduce import train_commands

    grid = Grid.load(PAPER_GRID)
    stages = [stage_of(args) for args in train_commands(grid, Path("runs/reproduce") / grid.name, False)]
    updates = {"acc": stages[0].runs * stages[0].updates, "acca": sum(s.runs * s.updates for s in stages[1:])}
    context = multiprocessing.get_context("spawn")  # a fresh interpreter per job, as joblib's workers
    for precision in ("float32", "bfloat16") if native_bfloat16() else ("float32",):
        rates = {}
        for agent_name in ("acc", "acca"):
            queue = context.Queue()
            stage = grid.acc if agent_name == "acc" else grid.acca
            args = (agent_name, [*grid.overrides, *stage], precision, seconds, queue)
            jobs = [context.Process(target=_updates_per_second, args=args) for _ in range(JOBS)]
            for job in jobs:
                job.start()
            rates[agent_name] = sum(queue.get() for _ in jobs)
            for job in jobs:
                job.join()
            network = f"agent={agent_name}, experiment=paper"
            config = {"network": network, "precision": precision, "jobs": JOBS, "threads": 1}
            yield {
                "name": "grid_updates_per_s",
                "value": rates[agent_name],
                "unit": "updates/s",
                "config": config,
            }
        minutes = sum(updates[a] / rates[a] for a in rates) / 60.0
        config = {
            "grid": "experiments/paper.yaml",
            "precision": precision,
            **{f"{a}_updates": n for a, n in updates.items()},
        }
        yield {"name": "grid_update_time", "value": minutes, "unit": "min", "config": config}
