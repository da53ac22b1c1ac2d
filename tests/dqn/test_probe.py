"""The supervised image probe: it learns what an image shows (better than the mean), comes back whole
from its state, and refuses a training it cannot run in one line."""

import numpy as np
import pytest

from dqn_btom.dqn import NetworkConfig
from dqn_btom.dqn.probe import ImageProbe, ProbeTraining

SMALL = NetworkConfig(width=8)


def _images(count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Images whose brightness is a value to regress and whose left half, bright or dark, a label."""
    rng = np.random.default_rng(seed)
    level = rng.uniform(0.1, 0.9, count)
    label = rng.random(count) < 0.5
    images = (rng.uniform(0, 40, (count, 16, 32, 3)) + 200 * level[:, None, None, None]).astype(np.uint8)
    images[label, :, :8] = 255
    return images, level, label


def test_the_probe_regresses_a_value_and_classifies_a_label_from_the_image():
    images, level, label = _images(600, 0)
    probe = ImageProbe(images.shape[1:], regressed=1, labels=1, network=SMALL)
    training = ProbeTraining(epochs=8, batch_size=32, label_weight=1.0)
    probe.fit(images, level[:, None], label[:, None], training, seed=0)
    test, test_level, test_label = _images(200, 1)
    values, probabilities = probe.predict(test)
    error = np.abs(values[:, 0] - test_level).mean()
    baseline = np.abs(level.mean() - test_level).mean()
    assert error < baseline / 3
    assert np.mean((probabilities[:, 0] > 0.5) == test_label) > 0.95


def test_a_probe_rebuilt_from_its_state_predicts_the_same():
    images, level, label = _images(64, 2)
    probe = ImageProbe(images.shape[1:], regressed=1, labels=1, network=SMALL)
    probe.fit(images, level[:, None], label[:, None], ProbeTraining(epochs=1), seed=0)
    again = ImageProbe.from_state(probe.state(), "test")
    for a, b in zip(probe.predict(images), again.predict(images), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "changes, message",
    [({"epochs": 0}, "epochs and batch_size must be >= 1"), ({"learning_rate": -1.0}, "must be > 0")],
)
def test_a_training_it_cannot_run_is_refused_in_one_line(changes, message):
    with pytest.raises(ValueError, match=message):
        ProbeTraining(**changes)


def test_with_a_score_the_late_epochs_best_weights_are_kept():
    images, level, label = _images(64, 3)
    probe = ImageProbe(images.shape[1:], regressed=1, labels=1, network=SMALL)
    seen, scripted = [], iter([3.0, 1.0, 2.0])

    def score(p: ImageProbe) -> float:
        seen.append(p.predict(images)[0])
        return next(scripted)

    training = ProbeTraining(epochs=6, late_share=0.5)  # epochs 3, 4 and 5 are scored
    assert probe.fit(images, level[:, None], label[:, None], training, seed=0, score=score) == [3.0, 1.0, 2.0]
    assert not np.array_equal(seen[1], seen[2])
    np.testing.assert_array_equal(probe.predict(images)[0], seen[1])
