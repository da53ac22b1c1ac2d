"""The training loop: act, store, learn, log to TensorBoard, evaluate, checkpoint, resume.

Checkpoints are written at episode ends (the first after every ``checkpoint_interval`` steps), holding
the agent, the replay buffer, the env's random generator and every counter, so a killed run resumed
from its last checkpoint continues exactly as if it had never stopped. The last checkpoint of a
finished run is written where the run stopped, possibly mid-episode; resuming it with a larger
``total_timesteps`` starts a fresh episode there.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from dqn_btom import presets
from dqn_btom.dqn import checkpoint, goals
from dqn_btom.dqn.agent import DQNAgent
from dqn_btom.dqn.config import DQNConfig
from dqn_btom.dqn.replay import ReplayBuffer
from dqn_btom.dqn.threads import use_threads

LAST = "last.pt"
BEST = "best.pt"


# seeds are offset by at most SEEDS' largest (pipeline/evaluate.py) and must stay what NumPy, Gymnasium and
# torch all accept
SEED_LIMIT = 2**31


@dataclass(frozen=True)
class TrainConfig:
    """How long to train and how to watch it. Intervals count env steps."""

    total_timesteps: int = 100_000
    seed: int = 0
    threads: int = 2
    frame_stack: int = 1  # how many frames the env stacks into its image (the buffer rebuilds them)
    eval_interval: int = 0  # 0: evaluate only at the end
    eval_episodes: int = 10
    eval_seed_offset: int = 10_000  # evaluations run from seed + this: episodes never trained on
    # False: no evaluation at the end (the caller evaluates the final weights itself); with no evaluation
    # at all, best.pt holds the final weights, the only candidate
    final_evaluation: bool = True
    stop_at_return: float | None = None  # end early once an evaluation's mean return reaches this
    checkpoint_interval: int = 10_000
    save_replay: bool = True
    log_interval: int = 100
    progress: bool = False

    def __post_init__(self) -> None:
        presets.require_finite(self, "train")
        for key in (
            "total_timesteps",
            "threads",
            "frame_stack",
            "eval_episodes",
            "checkpoint_interval",
            "log_interval",
        ):
            if getattr(self, key) < 1:
                raise ValueError(f"train.{key} must be >= 1, got {getattr(self, key)}")
        if self.eval_interval < 0:
            raise ValueError(f"train.eval_interval must be >= 0, got {self.eval_interval}")
        if not 0 <= self.seed < SEED_LIMIT:
            raise ValueError(f"train.seed must be an integer in [0, {SEED_LIMIT}), got {self.seed}")


def rollout(
    env: gym.Env,
    act: Callable[[Any, dict[str, Any]], int],
    episodes: int,
    seed: int,
    on_step: Callable[[dict[str, Any]], None] | None = None,
) -> list[float]:
    """The one greedy-evaluation loop: ``episodes`` returns of ``act(obs, info)``. Only the first reset
    is seeded: the episodes after it continue one run (an env whose state persists across episodes is
    evaluated the way it is used). ``on_step`` sees every step's info."""
    returns = []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed) if episode == 0 else env.reset()
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(act(obs, info))
            total += float(reward)
            done = terminated or truncated
            if on_step is not None:
                on_step(info)
        returns.append(total)
    return returns


def evaluate(env: gym.Env, agent: DQNAgent, episodes: int, seed: int) -> list[float]:
    """Greedy returns of ``agent`` over ``episodes`` episodes (:func:`rollout`)."""
    return rollout(env, lambda obs, _info: agent.act(obs, eval_mode=True), episodes, seed)


