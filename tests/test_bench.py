import json

from dqn_btom.bench import main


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
