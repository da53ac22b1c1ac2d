"""``dqn-btom-bench``: speed and memory benchmarks, one JSON line each (name, value, unit, config).

Benchmarks measure; tests never assert wall-clock thresholds. The README's performance table records
these lines with the machine they ran on.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import cv2

Result = dict[str, Any]


def _machine() -> dict[str, Any]:
    return {"machine": platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version()}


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
    import numpy as np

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


def bench_acc_env(seconds: float) -> Iterator[Result]:
    """ACC env steps with the observation built (random actions; 20 physics steps and one render each)."""
    from dqn_btom.envs import ACCEnv

    for weather in ("clear_noon", "wet_sunset"):
        env = ACCEnv({"world": {"weather": weather}})
        env.reset(seed=0)
        env.action_space.seed(0)

        def once(env: ACCEnv = env) -> None:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()

        config = {
            "weather": weather,
            "size": "72x128",
            "decision_period_s": env.config.decision_period,
            "threads": 1,
        }
        yield {"name": "acc_env_step", "value": _rate(once, seconds), "unit": "steps/s", "config": config}


BENCHMARKS: dict[str, Callable[[float], Iterator[Result]]] = {
    "world": bench_world,
    "acc_env": bench_acc_env,
}


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="dqn-btom-bench", description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(BENCHMARKS), help="run only these groups")
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per benchmark line")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.exit(2, "dqn-btom-bench: error: --seconds must be positive\n")
    cv2.setNumThreads(1)  # the world's goals are per core; OpenCV's thread pool only adds overhead here
    machine = _machine()
    for group in args.only or sorted(BENCHMARKS):
        for result in BENCHMARKS[group](args.seconds):
            result["config"] = {**result["config"], **machine}
            print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
