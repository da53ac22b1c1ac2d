import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import dqn_btom  # noqa: F401  (registers the envs)
from dqn_btom.controllers import baseline_assistants
from dqn_btom.envs import ACCA_ID, ACCAEnv
from dqn_btom.envs.acca import DECREASE, INCREASE, KEEP, SET

PASSIVE = {"name": "passive", "preferred_gap": 3.0, "tolerance": 100.0}  # never intervenes


@pytest.mark.parametrize(
    "config",
    [
        {},
        {"use_belief": True, "driver": "aggressive"},
        {"use_belief": True, "set_to": "belief"},
        {"use_belief": True, "set_to": "belief", "keep_action": False},
    ],
)
def test_registered_env_passes_gymnasiums_checker(config):
    check_env(gym.make(ACCA_ID, config=config).unwrapped, skip_render_check=True)


def test_observation_holds_image_set_gap_speed_and_optionally_the_belief():
    plain, informed = ACCAEnv(), ACCAEnv({"use_belief": True})
    assert set(plain.reset(seed=0)[0]) == {"image", "set_gap", "speed"}
    obs, info = informed.reset(seed=0)
    assert set(obs) == {"image", "set_gap", "speed", "belief"}
    assert obs["image"].shape == (72, 128, 3) and obs["set_gap"][0] == pytest.approx(5.0)
    assert obs["belief"][0] == pytest.approx(info["belief_mean"])
    assert obs["belief"][3] == pytest.approx(info["belief_mean"] - info["set_gap"])  # which way to move


def test_actions_change_the_set_gap_by_the_step():
    env = ACCAEnv({"driver": PASSIVE})
    env.reset(seed=0)
    assert env.step(INCREASE)[4]["set_gap"] == pytest.approx(5.2)
    assert env.step(DECREASE)[4]["set_gap"] == pytest.approx(5.0)
    assert env.step(KEEP)[4]["set_gap"] == pytest.approx(5.0)


def test_the_set_action_goes_at_once_to_the_legal_gap_nearest_the_belief_or_the_truth():
    assert ACCAEnv().action_space.n == 3  # the paper's three, unless asked
    believer = ACCAEnv({"driver": PASSIVE, "set_to": "belief"})
    assert believer.action_space.n == 4
    believer.reset(seed=0)
    sure = -((believer.belief.grid - 2.33) ** 2) / 0.01  # a belief sure of about 2.33 s (log, unnormalised)
    believer.belief.log_belief = sure - np.logaddexp.reduce(sure)
    mean = believer.belief.mean
    assert mean == pytest.approx(2.33, abs=0.02)
    assert believer.step(SET)[4]["set_gap"] == pytest.approx(2.4)  # 1.2 + 6 steps of 0.2, from 5 s at once
    assert believer.step(KEEP)[4]["set_gap"] == pytest.approx(2.4)  # then it stays
    knower = ACCAEnv({"driver": {**PASSIVE, "preferred_gap": 1.0}, "set_to": "truth"})
    knower.reset(seed=0)
    assert knower.step(SET)[4]["set_gap"] == pytest.approx(1.2)  # the truth, below the floor: the floor
    with pytest.raises(ValueError, match=r"3 \(set to the belief\)"):
        believer.step(4)
    with pytest.raises(ValueError, match=r"2 \(keep\), got 3"):
        ACCAEnv().step(SET)


def test_without_keep_the_set_action_takes_its_place_and_keeps_a_settled_gap():
    setter = ACCAEnv({"driver": PASSIVE, "set_to": "belief", "keep_action": False})
    assert setter.action_space.n == 3
    setter.reset(seed=0)
    sure = -((setter.belief.grid - 2.33) ** 2) / 0.01
    setter.belief.log_belief = sure - np.logaddexp.reduce(sure)
    assert setter.step(KEEP)[4]["set_gap"] == pytest.approx(2.4)  # action 2 sets: from 5 s at once
    assert setter.step(KEEP)[4]["set_gap"] == pytest.approx(2.4)  # and, settled, stays
    assert setter.step(INCREASE)[4]["set_gap"] == pytest.approx(2.6)  # the steps are the paper's
    with pytest.raises(ValueError, match=r"2 \(set to the belief\), got 3"):
        setter.step(SET)


@settings(max_examples=25, deadline=None)
@given(
    start=st.integers(0, 29).map(lambda k: round(1.2 + 0.2 * k, 1)),
    actions=st.lists(st.sampled_from([INCREASE, DECREASE, KEEP]), min_size=1, max_size=40),
)
def test_no_action_sequence_leaves_the_safe_range_and_the_acc_keeps_out_of_red(start, actions):
    env = ACCAEnv({"driver": PASSIVE, "initial_set_gap": start, "interval": 3.0, "max_steps": 10})
    _, info = env.reset(seed=0)
    for action in actions:
        _, _, terminated, truncated, info = env.step(action)
        assert env.config.gap_floor <= info["set_gap"] <= env.config.gap_max
        assert info["min_gap_acc"] >= env.config.acc.world.zones.red  # the ACC in control never enters red
        assert not terminated
        if truncated:
            env.reset()


