"""Learning is real (slow): the Hydra-configured ACC and ACCA, trained on a reduced preset, beat their
baselines on evaluation episodes they never trained on. Seeds are fixed; margins are stated per test."""

import numpy as np
import pytest

from dqn_btom import config as schema
from dqn_btom.controllers import FixedGapAssistant
from dqn_btom.dqn import Trainer
from dqn_btom.evaluate import EVAL_SEED_OFFSET, evaluate_policy, set_gap_tracking

pytestmark = pytest.mark.slow


def trained(tmp_path, overrides):
    cfg, plan = schema.compose_plan([*overrides, "progress=false", "threads=2"])
    trainer = Trainer(plan.make_env, plan.dqn, plan.train, tmp_path)
    trainer.run()
    return trainer.agent, plan, cfg


def test_the_trained_acc_beats_a_random_policy(tmp_path):
    overrides = ["agent=acc", "experiment=paper", "experiment.total_timesteps=1500", "camera_size=[36,64]"]
    agent, plan, cfg = trained(tmp_path, [*overrides, "backbone.width=16", "seed=0"])
    episodes, seed = 20, cfg.seed + EVAL_SEED_OFFSET
    learned = evaluate_policy(plan.make_env(), lambda obs, _: agent.act(obs, eval_mode=True), episodes, seed)
    rng = np.random.default_rng(0)
    env = plan.make_env()
    random = evaluate_policy(env, lambda obs, _: int(rng.integers(env.action_space.n)), episodes, seed)
    print(f"ACC mean return: trained {learned['mean_return']:.3f}, random {random['mean_return']:.3f}")
    # measured: trained 5.08, random 2.56; the margin asks for 40% of that gap
    assert learned["mean_return"] > random["mean_return"] + 1.0
    assert learned["collision_rate"] < random["collision_rate"]


def test_the_trained_acc_holds_two_set_gaps_apart_far_better_than_keeping_its_speed(tmp_path):
    # agent=acc's own learner (affordance head, updates every second step) on a reduced preset: a
    # 36x64 camera, a narrower backbone, 3,000 env steps; then the protocol at two set gaps
    overrides = ["agent=acc", "experiment=paper", "experiment.total_timesteps=3000", "camera_size=[36,64]"]
    agent, plan, cfg = trained(tmp_path, [*overrides, "backbone.width=16", "experiment.learning_starts=400"])
    greedy = lambda obs, _: agent.act(obs, eval_mode=True)  # noqa: E731
    hold_speed = plan.env_config.accelerations.index(0.0)
    gaps = (2.4, 5.4)
    learned = set_gap_tracking(plan.env_config, greedy, gaps, seed=cfg.seed + EVAL_SEED_OFFSET)
    keep = set_gap_tracking(
        plan.env_config, lambda obs, _: hold_speed, gaps, seed=cfg.seed + EVAL_SEED_OFFSET
    )
    print("held", [(r["set_gap"], round(r["held"], 2), round(r["error"], 2)) for r in learned["rows"]])
    low, high = learned["rows"]
    assert high["held"] - low["held"] > 2.0  # it holds them apart, as asked (3 s); measured: 3.2 s
    for mine, baseline in zip(learned["rows"], keep["rows"], strict=True):
        # keeping its speed stays where it started, 1 s off; measured: 0.17 s and 0.37 s against 1.0 s
        assert mine["error"] < 0.5 * baseline["error"] and not mine["collision"]


def test_the_trained_acca_beats_the_fixed_gap_for_the_aggressive_driver(tmp_path):
    # the classical ACC drives (agent.acc_checkpoint=null) so that only the assistant learns here
    overrides = [
        "agent=acca",
        "driver=aggressive",
        "experiment=paper",
        "camera_size=[36,64]",
        "backbone.width=16",
    ]
    agent, plan, cfg = trained(tmp_path, [*overrides, "experiment.total_timesteps=600", "seed=0"])
    episodes, seed = 10, cfg.seed + EVAL_SEED_OFFSET
    learned = evaluate_policy(plan.make_env(), lambda obs, _: agent.act(obs, eval_mode=True), episodes, seed)
    fixed = evaluate_policy(plan.make_env(), FixedGapAssistant().act, episodes, seed)
    print(f"ACCA success rate: trained {learned['success_rate']:.1%}, fixed 5 s {fixed['success_rate']:.1%}")
    # measured: trained 78.7%, fixed 5 s 0.0% (the aggressive driver wants 0.9 s)
    assert learned["success_rate"] > fixed["success_rate"] + 0.5
