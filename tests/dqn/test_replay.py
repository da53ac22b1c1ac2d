import gymnasium as gym
import numpy as np
import pytest

from dqn_btom.dqn.replay import ReplayBuffer
from dqn_btom.envs import ACCEnv

VECTOR = gym.spaces.Box(-10.0, 10.0, (3,), np.float32)


def image_space(stack: int, h: int = 6, w: int = 10) -> gym.spaces.Dict:
    return gym.spaces.Dict(
        {
            "image": gym.spaces.Box(0, 255, (h, w, 3 * stack), np.uint8),
            "speed": gym.spaces.Box(0, 40, (1,), np.float32),
        }
    )


def vec(t: float) -> np.ndarray:
    return np.full(3, t, np.float32)


def fill_episode(buffer: ReplayBuffer, start: float, length: int, terminated_at_end: bool) -> None:
    """An episode whose observation t is vec(start + t) and whose reward at step t is start + t."""
    buffer.start_episode(vec(start))
    for t in range(1, length + 1):
        buffer.add(
            action=t % 2,
            reward=start + t,
            next_obs=vec(start + t),
            terminated=terminated_at_end and t == length,
        )


@pytest.mark.parametrize("capacity", [8, 50, 1000])
def test_sampled_transitions_are_real_consecutive_observations(capacity):
    buffer = ReplayBuffer(capacity, VECTOR, seed=0)
    for episode in range(10):
        fill_episode(buffer, 100.0 * episode, length=7, terminated_at_end=episode % 2 == 0)
    batch = buffer.sample(256)
    np.testing.assert_allclose(batch.next_obs[:, 0] - batch.obs[:, 0], 1.0)  # never across an episode
    np.testing.assert_allclose(batch.reward, batch.next_obs[:, 0])
    assert (batch.action == batch.next_obs[:, 0].astype(int) % 100 % 2).all()
    if capacity < 70:  # the oldest episodes were overwritten
        assert batch.obs[:, 0].min() >= 100.0 * (10 - capacity // 8 - 1)


def test_truncated_episode_keeps_its_last_observation_and_only_termination_cuts_the_bootstrap():
    buffer = ReplayBuffer(100, VECTOR, seed=0)
    fill_episode(buffer, 0.0, length=3, terminated_at_end=False)  # truncated after 3 steps
    fill_episode(buffer, 100.0, length=3, terminated_at_end=True)
    batch = buffer.sample(500)
    last_truncated = batch.obs[:, 0] == 2.0
    assert last_truncated.any()
    np.testing.assert_allclose(batch.next_obs[last_truncated, 0], 3.0)  # its real final observation
    assert not batch.terminated[last_truncated].any()
    last_terminal = batch.obs[:, 0] == 102.0
    assert batch.terminated[last_terminal].all() and not batch.terminated[~last_terminal].any()
    assert not (batch.obs[:, 0] == 3.0).any()  # no transition from a final observation into a reset


def test_n_step_returns_stop_at_termination_and_at_the_episode_end():
    gamma = 0.5
    buffer = ReplayBuffer(100, VECTOR, n_step=3, gamma=gamma, seed=0)
    fill_episode(buffer, 0.0, length=4, terminated_at_end=True)
    batch = buffer.sample(400)
    expected = {  # start obs -> (reward sum, terminated, next obs, discount)
        0.0: (1 + gamma * 2 + gamma**2 * 3, False, 3.0, gamma**3),
        1.0: (2 + gamma * 3 + gamma**2 * 4, True, 4.0, gamma**3),
        2.0: (3 + gamma * 4, True, 4.0, gamma**2),
        3.0: (4.0, True, 4.0, gamma),
    }
    for start, (reward, terminated, nxt, discount) in expected.items():
        rows = batch.obs[:, 0] == start
        assert rows.any()
        np.testing.assert_allclose(batch.reward[rows], reward, rtol=1e-6)
        assert (batch.terminated[rows] == terminated).all()
        np.testing.assert_allclose(batch.next_obs[rows, 0], nxt)
        np.testing.assert_allclose(batch.discount[rows], discount, rtol=1e-6)


@pytest.mark.parametrize("stack", [1, 3])
def test_frame_stacks_rebuilt_at_sample_time_equal_the_envs_own(stack):
    env = ACCEnv({"frame_stack": stack, "max_steps": 5, "world": {"weather": "wet_sunset"}})
    buffer = ReplayBuffer(64, env.observation_space, frame_stack=stack, seed=0)
    seen = {}
    for episode in range(4):
        obs, _ = env.reset(seed=episode)
        buffer.start_episode(obs)
        done = False
        while not done:
            action = int(env.action_space.sample())
            next_obs, reward, terminated, truncated, _ = env.step(action)
            buffer.add(action, reward, next_obs, terminated)
            seen[obs["image"].tobytes()] = next_obs["image"].tobytes()
            obs, done = next_obs, terminated or truncated
    batch = buffer.sample(64)
    matches = [
        seen.get(batch.obs["image"][i].tobytes()) == batch.next_obs["image"][i].tobytes() for i in range(64)
    ]
    assert all(matches), f"{matches.count(False)} of 64 rebuilt transitions differ from what the env produced"


@pytest.mark.parametrize("stack", [1, 4])
def test_memory_per_transition_is_one_frame_plus_scalars(stack):
    h, w = 72, 128
    capacity = 1000
    buffer = ReplayBuffer(capacity, image_space(stack, h, w), frame_stack=stack)
    frame = h * w * 3
    per_slot = buffer.nbytes / capacity
    assert per_slot <= 1.05 * frame + 4 * 1  # the scalars: one float32 speed
    # filled with 30-step episodes, slots per transition are 31/30
    for _ in range(capacity // 31):
        buffer.start_episode(
            {"image": np.zeros((h, w, 3 * stack), np.uint8), "speed": np.zeros(1, np.float32)}
        )
        for _ in range(30):
            buffer.add(
                0,
                0.0,
                {"image": np.zeros((h, w, 3 * stack), np.uint8), "speed": np.zeros(1, np.float32)},
                False,
            )
    assert buffer.nbytes / len(buffer) <= 1.05 * (frame + 4)


def test_sampling_is_reproducible_with_a_seed_and_the_state_round_trips():
    def make() -> ReplayBuffer:
        buffer = ReplayBuffer(40, VECTOR, seed=3)
        for episode in range(6):
            fill_episode(buffer, 10.0 * episode, length=5, terminated_at_end=False)
        return buffer

    a, b = make(), make()
    np.testing.assert_array_equal(a.sample(16).obs, b.sample(16).obs)
    restored = ReplayBuffer(40, VECTOR, seed=99)
    restored.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(a.sample(16).obs, restored.sample(16).obs)


def test_misuse_fails_clearly():
    with pytest.raises(ValueError, match="capacity must be >= 2"):
        ReplayBuffer(1, VECTOR)
    with pytest.raises(ValueError, match="not a multiple of frame_stack"):
        ReplayBuffer(10, image_space(1), frame_stack=2)
    buffer = ReplayBuffer(10, VECTOR)
    with pytest.raises(RuntimeError, match="start_episode"):
        buffer.add(0, 0.0, vec(0), False)
    with pytest.raises(RuntimeError, match="holds no transition"):
        buffer.sample(1)
