import json

import pytest

from dqn_btom.bench import _variants, main


def test_bench_prints_one_json_line_per_benchmark_with_its_config(capsys):
    main(["--only", "world", "acc_env", "acca_env", "--seconds", "0.05"])
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    names = {(r["name"], r["config"].get("weather", r["config"].get("driver"))) for r in lines}
    expected = {
        ("world_step_render", "clear_noon"),
        ("world_step_render", "wet_sunset"),
        ("acc_env_step", "clear_noon"),
        ("acca_env_step", "aggressive"),
    }
    assert expected <= names
    for result in lines:
        assert set(result) == {"name", "value", "unit", "config"}
        assert result["value"] > 0 and result["unit"] == "steps/s"
        assert result["config"]["cpus"] >= 1


@pytest.mark.parametrize("native", [False, True])
def test_the_network_benchmarks_time_bfloat16_only_where_the_cpu_runs_it_natively(monkeypatch, native):
    monkeypatch.setattr("dqn_btom.dqn.precision.native_bfloat16", lambda: native)
    precisions = {precision for _, precision in _variants()}
    assert precisions == ({"float32", "bfloat16"} if native else {"float32"})
    assert {backbone for backbone, _ in _variants()} == {"xception_lite", "nature"}


# eight fresh interpreters (two jobs for each of four timings): 1.5-2 minutes on 2 cores
@pytest.mark.slow(minutes=1.5)
def test_the_grid_cost_model_adds_up_the_grids_updates_at_the_measured_rates(capsys, monkeypatch):
    # float32 only (the lines checked here): a bfloat16 CPU would time every network twice
    monkeypatch.setattr("dqn_btom.dqn.precision.native_bfloat16", lambda: False)
    main(["--only", "grid", "--seconds", "0.3"])
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    float32 = {
        r["name"] + r["config"].get("network", ""): r for r in lines if r["config"]["precision"] == "float32"
    }
    acc = float32["grid_updates_per_sagent=acc, experiment=paper"]
    acca = float32["grid_updates_per_sagent=acca, experiment=paper"]
    total = float32["grid_update_time"]
    assert acc["config"]["jobs"] == 2 and acc["config"]["threads"] == 1 and acc["value"] > 0
    # the paper grid: 6 ACCs of 6,550 updates, 36 ACCAs of 1,300
    assert (total["config"]["acc_updates"], total["config"]["acca_updates"]) == (6 * 6550, 36 * 1300)
    expected = (6 * 6550 / acc["value"] + 36 * 1300 / acca["value"]) / 60
    assert abs(total["value"] - expected) < 1e-9 and total["unit"] == "min"
    # the learned ACC inside the 24 ACCA runs on it: 1,500 env steps of 10 decisions each while training,
    # and five evaluations of ten 15-step episodes
    rate = float32["grid_learned_acc_decisions_per_sagent=acc, experiment=paper"]
    spent = float32["grid_learned_acc_time"]
    assert rate["config"]["jobs"] == 2 and rate["unit"] == "decisions/s" and rate["value"] > 0
    assert spent["config"]["decisions"] == 24 * (1500 + 5 * 10 * 15) * 10
    assert abs(spent["value"] - 24 * 2250 * 10 / rate["value"] / 60) < 1e-9 and spent["unit"] == "min"
    # and 24 frames at once, as the population grid's held-out drives side by side take them
    batched = float32["grid_learned_acc_batched_decisions_per_sagent=acc, experiment=paper"]
    assert batched["config"]["batch"] == 24 and batched["unit"] == "decisions/s" and batched["value"] > 0
