"""The learned ACC's two ceilings: the perception probe learns the gap from single frames, and the
control ceiling is the classical controller through the learned ACC's own protocol."""

import json

from dqn_btom.dqn import NetworkConfig
from dqn_btom.pipeline.paper.ceilings import main, perception_probe


def test_the_perception_probe_reads_the_gap_far_better_than_a_constant_guess():
    result = perception_probe(
        "clear_noon", frames=1536, epochs=8, batch_size=32, learning_rate=3e-3, network=NetworkConfig(width=8)
    )
    print(result)
    assert result["median_error_s"] < 0.5 * result["baseline_median_error_s"]  # measured 0.06 against 1.45


def test_the_command_prints_one_json_line_per_measurement(capsys):
    main(["--weathers", "clear_noon", "wet_sunset", "--skip-probe"])
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(line["name"], line["weather"]) for line in lines] == [
        ("control_ceiling", "clear_noon"),
        ("control_ceiling", "wet_sunset"),
    ]
    assert all(row["error"] < 0.5 for row in lines[0]["rows"])  # measured 0.04-0.45 s
