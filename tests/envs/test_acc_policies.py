"""The learned ACC's policies: ``ShieldedACC`` reads the perceived distance from the right auxiliary
output, starts afresh at every episode, and refuses an ACC without an affordance head."""

import numpy as np
import pytest

from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc import BRAKE_LIGHT_TARGET
from dqn_btom.envs.acc_policies import ShieldedACC
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.pipeline.evaluate import lead_safety
from dqn_btom.world import CameraConfig, WorldConfig

CONFIG = ACCConfig(world=WorldConfig(camera=CameraConfig(height=16, width=32)), set_gap_range=(1.2, 3.0))


class PerfectPerception:
    """A stand-in for a trained ACC: Q-values that always want the hardest acceleration, and an
    auxiliary head that reads the true distance and brake lights (the env it watches), scaled as ACC-v0's
    targets are."""

    aux_outputs = len(ACCEnv.AUX_TARGETS)

    def __init__(self) -> None:
        self.env: ACCEnv | None = None
        self.calls = 0

    def q_and_aux(self, obs):
        self.calls += 1
        aux = np.zeros(self.aux_outputs, np.float32)
        aux[ACCEnv.AUX_TARGETS.index("distance_50m")] = self.env.world.distance / 50.0
        aux[ACCEnv.AUX_TARGETS.index("brake_lights")] = BRAKE_LIGHT_TARGET * self.env.world.lead_braking
        return np.asarray(CONFIG.accelerations), aux


def test_the_shield_reads_the_perceived_distance_and_every_episode_starts_afresh(monkeypatch):
    agent = PerfectPerception()
    original_init = ACCEnv.__init__

    def remember(self, *args, **kwargs):  # the stand-in watches the env lead_safety builds
        original_init(self, *args, **kwargs)
        agent.env = self

    monkeypatch.setattr(ACCEnv, "__init__", remember)
    policy = ShieldedACC(agent, CONFIG, ShieldConfig(lead_brake=3.0))
    resets = []
    original_reset = policy.shield.reset
    policy.shield.reset = lambda: resets.append(1) or original_reset()
    reckless = lambda obs, info: int(np.argmax(CONFIG.accelerations))  # noqa: E731
    alone = lead_safety(CONFIG, reckless, episodes=3, seed=0)
    shielded = lead_safety(policy.env_config(CONFIG), policy, episodes=3, seed=0)  # a step per check
    for lead in ("follow_leading_vehicle", "hard_braking"):
        assert alone[lead]["collision_rate"] == 1.0
    assert shielded["follow_leading_vehicle"]["collision_rate"] == 0.0
    assert len(resets) == 3 * 3 - 1  # a fresh estimate for every episode after the very first
    assert agent.calls > 0


class Scripted(PerfectPerception):
    """Perfect perception whose Q-network ranks the actions by a script, one ranking per call."""

    def __init__(self, rankings) -> None:
        super().__init__()
        self.rankings = list(rankings)

    def q_and_aux(self, obs):
        _, aux = super().q_and_aux(obs)
        return np.asarray(self.rankings.pop(0), dtype=float), aux


def test_between_the_q_networks_decisions_the_shield_keeps_the_held_action_while_it_is_safe():
    twice = ShieldConfig(check_every=0.5)  # the shield checks twice per decision period
    env = ACCEnv(ShieldedACC(PerfectPerception(), CONFIG, twice).env_config(CONFIG))
    n = len(CONFIG.accelerations)
    coast = CONFIG.accelerations.index(0.0)
    wants_coast = [1.0 if a == coast else 0.0 for a in range(n)]
    wants_hardest = [float(a) for a in range(n)]  # the hardest acceleration ranked first
    agent = Scripted([wants_coast, wants_hardest, wants_hardest, wants_coast])
    agent.env = env
    policy = ShieldedACC(agent, CONFIG, twice)
    assert (policy.check, policy.ticks, env.config.decision_period) == (0.5, 2, 0.5)
    obs, info = env.reset(seed=0, options={"set_gap": 2.0, "initial_distance": 60.0, "ego_speed": 8.0})
    chosen = []
    for _ in range(4):
        chosen.append(policy(obs, info))
        obs, _, _, _, info = env.step(chosen[-1])
    # far behind the lead every action is safe: the Q-network's choice at each decision (ticks 0 and 2),
    # held at the check between, whatever the network would rank first there
    assert chosen == [coast, coast, n - 1, n - 1]


