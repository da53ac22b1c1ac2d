"""Training the shield's perception in an ACC run: the frames it learns from, the bound it measures
(covering every frame it was measured on), the reuse of a trained one, and its config's checks."""

import numpy as np
import pytest
import torch

from dqn_btom.dqn import NetworkConfig, checkpoint
from dqn_btom.dqn.probe import ImageProbe
from dqn_btom.envs import ACCConfig
from dqn_btom.envs.shield_perception import PERCEPTION_FILE, ShieldPerception
from dqn_btom.pipeline import perception
from dqn_btom.pipeline.perception import (
    PerceptionConfig,
    measure,
    measure_frames,
    render_frames,
    render_views,
)
from dqn_btom.world import CameraConfig, WorldConfig

CONFIG = ACCConfig(world=WorldConfig(camera=CameraConfig(height=16, width=32)), set_gap_range=(1.2, 3.0))


def test_the_frames_show_the_lead_at_log_uniform_distances_lit_in_about_half_anywhere_along_the_road():
    images, distances, lit = render_frames(CONFIG, 400, seed=0, nearest=0.5, farthest=70.0)
    assert images.shape == (400, 16, 32, 3) and images.dtype == np.uint8
    assert distances.min() >= 0.5 and distances.max() <= 70.0
    assert 0.35 < np.mean(distances < np.sqrt(0.5 * 70.0)) < 0.65  # the geometric middle halves them
    assert 0.4 < lit.mean() < 0.6
    again, _, _ = render_frames(CONFIG, 400, seed=0, nearest=0.5, farthest=70.0)
    np.testing.assert_array_equal(images, again)
    near = np.flatnonzero(distances < 3.0)[:2]
    assert not np.array_equal(images[near[0]], images[near[1]])


class Fixed(ImageProbe):
    """A probe whose readings are given: log distances and light probabilities, one per frame."""

    def __init__(self, values: np.ndarray, probabilities: np.ndarray) -> None:
        self.values, self.probabilities = values, probabilities

    def predict(self, images, batch=512):
        return self.values[:, None], self.probabilities[:, None]


def test_the_measured_bound_covers_every_frame_and_never_shrinks_with_distance():
    rng = np.random.default_rng(0)
    truth = np.exp(rng.uniform(np.log(0.5), np.log(70.0), 5000))
    perceived = truth * np.exp(rng.normal(0, 0.05, truth.size)) + rng.normal(0, 0.05, truth.size)
    perceived = np.maximum(perceived, 0.01)
    lit = rng.random(truth.size) < 0.5
    probabilities = np.where(lit, rng.uniform(0.3, 1.0, truth.size), rng.uniform(0.0, 0.6, truth.size))
    record = measure(Fixed(np.log(perceived), probabilities), np.zeros((truth.size, 1)), truth, lit)
    bound = ShieldPerception(None, {**record, "world": {}}).error
    assert all(abs(p - t) <= bound(p) + 1e-9 for p, t in zip(perceived, truth, strict=True))
    assert np.all(np.diff(record["error"]["bounds"]) >= 0)
    assert 0 < record["dark_below"] <= probabilities[lit].min()  # no lit frame reads surely dark
    assert record["by_true_distance"]["0-3 m"]["lit_read_dark"] == 0.0


def test_a_band_where_too_few_frames_were_perceived_takes_the_largest_error_of_all():
    truth = np.array([1.0] * 50 + [40.0] * 50)
    perceived = np.array([1.1] * 50 + [44.0] * 50)  # nothing read between 3 and 30 m
    record = measure(
        Fixed(np.log(perceived), np.full(100, 0.5)), np.zeros((100, 1)), truth, np.ones(100, bool)
    )
    bounds = dict(zip(record["error"]["knots"], record["error"]["bounds"], strict=True))
    assert bounds[0.0] == pytest.approx(0.1)
    assert bounds[10.0] == pytest.approx(4.0)


