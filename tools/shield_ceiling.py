"""Where the learned ACC's shield costs tracking: the same drives through the DQN alone, the shield on
what the ACC perceives, the same shield on the true distance and brake lights (its ceiling: a perfect
perception), and the true-state classical controller. Per lead: collisions, the shield's overrides per
drive and the mean |time gap - set gap| from 10 s on while the ego drives faster than 3 m/s. Prints a
markdown table (docs/notebook/learned_acc.md, "Where the shield's price comes from").

    python tools/shield_ceiling.py runs/reproduce/paper/acc/clear_noon-seed0/checkpoints/best.pt \
        --leads constant stop_and_go --drives 100 --set-gap 1.2 [--steady]
"""

from __future__ import annotations

import argparse
import math
import zlib
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from dqn_btom.envs import ACCEnv
from dqn_btom.envs.acc_policies import LearnedACC
from dqn_btom.pipeline.paper.campaign import drive_config
from dqn_btom.pipeline.safety import (
    ClassicalOnActions,
    DriveRecord,
    ShieldedLearnedACC,
    draw_starts,
    run_drives,
)
from dqn_btom.world import load_lead_profile

SETTLE, MOVING = 10.0, 3.0  # s before the error counts; m/s below which a time gap means little


class Greedy(ShieldedLearnedACC):
    """The Q-network's greedy action, no shield: once per decision period."""

    def __init__(self, agent, config, shield=None):  # noqa: ANN001, ANN204
        super().__init__(agent, config, shield)
        self.period = config.decision_period

    def decide(self, envs, slots, records):  # noqa: ANN001, ANN201  (the Driver protocol)
        answers = self.agent.q_and_aux_many([envs[i].observation() for i in slots])
        return [int(np.argmax(q)) for q, _ in answers]


class OnTruth(ShieldedLearnedACC):
    """The shield fed the true distance and brake lights instead of the ACC's affordances."""

    def decide(self, envs, slots, records):  # noqa: ANN001, ANN201
        answers = self.agent.q_and_aux_many([envs[i].observation() for i in slots])
        actions = []
        for i, (q_values, _) in zip(slots, answers, strict=True):
            w, shielded = envs[i].world, self._shields[i]
            before = shielded.shield.interventions
            truth = (w.distance, bool(w.lead_braking), w.ego_speed, w.time)
            actions.append(shielded.decide_on(q_values, *truth))
            records[i].interventions += shielded.shield.interventions - before
        return actions


def gap_error(records: Sequence[DriveRecord]) -> float:
    errors = [
        abs(row["distance"] / row["ego"] - row["set_gap"])
        for r in records
        for row in r.trace or []
        if row["time"] >= SETTLE and row["ego"] > MOVING
    ]
    return float(np.mean(errors)) if errors else math.nan


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path, help="a learned ACC's best.pt")
    parser.add_argument("--leads", nargs="+", default=["constant", "stop_and_go"])
    parser.add_argument("--drives", type=int, default=100)
    parser.add_argument("--set-gap", type=float, default=None, help="every drive's set gap (default: drawn)")
    parser.add_argument("--steady", action="store_true", help="start every drive at its set gap")
    args = parser.parse_args(argv)
    acc = None
    print("| lead | driver | collisions | overrides / drive | gap error (s) | closest (m) |")
    print("|---|---|---|---|---|---|")
    for lead in args.leads:
        config = drive_config(args.checkpoint, lead)
        if acc is None:
            acc = LearnedACC(str(args.checkpoint), ACCEnv(config))
        agent = acc.agent
        starts = draw_starts(config, load_lead_profile(lead), args.drives, 7 + zlib.crc32(lead.encode()))
        if args.set_gap is not None:
            starts = [replace(s, set_gap=args.set_gap) for s in starts]
        if args.steady:
            starts = [replace(s, gap=s.set_gap) for s in starts]
        drivers = {
            "DQN alone": Greedy(agent, config),
            "shield, perceived": ShieldedLearnedACC.of(acc, config),  # its own perception where trained
            "shield, true state": OnTruth(agent, config),
            "classical": ClassicalOnActions(config),
        }
        for name, driver in drivers.items():
            records = run_drives(config, driver, starts, trace=True)
            print(
                f"| {lead} | {name} | {sum(r.collided for r in records)} / {len(records)} | "
                f"{np.mean([r.interventions for r in records]):.1f} | {gap_error(records):.2f} | "
                f"{min(r.min_distance for r in records):.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
