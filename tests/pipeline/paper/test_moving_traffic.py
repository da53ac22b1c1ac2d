"""Table 1 in moving traffic: the ACCA's lead is drawn from the mix, cells pair each seed's value with
its value behind the paper's lead, and a grid with a cell missing reports none."""

import json

import pytest

from dqn_btom.envs.acca import ACCAEnv
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.paper import moving_traffic
from dqn_btom.pipeline.paper.grid import Grid
from dqn_btom.pipeline.paper.moving_traffic import ASSISTANTS, LEAD_MIX, cell_key, cell_path, markdown, rows


def test_the_mix_draws_the_lead_of_each_episode_from_the_papers_and_the_moving_presets():
    mix = f"agent.env.acc.lead_mix=[{','.join(LEAD_MIX)}]"
    _, plan = builder.compose_plan(["agent=acca", "experiment=quick", "agent.acc_checkpoint=null", mix])
    env = ACCAEnv(plan.env_config)
    drawn = set()
    for seed in range(12):
        env.reset(seed=seed)
        drawn.add(env.acc_env.world.lead.name)
    assert len(drawn) == 1 + len(LEAD_MIX)  # the paper's lead and each moving one


def _grid() -> Grid:
    return Grid(name="t", experiment="quick", seeds=(0, 1), weathers=("clear_noon",), drivers=("aggressive",))


def _paper(value: float) -> dict:
    by_seed = {s: {"success_rate": [value, 0.9][s]} for s in (0, 1)}
    cell = {"clear_noon": {"aggressive": {n: by_seed for n in ASSISTANTS}}}
    return {acc: cell for acc in ("learned", "classical")}


def test_rows_pair_each_seed_in_moving_traffic_with_its_value_behind_the_papers_lead(tmp_path):
    grid = _grid()
    for acc in ("learned", "classical"):
        for seed in grid.seeds:
            rate = [[0.2, 0.3], [0.7, 0.8]][acc == "classical"][seed]
            cell = {n: {"success_rate": rate} for n in ASSISTANTS}
            path = cell_path(tmp_path, "aggressive", "clear_noon", seed, acc)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(cell))
    table = rows(grid, tmp_path, _paper(0.8))
    assert [(r["acc"], r["oracle"]) for r in table] == [("learned", [0.2, 0.3]), ("classical", [0.7, 0.8])]
    assert table[0]["dqn_belief_paper_lead"] == [0.8, 0.9]
    lines = markdown(table)
    assert "| clear_noon | aggressive | learned | 25% (85%) | 25% (85%) | 25% (85%) |" in lines
    cell_path(tmp_path, "aggressive", "clear_noon", 1, "classical").unlink()
    assert rows(grid, tmp_path, _paper(0.8)) == [] and markdown([]) == []  # a missing cell: no table


def test_a_cell_of_the_same_run_is_kept_and_one_of_a_retrained_run_is_evaluated_again(tmp_path, monkeypatch):
    run, out = tmp_path / "run", tmp_path / "cell.json"
    run.mkdir()
    (run / "config.yaml").write_text("key: aaaa\noverrides: [agent=acca]\n")
    out.write_text(json.dumps({"key": cell_key(run), "oracle": {"success_rate": 0.5}}))

    def evaluated(overrides):
        raise RuntimeError(f"evaluated with {overrides}")

    monkeypatch.setattr(moving_traffic.builder, "compose_plan", evaluated)
    assert moving_traffic.evaluate_cell(run, out, 1)["oracle"]["success_rate"] == 0.5  # kept
    (run / "config.yaml").write_text("key: bbbb\noverrides: [agent=acca]\n")  # the run was retrained
    with pytest.raises(RuntimeError, match=r"evaluated with \['agent=acca', 'agent.env.acc.lead_mix="):
        moving_traffic.evaluate_cell(run, out, 1)
