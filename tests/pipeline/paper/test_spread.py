"""Figures that show the spread over seeds: each seed drawn, and the DQN assistants' performance profile."""

import cv2
import pytest

from dqn_btom.pipeline.paper.claims import ASSISTANTS_ON
from dqn_btom.pipeline.paper.grid import Grid
from dqn_btom.pipeline.paper.spread import THRESHOLDS, figure_assistants, figure_profile, profile

GRID = Grid("g", "quick", (0, 1, 2), ("clear_noon", "wet_sunset"), ("aggressive",))


def acca(learned: dict[str, list[float]]) -> dict:
    def cell(values: dict[str, list[float]], names: tuple[str, ...]) -> dict:
        return {n: {s: {"success_rate": values.get(n, [0.5] * 3)[s]} for s in GRID.seeds} for n in names}

    return {
        acc: {w: {"aggressive": cell(learned if acc == "learned" else {}, names)} for w in GRID.weathers}
        for acc, names in ASSISTANTS_ON.items()
    }


def test_the_profile_is_the_share_of_runs_at_or_above_each_success_rate():
    found = profile(GRID, acca({"dqn_belief": [0.2, 0.6, 1.0]}), "learned", "dqn_belief")
    share = dict(zip(found["threshold"], found["share"], strict=True))
    assert share[0.0] == 1.0 and share[0.5] == pytest.approx(2 / 3) and share[1.0] == pytest.approx(1 / 3)
    assert all(a >= b for a, b in zip(found["share"], found["share"][1:], strict=False))  # never rises
    i = list(THRESHOLDS).index(0.5)
    assert found["low"][i] < found["share"][i] < found["high"][i]  # the seeds disagree there: a band


def test_seeds_that_agree_give_a_profile_without_a_band():
    found = profile(GRID, acca({"dqn_pixels": [0.7, 0.7, 0.7]}), "learned", "dqn_pixels")
    assert found["low"] == found["share"] == found["high"]


def test_both_figures_are_written(tmp_path):
    data = acca({"dqn_belief": [0.2, 0.6, 1.0]})
    figure_assistants(GRID, data, tmp_path / "assistants.png")
    curves = figure_profile(GRID, data, tmp_path / "profile.png")
    assert set(curves) == {"learned/dqn_pixels", "learned/dqn_belief", "classical/dqn_belief"}
    for name in ("assistants.png", "profile.png"):
        image = cv2.imread(str(tmp_path / name))
        assert image is not None and image.shape[1] > 500
