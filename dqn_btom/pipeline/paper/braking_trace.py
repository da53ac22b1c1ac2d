"""``braking_trace.png``: one drive of the grid's learned ACC behind ``follow_leading_vehicle`` (the lead
stops at 18 s), the DQN alone beside the DQN through its safety shield (dqn_btom/envs/acc_shield.py), from
the same start: distance, speeds, and the distance the ACC perceives. What the braking-lead rows of
``acc_tracking.md`` count, seen."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from dqn_btom.dqn import checkpoint
from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc_policies import LearnedACC, ShieldedACC
from dqn_btom.envs.shield_perception import seen_in
from dqn_btom.pipeline.evaluate import protocol_config
from dqn_btom.pipeline.paper.grid import Grid, acc_dir

LEAD, SET_GAP, DURATION = "follow_leading_vehicle", 1.5, 30.0


def drive(best: Path, shielded: bool, seed: int = 0) -> dict[str, list[float]]:
    """A 30 s drive at a 1.5 s set gap, starting in steady following at it; one row per decision."""
    trained = ACCConfig.from_mapping(checkpoint.load(best, required=("agent",))["env_config"])
    config = protocol_config(
        trained,
        world=replace(trained.world, lead=LEAD),
        set_gap=SET_GAP,
        initial_gap_range=(SET_GAP, SET_GAP),
        time_limit=DURATION,
        max_steps=round(DURATION / trained.decision_period),
    )
    acc = LearnedACC(str(best), ACCEnv(config))
    agent = acc.sees  # the perceived distance is the one the shield reads
    shield = ShieldedACC(agent, config, error=acc.error_bound) if shielded else None
    env = ACCEnv(config if shield is None else shield.env_config(config))  # shielded: a step per check
    obs, info = env.reset(seed=seed)
    trace: dict[str, list[float]] = {k: [] for k in ("time", "distance", "perceived", "ego", "lead")}
    done = False
    while not done:
        _, aux = agent.q_and_aux(seen_in(obs, info))
        row = {
            "time": info["time"],
            "distance": info["distance"],
            "perceived": ShieldedACC.perceived_distance(aux),
        }
        row.update(ego=info["ego_speed"], lead=info["lead_speed"])
        for key, value in row.items():
            trace[key].append(float(value))
        action = agent.act(obs, eval_mode=True) if shield is None else shield(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    trace["collided"] = [float(info["collision"])]
    return trace


def figure(grid: Grid, root: Path, path: Path) -> dict[str, Any]:
    """Per weather, the first seed's ``best.pt``: the DQN alone and shielded. Returns the traces."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seed = grid.seeds[0]
    fig, axes = plt.subplots(2, len(grid.weathers), figsize=(6 * len(grid.weathers), 6.5), squeeze=False)
    traces: dict[str, Any] = {}
    for column, weather in enumerate(grid.weathers):
        best = acc_dir(root, weather, seed) / "checkpoints" / "best.pt"
        top, bottom = axes[0][column], axes[1][column]
        for shielded, color in ((False, "C3"), (True, "C0")):
            t = drive(best, shielded)
            traces[f"{weather}/{'shielded' if shielded else 'dqn_alone'}"] = t
            name = "through the shield" if shielded else "the DQN alone"
            end = " (collided)" if t["collided"][0] else ""
            top.plot(t["time"], t["distance"], color=color, label=f"distance, {name}{end}")
            top.plot(t["time"], t["perceived"], ":", color=color, label=f"perceived, {name}")
            bottom.plot(t["time"], t["ego"], color=color, label=f"ego speed, {name}")
        bottom.plot(t["time"], t["lead"], color="0.4", linewidth=0.8, label="lead speed")
        title = f"{weather.replace('_', ' ')}, seed {seed}"
        top.set(ylabel="distance to the lead (m)", ylim=(0, None), title=title)
        bottom.set(xlabel="time (s)", ylabel="speed (m/s)")
        for ax in (top, bottom):
            ax.axvline(18.0, color="0.7", linewidth=0.8)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    title = f"The learned ACC behind {LEAD} at a {SET_GAP} s set gap (the lead stops at 18 s)"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return traces
