"""One cell of the population grid: each assistant drives the env it speaks, and a belief variant
changes only the change model it names; the cells are evaluated in parallel, in their order."""

import io

from dqn_btom.controllers import FixedGapAssistant
from dqn_btom.drivers.belief import BeliefConfig
from dqn_btom.envs.acca import KEEP, SET, ACCAConfig, ACCAEnv
from dqn_btom.pipeline.population import cell
from dqn_btom.pipeline.population.grid import PopulationGrid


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


def test_the_evaluation_prints_a_line_as_each_cell_ends_and_keeps_the_cells_order(tmp_path, monkeypatch):
    def fake_cell(grid, runs_root, weather, seed, threads):
        import time

        (runs_root / f"ended-{seed}").touch()
        waited = time.perf_counter()  # the first cell ends last: it waits for the others (at most 60 s)
        while seed == 0 and len(list(runs_root.glob("ended-*"))) < 3 and time.perf_counter() - waited < 60:
            time.sleep(0.05)
        time.sleep(0.5 if seed == 0 else 0.0)  # the others' results on their way first
        rows = [{"success_rate": 0.5 + 0.1 * seed}, {"success_rate": 0.7 + 0.1 * seed}]
        return {"weather": weather, "seed": seed, "steady": {"dqn_belief": rows, "oracle": rows}}

    monkeypatch.setattr(cell, "evaluate_cell", fake_cell)
    grid = PopulationGrid(seeds=(0, 1, 2), weathers=("clear_noon",), acc="classical", jobs=2)
    cells = [("clear_noon", s) for s in grid.seeds]
    out = io.StringIO()
    results = cell.evaluate_cells(grid, tmp_path, cells, out)
    assert [(c["weather"], c["seed"]) for c in results] == cells
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("clear_noon seed 0 evaluated: success dqn_belief 60.0%")
    assert [line.split("[")[1].split(" cells")[0] for line in lines] == ["1/3", "2/3", "3/3"]