def test_a_check_interval_that_does_not_divide_the_decision_period_is_refused_in_one_line():
    with pytest.raises(ValueError, match="check_every must divide the decision period 1.0 s, got 0.3"):
        ShieldedACC(PerfectPerception(), CONFIG, ShieldConfig(check_every=0.3))
    stacked = ACCConfig(world=CONFIG.world, set_gap_range=(1.2, 3.0), frame_stack=2)
    assert ShieldedACC(PerfectPerception(), stacked).ticks == 2  # stacked frames too: a stride keeps them


def test_an_acc_without_an_affordance_head_is_refused_in_one_line():
    class NoHead:
        aux_outputs = 0

    with pytest.raises(ValueError, match="no affordance head of 6 outputs.*acc_shield.enabled=false"):
        ShieldedACC(NoHead(), CONFIG)


def test_the_brake_lights_are_read_from_their_output_and_assumed_lit_by_an_acc_without_it():
    aux = np.zeros(len(ACCEnv.AUX_TARGETS))
    assert ShieldedACC.brake_lights(aux) is False
    aux[ACCEnv.AUX_TARGETS.index("brake_lights")] = 0.5 * BRAKE_LIGHT_TARGET
    assert ShieldedACC.brake_lights(aux) is None  # it cannot tell
    aux[ACCEnv.AUX_TARGETS.index("brake_lights")] = 0.9 * BRAKE_LIGHT_TARGET
    assert ShieldedACC.brake_lights(aux) is True
    assert ShieldedACC.brake_lights(aux[:-1]) is True  # trained before the brake-light affordance

    class Older:
        aux_outputs = len(ACCEnv.AUX_TARGETS) - 1

    assert ShieldedACC.fits(Older())


def test_the_classical_controller_through_the_rule_drives_as_the_controller_unless_the_rule_objects():
    from dqn_btom.controllers import DiscreteClassicalACC
    from dqn_btom.envs.acc_policies import RuledClassicalACC

    def drive(lead: str, set_gap: float, shield: ShieldConfig | None = None) -> tuple[int, int, int]:
        config = ACCConfig(world=WorldConfig(lead=lead), set_gap=set_gap, max_steps=40, time_limit=40.0)
        ruled = RuledClassicalACC(config, shield)
        env = ACCEnv(ruled.env_config(config))  # a step per check of the rule: twice a period
        classical = DiscreteClassicalACC(config.accelerations)
        obs, info = env.reset(seed=0, options={"initial_distance": set_gap * 10.0, "ego_speed": 10.0})
        kept = objected = between = step = 0
        done = False
        while not done:
            if step % ruled.clock.ticks == 0:  # the controller decides once per period
                wanted = classical.act(obs, info)
            action = ruled(obs, info)
            kept, objected = kept + (action == wanted), objected + (action != wanted)
            between += action != wanted and step % ruled.clock.ticks != 0
            assert config.accelerations[action] <= config.accelerations[wanted]  # never gentler
            obs, _, terminated, truncated, info = env.step(action)
            done, step = terminated or truncated, step + 1
        assert not info["collision"]
        return kept, objected, between

    assert drive("constant", 3.0) == (80, 0, 0)  # a steady lead 3 s ahead: nothing to object to
    kept, objected, between = drive("sinusoidal", 1.2)
    assert kept > 0 and between > 0  # a held action that became unsafe is replaced within its period
    once_kept, once_objected, _ = drive("sinusoidal", 1.2, ShieldConfig(check_every=1.0))
    assert once_objected > once_kept > 0  # committed for a whole period, the 1.2 s floor is mostly unsafe
    assert objected / (kept + objected) < once_objected / (once_kept + once_objected)  # a shorter commitment


