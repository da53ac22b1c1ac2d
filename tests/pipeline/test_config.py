import pytest
from hydra import compose, initialize_config_module

from dqn_btom.envs import ACCAConfig, ACCConfig
from dqn_btom.pipeline import config


def plan(*overrides: str) -> config.Plan:
    return config.compose_plan(overrides)[1]


def test_the_paper_preset_is_100_episodes_of_15_steps_from_a_5_s_gap():
    acc = plan("agent=acc")
    assert isinstance(acc.env_config, ACCConfig)
    assert acc.train.total_timesteps == 100 * 15 and acc.env_config.max_steps == 15
    assert acc.env_config.time_limit == 30.0
    assert (
        acc.env_config.world.lead["initial_speed"] == 8.0
        and acc.env_config.world.lead["initial_distance"] == 15.0
    )
    acca = plan("agent=acca")
    assert isinstance(acca.env_config, ACCAConfig) and acca.env_config.initial_set_gap == 5.0


def test_groups_reach_the_dataclasses():
    p = plan(
        "agent=acca", "driver=aggressive", "weather=wet_sunset", "backbone=nature", "agent.dqn.gamma=0.95"
    )
    assert p.env_config.driver.name == "aggressive" and p.env_config.driver.preferred_gap == 0.9
    assert p.env_config.acc.world.weather["name"] == "wet_sunset"
    assert p.dqn.network.backbone == "nature" and p.dqn.gamma == 0.95
    assert p.dqn.learning_starts == 200  # from the experiment


def test_a_gym_env_id_trains_with_the_mlp():
    p = plan("agent=gym", "agent.env_id=CartPole-v1", "backbone=mlp", "experiment.total_timesteps=5000")
    assert p.env_config is None and p.train.total_timesteps == 5000
    assert p.make_env().spec.id == "CartPole-v1"
    with pytest.raises(ValueError, match="not a registered Gymnasium env"):
        plan("agent=gym", "agent.env_id=NoSuchEnv-v9")


@pytest.mark.parametrize(
    ("launcher", "key", "value"), [("slurm", "cpus_per_task", 2), ("local", "n_jobs", 2)]
)
def test_the_launchers_are_configured(launcher, key, value):
    with initialize_config_module("dqn_btom.conf", version_base="1.3"):
        cfg = compose("config", overrides=[f"hydra/launcher={launcher}"], return_hydra_config=True)
    assert cfg.hydra.launcher[key] == value


# A nested override merges into the group it names; it never replaces what the weather, lead, camera
# size and experiment groups built around it.
NESTED = [
    (
        "agent.env.world.camera.height=144",
        lambda world: (world.camera.height, world.camera.width) == (144, 64),
    ),
    ("agent.env.world.camera.fov_deg=20.0", lambda world: world.camera.fov_deg == 20.0),
    ("agent.env.world.zones.red=0.9", lambda world: (world.zones.red, world.zones.yellow) == (0.9, 2.0)),
    ("agent.env.world.dynamics.dt=0.1", lambda world: world.dynamics.dt == 0.1),
    ("agent.env.reward.green=5.0", lambda world: True),  # the reward: checked below, beside its other keys
]


@pytest.mark.parametrize(("override", "applied"), NESTED)
@pytest.mark.parametrize("agent", ["acc", "acca"])
def test_a_nested_override_merges_into_its_group_and_keeps_the_rest(agent, override, applied):
    if agent == "acca":
        override = override.replace("agent.env.", "agent.env.acc.")
    common = ["weather=wet_sunset", "lead=stop_and_go", "camera_size=[36,64]", "experiment=quick"]
    cfg, plan = config.compose_plan([f"agent={agent}", *common, override])
    acc = plan.env_config if agent == "acc" else plan.env_config.acc
    assert applied(acc.world)
    assert acc.world.weather["name"] == "wet_sunset" and acc.world.lead["name"] == "stop_and_go"
    assert acc.max_steps == cfg.experiment.max_steps and acc.time_limit == cfg.experiment.time_limit
    if "reward" in override:
        assert acc.reward.green == 5.0 and acc.reward.red == type(acc.reward)().red
    if agent == "acc":
        assert acc.initial_gap_range == (0.8, 7.0) and acc.reward.gap_tracking == 60.0  # agent=acc's own keys
    else:
        assert plan.env_config.max_steps == cfg.experiment.max_steps


def test_the_acca_merges_an_acc_override_and_keeps_weather_driver_and_experiment():
    cfg, plan = config.compose_plan(
        ["agent=acca", "weather=wet_sunset", "driver=aggressive", "agent.env.acc.set_gap_range=[1.0,7.5]"]
    )
    acca = plan.env_config
    assert acca.acc.set_gap_range == (1.0, 7.5)
    assert acca.acc.world.weather["name"] == "wet_sunset" and acca.acc.max_steps == cfg.experiment.max_steps
    assert acca.driver.name == "aggressive" and acca.max_steps == cfg.experiment.max_steps
    assert acca.reward.scale == 0.1  # agent=acca's own reward key survives too


def test_training_in_bfloat16_where_it_is_only_emulated_is_refused_and_auto_falls_back(monkeypatch):
    monkeypatch.setattr("dqn_btom.dqn.precision.native_bfloat16", lambda cpuinfo=None: False)
    with pytest.raises(ValueError, match="needs a CPU with native bfloat16"):
        plan("agent=acc", "agent.dqn.precision=bfloat16")
    assert plan("agent=acc", "agent.dqn.precision=auto").dqn.precision == "auto"  # float32 at run time
