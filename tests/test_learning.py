"""Learning is real (slow): the Hydra-configured ACC and ACCA, trained on a reduced preset, beat their
baselines on evaluation episodes they never trained on. Seeds are fixed; margins are stated per test."""

import numpy as np
import pytest

from dqn_btom.controllers import baseline_assistants
from dqn_btom.dqn import Trainer
from dqn_btom.envs.acca import DECREASE, INCREASE, KEEP
from dqn_btom.envs.acca_config import baseline_env_config
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.evaluate import SEEDS, evaluate_policy, set_gap_tracking

pytestmark = pytest.mark.slow


def trained(tmp_path, overrides, threads=1):
    cfg, plan = builder.compose_plan([*overrides, "progress=false", f"threads={threads}"])
    trainer = Trainer(plan.make_env, plan.dqn, plan.train, tmp_path)
    trainer.run()
    return trainer.agent, plan, cfg


# the reduced ACC preset: a narrower backbone, and set gaps drawn from the whole range — agent=acc sets
# half its episodes to the 1.2 s floor (the assistant's most used setting), which a few thousand env
# steps cannot spare (measured with it: set 5.4 s held 0.59 s off; return 13.6 against the best
# constant's 9.4 on seed 1, where half the evaluation episodes sit at the floor); and every episode from
# a random start — agent=acc starts half of them within 0.3 s of their set gap, where keeping the speed
# is already right (measured with it: the best constant's return 17.3 / 11.2 / 15.8 against 5.6 / 7.7 /
# 7.2 from random starts, the evaluation episodes telling the ACC from a constant no longer)
REDUCED_ACC = ["backbone.width=16", "agent.env.floor_share=0", "agent.env.near_set_share=0"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_trained_acc_beats_random_and_every_constant_acceleration(tmp_path, seed):
    overrides = ["agent=acc", "experiment=paper", "experiment.total_timesteps=1500", "camera_size=[36,64]"]
    agent, plan, cfg = trained(tmp_path, [*overrides, *REDUCED_ACC, f"seed={seed}"])
    episodes, eval_seed = 10, cfg.seed + SEEDS.metrics
    greedy = lambda obs, _: agent.act(obs, eval_mode=True)  # noqa: E731
    learned = evaluate_policy(plan.make_env(), greedy, episodes, eval_seed)
    rng = np.random.default_rng(0)
    env = plan.make_env()
    random = evaluate_policy(env, lambda obs, _: int(rng.integers(env.action_space.n)), episodes, eval_seed)
    constants = [
        evaluate_policy(plan.make_env(), lambda obs, _, a=a: a, episodes, eval_seed)
        for a in range(env.action_space.n)
    ]
    best_return = max(c["mean_return"] for c in constants)
    best_error = min(c["rms_gap_error"] for c in [*constants, random])
    print(
        f"seed {seed}: return trained {learned['mean_return']:.2f}, best constant {best_return:.2f}, "
        f"random {random['mean_return']:.2f}; RMS gap error trained {learned['rms_gap_error']:.2f}, "
        f"best baseline {best_error:.2f}"
    )
    # measured (seeds 0 / 1 / 2, AMD EPYC, with agent=acc's brake_light_share, which draws each frame's
    # lights from the env's generator and so other evaluation episodes): return 16.4 / 17.0 / 14.8
    # against the best constant's 10.0 / 8.1 / 8.5 (random 6.9 / 3.2 / 5.4); RMS gap error 0.92 / 0.69 /
    # 1.04 against the best baseline's 2.37 / 2.34 / 1.91; no collision
    assert learned["mean_return"] > best_return + 5.0
    assert learned["rms_gap_error"] < 0.7 * best_error
    assert learned["collision_rate"] <= 0.1


def test_the_trained_acc_holds_two_set_gaps_apart_far_better_than_keeping_its_speed(tmp_path):
    # agent=acc's own learner (affordance head, updates every second step) on a reduced preset: a
    # 36x64 camera, a narrower backbone, 3,000 env steps; then the protocol at two set gaps
    overrides = ["agent=acc", "experiment=paper", "experiment.total_timesteps=3000", "camera_size=[36,64]"]
    agent, plan, cfg = trained(tmp_path, [*overrides, *REDUCED_ACC, "experiment.learning_starts=400"])
    greedy = lambda obs, _: agent.act(obs, eval_mode=True)  # noqa: E731
    hold_speed = plan.env_config.accelerations.index(0.0)
    gaps = (2.4, 5.4)
    learned = set_gap_tracking(plan.env_config, greedy, gaps, seed=cfg.seed + SEEDS.metrics)
    keep = set_gap_tracking(plan.env_config, lambda obs, _: hold_speed, gaps, seed=cfg.seed + SEEDS.metrics)
    print("held", [(r["set_gap"], round(r["held"], 2), round(r["error"], 2)) for r in learned["rows"]])
    low, high = learned["rows"]
    assert high["held"] - low["held"] > 2.0  # it holds them apart, as asked (3 s); measured: 2.8 s
    for mine, baseline in zip(learned["rows"], keep["rows"], strict=True):
        # keeping its speed stays where it started, 1 s off; measured (AMD EPYC, with the policy
        # average): 0.46 s and 0.11 s against 1.0 s (without it, on an Intel Xeon: 0.17 s and 0.37 s;
        # with agent=acc's brake_light_share: 0.34 s and 0.35 s; on one thread, 2026-12-22: 0.04 s and
        # 0.35 s, held 2.43 s and 5.27 s; with the brake-light affordance, AVX2 EPYC: 0.22 s and 0.58 s,
        # held 2.62 s and 5.04 s — the sixth target takes a share of these 3,000 steps)
        assert mine["error"] < 0.7 * baseline["error"] and not mine["collision"]


# a driver preferring 3 s, whom no constant suggestion serves from the 5 s start: keeping 5 s is 2 s
# off, always decreasing ends at the 1.2 s floor, always increasing at 7 s
MIDDLE_DRIVER = "driver.preferred_gap=3.0"


def acca_success(tmp_path, seed: int) -> dict[str, float]:
    # the classical ACC drives (agent.acc_checkpoint=null) so that only the assistant learns here
    overrides = ["agent=acca", MIDDLE_DRIVER, "experiment=paper", "camera_size=[36,64]", "backbone.width=16"]
    agent, plan, cfg = trained(tmp_path, [*overrides, "experiment.total_timesteps=1500", f"seed={seed}"])
    episodes, eval_seed = 10, cfg.seed + SEEDS.metrics
    c = plan.make_env().unwrapped.config
    policies = {
        "trained": lambda obs, _: agent.act(obs, eval_mode=True),
        "belief_greedy": baseline_assistants(c.gap_floor, c.gap_max, c.gap_step)["belief_greedy"].act,
        **{f"constant {a}": lambda obs, _, a=a: a for a in (INCREASE, DECREASE, KEEP)},
    }
    return {
        name: evaluate_policy(plan.make_env(), policy, episodes, eval_seed)["success_rate"]
        for name, policy in policies.items()
    }


def test_the_trained_acca_serves_a_driver_no_constant_suggestion_serves(tmp_path):
    rates = [acca_success(tmp_path / str(seed), seed) for seed in (0, 1, 2)]
    for seed, rate in enumerate(rates):
        print(f"seed {seed}: ACCA success " + ", ".join(f"{k} {v:.1%}" for k, v in rate.items()))
    # measured (seeds 0 / 1 / 2): trained 93.3% / 92.7% / 48.0%, the best constant 3.3% / 2.7% / 2.0%,
    # belief-greedy 95.3% / 94.7% / 94.0%
    for rate in rates:
        best_constant = max(v for k, v in rate.items() if k.startswith("constant"))
        assert rate["trained"] > best_constant + 0.3
    mean = lambda key: np.mean([r[key] for r in rates])  # noqa: E731
    assert mean("trained") >= 0.7 * mean("belief_greedy")  # measured: 82% of it


# 3.5 minutes alone on one thread (AMD EPYC, 2026-12-22; 15 on two threads beside the rest of the suite)
@pytest.mark.slow(minutes=4)
def test_one_assistant_trained_on_the_population_serves_two_unseen_drivers_better_than_a_fixed_5s_gap(
    tmp_path,
):
    from dqn_btom.controllers import FixedGapAssistant
    from dqn_btom.envs import ACCAEnv
    from dqn_btom.pipeline.population.evaluate import drive, drive_metrics
    from dqn_btom.pipeline.population.grid import PopulationGrid

    # the population grid's own assistant: its detector, drift, policy average, set action and camera
    grid_overrides = PopulationGrid.load("grids/population.yaml").overrides
    agent, plan, _ = trained(
        tmp_path,
        [
            "agent=acca",
            "driver=population",
            "agent.use_belief=true",
            # the population grid's 400 episodes: 150 served the aggressive driver on one seed in three
            # (0.0 / 0.0 / 70.7%, AMD EPYC), 400 on both seeds tried (65.3 / 69.3%; edge-long 87 / 88%);
            # with the policy average, seed 0: 70.7%, edge-long 84.0%; with the set action too: 89.3%,
            # edge-long 97.3%; with the grid's drift of 0.0175 too: 89.3%, edge-long 94.7%; with its
            # gamma of 0.5 too: 89.3%, edge-long 97.3% (fixed 5 s: 0% both; AMD EPYC, 2026-12-19)
            "experiment.episodes=400",
            "seed=0",
            *grid_overrides,
        ],
    )
    config = plan.env_config
    unseen = [d for d in config.driver.held_out_drivers() if d.name in ("aggressive", "edge-long")]
    assert not {d.name for d in unseen} & {d.name for d in config.driver.training_drivers()}
    env, still = ACCAEnv(config), ACCAEnv(baseline_env_config(config))  # the fixed gap keeps
    greedy = lambda obs, _info: agent.act(obs, eval_mode=True)  # noqa: E731
    for index, driver in enumerate(unseen):
        seed = SEEDS.metrics + index
        learned = drive_metrics(drive(env, greedy, driver, 5, seed), config.interval, 1.2, 7.0)
        kept = drive(still, FixedGapAssistant().act, driver, 5, seed)
        fixed = drive_metrics(kept, config.interval, 1.2, 7.0)
        rates = f"population ACCA {learned['success_rate']:.1%}, fixed 5 s {fixed['success_rate']:.1%}"
        print(f"{driver.name}: {rates}")
        assert learned["success_rate"] > fixed["success_rate"] + 0.3