def test_an_acc_run_trains_one_once_and_again_only_for_another_config(tmp_path, monkeypatch):
    small = PerceptionConfig(frames=120, test_frames=120, epochs=1)
    monkeypatch.setattr(
        perception, "ImageProbe", lambda *a, **k: ImageProbe(*a, **k, network=NetworkConfig(width=8))
    )
    path = perception.ensure(CONFIG, small, 3, tmp_path)
    assert path == tmp_path / PERCEPTION_FILE
    trained = ShieldPerception.load(path)
    assert trained.record["trained"]["seed"] == 3 and trained.record["trained"]["config"]["frames"] == 120
    stamp = path.stat().st_mtime_ns
    perception.ensure(CONFIG, small, 3, tmp_path)
    assert path.stat().st_mtime_ns == stamp  # a resumed run keeps it
    perception.ensure(CONFIG, small, 4, tmp_path)
    assert ShieldPerception.load(path).record["trained"]["seed"] == 4
    # the same config and seed give the same file, byte for byte: runs and campaigns key on its content
    twin = perception.ensure(CONFIG, small, 4, tmp_path / "twin")
    assert twin.read_bytes() == path.read_bytes()


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"frames": 50}, "experiment.perception_frames must be 0 \\(no perception\\) or >= 100, got 50"),
        ({"epochs": 0}, "experiment.perception_epochs must be >= 1, got 0"),
        ({"nearest": 80.0}, "0 < nearest < farthest"),
        ({"learning_rate": float("nan")}, "perception.learning_rate must be finite, got nan"),
    ],
)
def test_a_perception_config_it_cannot_train_is_refused_in_one_line(changes, message):
    with pytest.raises(ValueError, match=message):
        PerceptionConfig(**changes)


def test_the_views_are_consecutive_steps_with_the_lead_in_range_and_the_egos_travel_since_each():
    images, distances, travel = render_views(CONFIG, 200, seed=0, nearest=0.5, farthest=70.0, frames=4)
    assert images.shape == (200, 4, 16, 32, 3)
    assert distances.min() >= 0.5 and distances.max() <= 70.0
    dt, top = CONFIG.world.dynamics.dt, CONFIG.world.dynamics.max_speed
    steps = -np.diff(travel, axis=1)  # the ego's travel in each step: its speed times dt, the same speed
    assert np.allclose(steps, steps[:, :1]) and steps.min() >= 0 and steps.max() <= top * dt + 1e-9
    assert np.all(travel[:, -1] == 0.0)
    closing = np.diff(distances, axis=1)
    assert (
        np.allclose(closing, closing[:, :1]) and np.abs(closing).max() > 0.3
    )  # leads at speeds of their own


def test_averaging_frames_with_their_own_noise_narrows_the_bound_and_the_egos_travel_is_taken_off():
    rng = np.random.default_rng(1)
    count, frames = 4000, 4
    newest = np.exp(rng.uniform(np.log(0.5), np.log(70.0), count))
    travel = np.outer(rng.uniform(0, 15, count), [0.15, 0.1, 0.05, 0.0])
    distances = newest[:, None] + 0.5 * travel  # a lead slower than the ego
    noisy = distances + rng.normal(0, 0.3, distances.shape)
    probe = Fixed(np.log(np.maximum(noisy, 0.01)).reshape(-1), np.zeros(count * frames))
    bounds = measure_frames(probe, np.zeros((count, frames, 1)), distances, travel)
    assert sorted(bounds) == ["2", "3", "4"]
    one = perception.error_bound(noisy[:, -1], np.abs(noisy[:, -1] - distances[:, -1]))
    at_10 = [dict(zip(b["knots"], b["bounds"], strict=True))[10.0] for b in (one, *bounds.values())]
    assert at_10[0] > at_10[1] > at_10[2] > at_10[3]  # iid noise: the more frames, the narrower
    assert at_10[3] < 0.7 * at_10[0]  # about half of one frame's tail at four: no travel left in it


def test_a_perception_measured_before_readings_of_several_frames_is_measured_again_not_retrained(
    tmp_path, monkeypatch
):
    small = PerceptionConfig(frames=120, test_frames=120, epochs=1)
    monkeypatch.setattr(
        perception, "ImageProbe", lambda *a, **k: ImageProbe(*a, **k, network=NetworkConfig(width=8))
    )
    path = perception.ensure(CONFIG, small, 3, tmp_path)
    trained = ShieldPerception.load(path)
    assert sorted(trained.record["error_frames"]) == ["2", "3", "4"]
    old = {k: v for k, v in trained.record.items() if k not in ("error_frames", "probe", "world")}
    checkpoint.save(path, ShieldPerception.payload(trained.probe, CONFIG, old))
    monkeypatch.setattr(perception, "train", lambda *a: pytest.fail("retrained"))
    perception.ensure(CONFIG, small, 3, tmp_path)
    again = ShieldPerception.load(path, frames=4)
    assert again.record["error_frames"] == trained.record["error_frames"]
    weights = zip(
        again.probe.state()["weights"].values(), trained.probe.state()["weights"].values(), strict=True
    )
    assert all(torch.equal(a, b) for a, b in weights)
