"""``dqn-btom-bench``: speed and memory benchmarks, one JSON line each (name, value, unit, config).

Benchmarks measure; tests never assert wall-clock thresholds. docs/notebook/performance.md's table records
these lines with the machine they ran on.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import cv2
import numpy as np

from dqn_btom.bench_grid import bench_grid
from dqn_btom.pipeline import cli, machine

Result = dict[str, Any]


def _machine() -> dict[str, Any]:
    return {
        "machine": platform.machine(),
        "cpu": machine.cpu_model(),
        "vector_units": machine.vector_units(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
    }


def _rate(run_once: Callable[[], None], seconds: float, warmup: int = 50) -> float:
    """Calls per second of ``run_once`` over at least ``seconds`` of wall time."""
    for _ in range(warmup):
        run_once()
    calls, start = 0, time.perf_counter()
    while True:
        for _ in range(100):
            run_once()
        calls += 100
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls / elapsed


def bench_world(seconds: float) -> Iterator[Result]:
    """One physics step plus one 72x128 render, per weather: what every env step is built from."""
    from dqn_btom.world import World, WorldConfig

    for weather in ("clear_noon", "wet_sunset", "clear_night", "fog"):
        world = World(WorldConfig(lead="sinusoidal", weather=weather))
        rng = np.random.default_rng(0)
        frame = world.render(rng)

        def once(world: World = world, frame: np.ndarray = frame, rng: np.random.Generator = rng) -> None:
            world.step(0.0)
            world.render(rng, out=frame)
            if world.time > 60.0:
                world.reset()

        config = {"weather": weather, "size": "72x128", "lead": "sinusoidal", "threads": 1}
        yield {
            "name": "world_step_render",
            "value": _rate(once, seconds),
            "unit": "steps/s",
            "config": config,
        }


def _random_steps_rate(env: Any, seconds: float, warmup: int = 50) -> float:
    """Env steps/s under random actions, resetting at episode ends."""
    env.reset(seed=0)
    env.action_space.seed(0)

    def once() -> None:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()

    return _rate(once, seconds, warmup=warmup)


def bench_acc_env(seconds: float) -> Iterator[Result]:
    """ACC env steps with the observation built (random actions; 20 physics steps and one render each)."""
    from dqn_btom.envs import ACCEnv

    for weather in ("clear_noon", "wet_sunset"):
        env = ACCEnv({"world": {"weather": weather}})
        config = {
            "weather": weather,
            "size": "72x128",
            "decision_period_s": env.config.decision_period,
            "threads": 1,
        }
        yield {
            "name": "acc_env_step",
            "value": _random_steps_rate(env, seconds),
            "unit": "steps/s",
            "config": config,
        }


def _acc_space():
    from dqn_btom.envs import ACCEnv

    return ACCEnv().observation_space


def bench_acca_env(seconds: float) -> Iterator[Result]:
    """ACCA env steps: one 10 s interval of classical-ACC driving with the driver, the belief and a render."""
    from dqn_btom.envs import ACCAEnv

    for driver in ("conservative", "aggressive"):
        env = ACCAEnv({"driver": driver, "use_belief": True})
        config = {"driver": driver, "interval_s": env.config.interval, "size": "72x128", "threads": 1}
        yield {
            "name": "acca_env_step",
            "value": _random_steps_rate(env, seconds, warmup=5),
            "unit": "steps/s",
            "config": config,
        }


def _variants() -> list[tuple[str, str]]:
    """Both backbones in float32, and in bfloat16 where the CPU runs it natively: training refuses
    emulated bfloat16, which is several times slower (dqn/precision.py)."""
    from dqn_btom.dqn.precision import trainable_precisions

    precisions = trainable_precisions()
    return [(backbone, precision) for backbone in ("xception_lite", "nature") for precision in precisions]


def bench_dqn_update(seconds: float) -> Iterator[Result]:
    """One DQN update (online + target forward, backward, Adam), batch 32, 72x128 RGB, 2 threads."""
    from dqn_btom.dqn import DQNAgent, DQNConfig, NetworkConfig, ReplayBuffer, count_macs, count_parameters
    from dqn_btom.dqn.threads import use_threads

    use_threads(2)
    space = _acc_space()
    for backbone, precision in _variants():
        config = DQNConfig(batch_size=32, precision=precision, network=NetworkConfig(backbone=backbone))
        agent = DQNAgent(space, _action_space(), config, total_timesteps=1)
        buffer = ReplayBuffer(256, space, seed=0)
        rng = np.random.default_rng(0)
        buffer.start_episode(space.sample())
        for _ in range(255):
            buffer.add(int(rng.integers(8)), float(rng.random()), space.sample(), False)
        batch = buffer.sample(32)
        rate = _rate(lambda agent=agent, batch=batch: agent.update(batch), seconds, warmup=5)
        example = agent._tensors(space.sample(), batched=False)
        net_config = {
            "backbone": backbone,
            "precision": precision,
            "batch": 32,
            "size": "72x128x3",
            "threads": 2,
            "parameters": count_parameters(agent.online),
            "macs_per_frame": count_macs(agent.online, example),
        }
        yield {"name": "dqn_update_time", "value": 1000.0 / rate, "unit": "ms", "config": net_config}


def bench_replay_memory(seconds: float) -> Iterator[Result]:
    """Allocated replay bytes per stored observation, against one frame plus its scalars."""
    from dqn_btom.dqn import ReplayBuffer

    space = _acc_space()
    for stack in (1, 4):
        stacked = type(space)(
            {**space.spaces, "image": type(space["image"])(0, 255, (72, 128, 3 * stack), np.uint8)}
        )
        buffer = ReplayBuffer(10_000, stacked, frame_stack=stack)
        frame_and_scalars = 72 * 128 * 3 + 2 * 4
        config = {"frame_stack": stack, "capacity": 10_000, "frame_and_scalars_bytes": frame_and_scalars}
        ratio = buffer.nbytes / 10_000 / frame_and_scalars
        yield {
            "name": "replay_bytes_per_slot",
            "value": ratio,
            "unit": "x(frame+scalars)",
            "config": config,
        }


_WARMUP_STEPS = 150  # learning_starts of both learners: 5 ACC episodes of 30 steps


def _training_rate(marks: list[tuple[float, int]]) -> float:
    """Env steps/s between the first and the last episode end after learning started."""
    learning = [(t, step) for t, step in marks if step > _WARMUP_STEPS]
    (t0, s0), (t1, s1) = learning[0], learning[-1]
    return (s1 - s0) / (t1 - t0)


def _dqn_btom_rate(backbone: str, precision: str, steps: int) -> float:
    from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, Trainer
    from dqn_btom.envs import ACCEnv

    network = NetworkConfig(backbone=backbone)
    dqn = DQNConfig(
        batch_size=32, buffer_size=10_000, learning_starts=_WARMUP_STEPS, precision=precision, network=network
    )
    train_config = TrainConfig(total_timesteps=steps, eval_episodes=1, checkpoint_interval=10**9)
    marks: list[tuple[float, int]] = []
    with tempfile.TemporaryDirectory() as run_dir:
        hook = lambda _info, _writer, step, _env: marks.append((time.perf_counter(), step))  # noqa: E731
        Trainer(ACCEnv, dqn, train_config, run_dir, on_episode=hook).run()
    return _training_rate(marks)


def _sb3_rate(steps: int) -> float | None:
    """SB3's DQN on the same env, network, batch and buffer; None when SB3 is not installed."""
    try:
        from stable_baselines3 import DQN
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError:
        return None
    from dqn_btom.dqn.threads import use_threads
    from dqn_btom.envs import ACCEnv

    class EpisodeMarks(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.marks: list[tuple[float, int]] = []

        def _on_step(self) -> bool:
            if self.locals["dones"][0]:
                self.marks.append((time.perf_counter(), self.num_timesteps))
            return True

    use_threads(2)
    policy = {"net_arch": [], "features_extractor_kwargs": {"cnn_output_dim": 256}}
    model = DQN(
        "MultiInputPolicy",
        ACCEnv(),
        buffer_size=10_000,
        batch_size=32,
        learning_starts=_WARMUP_STEPS,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs=policy,
        device="cpu",
        seed=0,
    )
    callback = EpisodeMarks()
    model.learn(total_timesteps=steps, callback=callback)
    return _training_rate(callback.marks)


def bench_dqn_training(seconds: float) -> Iterator[Result]:
    """Env steps/s while training on the ACC env with train_freq 1, against SB3's DQN if installed.

    Same network (NatureCNN; features and scalars into one linear layer after a 256 hidden layer),
    batch 32, buffer 10,000, one update per env step, 2 threads. Each is timed between episode ends
    once learning has started (start-up, warm-up and final evaluation left out alike), three times
    in interleaved rounds; the median is the value.
    """
    steps = _WARMUP_STEPS + 30 * max(4, round(seconds))
    runs: dict[tuple[str, str, str], list[float]] = {}
    for _ in range(3):
        for backbone, precision in _variants():
            runs.setdefault(("dqn_btom", backbone, precision), []).append(
                _dqn_btom_rate(backbone, precision, steps)
            )
        sb3 = _sb3_rate(steps)
        if sb3 is not None:
            runs.setdefault(("stable-baselines3", "NatureCNN", "float32"), []).append(sb3)
    if not any(key[0] == "stable-baselines3" for key in runs):
        print(
            "dqn-btom-bench: no stable-baselines3 (pip install -e .[bench]); SB3 line skipped",
            file=sys.stderr,
        )
    common = {"steps_timed": steps - _WARMUP_STEPS - 30, "train_freq": 1, "batch": 32, "threads": 2}
    for (implementation, backbone, precision), rates in runs.items():
        config = {"implementation": implementation, "backbone": backbone, "precision": precision, **common}
        config["runs"] = [round(rate, 2) for rate in rates]
        yield {
            "name": "dqn_train_sps",
            "value": float(np.median(rates)),
            "unit": "env steps/s",
            "config": config,
        }


def _action_space():
    from dqn_btom.envs import ACCEnv

    return ACCEnv().action_space


BENCHMARKS: dict[str, Callable[[float], Iterator[Result]]] = {
    "world": bench_world,
    "acc_env": bench_acc_env,
    "acca_env": bench_acca_env,
    "dqn_update": bench_dqn_update,
    "replay_memory": bench_replay_memory,
    "dqn_training": bench_dqn_training,
    "grid": bench_grid,
}


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(prog="dqn-btom-bench", description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(BENCHMARKS), help="run only these groups")
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per benchmark line")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        parser.exit(2, f"dqn-btom-bench: error: --seconds must be a finite number > 0, got {args.seconds}\n")
    cv2.setNumThreads(1)  # the world's goals are per core; OpenCV's thread pool only adds overhead here
    machine = _machine()
    for group in args.only or sorted(BENCHMARKS):
        for result in BENCHMARKS[group](args.seconds):
            result["config"] = {**result["config"], **machine}
            print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
