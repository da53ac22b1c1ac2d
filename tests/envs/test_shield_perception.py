"""The shield's own perception as the shield reads it: its error bound, its three readings of the
lights, the checks that it was measured for this camera and weather, and its checkpoint."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from dqn_btom.dqn import NetworkConfig, checkpoint
from dqn_btom.dqn.probe import ImageProbe
from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc_policies import PerceivingAgent, ShieldedACC
from dqn_btom.envs.shield_perception import LIT_PROBABILITY, VIEW, ErrorBound, ShieldPerception
from dqn_btom.world import CameraConfig, WorldConfig

CONFIG = ACCConfig(world=WorldConfig(camera=CameraConfig(height=16, width=32)), set_gap_range=(1.2, 3.0))
RECORD = {"error": {"knots": [0.0, 10.0, 30.0], "bounds": [0.2, 1.0, 3.0], "growth": 0.5}, "dark_below": 0.02}


def _perception(config: ACCConfig = CONFIG) -> ShieldPerception:
    probe = ImageProbe((16, 32, 3), regressed=1, labels=1, network=NetworkConfig(width=8))
    return ShieldPerception(probe, ShieldPerception.payload(probe, config, RECORD)["perception"])


def test_the_error_bound_is_linear_between_its_knots_and_grows_beyond_the_last():
    bound = ErrorBound((0.0, 10.0, 30.0), (0.2, 1.0, 3.0), 0.5)
    assert bound(0.0) == pytest.approx(0.2)
    assert bound(5.0) == pytest.approx(0.6)
    assert bound(20.0) == pytest.approx(2.0)
    assert bound(40.0) == pytest.approx(3.0 + 0.5 * 10)


def test_the_error_bound_gives_np_interps_own_bits_at_knots_between_and_beyond_them():
    bound = ErrorBound((0.0, 3.0, 6.5, 10.0, 15.0, 22.0), (0.25, 0.42, 0.95, 1.47, 1.54, 3.38), 0.34)
    rng = np.random.default_rng(0)
    points = [*bound.knots, *rng.uniform(-5.0, 60.0, 5000), *rng.uniform(6.0, 16.0, 5000)]
    for d in points:
        beyond = max(d - bound.knots[-1], 0.0) * bound.growth
        assert bound(d) == float(np.interp(d, bound.knots, bound.bounds)) + beyond
    assert np.isnan(bound(float("nan")))


def test_the_lights_read_lit_above_the_threshold_dark_below_the_measured_one_and_unsure_between(monkeypatch):
    perception = _perception()
    readings = np.array([[np.log(8.0)], [np.log(20.0)], [np.log(40.0)]])
    probabilities = np.array([[LIT_PROBABILITY + 0.01], [0.01], [0.5]])
    monkeypatch.setattr(perception.probe, "predict", lambda frames: (readings, probabilities))
    frames = np.zeros((3, 16, 32, 6), np.uint8)  # two stacked frames: the newest three channels are read
    seen = perception.read(frames)
    assert [d for d, _ in seen] == pytest.approx([8.0, 20.0, 40.0])
    assert [lights for _, lights in seen] == [True, False, None]


def test_beyond_the_farthest_lead_it_was_measured_on_the_lights_read_unsure(monkeypatch):
    probe = ImageProbe((16, 32, 3), regressed=1, labels=1, network=NetworkConfig(width=8))
    record = {**RECORD, "trained": {"config": {"farthest": 30.0}}}
    perception = ShieldPerception(probe, ShieldPerception.payload(probe, CONFIG, record)["perception"])
    # the bound at 28 m is 2.8 m: a lead read there may lie beyond 30 m (at 26 m, 2.6 m: it may not)
    readings, dark = np.log([[26.0], [28.0], [31.0]]), np.full((3, 1), 0.001)
    monkeypatch.setattr(perception.probe, "predict", lambda frames: (readings, dark))
    seen = perception.read(np.zeros((3, 16, 32, 3), np.uint8))
    assert [lights for _, lights in seen] == [False, None, None]


def test_the_shield_reads_the_perception_not_the_acc_head_and_assumes_the_larger_error(monkeypatch):
    class Head:  # an ACC whose own head reads the lead 1 m away and lit
        aux_outputs = len(ACCEnv.AUX_TARGETS)

        def q_and_aux(self, obs):
            return np.arange(len(CONFIG.accelerations), dtype=float), np.full(self.aux_outputs, 0.02)

        def q_and_aux_many(self, observations):
            return [self.q_and_aux(o) for o in observations]

    perception = _perception()
    monkeypatch.setattr(perception, "read", lambda images: [(25.0, False)] * len(images))
    sees = PerceivingAgent(Head(), perception)
    q_values, aux = sees.q_and_aux({"image": np.zeros((16, 32, 3), np.uint8)})
    np.testing.assert_array_equal(q_values, np.arange(len(CONFIG.accelerations)))
    assert ShieldedACC.perceived_distance(aux) == pytest.approx(25.0)
    assert ShieldedACC.brake_lights(aux) is False
    shielded = ShieldedACC(sees, CONFIG, error=perception.error)
    assert shielded.shield.error(20.0) == pytest.approx(2.0)  # the measured bound, larger than 0.3 + 1.0
    assert shielded.shield.error(1.0) == pytest.approx(0.3)  # the configured one, larger than 0.28


def test_a_perception_measured_for_another_camera_or_weather_is_refused_in_one_line():
    perception = _perception()
    perception.check_fits(CONFIG, "here")
    other_camera = replace(CONFIG, world=replace(CONFIG.world, camera=CameraConfig(height=16, width=40)))
    with pytest.raises(ValueError, match="another camera"):
        perception.check_fits(other_camera, "here")
    wet = replace(CONFIG, world=replace(CONFIG.world, weather="wet_sunset"))
    with pytest.raises(ValueError, match="measured in weather 'clear_noon', this env's is 'wet_sunset'"):
        perception.check_fits(wet, "here")


def test_a_perception_checkpoint_comes_back_whole_and_one_of_another_kind_is_refused(tmp_path):
    perception = _perception()
    path = tmp_path / "perception.pt"
    checkpoint.save(path, ShieldPerception.payload(perception.probe, CONFIG, RECORD))
    again = ShieldPerception.load(path)
    frames = np.random.default_rng(0).integers(0, 255, (4, 16, 32, 3), dtype=np.uint8)
    assert again.read(frames) == perception.read(frames)
    assert again.error(12.0) == perception.error(12.0)
    assert ShieldPerception.beside(tmp_path / "best.pt") is not None
    assert ShieldPerception.beside(tmp_path / "elsewhere" / "best.pt") is None
    checkpoint.save(tmp_path / "agent.pt", {"agent": {}})
    with pytest.raises(ValueError, match="lacks perception"):
        ShieldPerception.load(tmp_path / "agent.pt")
    torch.save({"not": "ours"}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not a dqn_btom checkpoint"):
        ShieldPerception.load(tmp_path / "foreign.pt")


def _reading(perception: ShieldPerception, monkeypatch, readings: list[float], lit: list[float]) -> None:
    values, probabilities = np.log(np.array(readings))[:, None], np.array(lit)[:, None]
    monkeypatch.setattr(perception.probe, "predict", lambda frames: (values[: len(frames)], probabilities))


def test_a_reading_of_several_frames_averages_them_each_moved_to_now_and_takes_the_newest_lights(monkeypatch):
    record = {**RECORD, "error_frames": {"4": {"knots": [0.0, 30.0], "bounds": [0.1, 0.5], "growth": 0.1}}}
    probe = ImageProbe((16, 32, 3), regressed=1, labels=1, network=NetworkConfig(width=8))
    perception = ShieldPerception(probe, ShieldPerception.payload(probe, CONFIG, record)["perception"], 4)
    assert perception.error(30.0) == pytest.approx(0.5)  # the bound measured for four frames
    # the ego drove 1.2 m over the four frames (0.4 m a step); each read 0.2 m off, by turns
    _reading(perception, monkeypatch, [21.4, 20.6, 20.6, 19.8], [0.5, 0.5, 0.5, LIT_PROBABILITY + 0.1])
    frames = np.zeros((4, 16, 32, 3), np.uint8)
    ((distance, lights),) = perception.read_views([(frames, np.array([1.2, 0.8, 0.4, 0.0]))])
    assert distance == pytest.approx(20.0) and lights is True
    with pytest.raises(ValueError, match="a shield reading 4 frames needs each observation's 'shield_view'"):
        perception.read_observations([{"image": frames[0]}])
    ((again, _),) = perception.read_observations([{"image": frames[0], VIEW: (frames, [1.2, 0.8, 0.4, 0])}])
    assert again == pytest.approx(20.0)


def test_a_perception_not_measured_for_that_many_frames_is_refused_in_one_line(tmp_path):
    perception = _perception()
    path = tmp_path / "perception.pt"
    checkpoint.save(path, {"perception": perception.record})
    with pytest.raises(
        ValueError, match="measured for 1 frames a reading, not 3: python -m dqn_btom.pipeline.perception"
    ):
        ShieldPerception.load(path, frames=3)
