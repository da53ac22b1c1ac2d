"""The whole grid's cost model for ``dqn-btom-bench``: updates per second of the paper grid's own
networks (the ACC's, the ACCA's) with 2 jobs x 1 thread, as ``make reproduce`` runs them, and the
minutes of updates the grid's sweeps therefore need; then the learned ACC's decisions per second inside
the ACCA (one observation at a time, as the agent acts; and 24 at once, as the population grid's
held-out drives side by side take them) and the minutes the grid's learned-ACC sweeps spend on them
while training (docs/notebook/performance.md). The two are most of a grid's time, so these lines
can be watched between releases without running the grid."""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

JOBS = 2
BATCH = 24  # the population grid's held-out drivers, driven side by side (population_eval.drive_many)
PAPER_GRID = Path(__file__).resolve().parent.parent / "grids" / "paper.yaml"


def _calls_per_second(call: Any, inputs: list[Any], seconds: float, warmup: int) -> float:
    """Calls per second of ``call`` over ``inputs`` in turn for ``seconds``, after ``warmup`` calls."""
    for item in inputs[:warmup]:
        call(item)
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        call(inputs[count % len(inputs)])
        count += 1
    return count / (time.perf_counter() - start)


def _updates_per_second(
    agent_name: str, overrides: list[str], precision: str, seconds: float, queue: Any
) -> None:
    """One job: the grid's network for ``agent_name`` (its camera and settings: the grid's ``overrides``)
    on one thread, updated on replayed env steps."""
    from dqn_btom.dqn import DQNAgent, ReplayBuffer, goals
    from dqn_btom.dqn.threads import use_threads
    from dqn_btom.pipeline import config as builder

    use_threads(1)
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
    queue.put(_calls_per_second(agent.update, batches, seconds, warmup=5))


def _decisions_per_second(overrides: list[str], seconds: float, batch: int, queue: Any) -> None:
    """One job: the grid's ACC network (untrained: the time does not depend on the weights) perceiving
    ACC-v0 frames on one thread: one at a time (``batch`` 1), as the learned ACC does at each of its
    decisions, or ``batch`` at once, as in the population grid's drives side by side."""
    from dqn_btom.dqn import DQNAgent, goals
    from dqn_btom.dqn.threads import use_threads
    from dqn_btom.pipeline import config as builder

    use_threads(1)
    _, plan = builder.compose_plan(["agent=acc", "experiment=paper", *overrides])
    env, dqn = plan.make_env(), plan.dqn
    extras = goals.replay_extras(env, dqn.aux_weight, dqn.relabel_fraction, 0)
    agent = DQNAgent(
        env.observation_space, env.action_space, dqn, 10_000, aux_outputs=extras.get("aux_targets", 0)
    )
    frames = [env.reset(seed=0)[0]]
    while len(frames) < 50:
        obs, _, terminated, truncated, _ = env.step(int(env.action_space.sample()))
        frames.append(env.reset()[0] if terminated or truncated else obs)
    if batch == 1:
        queue.put(_calls_per_second(agent.q_and_aux, frames, seconds, warmup=10))
        return
    batches = [[frames[(k + i) % len(frames)] for i in range(batch)] for k in range(10)]
    queue.put(batch * _calls_per_second(agent.q_and_aux_many, batches, seconds, warmup=3))


def _in_parallel(target: Any, args: tuple[Any, ...]) -> float:
    """The summed rate of ``JOBS`` fresh interpreters running ``target`` at once, as joblib's workers."""
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    jobs = [context.Process(target=target, args=(*args, queue)) for _ in range(JOBS)]
    for job in jobs:
        job.start()
    rate = sum(queue.get() for _ in jobs)
    for job in jobs:
        job.join()
    return rate


def _learned_acc_decisions(grid: Any, commands: list[list[str]]) -> int:
    """The learned ACC's decisions while the grid's ACCA sweeps on it train and evaluate (at most: every
    evaluation episode run to its end): each env step is one interval of ``interval / decision_period``
    decisions."""
    from dqn_btom.pipeline import config as builder
    from dqn_btom.pipeline.progress import stage_of

    _, plan = builder.compose_plan(
        ["agent=acca", f"experiment={grid.experiment}", *grid.overrides, *grid.acca]
    )
    per_step = round(plan.env_config.interval / plan.env_config.acc.decision_period)
    learned = [args for args in commands[1:] if "agent.acc_checkpoint=null" not in args]
    return sum(
        stage.runs * (stage.env_steps + stage.eval_steps) * per_step for stage in map(stage_of, learned)
    )


def bench_grid(seconds: float) -> Iterator[dict[str, Any]]:
    """Aggregate updates/s of ``JOBS`` one-thread jobs per network and precision (bfloat16 where the CPU
    runs it natively), and the grid's minutes of updates at those rates; then the learned ACC's aggregate
    decisions/s (float32, as it acts) and the minutes of them in the grid's learned-ACC training."""
    from dqn_btom.dqn.precision import trainable_precisions
    from dqn_btom.pipeline.paper.grid import Grid
    from dqn_btom.pipeline.paper.reproduce import train_commands
    from dqn_btom.pipeline.progress import stage_of

    grid = Grid.load(PAPER_GRID)
    commands = train_commands(grid, Path("runs/reproduce") / grid.name, False)
    stages = [stage_of(args) for args in commands]
    updates = {"acc": stages[0].runs * stages[0].updates, "acca": sum(s.runs * s.updates for s in stages[1:])}
    for precision in trainable_precisions():
        rates = {}
        for agent_name in ("acc", "acca"):
            stage = grid.acc if agent_name == "acc" else grid.acca
            rates[agent_name] = _in_parallel(
                _updates_per_second, (agent_name, [*grid.overrides, *stage], precision, seconds)
            )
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
            "grid": "grids/paper.yaml",
            "precision": precision,
            **{f"{a}_updates": n for a, n in updates.items()},
        }
        yield {"name": "grid_update_time", "value": minutes, "unit": "min", "config": config}
    rate = _in_parallel(_decisions_per_second, ([*grid.overrides, *grid.acc], seconds, 1))
    config = {"network": "agent=acc, experiment=paper", "precision": "float32", "jobs": JOBS, "threads": 1}
    yield {"name": "grid_learned_acc_decisions_per_s", "value": rate, "unit": "decisions/s", "config": config}
    batched = _in_parallel(_decisions_per_second, ([*grid.overrides, *grid.acc], seconds, BATCH))
    yield {
        "name": "grid_learned_acc_batched_decisions_per_s",
        "value": batched,
        "unit": "decisions/s",
        "config": {**config, "batch": BATCH},
    }
    decisions = _learned_acc_decisions(grid, commands)
    config = {"grid": "grids/paper.yaml", "precision": "float32", "decisions": decisions}
    yield {"name": "grid_learned_acc_time", "value": decisions / rate / 60.0, "unit": "min", "config": config}
