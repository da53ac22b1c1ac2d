"""The ACC that drives inside the ACCA env: the classical controller, or a trained DQN checkpoint."""

from __future__ import annotations

from dqn_btom import presets
from dqn_btom.controllers import ConstantTimeGapController
from dqn_btom.envs.acc import ACCEnv


class ClassicalACC:
    """The constant-time-gap controller, continuously (every physics step), on the true state."""

    def __init__(self, controller: ConstantTimeGapController | None = None) -> None:
        self.controller = controller or ConstantTimeGapController()

    def reset(self) -> None:
        pass

    def acceleration(self, acc_env: ACCEnv) -> float:
        w = acc_env.world
        return self.controller.acceleration(w.distance, w.ego_speed, w.lead_speed, acc_env.set_gap)


class LearnedACC:
    """A trained ACC: greedy actions of a DQN checkpoint, one per ACC decision period, on its pixels."""

    def __init__(self, checkpoint_path: str, acc_env: ACCEnv) -> None:
        from dqn_btom.dqn import DQNAgent, DQNConfig, NetworkConfig, checkpoint

        state = checkpoint.load(checkpoint_path, required=("agent",))
        saved = dict(state["agent"]["config"])
        saved["network"] = presets.build(NetworkConfig, saved["network"], "acc_checkpoint.network")
        config = presets.build(DQNConfig, saved, "acc_checkpoint")
        self.agent = DQNAgent(acc_env.observation_space, acc_env.action_space, config, total_timesteps=1)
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
