"""``dqn-btom-train`` and ``dqn-btom-eval``: Hydra-configured runs of the ACC, the ACCA or any Gym env.

A run folder (Hydra's output directory; in a sweep, named by the run's overrides) holds
``config.yaml`` (the resolved config and the overrides that made it), ``tensorboard/``,
``checkpoints/`` and ``metrics.json`` (the final greedy evaluation). Everything is validated before
anything is written: a bad key, type, group option or value fails in one line and leaves no folder.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import yaml
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from torch.utils.tensorboard import SummaryWriter

from dqn_btom.dqn import DQNAgent, Trainer, checkpoint
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline import fingerprint, launch, machine, perception, runs
from dqn_btom.pipeline.cli import config_dirs, one_line, task_overrides, validate, with_config_dirs
from dqn_btom.pipeline.evaluate import SEEDS, Policy, evaluate_policy
from dqn_btom.pipeline.progress import FINISHED
from dqn_btom.pipeline.tasks import Task

_GROUPS = ("agent", "weather", "lead", "driver", "backbone", "experiment")


# ------------------------------------------------------------------------------ validation first
def _json(metrics: dict[str, Any]) -> str:
    """Strict JSON: undefined values (no successful interval, say) become null, not NaN."""
    return json.dumps(runs.finite(metrics), indent=2)


# ------------------------------------------------------------------------------ training
def _run_dir() -> Path:
    return Path(HydraConfig.get().runtime.output_dir)


def _choices() -> dict[str, str]:
    return dict(HydraConfig.get().runtime.choices)


def _save_config(resolved: dict[str, Any], key: str, inputs: dict[str, str], run_dir: Path) -> None:
    overrides = list(HydraConfig.get().overrides.task)
    choices = {k: v for k, v in _choices().items() if k in _GROUPS}
    record = {"key": key, "inputs": inputs, "overrides": overrides, "choices": choices, "config": resolved,
              "trained_on": machine.trained_on()}  # fmt: skip
    runs.write_atomic(run_dir / "config.yaml", yaml.safe_dump(record, sort_keys=False))


class EpisodeCharts:
    """Per-episode TensorBoard charts of a task (its evaluation's own metrics, computed on the training
    episode), plus a camera frame every few episodes."""

    def __init__(self, task: Task, frame_every: int) -> None:
        self.task, self.frame_every = task, frame_every
        self.episodes, self.steps = 0, []

    def on_step(self, info: dict[str, Any]) -> None:
        self.steps.append(info)

    def on_episode(self, info: dict[str, Any], writer: SummaryWriter, step: int, env: Any) -> None:
        self.episodes += 1
        base = env.unwrapped
        for key, value in self.task.charts(self.steps, info, base).items():
            writer.add_scalar(key, value, step)
        if self.task.camera and self.episodes % self.frame_every == 1:
            frame = base.world.render()  # a fresh frame from the state: no env randomness used
            writer.add_image("camera/frame", frame, step, dataformats="HWC")
        self.steps = []


def _label(run_dir: Path) -> str:
    """The run folder as a person finds it: relative to where the command ran, if it lies there."""
    try:
        return str(run_dir.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(run_dir)


def _train(cfg: DictConfig) -> dict[str, Any]:
    started = time.perf_counter()
    launch.follow_grid()
    run_dir = _run_dir()
    plan = builder.build_plan(cfg, _choices())
    resolved = builder.resolved(cfg)
    inputs = runs.inputs_of(resolved)
    key = runs.run_key(resolved, inputs)
    state = runs.state_of(run_dir, key)
    if cfg.reuse and state is runs.RunState.FINISHED:
        print(f"run {_label(run_dir)} reused", flush=True)  # finished with this config
        note = fingerprint.elsewhere(yaml.safe_load((run_dir / "config.yaml").read_text()))
        if note:
            print(note, flush=True)
        return json.loads((run_dir / "metrics.json").read_text())
    resume = cfg.resume or (cfg.reuse and state is runs.RunState.PARTIAL)
    if not resume:
        runs.clear(run_dir)  # a fresh run: no stale curves or checkpoints of an earlier one
    run_dir.mkdir(parents=True, exist_ok=True)
    _save_config(resolved, key, inputs, run_dir)
    launch.record_job(run_dir)
    charts = EpisodeCharts(plan.task, plan.frame_every)
    score = None
    if plan.task.best_score is not None:
        score = lambda agent: plan.task.best_score(plan.env_config, _greedy(agent))  # noqa: E731
    trainer = Trainer(
        plan.make_env,
        plan.dqn,
        plan.train,
        run_dir,
        on_step=charts.on_step,
        on_episode=charts.on_episode,
        score=score,
    )
    summary = trainer.run(resume=resume)
    checkpoints = run_dir / "checkpoints"
    if plan.perception is not None:  # the shield's own, beside the weights (dqn_btom/pipeline/perception.py)
        perception.ensure(plan.env_config, plan.perception, cfg.seed + SEEDS.perception, checkpoints)
    best = checkpoint.load(checkpoints / "best.pt", required=("agent",))
    trainer.agent.load_policy(best["agent"])  # what the ACCA and dqn-btom-eval use
    seed = cfg.seed + SEEDS.metrics
    metrics = _evaluate(trainer.agent, plan, cfg.experiment.eval_episodes, seed, checkpoints)
    metrics.update({"global_step": summary["global_step"], "episodes_trained": summary["episodes"]})
    runs.write_atomic(run_dir / "metrics.json", _json(metrics))
    wall = time.perf_counter() - started
    print(f"run {_label(run_dir)}{FINISHED}{wall:.0f} s: {plan.task.headline(metrics)}", flush=True)
    with SummaryWriter(str(run_dir / "tensorboard")) as writer:
        hparams = {
            "agent": plan.agent,
            "seed": cfg.seed,
            **{k: v for k, v in _choices().items() if k in _GROUPS},
        }
        scalars = {
            f"final/{k}": v for k, v in metrics.items() if isinstance(v, (int, float)) and np.isfinite(v)
        }
        writer.add_hparams(hparams, scalars, run_name="hparams")
    return metrics


def _greedy(agent: DQNAgent) -> Policy:
    return lambda obs, _info: agent.act(obs, eval_mode=True)


def _evaluate(
    agent: DQNAgent, plan: builder.Plan, episodes: int, seed: int, checkpoints: Path
) -> dict[str, Any]:
    """The env's greedy metrics, and what the task's evaluation adds (for the ACC: stepped set gaps
    behind the paper's lead, braking leads; through the shield reading the perception in
    ``checkpoints``)."""
    metrics = evaluate_policy(plan.make_env(), _greedy(agent), episodes, seed)
    metrics.update(plan.task.evaluate_more(plan.env_config, agent, episodes, seed, checkpoints))
    return metrics


@hydra.main(config_path="pkg://dqn_btom.conf", config_name="config", version_base="1.3")
def _train_main(cfg: DictConfig) -> None:
    _train(cfg)


def main() -> None:
    """``dqn-btom-train``: validate every run the command asks for, then let Hydra launch them."""
    validate(sys.argv[1:], "dqn-btom-train")
    _train_main()


# ------------------------------------------------------------------------------ evaluation
def load_agent(path: Path, plan: builder.Plan) -> DQNAgent:
    """The greedy agent of a checkpoint, for the env of ``plan`` (RuntimeError where it does not fit)."""
    state = checkpoint.load(path, required=("agent",))
    env = plan.make_env()
    aux_outputs = int(state["agent"].get("aux_outputs", 0))
    agent = DQNAgent(
        env.observation_space, env.action_space, plan.dqn, total_timesteps=1, aux_outputs=aux_outputs
    )
    agent.load_policy(state["agent"])
    return agent


def evaluate_checkpoint(argv: Sequence[str]) -> tuple[Path, dict[str, Any]]:
    """Evaluate ``checkpoint=PATH`` on its run's config plus the overrides in ``argv`` (``--config-dir``
    adds the user's own groups, as for ``dqn-btom-train``); returns (folder, metrics). The folder, beside
    the run's, is named by every override that changes the result, ``episodes`` included."""
    search = with_config_dirs([], config_dirs(argv))
    given = [*task_overrides(argv), *search]
    cfg = builder.compose_config(given)
    if cfg.checkpoint is None:
        raise ValueError("checkpoint=PATH is required")
    path = Path(cfg.checkpoint)
    recorded = runs.checkpoint_record(path, "dqn-btom-eval")["overrides"]
    mine = [o for o in given if not o.startswith(("checkpoint=", "episodes="))]
    _, plan = builder.compose_plan([*recorded, *mine])
    named = [o for o in mine if not o.startswith("hydra.")]  # where presets are found changes nothing
    try:
        agent = load_agent(path, plan)
    except RuntimeError:
        raise ValueError(f"checkpoint {path} does not fit the env of its run config with {named}") from None
    metrics = _evaluate(agent, plan, cfg.episodes, cfg.seed + SEEDS.reevaluation, path.parent)
    metrics.update({"checkpoint": str(path), "overrides": named, "episodes": cfg.episodes})
    out = path.parent.parent / ("eval-" + "_".join([*named, f"episodes={cfg.episodes}"]).replace("/", "-"))
    out.mkdir(parents=True, exist_ok=True)
    runs.write_atomic(out / "metrics.json", _json(metrics))
    return out, metrics


def eval_main() -> None:
    """``dqn-btom-eval checkpoint=PATH episodes=N [overrides]``: greedy evaluation into metrics.json."""
    try:
        out, metrics = evaluate_checkpoint(sys.argv[1:])
    except Exception as error:  # noqa: BLE001  (one line, exit 2)
        print(f"dqn-btom-eval: error: {one_line(error)}", file=sys.stderr)
        raise SystemExit(2) from None
    print(_json({"out": str(out), **metrics}))


if __name__ == "__main__":
    main()
