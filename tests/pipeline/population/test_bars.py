"""The population's bars judged seed by seed: the interval over seeds, not the pooled mean, meets a bar."""

import math

import pytest

from dqn_btom.pipeline.population import bars, page, report

from .cells import cell


def _claims(*cells: dict) -> dict[str, dict]:
    summary = report.summarise(list(cells))
    return {(t["cell"], t["target"]): t for t in bars.claims(summary)}


SUCCESS = "success >= 95% of the oracle's (held-out mean)"
COVERAGE = "90% credible interval covers the preferred gap 85-95%"


def test_every_seed_is_measured_on_its_own_cell():
    rows = _claims(cell(0, 0.6), cell(1, 0.8), cell(2, 0.7))
    success = rows[("clear_noon", SUCCESS)]
    assert success["per_seed"] == pytest.approx([0.6 / 0.8, 1.0, 0.7 / 0.8])  # the oracle's 0.8 each seed
    assert success["point"] == pytest.approx(0.875)
    assert success["low"] == pytest.approx(0.75) and success["high"] == pytest.approx(1.0)  # three seeds
    assert not success["met"]
    gained = rows[("clear_noon", "no worse than belief-greedy")]["per_seed"]
    assert gained == pytest.approx([-0.1, 0.1, 0.0])


def test_a_bar_the_mean_meets_is_not_met_while_a_seed_misses_it():
    # seeds 0.8, 0.8 and 0.68 of a 0.8 oracle: a mean of 0.95 of the oracle's, the last seed at 0.85
    missing = _claims(cell(0, 0.8), cell(1, 0.8), cell(2, 0.68))[("clear_noon", SUCCESS)]
    assert missing["point"] == pytest.approx(0.95) and missing["low"] == pytest.approx(0.85)
    assert not missing["met"]
    assert _claims(cell(0, 0.8), cell(1, 0.78), cell(2, 0.77))[("clear_noon", SUCCESS)]["met"]


def test_one_seed_gives_no_interval_and_meets_no_bar():
    rows = _claims(cell(0, 0.8))
    assert all(math.isnan(t["low"]) and not t["met"] for t in rows.values())


def test_a_range_needs_the_whole_interval_inside_it():
    inside = _claims(cell(0, 0.8, coverage=0.88), cell(1, 0.8, coverage=0.92))
    assert inside[("clear_noon", COVERAGE)]["met"]
    over = _claims(cell(0, 0.8, coverage=0.9), cell(1, 0.8, coverage=0.97))
    assert not over[("clear_noon", COVERAGE)]["met"]  # the mean, 0.935, lies inside


def test_each_weather_is_judged_on_its_own_seeds():
    wet = [cell(seed, 0.5, weather="wet_sunset") for seed in (0, 1)]
    rows = _claims(cell(0, 0.8), cell(1, 0.8), *wet)
    assert rows[("clear_noon", SUCCESS)]["met"] and not rows[("wet_sunset", SUCCESS)]["met"]


def test_the_page_shows_each_bars_interval_and_every_seed():
    summary = report.summarise([cell(0, 0.6), cell(1, 0.8), cell(2, 0.7)])
    summary["claims"] = bars.claims(summary)
    text = page.page({**summary, "machine": "m", "wall_time_s": 60.0})
    # (0.7 / 0.8 is 0.8749…)
    assert f"| clear_noon | {SUCCESS} | 0.88 [0.75, 1.00] | 0.75, 1.00, 0.87 | **no** |" in text