class Trainer:
    """Owns the env, the agent, the buffer and the run folder of one training run."""

    def __init__(
        self,
        make_env: Callable[[], gym.Env],
        dqn: DQNConfig,
        config: TrainConfig,
        run_dir: str | Path,
        on_step: Callable[[dict[str, Any]], None] | None = None,
        on_episode: Callable[[dict[str, Any], SummaryWriter, int, gym.Env], None] | None = None,
        score: Callable[[DQNAgent], float] | None = None,
    ) -> None:
        self.dqn, self.config, self.run_dir = dqn, config, Path(run_dir)
        self.score = score  # what "best" means at each evaluation (higher is better); default: mean return
        use_threads(config.threads)
        self.env = make_env()
        self.eval_env = make_env()
        self.relabel = goals.relabelling(self.env, dqn.relabel_fraction, dqn.relabel_future)
        extras = goals.replay_extras(self.env, dqn.aux_weight, dqn.relabel_fraction, config.seed)
        self.agent = DQNAgent(
            self.env.observation_space,
            self.env.action_space,
            dqn,
            config.total_timesteps,
            config.seed,
            aux_outputs=extras.get("aux_targets", 0),
        )
        self.buffer = ReplayBuffer(
            dqn.buffer_size,
            self.env.observation_space,
            frame_stack=config.frame_stack,
            n_step=dqn.n_step,
            gamma=dqn.gamma,
            seed=config.seed,
            extras=extras,
        )
        self.on_step = on_step  # called with every step's info
        self.on_episode = on_episode  # called at every episode end: (last info, writer, step, env)
        self.global_step = 0
        self.episodes = 0
        self.evaluations: list[dict[str, float]] = []
        self.checkpoint_dir = self.run_dir / "checkpoints"

    # ------------------------------------------------------------------------------ extras
    def _step_extras(self, info: dict[str, Any]) -> dict[str, Any]:
        return {k: info[k] for k in self.buffer.extra_keys}

    # ------------------------------------------------------------------------------ state
    def _state(self) -> dict[str, Any]:
        env = self.env.unwrapped
        return {
            "agent": self.agent.state_dict(),
            "replay": self.buffer.state_dict() if self.config.save_replay else None,
            "env_rng": env.np_random.bit_generator.state,
            # an env that carries state across episodes (the ACCA's set gap and belief) hands it over
            "env_state": env.state_dict() if hasattr(env, "state_dict") else None,
            "torch_rng": torch.get_rng_state(),
            "global_step": self.global_step,
            "episodes": self.episodes,
            "evaluations": self.evaluations,
            "train_config": asdict(self.config),
            "env_config": self._env_config(),
        }

    def _env_config(self) -> dict[str, Any] | None:
        """The env's own config (a dataclass), so a checkpoint says what it was trained on."""
        config = getattr(self.env.unwrapped, "config", None)
        return asdict(config) if dataclasses.is_dataclass(config) else None

    def save(self) -> None:
        checkpoint.save(self.checkpoint_dir / LAST, self._state())

    def restore(self) -> bool:
        """Continue from ``checkpoints/last.pt`` if there is one; False when starting afresh."""
        path = self.checkpoint_dir / LAST
        if not path.exists():
            return False
        state = checkpoint.load(path, required=("agent", "env_rng", "global_step", "episodes"))
        free = ("total_timesteps", "progress", "final_evaluation")  # may change on a resume
        defaults = asdict(TrainConfig())  # keys added since the checkpoint was written: their defaults
        saved = {k: v for k, v in {**defaults, **state["train_config"]}.items() if k not in free}
        current = {k: v for k, v in asdict(self.config).items() if k not in free}
        if saved != current:
            changed = sorted(k for k in current if saved.get(k) != current[k])
            raise ValueError(
                f"checkpoint {path} was made with a different train config (differs in: {', '.join(changed)})"
            )
        if state["replay"] is None:
            raise ValueError(
                f"checkpoint {path} holds no replay buffer (save_replay=false): it cannot resume exactly"
            )
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["replay"])
        self.env.reset(seed=self.config.seed)  # creates the env's generator, then set it as it was
        self.env.unwrapped.np_random.bit_generator.state = state["env_rng"]
        if state.get("env_state") is not None:
            self.env.unwrapped.load_state_dict(state["env_state"])
        torch.set_rng_state(state["torch_rng"])
        self.global_step, self.episodes = int(state["global_step"]), int(state["episodes"])
        self.evaluations = list(state["evaluations"])
        return True

    # ------------------------------------------------------------------------------ the loop
    def run(self, resume: bool = False) -> dict[str, Any]:
        c = self.config
        resumed = resume and self.restore()
        if resumed and self.global_step >= c.total_timesteps and (self.evaluations or not c.final_evaluation):
            return self._summary(0.0)  # nothing left to do: the run had finished
        writer = SummaryWriter(
            str(self.run_dir / "tensorboard"), purge_step=self.global_step + 1 if resumed else None
        )
        obs, info = self.env.reset() if resumed else self.env.reset(seed=c.seed)
        self.buffer.start_episode(obs, self._step_extras(info))
        episode_return, episode_length = 0.0, 0
        next_checkpoint = (self.global_step // c.checkpoint_interval + 1) * c.checkpoint_interval
        next_eval = (self.global_step // c.eval_interval + 1) * c.eval_interval if c.eval_interval else None
        start_step, start_time = self.global_step, time.perf_counter()
        stop = False
        bar = tqdm(
            total=c.total_timesteps,
            initial=self.global_step,
            disable=not (c.progress and sys.stdout.isatty()),
        )
        while self.global_step < c.total_timesteps and not stop:
            action = self.agent.act(obs)
            next_obs, reward, terminated, truncated, info = self.env.step(action)
            self.global_step += 1
            bar.update(1)
            self.buffer.add(action, float(reward), next_obs, terminated, self._step_extras(info))
            episode_return += float(reward)
            episode_length += 1
            if self.on_step is not None:
                self.on_step(info)
            self._learn(writer)
            if not (terminated or truncated):
                obs = next_obs
                continue
            self.episodes += 1
            sps = (self.global_step - start_step) / max(time.perf_counter() - start_time, 1e-9)
            charts = {"episodic_return": episode_return, "episodic_length": episode_length, "SPS": sps}
            for key, value in {**charts, "epsilon": self.agent.epsilon}.items():
                writer.add_scalar(f"charts/{key}", value, self.global_step)
            if self.on_episode is not None:
                self.on_episode(info, writer, self.global_step, self.env)
            if next_eval is not None and self.global_step >= next_eval:
                next_eval = (self.global_step // c.eval_interval + 1) * c.eval_interval
                stop = self._evaluate(writer)
            if self.global_step >= next_checkpoint or stop:
                next_checkpoint = (self.global_step // c.checkpoint_interval + 1) * c.checkpoint_interval
                self.save()
            obs, info = self.env.reset()
            self.buffer.start_episode(obs, self._step_extras(info))
            episode_return, episode_length = 0.0, 0
        bar.close()
        evaluated_here = bool(self.evaluations) and self.evaluations[-1]["step"] == self.global_step
        if not stop and c.final_evaluation and not evaluated_here:  # the same weights are not scored twice
            self._evaluate(writer)
        if not self.evaluations:
            self._save_best()
        self.save()
        writer.close()
        return self._summary(time.perf_counter() - start_time)

    def _learn(self, writer: SummaryWriter) -> None:
        """The updates due at this env step (eq. 2), their losses logged every ``log_interval`` steps."""
        c, d = self.config, self.dqn
        if self.global_step <= d.learning_starts or self.global_step % d.train_freq != 0:
            return
        for _ in range(d.gradient_steps):
            metrics = self.agent.update(self.buffer.sample(d.batch_size, self.relabel))
        if self.global_step % c.log_interval < d.train_freq:
            for key, value in metrics.items():
                writer.add_scalar(key, value, self.global_step)

    def _evaluate(self, writer: SummaryWriter) -> bool:
        """Greedy evaluation on the eval env; keeps the best weights. True when the goal is reached."""
        c = self.config
        returns = evaluate(self.eval_env, self.agent, c.eval_episodes, c.seed + c.eval_seed_offset)
        mean = float(np.mean(returns))
        score = mean if self.score is None else float(self.score(self.agent))
        # a run resumed from before scores were recorded scored by its mean return
        best = max((e.get("score", e["mean_return"]) for e in self.evaluations), default=-np.inf)
        self.evaluations.append(
            {
                "step": self.global_step,
                "mean_return": mean,
                "std_return": float(np.std(returns)),
                "score": score,
            }
        )
        writer.add_scalar("eval/mean_return", mean, self.global_step)
        if self.score is not None:
            writer.add_scalar("eval/score", score, self.global_step)
        if score > best or not self.evaluations[:-1]:  # the first evaluation always writes best.pt
            self._save_best()
        goal = self.config.stop_at_return
        return goal is not None and mean >= goal

    def _save_best(self) -> None:
        state = {"agent": self.agent.state_dict(), "global_step": self.global_step}
        checkpoint.save(self.checkpoint_dir / BEST, {**state, "env_config": self._env_config()})

    def _summary(self, wall_time: float) -> dict[str, Any]:
        final = self.evaluations[-1] if self.evaluations else {}  # none: the caller evaluates
        summary = {
            "global_step": self.global_step,
            "episodes": self.episodes,
            "updates": self.agent.updates,
            "eval_mean_return": final.get("mean_return"),
            "eval_std_return": final.get("std_return"),
            "best_eval_return": max((e["mean_return"] for e in self.evaluations), default=None),
            "evaluations": self.evaluations,
            "wall_time_s": wall_time,
        }
        (self.run_dir / "train_summary.json").write_text(json.dumps(summary, indent=2))
        return summary


def train(
    make_env: Callable[[], gym.Env] | str,
    dqn: DQNConfig,
    config: TrainConfig,
    run_dir: str | Path,
    resume: bool = False,
) -> dict[str, Any]:
    """Train a DQN on any Gymnasium env (an id or a factory); returns the run's summary."""
    factory = (lambda: gym.make(make_env)) if isinstance(make_env, str) else make_env
    return Trainer(factory, dqn, config, run_dir).run(resume=resume)