def test_after_a_driver_hands_back_the_learned_acc_decides_at_once_on_a_fresh_frame_stack(tmp_path):
    from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, train
    from dqn_btom.envs.acc_policies import LearnedACC

    config = ACCConfig(world=CONFIG.world, frame_stack=2)
    train(
        lambda: ACCEnv(config),
        DQNConfig(batch_size=4, learning_starts=20, network=NetworkConfig(width=8)),
        TrainConfig(total_timesteps=40, eval_episodes=1, threads=1),
        tmp_path,
    )
    env = ACCEnv(config)
    env.reset(seed=0)
    acc = LearnedACC(str(tmp_path / "checkpoints" / "last.pt"), env, shield=ShieldConfig(enabled=False))
    seen = []
    original = acc.agent.act
    acc.agent.act = lambda obs, eval_mode=False: seen.append(obs["image"]) or original(obs, eval_mode)
    steps = round(config.decision_period / config.world.dynamics.dt)
    for _ in range(steps // 2):  # half a decision period: one decision
        env.world.step(acc.acceleration(env))
    assert len(seen) == 1
    for _ in range(3):  # a driver drives three physics steps
        env.world.step(0.0)
    env.world.step(acc.acceleration(env))  # handed back: it decides now, not at the grid's next second
    assert len(seen) == 2
    image = seen[-1]
    assert np.array_equal(image[..., :3], image[..., 3:])  # no frame from before the takeover in the stack
    assert not np.array_equal(seen[0][..., 3:], image[..., 3:])  # a frame of now, not the old one
    for _ in range(steps - 1):  # then once a decision period again, counted from the hand-back
        env.world.step(acc.acceleration(env))
    assert len(seen) == 2
    env.world.step(acc.acceleration(env))
    assert len(seen) == 3 and not np.array_equal(seen[-1][..., :3], seen[-1][..., 3:])


def test_a_frame_stacked_acc_checked_twice_a_period_is_shown_frames_a_period_apart_at_every_check(tmp_path):
    from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, train
    from dqn_btom.envs.acc_policies import LearnedACC

    config = ACCConfig(world=CONFIG.world, frame_stack=2)
    train(
        lambda: ACCEnv(config),
        DQNConfig(batch_size=4, learning_starts=20, network=NetworkConfig(width=8), aux_weight=0.1),
        TrainConfig(total_timesteps=40, eval_episodes=1, threads=1),
        tmp_path,
    )
    env = ACCEnv(config)
    acc = LearnedACC(str(tmp_path / "checkpoints" / "last.pt"), env)  # through its shield: twice a period
    assert acc.shielded.ticks == 2 and env.config.stack_stride == 2
    env.reset(seed=0)
    seen = []
    original = acc.sees.q_and_aux
    acc.sees.q_and_aux = lambda obs: seen.append(obs["image"]) or original(obs)
    steps = round(config.decision_period / config.world.dynamics.dt)
    for _ in range(3 * steps):
        env.world.step(acc.acceleration(env))
    assert len(seen) == 6  # three periods, two checks each
    for k in range(2, 6):  # each check's older frame is the newest of the check a period before
        np.testing.assert_array_equal(seen[k][..., :3], seen[k - 2][..., 3:])
        assert not np.array_equal(seen[k][..., :3], seen[k - 1][..., 3:])


def test_a_shield_reading_four_frames_gets_the_last_four_steps_at_every_check_inside_the_acca_loop(
    tmp_path,
):
    from dqn_btom.dqn import DQNConfig, NetworkConfig, TrainConfig, checkpoint, train
    from dqn_btom.dqn.probe import ImageProbe
    from dqn_btom.envs.acc_policies import LearnedACC
    from dqn_btom.envs.shield_perception import PERCEPTION_FILE, ShieldPerception

    train(
        lambda: ACCEnv(CONFIG),
        DQNConfig(batch_size=4, learning_starts=20, network=NetworkConfig(width=8), aux_weight=0.1),
        TrainConfig(total_timesteps=40, eval_episodes=1, threads=1),
        tmp_path,
    )
    bound = {"knots": [0.0, 30.0], "bounds": [0.2, 1.0], "growth": 0.1}
    record = {"error": bound, "dark_below": 0.02, "error_frames": {str(k): bound for k in (2, 3, 4)}}
    probe = ImageProbe((16, 32, 3), regressed=1, labels=1, network=NetworkConfig(width=8))
    path = tmp_path / "checkpoints" / PERCEPTION_FILE
    checkpoint.save(path, ShieldPerception.payload(probe, CONFIG, record))
    env = ACCEnv(CONFIG)
    acc = LearnedACC(str(tmp_path / "checkpoints" / "last.pt"), env, shield=ShieldConfig(frames=4))
    env.reset(seed=0)  # the world remembers its last three steps from here on
    views = []
    original = acc.perception.read_views
    acc.perception.read_views = lambda seen: views.extend(seen) or original(seen)
    steps = round(CONFIG.decision_period / CONFIG.world.dynamics.dt)
    for _ in range(2 * steps):
        env.world.step(acc.acceleration(env))
    assert len(views) == 2 * acc.shielded.ticks  # two periods of checks (twice a period by default)
    frames, travel = views[-1]
    assert frames.shape == (4, 16, 32, 3) and travel[-1] == 0.0 and np.all(np.diff(travel) <= 0)
    assert acc.shielded.shield.lag == pytest.approx(1.5 * CONFIG.world.dynamics.dt)
    with pytest.raises(ValueError, match="acc_shield.frames=4 needs the shield's own perception"):
        path.unlink()
        LearnedACC(str(tmp_path / "checkpoints" / "last.pt"), env, shield=ShieldConfig(frames=4))
