"""The hand-written DQN agent (eq. 2): online and target Q-networks, epsilon-greedy acting, TD updates.

It knows nothing of driving: the same agent learns CartPole from vectors and the ACC from pixels.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from dqn_btom.dqn.acting import ActingCopy, acting_copy
from dqn_btom.dqn.config import DQNConfig, linear_schedule
from dqn_btom.dqn.networks import QNetwork
from dqn_btom.dqn.precision import resolve
from dqn_btom.dqn.replay import Batch, Observation


class DQNAgent:
    """``act(obs, eval_mode)`` and ``update(batch) -> metrics`` around an online and a target Q-network."""

    def __init__(
        self,
        observation_space: gym.Space,
        action_space: gym.spaces.Discrete,
        config: DQNConfig,
        total_timesteps: int,
        seed: int = 0,
        aux_outputs: int = 0,
    ) -> None:
        if not isinstance(action_space, gym.spaces.Discrete):
            raise TypeError(f"DQN needs a Discrete action space, got {type(action_space).__name__}")
        for key, value, low in (("total_timesteps", total_timesteps, 1), ("aux_outputs", aux_outputs, 0)):
            if not isinstance(value, (int, np.integer)) or value < low:
                raise ValueError(f"DQNAgent {key} must be an integer >= {low}, got {value!r}")
        self.config = config
        self.n_actions = int(action_space.n)
        self.total_timesteps = total_timesteps
        torch.manual_seed(seed)
        self.aux_outputs = aux_outputs if config.aux_weight > 0 else 0
        self.online = QNetwork(observation_space, self.n_actions, config.network, self.aux_outputs)
        self.target = copy.deepcopy(self.online).requires_grad_(False)
        # the greedy policy's weights: the online net's, or their moving average (policy_ema)
        self.average = copy.deepcopy(self.online).requires_grad_(False) if config.policy_ema > 0 else None
        self._optimizer: torch.optim.Adam | None = None  # built when first asked for (``optimizer``)
        self.rng = np.random.default_rng(seed)
        self.augment_generator = torch.Generator().manual_seed(seed)
        self.steps = 0  # exploratory act() calls, i.e. env steps taken while learning
        self.updates = 0
        self._bfloat16 = resolve(config.precision) == "bfloat16"  # auto: what this CPU runs natively
        self._acting: dict[int, ActingCopy | None] = {}  # per network: its copy for one observation

    @property
    def optimizer(self) -> torch.optim.Adam:
        """The online network's optimizer, built at its first use: an agent that only acts (an evaluation,
        a safety campaign's worker) never builds one, and never imports what it pulls in (torch._dynamo:
        seconds a process). Adam draws no random numbers, so when it is built changes nothing."""
        if self._optimizer is None:
            # fused: one kernel for the whole update on CPU, measurably faster than the per-tensor loop
            self._optimizer = torch.optim.Adam(
                self.online.parameters(), lr=self.config.learning_rate, fused=True
            )
        return self._optimizer

    @property
    def greedy(self) -> QNetwork:
        """The network greedy actions come from: the moving average where ``policy_ema`` > 0."""
        return self.online if self.average is None else self.average

    def _autocast(self) -> torch.autocast:
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=self._bfloat16)

    @property
    def epsilon(self) -> float:
        c = self.config
        duration = int(c.exploration_fraction * self.total_timesteps)
        return linear_schedule(c.exploration_initial, c.exploration_final, duration, self.steps)

    def act(self, obs: Observation, eval_mode: bool = False) -> int:
        """Greedy in ``eval_mode``; else epsilon-greedy, and the step counts towards the schedule."""
        if not eval_mode:
            epsilon = self.epsilon
            self.steps += 1
            if self.rng.random() < epsilon:
                return int(self.rng.integers(self.n_actions))
        q, _ = self._one(self.greedy if eval_mode else self.online, obs)
        return int(np.argmax(q))

    def q_and_aux(self, obs: Observation) -> tuple[np.ndarray, np.ndarray | None]:
        """Q(obs, .) and the auxiliary head's prediction (None without one) for one observation."""
        return self._one(self.greedy, obs)

    def q_and_aux_many(self, observations: list[Observation]) -> list[tuple[np.ndarray, np.ndarray | None]]:
        """:meth:`q_and_aux` for several observations in one batched forward pass of the greedy network
        (separable, not folded: in a batch the fold's dense arithmetic costs more than it saves)."""
        first = observations[0]
        if isinstance(first, Mapping):
            stacked: Observation = {k: np.stack([np.asarray(o[k]) for o in observations]) for k in first}
        else:
            stacked = np.stack([np.asarray(o) for o in observations])
        with torch.inference_mode(), self._autocast():
            q, aux = self.greedy.forward_with_aux(self._tensors(stacked, batched=True))
        q_rows = q.float().numpy()
        aux_rows = None if aux is None else aux.float().numpy()
        return [(q_rows[i], None if aux_rows is None else aux_rows[i]) for i in range(len(observations))]

    def _one(self, net: QNetwork, obs: Observation) -> tuple[np.ndarray, np.ndarray | None]:
        """``net.forward_with_aux`` on one observation: in NumPy with its separable convolutions folded
        (dqn/acting.py; less than half the time of PyTorch at batch 1, the same Q-values up to float
        rounding), or through PyTorch under bfloat16 autocast, whose rounding is that setting's point."""
        if id(net) not in self._acting:
            self._acting[id(net)] = None if self._bfloat16 else acting_copy(net)
        acting = self._acting[id(net)]
        if acting is not None:
            return acting(obs)
        with torch.inference_mode(), self._autocast():
            q, aux = net.forward_with_aux(self._tensors(obs, batched=False))
        return q[0].float().numpy(), None if aux is None else aux[0].float().numpy()

    def _weights_changed(self) -> None:
        for acting in self._acting.values():
            if acting is not None:
                acting.invalidate()

    def q_values(self, obs: Observation) -> np.ndarray:
        """Q(obs, .) for a batch of observations, as numpy."""
        with torch.inference_mode(), self._autocast():
            return self.greedy(self._tensors(obs, batched=True)).float().numpy()

    def update(self, batch: Batch) -> dict[str, float]:
        """One gradient step on the TD error of eq. (2), then the target network's update."""
        c = self.config
        obs = self._tensors(batch.obs, batched=True, augment=True)
        next_obs = self._tensors(batch.next_obs, batched=True, augment=True)
        action = torch.from_numpy(batch.action).long()
        reward = torch.from_numpy(batch.reward)
        not_done = 1.0 - torch.from_numpy(batch.terminated).float()
        discount = torch.from_numpy(batch.discount)  # gamma^m for an m-step return (gamma for m = 1)
        with torch.no_grad(), self._autocast():
            next_value = self._next_value(next_obs)
            td_target = reward + discount * not_done * next_value  # eq. (2): r + gamma max_a Q'(s', a)
        with self._autocast():
            inputs, aux = self.online.head_inputs(obs)
            q = self.online.head(inputs).float().gather(1, action[:, None]).squeeze(1)
        if c.action_gap > 0:  # advantage learning: minus alpha (V'(s) - Q'(s, a))
            td_target = td_target - c.action_gap * self._action_gap(obs, inputs, action)
        loss = td_loss = F.huber_loss(q, td_target, delta=c.huber_delta)
        metrics = {}
        if aux is not None:  # auxiliary regression from the same image features
            aux_loss = auxiliary_loss(aux.float(), batch)
            loss = td_loss + c.aux_weight * aux_loss
            metrics["losses/aux_loss"] = aux_loss.item()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.online.parameters(), c.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        self._update_policy_average()
        self._update_target()
        self._weights_changed()
        return {
            "losses/td_loss": td_loss.item(),
            "losses/q_values": q.mean().item(),
            "losses/grad_norm": grad_norm.item(),
            **metrics,
        }

    def _next_value(self, next_obs: dict[str, torch.Tensor] | torch.Tensor) -> torch.Tensor:
        """max_a Q'(s', a) of eq. (2); with double DQN the online net picks the action, the target values
        it. When the heads read only the affordances, one online perception pass serves both heads."""
        if self.online.head_reads_affordances_only:
            inputs, _ = self.online.head_inputs(next_obs)
            online, target = self.online.head, self.target.head
        else:
            inputs, online, target = next_obs, self.online, self.target
        next_q = target(inputs).float()
        if not self.config.double_dqn:
            return next_q.max(dim=1).values
        return next_q.gather(1, online(inputs).argmax(dim=1, keepdim=True)).squeeze(1)

    def _action_gap(self, obs: Any, inputs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """max_b Q'(s, b) - Q'(s, a) by the target net; from the online pass's affordances where the
        heads read only those (no second perception pass)."""
        with torch.no_grad(), self._autocast():
            if self.online.head_reads_affordances_only:
                values = self.target.head(inputs.detach()).float()
            else:
                values = self.target(obs).float()
        return values.max(dim=1).values - values.gather(1, action[:, None]).squeeze(1)

    def _update_policy_average(self) -> None:
        """The moving average of the online weights that acts greedily (``policy_ema``), if any."""
        if self.average is not None:
            average_into(self.average, self.online, self.config.policy_ema)

    def _update_target(self) -> None:
        """The target net after an update: averaged in with ``tau`` < 1, else copied every
        ``target_update_interval`` updates."""
        c = self.config
        if c.tau < 1.0:
            average_into(self.target, self.online, c.tau)
        elif self.updates % c.target_update_interval == 0:
            self.target.load_state_dict(self.online.state_dict())

    # ------------------------------------------------------------------------------ tensors
    def _tensors(
        self, obs: Observation, batched: bool, augment: bool = False
    ) -> dict[str, torch.Tensor] | torch.Tensor:
        if not isinstance(obs, Mapping):
            tensor = torch.as_tensor(np.asarray(obs))
            return tensor if batched else tensor.unsqueeze(0)
        out = {}
        for key, value in obs.items():
            tensor = torch.as_tensor(np.asarray(value))
            out[key] = tensor if batched else tensor.unsqueeze(0)
        image_key = self.online.image_key
        if augment and self.config.augment_shift and image_key is not None:
            out[image_key] = random_shift(out[image_key], self.config.augment_shift, self.augment_generator)
        return out

    # ------------------------------------------------------------------------------ state
    def load_policy(self, state: Mapping[str, Any]) -> None:
        """The greedy policy of an agent's ``state_dict`` (a checkpoint's ``agent``), for acting only:
        the online weights, and their moving average where the checkpoint kept one."""
        self.online.load_state_dict(state["online"])
        if self.average is not None:
            self.average.load_state_dict(state.get("average") or state["online"])
        self._weights_changed()

    def state_dict(self) -> dict[str, Any]:
        return {
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "average": None if self.average is None else self.average.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "steps": self.steps,
            "updates": self.updates,
            "epsilon": self.epsilon,  # for inspection; it follows from steps
            "rng": self.rng.bit_generator.state,
            "augment_rng": self.augment_generator.get_state(),
            "config": asdict(self.config),
            "aux_outputs": self.aux_outputs,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        # keys added to DQNConfig since the checkpoint was written: their defaults, as they then acted
        saved = {**asdict(DQNConfig()), **state["config"]}
        if saved != asdict(self.config):
            changed = sorted(k for k in asdict(self.config) if saved.get(k) != asdict(self.config)[k])
            raise ValueError(
                f"checkpoint was made with a different DQN config (differs in: {', '.join(changed)})"
            )
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        if self.average is not None:
            self.average.load_state_dict(state["average"])
        self.optimizer.load_state_dict(state["optimizer"])
        self._weights_changed()
        self.steps, self.updates = int(state["steps"]), int(state["updates"])
        self.rng.bit_generator.state = state["rng"]
        self.augment_generator.set_state(state["augment_rng"])


def average_into(average: torch.nn.Module, source: torch.nn.Module, fraction: float) -> None:
    """Polyak averaging: ``average`` <- (1 - fraction) * ``average`` + fraction * ``source``, per
    parameter (two networks of one architecture)."""
    with torch.no_grad():
        for mine, theirs in zip(average.parameters(), source.parameters(), strict=True):
            mine.lerp_(theirs, fraction)


def auxiliary_loss(prediction: torch.Tensor, batch: Batch) -> torch.Tensor:
    """Mean squared error against ``extras["aux_targets"]``, over the rows still under their own goal
    (a target such as the gap error was recorded for that goal, not for a relabelled one)."""
    error = (prediction - torch.from_numpy(batch.extras["aux_targets"])).square().mean(dim=1)
    if batch.relabelled is None:
        return error.mean()
    kept = torch.from_numpy(~batch.relabelled).float()
    return (error * kept).sum() / kept.sum().clamp(min=1.0)


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator) -> torch.Tensor:
    """Pad NHWC images by ``pad`` (edge pixels repeated) and crop each back at a random integer offset.

    Works for any height and width: rows and columns are shifted independently.
    """
    n, h, w, _ = images.shape
    padded = F.pad(images.permute(0, 3, 1, 2).float(), (pad, pad, pad, pad), mode="replicate")
    padded = padded.to(images.dtype).permute(0, 2, 3, 1)  # back to NHWC
    dy = torch.randint(0, 2 * pad + 1, (n, 1, 1), generator=generator)
    dx = torch.randint(0, 2 * pad + 1, (n, 1, 1), generator=generator)
    rows = torch.arange(h).view(1, h, 1) + dy
    cols = torch.arange(w).view(1, 1, w) + dx
    return padded[torch.arange(n).view(n, 1, 1), rows, cols]
