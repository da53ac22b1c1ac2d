import math

import pytest

from dqn_btom.envs import ACCAEnv
from dqn_btom.envs.acca import DECREASE
from dqn_btom.evaluate import acc_metrics, acca_metrics, evaluate_policy


def test_table1_fields_from_intervals():
    steps = [
        {"success": s, "set_gap": g, "interventions": n, "collision": False}
        for s, g, n in [(True, 1.2, 0), (True, 1.4, 0), (False, 2.6, 2), (False, 2.4, 1)]
    ]
    m = acca_metrics(steps, interval=10.0)
    assert m["success_rate"] == 0.5 and m["fail_rate"] == 0.5 and m["mean_set_gap"] == pytest.approx(1.9)
    assert m["mean_gap_success"] == pytest.approx(1.3) and m["mean_gap_failure"] == pytest.approx(2.5)
    assert m["gap_difference"] == pytest.approx(1.2)
    assert m["interventions_per_minute"] == pytest.approx(3 / (40 / 60))
    assert math.isnan(acca_metrics(steps[2:], 10.0)["mean_gap_success"])  # no success: undefined, not 0


def test_acc_metrics_count_zones_and_gap_error():
    steps = [
        {"gap": 2.0, "set_gap": 2.0, "zone": "green", "collision": False},
        {"gap": 0.8, "set_gap": 2.0, "zone": "red", "collision": True},
    ]
    m = acc_metrics(steps, episodes=1)
    assert m["collision_rate"] == 1.0 and m["time_in_red"] == 0.5 and m["time_in_green"] == 0.5
    assert m["rms_gap_error"] == pytest.approx(math.sqrt(1.2**2 / 2))


def test_an_acca_evaluation_is_one_continuing_run():
    env = ACCAEnv({"driver": "aggressive", "max_steps": 3})
    m = evaluate_policy(env, lambda obs, info: DECREASE, episodes=2, seed=0)
    assert m["episodes"] == 2
    assert env.set_gap == pytest.approx(5.0 - 6 * 0.2)  # the second episode went on from the first's gap
