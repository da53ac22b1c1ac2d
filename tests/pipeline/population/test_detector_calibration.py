"""The change detector's calibration: a recorded run's log predictive ratios, replayed through the
CUSUM, give the flags the filter itself raises; the rule picks the lowest threshold within budget."""

import json
from dataclasses import replace

import numpy as np
import pytest

from dqn_btom.controllers import BeliefGreedyAssistant
from dqn_btom.drivers.belief import BeliefConfig, BeliefFilter
from dqn_btom.envs.acca import ACCAConfig, ACCAEnv
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline.evaluate import SEEDS
from dqn_btom.pipeline.population import cell
from dqn_btom.pipeline.population import detector_calibration as calibration
from dqn_btom.pipeline.population.grid import PopulationGrid
from tests.pipeline.one_line import refused


def _likelihoods(switch_at=40, checks=80, seed=0):
    """Observations of a preferred gap near 1.5 s, then (unannounced) near 5 s."""
    rng = np.random.default_rng(seed)
    grid = BeliefFilter().grid
    centres = [1.5 if t < switch_at else 5.0 for t in range(checks)]
    return [-0.5 * ((grid - c - 0.3 * rng.standard_normal()) / 0.6) ** 2 for c in centres]


def _flags(config, likelihoods):
    belief = BeliefFilter(config)
    flags, ratios = [], []
    for log_likelihood in likelihoods:
        belief.predict()
        flags.append(int(belief.update(log_likelihood)))
        ratios.append([belief.last_log_ratio])
    return flags, ratios


@pytest.mark.parametrize("threshold", [2.0, 5.0, 8.0])
def test_a_recording_replayed_at_a_threshold_flags_first_where_the_filter_at_it_does(threshold):
    likelihoods = _likelihoods()
    never, ratios = _flags(BeliefConfig(change_threshold=calibration.RECORD_ONLY), likelihoods)
    real, _ = _flags(BeliefConfig(change_threshold=threshold), likelihoods)
    assert not any(never)
    assert min(r for [r] in ratios) < 0  # the statistic restarts along the way: the replay must too
    replayed = calibration.replay_flags(ratios, threshold)
    assert 40 <= real.index(1) <= 42
    assert replayed.index(1) == real.index(1)


@pytest.mark.parametrize("allowance", [0.0, 0.05])
def test_a_runs_own_ratios_replayed_at_its_threshold_give_its_flags_interval_by_interval(allowance):
    belief = BeliefConfig(drift=0.0175, change_threshold=6.0, change_allowance=allowance)
    config = ACCAConfig(belief=belief, set_to="belief")
    env = ACCAEnv(config)
    recorder = calibration.RatioRecorder(env)
    act = BeliefGreedyAssistant(config.gap_floor, config.gap_max, config.gap_step, can_set=True).act
    obs, info = env.reset(seed=3, options={"driver": "aggressive"})
    flagged, interventions, to_flag = [], [], []
    for interval in range(60):
        if interval == 20:
            env.change_driver("conservative")
        before = env.belief.changes
        obs, _, terminated, truncated, info = env.step(act(obs, info))
        flagged.append(env.belief.changes - before)
        interventions.append(info["interventions"])
        to_flag.append(info["interventions_to_flag"])
        if terminated or truncated:
            obs, info = env.reset()
    events = recorder.take()
    assert len(events) == 60 and sum(flagged) >= 1
    assert calibration.replay_flags(calibration.ratios_of(events), 6.0, allowance) == flagged
    assert [sum(i for _, i in e) for e in events] == interventions  # every intervention's check marked
    first = next(k for k in range(20, 60) if flagged[k])
    expected = sum(interventions[20:first]) + to_flag[first]
    assert calibration.flag_delay(events, 20, 6.0, allowance) == expected
    assert recorder.take() == []


def test_a_flags_delay_counts_the_new_drivers_interventions_up_to_the_flagging_observation():
    events = [[(0.0, True)], [(5.0, True)], [(-1.0, False)], [(3.0, True), (4.0, True)], [(0.0, False)]]
    # the statistic 5, 4, 7 > 6 at the first observation of interval 3: 1 + 0 + 1, not that interval's 2
    assert calibration.flag_delay(events, after=1, threshold=6.0) == 2.0
    assert calibration.flag_delay(events, after=1, threshold=20.0) == float("inf")
    # less 1 each: 0, 4, 2, 4, then 7 at the second observation of interval 3
    assert calibration.flag_delay(events, after=1, threshold=6.0, allowance=1.0) == 3.0
    assert calibration.replay_flags(calibration.ratios_of(events), 6.0) == [0, 0, 0, 1, 0]


