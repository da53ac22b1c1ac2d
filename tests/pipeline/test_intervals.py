"""Interval estimates over seeds and the rule a bar is judged by."""

import math

import pytest

from dqn_btom.pipeline.intervals import Interval, all_met, claim, keeps, over_seeds, stratified


def test_the_interval_of_three_seeds_is_their_range():
    # each seed drawn three times running has chance 1/27 > 2.5%: the 95% interval reaches the extremes,
    # so with three seeds a bar is met only where every seed meets it
    found = over_seeds([0.70, 0.80, 0.90])
    assert (found.low, found.point, found.high) == pytest.approx((0.70, 0.80, 0.90))
    five = over_seeds([0.70, 0.75, 0.80, 0.85, 0.90])  # 1/3125 each: the interval lies inside the range
    assert 0.70 < five.low < 0.80 < five.high < 0.90


def test_more_seeds_of_the_same_spread_give_a_narrower_interval():
    three, thirty = over_seeds([0.6, 0.8, 1.0]), over_seeds([0.6, 0.8, 1.0] * 10)
    assert thirty.point == pytest.approx(three.point)
    assert thirty.high - thirty.low < (three.high - three.low) / 2


def test_the_interval_is_the_same_on_every_call():
    assert over_seeds([0.3, 0.9, 0.5, 0.6]) == over_seeds([0.3, 0.9, 0.5, 0.6])


def test_seeds_that_agree_give_the_point_itself():
    assert over_seeds([0.75, 0.75, 0.75]) == Interval(0.75, 0.75, 0.75)


def test_one_seed_has_a_point_but_no_interval_and_a_missing_seed_has_neither():
    one = over_seeds([0.8])
    assert one.point == 0.8 and math.isnan(one.low) and math.isnan(one.high) and not one.defined
    assert over_seeds([0.8, 0.9]).defined
    assert math.isnan(over_seeds([0.8, math.nan, 0.9]).point)
    assert math.isnan(over_seeds([0.8, None, 0.9]).point)


def test_the_stratified_interval_resamples_each_cell_apart():
    # a pooled bootstrap would mix the cells' seeds; stratified, a cell's seeds stay in that cell, so two
    # cells of identical seeds have no spread at all, however far apart the cells are
    assert stratified([[0.2, 0.2], [0.9, 0.9]]) == Interval(0.55, 0.55, 0.55)
    spread = stratified([[0.2, 0.4], [0.9, 0.9]])
    assert spread.point == pytest.approx(0.6) and spread.low == pytest.approx(0.55)
    assert spread.high == pytest.approx(0.65)


@pytest.mark.parametrize(
    ("seeds", "at_least", "met"),
    [
        ([0.96, 0.97, 0.98], True, True),
        ([0.99, 0.99, 0.90], True, False),  # the mean clears 0.95, the interval does not
        ([0.2, 0.25, 0.28], False, True),
        ([0.1, 0.1, 0.32], False, False),  # the mean within 0.3, the interval not
        ([0.99], True, False),  # one seed: no interval, no claim
    ],
)
def test_a_bar_is_met_only_where_the_whole_interval_clears_it(seeds, at_least, met):
    bar = 0.95 if at_least else 0.3
    judged = claim("t", "cell", seeds, bar, at_least)
    assert judged.met is met
    assert judged.as_dict()["met"] is met and judged.as_dict()["per_seed"] == seeds


def test_no_claims_meet_no_target():
    assert all_met([]) is False
    assert all_met([claim("t", "a", [1.0, 1.0], 0.9, True)]) is True


def test_intervals_overlap_only_where_they_share_a_value():
    a = Interval(0.5, 0.4, 0.6)
    assert a.overlaps(Interval(0.7, 0.6, 0.8)) and not a.overlaps(Interval(0.8, 0.7, 0.9))
    assert not a.overlaps(Interval(0.5, math.nan, math.nan))
    assert Interval.from_dict({"point": 0.5, "low": None, "high": None}).overlaps(a) is False


def test_the_text_of_an_interval_shows_what_there_is():
    assert str(Interval(0.5, 0.4, 0.6)) == "0.50 [0.40, 0.60]"
    assert str(Interval(0.5, math.nan, math.nan)) == "0.50"
    assert str(Interval(math.nan, math.nan, math.nan)) == "—"


def test_a_range_is_kept_only_by_an_interval_inside_it_and_no_interval_keeps_any_bound():
    inside, across = Interval(0.9, 0.86, 0.94), Interval(0.9, 0.86, 0.97)
    assert keeps(inside, 0.85, 0.95) and not keeps(across, 0.85, 0.95)
    assert keeps(across, 0.85, None) and not keeps(across, None, 0.95)
    assert not keeps(Interval(0.9, math.nan, math.nan), 0.0, None)
