"""The ACCA task's config (dqn_btom/envs/acca_config.py): the shield on the set gap, and every bad
number refused in one line before anything runs."""

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dqn_btom.envs.acca import DECREASE, INCREASE, KEEP, SET
from dqn_btom.envs.acca_config import ACCAConfig, baseline_env_config, shielded_set_gap


@pytest.mark.parametrize(
    ("target", "expected"), [(3.33, 3.4), (3.29, 3.2), (5.0, 5.0), (100.0, 7.0), (-5.0, 1.2), (1.29, 1.2)]
)
def test_the_shield_sets_the_grid_gap_nearest_a_target_inside_the_safe_range(target, expected):
    config = ACCAConfig()
    assert shielded_set_gap(5.0, SET, config, target) == expected
    assert shielded_set_gap(5.0, KEEP, config, target) == 5.0  # a target matters to the set action only


NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])


@st.composite
def shield_configs(draw) -> dict[str, float]:
    """Mostly configs the schema accepts, any field of them now and then nan, inf or out of range."""
    floor = draw(st.floats(0.5, 7.5))
    ceiling = draw(st.floats(floor - 0.5, 7.5))
    values = {
        "gap_floor": floor,
        "gap_max": ceiling,
        "initial_set_gap": draw(st.floats(floor - 0.5, max(ceiling, floor) + 0.5)),
        "gap_step": draw(st.floats(-0.1, 3.0)),
    }
    spoiled = draw(st.sampled_from([None, *values]))  # at most one field nan or infinite
    if spoiled is not None:
        values[spoiled] = draw(NON_FINITE)
    return values


@settings(max_examples=400, deadline=None)
@example(  # the case that reached the shield before nan was refused in the Python API
    values={"gap_floor": 1.2, "gap_max": 7.0, "initial_set_gap": 5.0, "gap_step": math.nan},
    actions=[INCREASE],
    through_mapping=False,
)
@example(  # a bound with more than six decimals: rounding after the clip stepped below it
    values={"gap_floor": 2.0390625, "gap_max": 2.0390625, "initial_set_gap": 2.0390625, "gap_step": 1.0},
    actions=[INCREASE],
    through_mapping=False,
)
@given(
    values=shield_configs(),
    actions=st.lists(st.sampled_from([INCREASE, DECREASE, KEEP]), min_size=1, max_size=60),
    through_mapping=st.booleans(),
)
def test_under_any_config_the_schema_accepts_the_shield_keeps_the_set_gap_in_the_safe_range(
    values, actions, through_mapping
):
    try:
        config = ACCAConfig.from_mapping(values) if through_mapping else ACCAConfig(**values)
    except ValueError:
        return  # refused in one line, before anything ran
    assert all(map(math.isfinite, values.values()))  # nan and inf never get this far
    set_gap = config.initial_set_gap
    for action in actions:
        set_gap = shielded_set_gap(set_gap, action, config)
        assert math.isfinite(set_gap) and config.gap_floor <= set_gap <= config.gap_max


@pytest.mark.parametrize("key", ["gap_step", "gap_floor", "gap_max", "initial_set_gap", "interval"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_acca_number_is_refused_in_the_python_api_too(key, bad):
    with pytest.raises(ValueError, match=f"^acca.{key} must be finite, got {bad}$"):
        ACCAConfig(**{key: bad})


def test_the_baselines_drive_with_keep_where_a_learner_sets_in_its_place():
    paper = ACCAConfig(set_to="belief")
    assert baseline_env_config(paper) is paper  # keep there already: the same task
    restored = baseline_env_config(ACCAConfig(set_to="belief", keep_action=False, initial_set_gap=4.0))
    assert restored.keep_action and (restored.set_to, restored.initial_set_gap) == ("belief", 4.0)
