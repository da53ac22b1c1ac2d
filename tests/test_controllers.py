import math

import numpy as np
import pytest

from dqn_btom import presets
from dqn_btom.controllers import (
    BeliefGreedyAssistant,
    ConstantTimeGapController,
    DiscreteClassicalACC,
    OracleAssistant,
    step_towards,
)
from dqn_btom.envs import ACCEnv
from dqn_btom.envs.acca import DECREASE, INCREASE, KEEP, SET


def run_episode(env: ACCEnv, policy: DiscreteClassicalACC, seed: int) -> tuple[bool, list[float]]:
    obs, info = env.reset(seed=seed)
    errors = []
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        if info["time"] >= 40.0:  # steady following: the last 20 s of a 60 s drive
            errors.append(info["gap"] - info["set_gap"])
        if terminated or truncated:
            return info["collision"], errors


@pytest.mark.parametrize("lead", presets.available("lead"))
def test_classical_acc_never_collides_over_100_episodes(lead):
    env = ACCEnv({"world": {"lead": lead}, "max_steps": 60, "time_limit": 60.0})
    policy = DiscreteClassicalACC(env.config.accelerations)
    collisions = sum(run_episode(env, policy, seed)[0] for seed in range(100))
    assert collisions == 0


def test_classical_acc_tracks_the_set_gap_in_steady_following():
    env = ACCEnv({"world": {"lead": "constant"}, "max_steps": 60, "time_limit": 60.0})
    policy = DiscreteClassicalACC(env.config.accelerations)
    errors = [e for seed in range(100) for e in run_episode(env, policy, seed)[1]]
    rms = float(np.sqrt(np.mean(np.square(errors))))
    print(f"classical ACC steady-state RMS gap error: {rms:.3f} s over 100 episodes")
    assert rms <= 0.3


def test_controller_brakes_when_too_close_and_closes_in_when_far():
    controller = ConstantTimeGapController()
    assert controller.acceleration(distance=5.0, ego_speed=10.0, lead_speed=10.0, set_gap=2.0) < 0
    assert controller.acceleration(distance=60.0, ego_speed=10.0, lead_speed=10.0, set_gap=2.0) > 0
    # in steady following at speed the distance is the set time gap itself (plus a vanishing margin)
    steady = controller.acceleration(
        distance=20.0 + 2.0 * math.exp(-10.0 / 3.0), ego_speed=10.0, lead_speed=10.0, set_gap=2.0
    )
    assert steady == pytest.approx(0.0)
    assert controller.acceleration(distance=2.0, ego_speed=0.0, lead_speed=0.0, set_gap=2.0) == pytest.approx(
        0.0
    )


def test_safety_override_asks_for_the_braking_physics_needs():
    controller = ConstantTimeGapController()
    # closing at 10 m/s with 11 m to spare needs 10^2 / (2 * 10) = 5 m/s^2
    assert controller.acceleration(distance=11.0, ego_speed=20.0, lead_speed=10.0, set_gap=0.5) <= -5.0


def test_policy_picks_the_nearest_allowed_acceleration():
    policy = DiscreteClassicalACC([-3.5, -1.0, 0.0, 1.0])
    obs = {"speed": np.array([10.0]), "set_gap": np.array([2.0])}
    assert policy.act(obs, {"distance": 22.0, "lead_speed": 10.0}) == 2
    assert policy.act(obs, {"distance": 8.0, "lead_speed": 4.0}) == 0


# ------------------------------------------------------------------------------ baseline assistants
@pytest.mark.parametrize(
    ("set_gap", "target", "can_set", "action"),
    [
        (5.0, 2.0, False, DECREASE),
        (5.0, 6.0, False, INCREASE),
        (5.0, 5.1, False, KEEP),  # within 0.6 steps: no flapping between two settings
        (5.0, 2.0, True, SET),  # far: at once
        (5.0, 5.2, True, SET),  # one step away: the set action lands where the step would
        (5.0, 5.1, True, KEEP),
        (1.2, 0.5, True, KEEP),  # below the floor, already at the floor
    ],
)
def test_step_towards_steps_or_sets_only_when_the_target_is_more_than_0_6_steps_away(
    set_gap, target, can_set, action
):
    assert step_towards(set_gap, target, 1.2, 7.0, 0.2, can_set) == action


def test_the_oracle_follows_the_truth_and_belief_greedy_the_belief():
    info = {"set_gap": 5.0, "preferred_gap": 2.0, "belief_mean": 6.5}
    assert OracleAssistant(1.2, 7.0, 0.2).act({}, info) == DECREASE
    assert BeliefGreedyAssistant(1.2, 7.0, 0.2).act({}, info) == INCREASE
    assert BeliefGreedyAssistant(1.2, 7.0, 0.2, can_set=True).act({}, info) == SET
