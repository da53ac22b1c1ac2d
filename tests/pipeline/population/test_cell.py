"""One cell of the population grid: each assistant drives the env it speaks, and a belief variant
changes only the change model it names."""

from dqn_btom.controllers import FixedGapAssistant
from dqn_btom.drivers.belief import BeliefConfig
from dqn_btom.envs.acca import KEEP, SET, ACCAConfig, ACCAEnv
from dqn_btom.pipeline.population import cell


def test_a_belief_variant_keeps_the_assistants_drift_and_names_only_its_change_model():
    assistant = BeliefConfig(drift=0.0175, change_threshold=12.0)
    plain = cell.belief_variant(assistant, {})
    hazard = cell.belief_variant(assistant, {"hazard": 0.03})
    assert (plain.drift, plain.change_threshold, plain.hazard) == (0.0175, 0.0, 0.0)
    assert (hazard.drift, hazard.change_threshold, hazard.hazard) == (0.0175, 0.0, 0.03)
    assert cell.belief_variant(assistant, {"change_threshold": 8.0}).change_threshold == 8.0


def test_without_keep_for_the_dqn_the_baselines_still_drive_with_keep():
    configs = cell.env_configs(ACCAConfig(set_to="belief", keep_action=False))
    assert configs["dqn_belief"].keep_action is False
    assert configs["belief_greedy"].keep_action and configs["oracle"].keep_action
    assert (configs["belief_greedy"].set_to, configs["oracle"].set_to) == ("belief", "truth")
    env = ACCAEnv(configs["belief_greedy"])  # a fixed step keeps its gap there, not the belief's
    env.reset(seed=0)
    assert env.step(FixedGapAssistant().act({}, {}))[4]["set_gap"] == 5.0
    greedy = cell.baselines(configs["belief_greedy"])["belief_greedy"]
    assert greedy({}, {"set_gap": 5.0, "belief_mean": 3.0}) == SET


def test_with_keep_every_assistant_drives_the_same_env_but_the_oracle():
    config = ACCAConfig(set_to="belief")
    configs = cell.env_configs(config)
    assert configs["dqn_belief"] is config and configs["belief_greedy"] is config
    assert configs["oracle"].set_to == "truth"
    paper = ACCAConfig()  # the paper's three actions: the oracle steps too, on the same env
    assert all(c is paper for c in cell.env_configs(paper).values())
    assert cell.baselines(paper)["oracle"]({}, {"set_gap": 5.0, "preferred_gap": 5.1}) == KEEP
