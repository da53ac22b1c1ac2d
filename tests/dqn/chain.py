"""A small deterministic MDP whose optimal Q-values a test can compute exactly."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

N_STATES = 5
GAMMA = 0.9


class ChainEnv(gym.Env):
    """States 0..4 on a line, one-hot observed. Action 0 steps left, 1 steps right; stepping right from
    state 4 ends the episode with reward 1, stepping left from state 0 pays 0.5 and stays. Episodes start
    in a random state and are truncated after 6 steps: the MDP itself has no time limit, so a learner
    that treats truncation as termination gets the Q-values wrong."""

    def __init__(self, time_limit: int = 6):
        self.observation_space = gym.spaces.Box(0.0, 1.0, (N_STATES,), np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.time_limit = time_limit

    def _obs(self):
        one_hot = np.zeros(N_STATES, np.float32)
        one_hot[self.state] = 1.0
        return one_hot

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state, self.t = int(self.np_random.integers(N_STATES)), 0
        return self._obs(), {}

    def step(self, action):
        reward, terminated = transition_reward(self.state, int(action))
        self.state, self.t = next_state(self.state, int(action)), self.t + 1
        return self._obs(), reward, terminated, self.t >= self.time_limit and not terminated, {}


def next_state(s: int, a: int) -> int:
    return max(s - 1, 0) if a == 0 else min(s + 1, N_STATES - 1)


def transition_reward(s: int, a: int) -> tuple[float, bool]:
    if a == 1 and s == N_STATES - 1:
        return 1.0, True
    if a == 0 and s == 0:
        return 0.5, False
    return 0.0, False


def optimal_q(gamma: float = GAMMA) -> np.ndarray:
    """Q* by value iteration on the infinite-horizon MDP."""
    q = np.zeros((N_STATES, 2))
    for _ in range(2000):
        new = np.zeros_like(q)
        for s in range(N_STATES):
            for a in range(2):
                reward, terminal = transition_reward(s, a)
                new[s, a] = reward + (0.0 if terminal else gamma * q[next_state(s, a)].max())
        q = new
    return q
