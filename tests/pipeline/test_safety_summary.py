"""From drives to the campaign's numbers: the bound on a rate, and the perception error's tails."""

import math

import numpy as np
import pytest
from scipy import stats

from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.pipeline.safety import DriveRecord, DriveStart
from dqn_btom.pipeline.safety_summary import percentile, summarise, upper_bound


def test_the_upper_bound_is_clopper_pearsons_one_sided_95_percent():
    assert upper_bound(0, 1000) == pytest.approx(1 - 0.05 ** (1 / 1000))  # 0.30%: "0 of 1,000"
    for events, trials in ((0, 10), (3, 200), (6, 200)):
        bound = upper_bound(events, trials)
        assert stats.binom.cdf(events, trials, bound) == pytest.approx(0.05)
        assert bound > events / trials
    assert upper_bound(4, 200) < upper_bound(6, 200) and upper_bound(5, 5) == 1.0


def test_the_perception_error_is_summarised_by_true_distance_against_what_the_shield_assumed():
    start = DriveStart(set_gap=1.2, gap=1.2, ego_speed=8.0, start_time=0.0, seed=0)
    near = DriveRecord(start, min_distance=5.0, min_ttc=3.0, perception_errors=[0.1, -0.2, 0.9],
                       true_distances=[5.0, 10.0, 12.0], assumed_errors=[0.3, 0.3, 0.3])  # fmt: skip
    far = DriveRecord(start, collided=True, min_distance=0.0, min_ttc=0.0, perception_errors=[4.0],
                      true_distances=[40.0], assumed_errors=[0.5])  # fmt: skip
    out = summarise([near, far], ShieldConfig())
    assert out["collisions"] == 1 and out["collision_rate_upper95"] == pytest.approx(upper_bound(1, 2))
    assert out["min_distance"] == 0.0 and not math.isinf(out["min_ttc"])
    bands = out["perception"]["by_distance"]
    assert bands["0-6.5 m"]["decisions"] == 1 and bands["6.5-15 m"]["decisions"] == 2
    assert bands["6.5-15 m"]["beyond_bound"] == 0.5  # 0.9 m off where 0.3 m was assumed; 0.2 m within
    assert bands["30-inf m"]["over_max"] == 4.0 and out["perception"]["beyond_bound"] == 0.5
    assert np.isclose(out["perception"]["under_max"], 0.2)


def test_a_percentile_between_drives_that_never_closed_in_is_infinite_not_nan():
    assert percentile([math.inf], 1) == math.inf and percentile([math.inf, math.inf, 3.0], 90) == math.inf
    assert percentile([2.0, math.inf], 50) == math.inf  # between a finite and an infinite value
    assert percentile([1.0, 2.0] + [math.inf] * 99, 1) == 2.0  # exactly on the last finite one
    finite = np.random.default_rng(0).exponential(size=1000)
    assert percentile(finite, 1) == np.percentile(finite, 1)  # the same bits where all are finite
    start = DriveStart(set_gap=1.2, gap=3.0, ego_speed=8.0, start_time=0.0, seed=0)
    apart = DriveRecord(start, min_distance=20.0, min_ttc=math.inf)
    assert summarise([apart, apart])["min_ttc_p1"] == math.inf
