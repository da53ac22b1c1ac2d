import re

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


def windows_by_hand(episodes: list[tuple[float, int, bool]], n: int, gamma: float) -> dict:
    """Every transition's n-step window, from a plain loop over the episodes as written: start obs ->
    (reward sum, terminated, next obs, discount). Episode (start, length, terminated at its end)."""
    out = {}
    for start, length, terminal in episodes:
        for t in range(length):  # the transition from observation t
            total, steps, ended = 0.0, 0, False
            while steps < n and t + steps < length and not ended:
                step = t + steps + 1
                total += gamma**steps * (start + step)
                ended = terminal and step == length
                steps += 1
            out[start + t] = (total, ended, start + t + steps, gamma**steps)
    return out


def test_n_step_windows_stop_at_a_termination_and_a_truncation_and_never_enter_the_next_episode():
    gamma, n = 0.5, 3
    episodes = [(0.0, 3, False), (100.0, 2, True), (200.0, 5, True), (300.0, 4, False)]  # the last runs on
    buffer = ReplayBuffer(100, VECTOR, n_step=n, gamma=gamma, seed=0)
    for start, length, terminal in episodes:
        fill_episode(buffer, start, length, terminal)
    expected = windows_by_hand(episodes, n, gamma)
    batch = buffer.sample(2000)
    seen = set(batch.obs[:, 0].tolist())
    assert seen == set(expected)  # every transition is drawn, and nothing else
    for i, start in enumerate(batch.obs[:, 0]):
        reward, terminated, nxt, discount = expected[start]
        assert batch.reward[i] == pytest.approx(reward, rel=1e-6), start
        assert batch.terminated[i] == terminated and batch.next_obs[i, 0] == nxt, start
        assert batch.discount[i] == pytest.approx(discount, rel=1e-6), start
        assert batch.action[i] == int(start + 1) % 2  # the action that left the window's first observation


def frame_episode(buffer: ReplayBuffer, first: int, length: int, stack: int) -> dict[int, list[int]]:
    """Write an episode whose frame t is filled with the value first + t (the env stacks it as replay
    must rebuild it: the reset frame repeated); return frame value -> the stack that ends at it."""

    def obs(values: list[int]) -> dict[str, np.ndarray]:
        image = np.concatenate([np.full((2, 2, 3), v, np.uint8) for v in values], axis=-1)
        return {"image": image, "speed": np.array([values[-1]], np.float32)}

    stacks, history = {}, [first] * stack
    buffer.start_episode(obs(history))
    stacks[first] = list(history)
    for t in range(1, length + 1):
        history = [*history[1:], first + t]
        buffer.add(0, 0.0, obs(history), False)
        stacks[first + t] = list(history)
    return stacks


@pytest.mark.parametrize("stack", [1, 3])
def test_after_many_wrap_arounds_stacks_come_only_from_frames_still_held(stack):
    capacity = 10
    buffer = ReplayBuffer(capacity, image_space(stack, 2, 2), frame_stack=stack, seed=0)
    stacks, successor, firsts, first = {}, {}, set(), 0
    for length in (4, 6, 2, 7, 3, 5, 8, 4):  # 47 observations through 10 slots
        stacks.update(frame_episode(buffer, first, length, stack))
        successor.update({v: v + 1 for v in range(first, first + length)})  # within the episode
        firsts.add(first)
        first += length + 1
    oldest_held = first - capacity
    valid = {v for v in successor if min(stacks[v]) >= oldest_held}
    batch = buffer.sample(1000)
    newest = batch.obs["image"][:, 0, 0, -1].astype(int)
    assert set(newest.tolist()) == valid  # all of them, and none with an overwritten frame
    for i, v in enumerate(newest):
        assert [int(batch.obs["image"][i, 0, 0, 3 * k]) for k in range(stack)] == stacks[v]
        assert [int(batch.next_obs["image"][i, 0, 0, 3 * k]) for k in range(stack)] == stacks[v + 1]
    assert len(buffer) == sum(v not in firsts for v in range(oldest_held, first))


def test_a_replay_state_of_another_shape_or_other_extras_is_refused_with_both_shapes():
    small = ReplayBuffer(10, image_space(1, 6, 10), seed=0)
    small.start_episode({"image": np.zeros((6, 10, 3), np.uint8), "speed": np.zeros(1, np.float32)})
    other = ReplayBuffer(10, image_space(1, 4, 10), seed=0)
    with pytest.raises(
        ValueError, match=r"replay state for 'image' has shape \(1, 6, 10, 3\), expected \(1, 4, 10, 3\)"
    ):
        other.load_state_dict(small.state_dict())
    with pytest.raises(ValueError, match=r"replay state holds extras \[\], expected \['aux'\]"):
        ReplayBuffer(10, image_space(1, 6, 10), extras={"aux": 2}).load_state_dict(small.state_dict())


