"""The ACC that drives inside the ACCA env: the classical controller, or a trained DQN checkpoint."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from dqn_btom import presets
from dqn_btom.controllers import ConstantTimeGapController
from dqn_btom.envs.acc import ACCConfig, ACCEnv


class ClassicalACC:
    """The constant-time-gap controller, continuously (every physics step), on the true state."""

    def __init__(self, controller: ConstantTimeGapController | None = None) -> None:
        self.controller = controller or ConstantTimeGapController()

    def reset(self) -> None:
        pass

    def acceleration(self, acc_env: ACCEnv) -> float:
        w = acc_env.world
        return self.controller.acceleration(w.distance, w.ego_speed, w.lead_speed, acc_env.set_gap)


def check_fits(
    trained: Mapping[str, Any] | None, acc: ACCConfig, gap_range: tuple[float, float] | None, where: str
) -> None:
    """Fail in one line, naming both values, where ``acc`` is not the ACC env the checkpoint learnt in:
    another camera, action set, decision period or frame stack, or set gaps outside its trained range."""
    if trained is None:
        return  # a checkpoint from before env configs were recorded: the weights' shapes still decide
    now = asdict(acc)
    checks = {
        "world.camera": (trained["world"]["camera"], now["world"]["camera"]),
        "accelerations": (list(trained["accelerations"]), list(now["accelerations"])),
        "decision_period": (trained["decision_period"], now["decision_period"]),
        "frame_stack": (trained["frame_stack"], now["frame_stack"]),
    }
    for key, (then, here) in checks.items():
        if then != here:
            raise ValueError(f"acc_checkpoint {where} was trained with acc.{key}={then}, this env has {here}")
    low, high = trained["set_gap_range"]
    if gap_range is not None and not (low - 1e-9 <= gap_range[0] and gap_range[1] <= high + 1e-9):
        raise ValueError(
            f"acc_checkpoint {where} was trained on set gaps [{low}, {high}] s; "
            f"the assistant would set [{gap_range[0]}, {gap_range[1]}] s"
        )


class LearnedACC:
    """A trained ACC: greedy actions of a DQN checkpoint, one per ACC decision period, on its pixels."""

    def __init__(
        self, checkpoint_path: str, acc_env: ACCEnv, gap_range: tuple[float, float] | None = None
    ) -> None:
        from dqn_btom.dqn import DQNAgent, DQNConfig, NetworkConfig, checkpoint

        state = checkpoint.load(checkpoint_path, required=("agent",))
        check_fits(state.get("env_config"), acc_env.config, gap_range, checkpoint_path)
        saved = dict(state["agent"]["config"])
        saved["network"] = presets.build(NetworkConfig, saved["network"], "acc_checkpoint.network")
        config = presets.build(DQNConfig, saved, "acc_checkpoint")
        self.agent = DQNAgent(
            acc_env.observation_space,
            acc_env.action_space,
            config,
            total_timesteps=1,
            aux_outputs=int(state["agent"].get("aux_outputs", 0)),
        )
        try:
            self.agent.online.load_state_dict(state["agent"]["online"])
        except RuntimeError as error:
            first = str(error).splitlines()[1].strip() if len(str(error).splitlines()) > 1 else str(error)
            raise ValueError(
                f"acc_checkpoint {checkpoint_path} does not fit this ACC env ({first})"
            ) from None
        self._period = round(acc_env.config.decision_period / acc_env.config.world.dynamics.dt)
        self._accelerations = acc_env.config.accelerations
        self._steps, self._accel = 0, 0.0

    def reset(self) -> None:
        self._steps = 0

    def acceleration(self, acc_env: ACCEnv) -> float:
        if self._steps % self._period == 0:
            acc_env.capture_frame()
            self._accel = self._accelerations[self.agent.act(acc_env.observation(), eval_mode=True)]
        self._steps += 1
        return self._accel