def test_an_intervention_is_reported_with_its_direction_and_revealed_gap():
    env = ACCAEnv({"driver": "aggressive"})
    env.reset(seed=0)
    infos = [env.step(KEEP)[4] for _ in range(4)]
    assert not infos[0]["success"] and infos[0]["intervened"] and infos[0]["direction"] == "accelerate"
    revealed = [i["revealed_gap"] for i in infos if i["revealed_gap"] is not None]
    assert revealed and all(abs(r - env.driver.preferred_gap) < 0.4 for r in revealed)


def test_reward_is_the_sum_of_named_eq4_terms():
    env = ACCAEnv({"driver": "aggressive", "reward": {"disagreement": 2.0, "scale": 0.5}})
    env.reset(seed=0)
    _, reward, _, _, info = env.step(KEEP)
    terms = info["reward_terms"]
    assert set(terms) == {"collision", "disagreement", "accepted", "speed", "alive"}
    assert reward == pytest.approx(sum(terms.values()))
    assert terms["accepted"] == 0.0 and terms["disagreement"] <= 0.0 and terms["alive"] == pytest.approx(0.05)
    quiet = ACCAEnv({"driver": PASSIVE})
    quiet.reset(seed=0)
    _, _, _, _, info = quiet.step(KEEP)
    assert (
        info["success"]
        and info["reward_terms"]["accepted"] == 10.0
        and info["reward_terms"]["disagreement"] == 0.0
    )


def test_the_disagreement_grows_with_the_set_gap_even_when_the_driver_releases_in_red():
    # the aggressive driver hands back at about 0.9 s (red) after driving through yellow and green: the
    # penalty is for what the driver had to do, so it must still see how far the setting was off
    penalties = {}
    for start in (2.0, 5.0):
        env = ACCAEnv({"driver": "aggressive", "initial_set_gap": start})
        env.reset(seed=0)
        infos = [env.step(KEEP)[4] for _ in range(6)]
        revealed = [i for i in infos if i["revealed_gap"] is not None]
        assert revealed and min(i["revealed_gap"] for i in revealed) < 1.0
        penalties[start] = np.mean([i["reward_terms"]["disagreement"] for i in revealed])
    assert penalties[5.0] < penalties[2.0] < 0.0


def test_set_gap_and_belief_persist_across_episodes_until_a_seeded_reset():
    env = ACCAEnv({"driver": "aggressive", "max_steps": 3})
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, truncated, info = env.step(DECREASE)
    assert truncated and info["set_gap"] == pytest.approx(4.4)
    obs, info = env.reset()
    assert obs["set_gap"][0] == pytest.approx(4.4) and info["belief_std"] < 1.0
    obs, info = env.reset(seed=1)
    assert obs["set_gap"][0] == pytest.approx(5.0) and info["belief_std"] > 1.5
    fresh = ACCAEnv({"driver": "aggressive", "max_steps": 1, "persist_set_gap": False})
    fresh.reset(seed=0)
    fresh.step(DECREASE)
    assert fresh.reset()[0]["set_gap"][0] == pytest.approx(5.0)