def _summary(alarms_clear, alarms_wet):
    rows = lambda alarms: [  # noqa: E731
        {"threshold": t, "false_alarms_per_10h": a}
        for t, a in zip(calibration.THRESHOLDS, alarms, strict=True)
    ]
    return {"clear_noon": rows(alarms_clear), "wet_sunset": rows(alarms_wet)}


def test_the_chosen_threshold_is_the_lowest_within_budget_in_every_weather():
    n = len(calibration.THRESHOLDS)
    clear = [3.0, 1.0, 0.4] + [0.0] * (n - 3)
    wet = [2.0, 0.3, 0.6, 0.5] + [0.0] * (n - 4)
    assert calibration.choose(_summary(clear, wet), budget=0.5) == calibration.THRESHOLDS[3]
    assert calibration.choose(_summary(clear, wet), budget=1.0) == calibration.THRESHOLDS[1]
    assert calibration.choose(_summary([9.0] * n, wet), budget=0.5) is None


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--drivers", "0"], "--drivers must lie in [1, 181] (the training drivers), got 0"),
        (["--drivers", "182"], "--drivers must lie in [1, 181] (the training drivers), got 182"),
        (["--budget", "nan"], "--budget must be a finite number >= 0, got nan"),
        (["--budget", "inf"], "--budget must be a finite number >= 0, got inf"),
        (["--grid", "nowhere.yaml"], "grid file nowhere.yaml not found"),
    ],
)
def test_bad_input_fails_in_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "calibration" / "out.json"
    error = refused(calibration.main, [*args, "--runs", str(tmp_path / "runs"), "--out", str(out)], capsys)
    assert message in error and not (tmp_path / "calibration").exists()


def test_without_the_acc_grids_acc_it_says_to_run_make_reproduce_first(tmp_path, capsys):
    args = ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out.json")]
    assert refused(calibration.main, args, capsys).endswith("run make reproduce first")
    assert not (tmp_path / "out.json").exists()


def test_a_cell_counts_what_the_detector_at_each_threshold_would_have_flagged(tmp_path):
    grid = PopulationGrid(
        acc="classical",
        eval_episodes=1,
        change_episodes=2,
        change_after=12,
        overrides=("agent.env.belief.drift=0.0175", "agent.env.set_to=belief"),
    )
    calibrated = calibration.calibrate_cell(grid, tmp_path, "clear_noon", seed=0, drivers=4, threads=1)
    assert calibrated["drivers"] == 4 and calibrated["hours"] == pytest.approx(4 * 15 * 10 / 3600)
    _, plan = builder.compose_plan(grid.run_overrides("clear_noon", 0, tmp_path))
    config = plan.env_config
    training = config.driver.training_drivers()[:4]
    act = cell.baselines(config)["belief_greedy"]
    for threshold in (6.0, 12.0):  # the detector itself at that threshold, on the same change drives
        env = ACCAEnv(
            replace(
                cell.env_configs(config)["belief_greedy"],
                belief=replace(config.belief, change_threshold=threshold),
            )
        )
        start = SEEDS.calibration + 1000
        rows = cell._change_drives(grid, training, [env], act, start)
        row = next(r for r in calibrated["rows"] if r["threshold"] == threshold)
        assert row["changes"] == 4
        assert row["within_2"] == sum(r["flag_interventions"] <= 2 for r in rows)
        assert row["flagged"] == sum(r["flag_interventions"] < float("inf") for r in rows)


def test_by_default_it_writes_a_new_record_under_the_runs_folder_and_no_tracked_file(tmp_path, monkeypatch):
    grid = tmp_path / "grid.yaml"
    grid.write_text(
        "name: tiny\nexperiment: quick\nseeds: [0]\nweathers: [clear_noon]\nacc: classical\n"
        "eval_episodes: 1\nchange_episodes: 1\nchange_after: 12\noverrides: [agent.env.set_to=belief]\n"
        "jobs: 1\n"
    )
    monkeypatch.chdir(tmp_path)
    calibration.main(["--grid", str(grid), "--drivers", "1"])
    (record,) = (tmp_path / "runs" / "reproduce" / "calibration").glob("detector-*.json")
    assert json.loads(record.read_text())["drivers"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.yaml", "runs"]  # no results/