def test_construction_edges_and_every_refusal_in_one_line():
    assert ReplayBuffer(2, VECTOR).image_key is None  # the smallest buffer; a vector has no image
    assert ReplayBuffer(10, image_space(1)).frame_stack == 1  # one frame unless asked
    for gamma in (0.0, 1.0):
        ReplayBuffer(10, VECTOR, gamma=gamma)
    refusals = [
        ({"n_step": 0}, "replay n_step and frame_stack must be >= 1"),
        ({"frame_stack": 0}, "replay n_step and frame_stack must be >= 1"),
        ({"gamma": 1.01}, "gamma must lie in [0, 1], got 1.01"),
    ]
    for kwargs, message in refusals:
        with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
            ReplayBuffer(10, VECTOR, **kwargs)
    with pytest.raises(ValueError, match=r"^image channels 3 are not a multiple of frame_stack=2$"):
        ReplayBuffer(10, image_space(1), frame_stack=2)
    with pytest.raises(
        RuntimeError, match=r"^call start_episode\(obs\) with the reset observation before add\(\)$"
    ):
        ReplayBuffer(10, VECTOR).add(0, 0.0, vec(0), False)
    with pytest.raises(RuntimeError, match="^the replay buffer holds no transition yet$"):
        ReplayBuffer(10, VECTOR).sample(1)


def test_a_buffer_whose_every_stack_was_overwritten_says_so():
    buffer = ReplayBuffer(3, image_space(3, 2, 2), frame_stack=3, seed=0)
    frame_episode(buffer, 0, 10, 3)  # 3 slots hold 3 frames: no transition keeps its whole stack
    assert len(buffer) == 3
    with pytest.raises(RuntimeError, match="^could not find enough valid transitions to sample from$"):
        buffer.sample(4)


def test_batches_keep_integer_actions_and_float32_extras():
    buffer = ReplayBuffer(20, VECTOR, seed=0, extras={"aux": 2})
    buffer.start_episode(vec(0), {"aux": [0.5, 1.5]})
    buffer.add(2, 1.0, vec(1), False, {"aux": [2.5, 3.5]})
    batch = buffer.sample(4)
    assert batch.action.dtype == np.int64 and (batch.action == 2).all()
    assert batch.extras["aux"].dtype == np.float32 and batch.reward.dtype == np.float32
    # per slot: 3 float32 obs, int64 action, float32 reward, two bools, int64 episode, 2 float32 extras
    assert buffer.nbytes == 20 * (3 * 4 + 8 + 4 + 1 + 1 + 8 + 2 * 4)
    np.testing.assert_array_equal(batch.extras["aux"], [[0.5, 1.5]] * 4)


def test_a_state_saved_before_extras_existed_still_loads():
    buffer = ReplayBuffer(20, VECTOR, seed=0)
    fill_episode(buffer, 0.0, 4, False)
    state = buffer.state_dict()
    del state["extras"]  # checkpoints written before replay extras
    restored = ReplayBuffer(20, VECTOR, seed=0)
    restored.load_state_dict(state)
    np.testing.assert_array_equal(restored.sample(8).obs, buffer.sample(8).obs)


def test_an_episode_longer_than_the_buffer_never_wraps_into_its_own_oldest_steps():
    gamma, n = 0.5, 3
    buffer = ReplayBuffer(8, VECTOR, n_step=n, gamma=gamma, seed=0)
    fill_episode(buffer, 0.0, 20, False)  # still running, 21 observations through 8 slots
    expected = windows_by_hand([(0.0, 20, False)], n, gamma)
    batch = buffer.sample(500)
    assert set(batch.obs[:, 0].tolist()) == set(range(13, 20))  # the 7 transitions still held
    for i, start in enumerate(batch.obs[:, 0]):
        reward, terminated, nxt, discount = expected[start]
        assert batch.reward[i] == pytest.approx(reward, rel=1e-6) and batch.next_obs[i, 0] == nxt
        assert batch.discount[i] == pytest.approx(discount, rel=1e-6) and not batch.terminated[i]


def test_an_observation_wider_than_its_space_is_refused_not_cut():
    buffer = ReplayBuffer(10, VECTOR, seed=0)
    with pytest.raises(ValueError, match="broadcast"):
        buffer.start_episode(np.zeros(4, np.float32))
