"""A frame-efficient circular replay buffer with explicit episode boundaries.

The buffer stores a timeline of observations, one slot per observation: an episode of T steps takes
T + 1 slots (its reset observation, then one per step, each with the action, reward and termination
that led to it). Nothing is stored twice: a transition is two neighbouring slots of one episode, and
an image stack of k frames is rebuilt at sample time from the last k slots (repeating the episode's
first frame, as the env's own stack does after a reset), so each uint8 frame exists once.

Because every episode keeps its real last observation, a truncated episode bootstraps from it, and only
``terminated`` cuts the bootstrap — the flaw of buffers that store ``next_obs`` only through the next
slot, where the reset observation overwrites a truncated episode's ending.

Capacity counts slots (observations). Sampling is vectorised; ``n_step > 1`` returns n-step returns
that stop at termination, at the episode's end and at the newest observation.

Optional per-slot ``extras`` (float vectors the env reports in ``info``) ride along: auxiliary targets
of each observation, and what a goal-conditioned reward needs to be recomputed, so that a
:class:`GoalRelabelling` can replay each transition under other goals (universal value functions).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

if TYPE_CHECKING:
    from dqn_btom.dqn.goals import GoalRelabelling

Observation = dict[str, np.ndarray] | np.ndarray


@dataclass
class Batch:
    """A sampled batch. ``discount`` is gamma**m for the m rewards summed into ``reward``; ``extras``
    holds each stored extra of ``obs`` (its auxiliary targets, say), recorded under the original goal:
    ``relabelled`` marks the rows replayed under another one."""

    obs: Observation
    action: np.ndarray
    reward: np.ndarray
    next_obs: Observation
    terminated: np.ndarray
    discount: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    relabelled: np.ndarray | None = None


class ReplayBuffer:
    """Replay for Box or Dict observations; a Dict ``image`` entry may be a stack of ``frame_stack`` frames.

    Call :meth:`start_episode` with each reset observation and :meth:`add` after each step; ``extras``
    names the float vectors (and their sizes) stored with every observation.
    """

    def __init__(
        self,
        capacity: int,
        observation_space: gym.Space,
        *,
        frame_stack: int = 1,
        image_key: str = "image",
        n_step: int = 1,
        gamma: float = 0.99,
        seed: int | None = None,
        extras: Mapping[str, int] | None = None,
    ) -> None:
        if capacity < 2:
            raise ValueError(f"replay capacity must be >= 2, got {capacity}")
        if n_step < 1 or frame_stack < 1:
            raise ValueError("replay n_step and frame_stack must be >= 1")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {gamma}")
        self.capacity, self.n_step, self.gamma, self.frame_stack = capacity, n_step, gamma, frame_stack
        self._dict = isinstance(observation_space, gym.spaces.Dict)
        spaces = dict(observation_space.spaces) if self._dict else {"": observation_space}
        self.image_key = image_key if image_key in spaces else None
        self._storage: dict[str, np.ndarray] = {}
        for key, space in spaces.items():
            shape = tuple(space.shape)
            if key == self.image_key:
                if shape[-1] % frame_stack:
                    raise ValueError(
                        f"image channels {shape[-1]} are not a multiple of frame_stack={frame_stack}"
                    )
                shape = (*shape[:-1], shape[-1] // frame_stack)  # one frame per slot
            self._storage[key] = np.zeros((capacity, *shape), dtype=space.dtype)
        self._extras = {k: np.zeros((capacity, int(n)), np.float32) for k, n in (extras or {}).items()}
        self._action = np.zeros(capacity, np.int64)
        self._reward = np.zeros(capacity, np.float32)
        self._terminated = np.zeros(capacity, bool)
        self._first = np.ones(capacity, bool)  # a reset observation: no transition ends here
        self._episode = np.full(capacity, -1, np.int64)  # global index of the episode's first slot
        self._written = 0  # slots ever written; slot i lives at i % capacity
        self._episode_start = -1
        self.rng = np.random.default_rng(seed)

    # -------------------------------------------------------------------------------- writing
    @property
    def extra_keys(self) -> tuple[str, ...]:
        return tuple(self._extras)

    def start_episode(self, obs: Observation, extras: Mapping[str, Any] | None = None) -> None:
        """Record the reset observation of a new episode (and its extras)."""
        self._episode_start = self._written
        self._write(obs, 0, 0.0, False, True, extras)

    def add(
        self,
        action: int,
        reward: float,
        next_obs: Observation,
        terminated: bool,
        extras: Mapping[str, Any] | None = None,
    ) -> None:
        """Record one step: the action taken, its reward, and the observation it led to (and its extras).

        A truncated episode needs nothing special: its last observation is kept as written here, and
        the next :meth:`start_episode` begins a new episode.
        """
        if self._episode_start < 0:
            raise RuntimeError("call start_episode(obs) with the reset observation before add()")
        self._write(next_obs, action, reward, terminated, False, extras)

    def _write(
        self,
        obs: Observation,
        action: int,
        reward: float,
        terminated: bool,
        first: bool,
        extras: Mapping[str, Any] | None,
    ) -> None:
        slot = self._written % self.capacity
        values = obs if self._dict else {"": obs}
        for key, store in self._storage.items():
            value = np.asarray(values[key])
            store[slot] = value[..., -store.shape[-1] :] if key == self.image_key else value
        if self._extras:
            missing = [k for k in self._extras if extras is None or k not in extras]
            if missing:
                raise KeyError(f"replay extras {missing} missing from this step")
            for key, store in self._extras.items():
                store[slot] = np.asarray(extras[key], np.float32).reshape(-1)
        self._action[slot], self._reward[slot] = action, reward
        self._terminated[slot], self._first[slot] = terminated, first
        self._episode[slot] = self._episode_start
        self._written += 1

    # -------------------------------------------------------------------------------- reading
    def __len__(self) -> int:
        """Transitions held (slots that end one), counting those whose history was partly overwritten."""
        stored = min(self._written, self.capacity)
        return int(stored - self._first[:stored].sum())

    @property
    def nbytes(self) -> int:
        """Bytes allocated by the buffer's arrays."""
        arrays = [
            *self._storage.values(),
            self._action,
            self._reward,
            self._terminated,
            self._first,
            self._episode,
            *self._extras.values(),
        ]
        return int(sum(a.nbytes for a in arrays))

    def _oldest(self) -> int:
        return max(0, self._written - self.capacity)

    def _valid(self, end: np.ndarray) -> np.ndarray:
        """Transitions ending at global slots ``end`` whose start observation (and stack) is still held."""
        slot = end % self.capacity
        start = end - 1
        earliest = np.maximum(start - (self.frame_stack - 1), self._episode[slot])
        return ~self._first[slot] & (start >= self._oldest()) & (earliest >= self._oldest())

    def sample(self, batch_size: int, relabel: GoalRelabelling | None = None) -> Batch:
        """A uniform batch of valid transitions (vectorised, with rejection of the few invalid slots);
        with ``relabel``, a share of it under other goals."""
        if len(self) == 0:
            raise RuntimeError("the replay buffer holds no transition yet")
        oldest, newest = self._oldest(), self._written - 1
        chosen = np.empty(0, np.int64)
        for _ in range(100):
            draw = self.rng.integers(oldest + 1, newest + 1, size=2 * batch_size)
            chosen = np.concatenate((chosen, draw[self._valid(draw)]))
            if len(chosen) >= batch_size:
                break
        else:
            raise RuntimeError("could not find enough valid transitions to sample from")
        end = chosen[:batch_size]
        obs = self._observation(end - 1)
        goals = self._draw_goals(relabel, obs, end) if relabel is not None else None
        reward, terminated, last, discount = self._n_step(end, relabel, goals)
        next_obs = self._observation(last)
        relabelled = np.zeros(len(end), bool)
        if goals is not None:
            rows, goal = goals
            obs[relabel.goal_key][rows] = goal
            next_obs[relabel.goal_key][rows] = goal
            relabelled[rows] = True
        return Batch(
            obs=obs,
            action=self._action[end % self.capacity],
            reward=reward,
            next_obs=next_obs,
            terminated=terminated,
            discount=discount,
            extras={k: v[(end - 1) % self.capacity] for k, v in self._extras.items()},
            relabelled=relabelled,
        )

    def _draw_goals(
        self, relabel: GoalRelabelling, obs: Observation, end: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Which rows are relabelled, and their new goals: uniform in the goal's range, or (a ``future``
        share) the goal met by what was achieved at a random later step of the same episode."""
        if not self._dict or relabel.goal_key not in self._storage:
            raise KeyError(f"relabelling needs a dict observation with a {relabel.goal_key!r} entry")
        if relabel.achieved_key not in self._extras:
            raise KeyError(f"relabelling needs the replay extra {relabel.achieved_key!r}")
        rows = np.flatnonzero(self.rng.random(len(end)) < relabel.fraction)
        shape = (len(rows), *obs[relabel.goal_key].shape[1:])
        goal = self.rng.uniform(relabel.low, relabel.high, shape)
        future = np.flatnonzero(self.rng.random(len(rows)) < relabel.future)
        if len(future):
            later = self._later_slots(end[rows[future]], relabel.horizon)
            achieved = self._extras[relabel.achieved_key][later % self.capacity]
            met = np.asarray(relabel.achieved_goal(achieved)).reshape(len(future), *shape[1:])
            goal[future] = np.clip(met, relabel.low, relabel.high)
        return rows, goal.astype(self._storage[relabel.goal_key].dtype)

    def _later_slots(self, end: np.ndarray, horizon: int) -> np.ndarray:
        """A uniformly drawn slot among ``end`` and the next ``horizon - 1`` of the same episode."""
        ids = end[:, None] + np.arange(horizon)[None, :]
        same = (ids <= self._written - 1) & (
            self._episode[ids % self.capacity] == self._episode[end % self.capacity][:, None]
        )
        count = np.cumprod(same, axis=1).sum(axis=1)  # offsets before the episode (or the data) ends
        return end + (self.rng.random(len(end)) * count).astype(np.int64)

    def _n_step(
        self,
        end: np.ndarray,
        relabel: GoalRelabelling | None = None,
        goals: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sum up to n rewards from ``end`` on, within one episode, stopping after a termination; the
        relabelled rows' rewards are recomputed under their new goals."""
        offsets = np.arange(self.n_step)
        ids = end[:, None] + offsets[None, :]
        slots = ids % self.capacity
        in_episode = (ids <= self._written - 1) & (
            self._episode[slots] == self._episode[end % self.capacity][:, None]
        )
        terminated_here = self._terminated[slots] & in_episode
        # a step counts if every earlier step in the window was in the episode and not terminal
        ended_before = (
            np.cumsum(
                np.concatenate((np.zeros((len(end), 1), bool), terminated_here[:, :-1]), axis=1), axis=1
            )
            > 0
        )
        counts = np.cumprod(in_episode, axis=1).astype(bool) & ~ended_before
        steps = counts.sum(axis=1)
        rewards = self._reward[slots]
        if goals is not None and len(goals[0]):
            rows, goal = goals
            achieved = self._extras[relabel.achieved_key][slots[rows]]  # (rows, n, k)
            per_step = np.repeat(goal.reshape(len(rows), 1, -1), self.n_step, axis=1)  # the goal holds
            flat = len(rows) * self.n_step
            recomputed = relabel.reward(achieved.reshape(flat, -1), per_step.reshape(flat, -1))
            rewards = rewards.copy()
            rewards[rows] = np.asarray(recomputed, np.float32).reshape(len(rows), self.n_step)
        reward = (rewards * counts * self.gamma ** offsets[None, :]).sum(axis=1).astype(np.float32)
        terminated = (terminated_here & counts).any(axis=1)
        return reward, terminated, end + steps - 1, (self.gamma**steps).astype(np.float32)

    def _observation(self, ids: np.ndarray) -> Observation:
        """Observations at global slots ``ids``, image stacks rebuilt oldest to newest on channels."""
        slots = ids % self.capacity
        out: dict[str, np.ndarray] = {}
        for key, store in self._storage.items():
            if key == self.image_key and self.frame_stack > 1:
                first = self._episode[slots]
                history = np.maximum(
                    ids[:, None] - np.arange(self.frame_stack - 1, -1, -1)[None, :], first[:, None]
                )
                frames = store[history % self.capacity]  # (batch, k, H, W, C)
                out[key] = np.concatenate([frames[:, i] for i in range(self.frame_stack)], axis=-1)
            else:
                out[key] = store[slots]
        return out if self._dict else out[""]

    # -------------------------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly: the filled slots, the counters, the sampling generator."""
        filled = min(self._written, self.capacity)
        return {
            "storage": {k: v[:filled].copy() for k, v in self._storage.items()},
            "action": self._action[:filled].copy(),
            "reward": self._reward[:filled].copy(),
            "terminated": self._terminated[:filled].copy(),
            "first": self._first[:filled].copy(),
            "episode": self._episode[:filled].copy(),
            "extras": {k: v[:filled].copy() for k, v in self._extras.items()},
            "written": self._written,
            "episode_start": self._episode_start,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        filled = min(int(state["written"]), self.capacity)
        for key, store in self._storage.items():
            saved = state["storage"][key]
            if saved.shape != (filled, *store.shape[1:]):
                raise ValueError(
                    f"replay state for {key!r} has shape {saved.shape}, expected {(filled, *store.shape[1:])}"
                )
            store[:filled] = saved
        for name in ("action", "reward", "terminated", "first", "episode"):
            getattr(self, f"_{name}")[:filled] = state[name]
        saved_extras = state.get("extras", {})
        if set(saved_extras) != set(self._extras):
            raise ValueError(
                f"replay state holds extras {sorted(saved_extras)}, expected {sorted(self._extras)}"
            )
        for key, store in self._extras.items():
            store[:filled] = saved_extras[key]
        self._written, self._episode_start = int(state["written"]), int(state["episode_start"])
        self.rng.bit_generator.state = state["rng"]