def test_the_acca_can_drive_a_trained_acc_checkpoint(tmp_path):
    from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, train
    from dqn_btom.envs import ACCEnv

    train(
        ACCEnv,
        DQNConfig(batch_size=4, learning_starts=20, network=NetworkConfig(width=8)),
        TrainConfig(total_timesteps=40, eval_episodes=1, threads=1),
        tmp_path,
    )
    drive = {
        "acc_checkpoint": str(tmp_path / "checkpoints" / "last.pt"),
        "interval": 4.0,
        "max_steps": 2,
        "driver": PASSIVE,
    }
    with pytest.raises(ValueError, match="no affordance head.*acc_shield.enabled=false"):
        ACCAEnv(drive)  # the shield reads the perceived distance, which this ACC does not regress
    env = ACCAEnv({**drive, "acc_shield": {"enabled": False}})
    env.reset(seed=0)
    chosen = []
    original = env.acc.agent.act
    env.acc.agent.act = lambda obs, eval_mode=False: chosen.append(original(obs, eval_mode)) or chosen[-1]
    start = env.world.time
    env.step(KEEP)
    driven = env.world.time - start  # 4 s, or less if the barely trained ACC ran into the lead
    assert len(chosen) == math.ceil(round(driven / 1.0, 6))  # one ACC decision per second driven
    assert len(chosen) >= 1
    checkpoint = str(tmp_path / "checkpoints" / "last.pt")
    mismatches = [
        ({"acc": {"frame_stack": 2}}, "trained with acc.frame_stack=1, this env has 2"),
        (
            {"acc": {"accelerations": [-3.5, 0.0, 2.0]}},
            r"acc.accelerations=\[-3.5, -2.0.*this env has \[-3.5, 0.0, 2.0\]",
        ),
        (
            {"acc": {"world": {"camera": {"height": 36, "width": 64}}}},
            r"trained with acc.world.camera=.*'height': 72.*this env has.*'height': 36.*; "
            r"agent.env.acc.world.camera.height=72 agent.env.acc.world.camera.width=128 fits it$",
        ),
        ({"acc": {"decision_period": 0.5}}, "trained with acc.decision_period=1.0, this env has 0.5"),
        (
            {"acc": {"exposure_frames": 8}},
            "trained with acc.exposure_frames=1, this env has 8; agent.env.acc.exposure_frames=1 fits it$",
        ),
        (
            {"acc": {"set_gap_range": [1.0, 8.0]}, "gap_floor": 1.0, "gap_max": 8.0},
            r"trained on set gaps \[1.2, 7.0\] s; the assistant would set \[1.0, 8.0\] s",
        ),
    ]
    for config, message in mismatches:  # each names both values, before any driving
        with pytest.raises(ValueError, match=message):
            ACCAEnv({"acc_checkpoint": checkpoint, **config})
    # an assistant's own checkpoint given as the ACC's (issue 43): what it is, and what was expected
    acca = tmp_path / "acca"
    train(
        lambda: ACCAEnv({"max_steps": 2, "driver": PASSIVE}),
        DQNConfig(batch_size=2, learning_starts=2, network=NetworkConfig(width=8)),
        TrainConfig(total_timesteps=4, eval_episodes=1, threads=1),
        acca,
    )
    with pytest.raises(ValueError, match=r"is an assistant's \(agent=acca\) checkpoint: give the best.pt"):
        ACCAEnv({"acc_checkpoint": str(acca / "checkpoints" / "last.pt")})


@pytest.mark.parametrize(
    ("config", "error"),
    [
        ({"driver": "reckless"}, "unknown driver 'reckless'; valid: aggressive, conservative"),
        ({"driver": {"tolerance": 0.0}}, "tolerance must be > 0"),
        ({"gap_floor": 0.8}, "inside the red zone"),
        ({"gap_floor": 7.5, "gap_max": 7.0}, "above acca.gap_max"),
        ({"initial_set_gap": 9.0}, "initial_set_gap must lie in"),
        ({"interval": 0.07}, "multiple of dt"),
        ({"reward": {"accepted": -1.0}}, "must be >= 0"),
        ({"acc_checkpoint": "/nonexistent.pt"}, "does not exist"),
        ({"intervall": 3}, "unknown key"),
        ({"set_to": "jump"}, "acca.set_to must be one of none, belief, truth, got 'jump'"),
        ({"keep_action": False}, "acca.keep_action=false needs a set action"),
    ],
)
def test_bad_config_fails_at_construction(config, error):
    with pytest.raises((ValueError, TypeError, FileNotFoundError), match=error):
        ACCAEnv(config)


# --------------------------------------------------------------------------- evidence: calibration
SEEDS, WARMUP, MEASURED = range(4), 30, 50


def success_rate(driver: str, weather: str, assistant: str) -> float:
    successes = []
    for seed in SEEDS:
        env = ACCAEnv({"driver": driver, "acc": {"world": {"weather": weather}}})
        c = env.config
        policy = baseline_assistants(c.gap_floor, c.gap_max, c.gap_step)[assistant]
        obs, info = env.reset(seed=seed)
        for step in range(WARMUP + MEASURED):
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            if step >= WARMUP:
                successes.append(info["success"])
            if terminated or truncated:
                obs, info = env.reset()
    return float(np.mean(successes))


@pytest.mark.parametrize("weather", ["clear_noon", "wet_sunset"])
@pytest.mark.parametrize("driver", ["aggressive", "conservative"])
def test_presets_are_calibrated_and_belief_greedy_is_the_bar(driver, weather):
    oracle = success_rate(driver, weather, "oracle")
    fixed = success_rate(driver, weather, "fixed")
    greedy = success_rate(driver, weather, "belief_greedy")
    print(
        f"{driver} / {weather}: success fixed 5 s {fixed:.1%}, oracle {oracle:.1%}, "
        f"belief-greedy {greedy:.1%}"
    )
    assert oracle >= 0.90
    if driver == "aggressive":
        assert fixed < 0.30
    assert greedy >= 0.95 * oracle


def test_the_run_state_round_trips_for_an_exact_resume():
    env = ACCAEnv({"driver": "aggressive", "max_steps": 2})
    env.reset(seed=0)
    for _ in range(2):
        env.step(DECREASE)
    state = env.state_dict()
    other = ACCAEnv({"driver": "aggressive", "max_steps": 2})
    other.reset(seed=5)
    other.load_state_dict(state)
    obs, info = other.reset()
    assert obs["set_gap"][0] == pytest.approx(4.6)
    assert info["belief_mean"] == pytest.approx(env.belief.mean) and info["belief_std"] < 1.0
