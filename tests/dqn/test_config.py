"""DQNConfig: every refusal in one line with its exact message, and every inclusive edge accepted; the
exploration schedule."""

import re

import pytest

from dqn_btom.dqn.config import DQNConfig, linear_schedule


@pytest.mark.parametrize(
    ("key", "value", "error"),
    [
        ("gamma", 1.01, "dqn.gamma must lie in [0, 1], got 1.01"),
        ("gamma", -0.01, "dqn.gamma must lie in [0, 1], got -0.01"),
        ("tau", 0.0, "dqn.tau must lie in (0, 1], got 0.0"),
        ("tau", 1.01, "dqn.tau must lie in (0, 1], got 1.01"),
        *[(key, 0, f"dqn.{key} must be >= 1, got 0") for key in ("batch_size", "buffer_size", "train_freq")],
        *[(key, 0, f"dqn.{key} must be >= 1, got 0") for key in ("gradient_steps", "target_update_interval")],
        ("n_step", 0, "dqn.n_step must be >= 1, got 0"),
        ("learning_starts", -1, "dqn.learning_starts and dqn.augment_shift must be >= 0"),
        ("augment_shift", -1, "dqn.learning_starts and dqn.augment_shift must be >= 0"),
        ("exploration_initial", 1.01, "dqn.exploration_initial must lie in [0, 1], got 1.01"),
        ("exploration_final", -0.1, "dqn.exploration_final must lie in [0, 1], got -0.1"),
        ("exploration_fraction", 1.5, "dqn.exploration_fraction must lie in [0, 1], got 1.5"),
        ("huber_delta", 0.0, "dqn.huber_delta and dqn.max_grad_norm must be positive"),
        ("max_grad_norm", 0.0, "dqn.huber_delta and dqn.max_grad_norm must be positive"),
        ("aux_weight", float("nan"), "dqn.aux_weight must be finite, got nan"),
        ("aux_weight", float("inf"), "dqn.aux_weight must be finite, got inf"),
        ("huber_delta", float("nan"), "dqn.huber_delta must be finite, got nan"),
        ("learning_rate", float("nan"), "dqn.learning_rate must be finite, got nan"),
        ("aux_weight", -1.0, "dqn.aux_weight must be >= 0, got -1.0"),
        ("relabel_fraction", 1.5, "dqn.relabel_fraction must lie in [0, 1], got 1.5"),
        ("relabel_future", -0.5, "dqn.relabel_future must lie in [0, 1], got -0.5"),
        ("precision", "float16", "dqn.precision must be one of float32, bfloat16, auto, got 'float16'"),
    ],
)
def test_bad_config_fails_clearly(key, value, error):
    with pytest.raises(ValueError, match=f"^{re.escape(error)}$"):
        DQNConfig(**{key: value})


@pytest.mark.parametrize(
    "edge",
    [
        {"gamma": 0.0},
        {"gamma": 1.0},
        {"tau": 1.0},
        {"batch_size": 1, "buffer_size": 1, "train_freq": 1, "gradient_steps": 1, "n_step": 1},
        {"target_update_interval": 1, "learning_starts": 0, "augment_shift": 0},
        {"exploration_initial": 0.0, "exploration_final": 1.0, "exploration_fraction": 0.0},
        {"exploration_initial": 1.0, "exploration_final": 0.0, "exploration_fraction": 1.0},
        {"aux_weight": 0.0, "relabel_fraction": 0.0, "relabel_future": 1.0},
        {"relabel_fraction": 1.0, "relabel_future": 0.0, "precision": "bfloat16"},
        {"huber_delta": 1e-6, "max_grad_norm": 1e-6},
    ],
)
def test_every_range_includes_its_edges(edge):
    assert DQNConfig(**edge)  # each bound is inclusive where the docstring says so


@pytest.mark.parametrize("rate", [0.0, -1e-3])
def test_a_learning_rate_that_is_not_positive_is_refused_in_the_python_api_too(rate):
    with pytest.raises(ValueError, match="dqn.learning_rate must be positive"):
        DQNConfig(learning_rate=rate)


def test_the_schedule_is_flat_for_no_duration_and_starts_at_its_start_for_one_step():
    assert linear_schedule(1.0, 0.1, 0, 0) == 0.1 and linear_schedule(1.0, 0.1, 0, 5) == 0.1
    assert linear_schedule(1.0, 0.0, 1, 0) == 1.0 and linear_schedule(1.0, 0.0, 1, 1) == 0.0
