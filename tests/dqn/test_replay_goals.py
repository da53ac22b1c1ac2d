"""Replay extras and goal relabelling: each stored extra rides with its observation, and a relabelled
transition's reward is recomputed under its new goal exactly, within its own episode."""

import gymnasium as gym
import numpy as np
import pytest

from dqn_btom.dqn.goals import GoalRelabelling
from dqn_btom.dqn.replay import ReplayBuffer

SPACE = gym.spaces.Dict(
    {
        "t": gym.spaces.Box(-1e6, 1e6, (1,), np.float32),  # the step's id: episode * 100 + t
        "goal": gym.spaces.Box(0.0, 10.0, (1,), np.float32),
    }
)


def reward(achieved: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A goal-conditioned reward: minus the distance between what was achieved and the goal."""
    return -np.abs(achieved[:, 0] - goal[:, 0])


def fill(buffer: ReplayBuffer, episodes: int, length: int, goal: float = 5.0) -> None:
    """Episode e's step t achieves the value e + t / 10 and is rewarded under ``goal``; the last one ends
    by termination in odd episodes and by truncation in even ones."""
    for e in range(episodes):
        buffer.start_episode({"t": np.array([e * 100.0]), "goal": np.array([goal])}, {"achieved": [e]})
        for t in range(1, length + 1):
            achieved = np.array([e + t / 10], np.float32)
            obs = {"t": np.array([e * 100.0 + t]), "goal": np.array([goal])}
            r = float(reward(achieved[None], np.array([[goal]]))[0])
            buffer.add(0, r, obs, terminated=e % 2 == 1 and t == length, extras={"achieved": achieved})


def relabelling(fraction: float = 1.0, future: float = 0.0) -> GoalRelabelling:
    return GoalRelabelling(
        "goal",
        np.zeros(1),
        np.full(1, 10.0),
        reward,
        fraction,
        future=future,
        achieved_goal=lambda achieved: achieved[:, :1],
        horizon=4,
    )


def steps_of(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return t // 100, t % 100


def test_extras_ride_with_their_observation_and_must_be_given():
    buffer = ReplayBuffer(100, SPACE, seed=0, extras={"achieved": 1})
    fill(buffer, episodes=3, length=4)
    batch = buffer.sample(64)
    episode, t = steps_of(batch.obs["t"][:, 0])
    np.testing.assert_allclose(batch.extras["achieved"][:, 0], episode + t / 10, rtol=1e-6)
    with pytest.raises(KeyError, match="achieved"):
        buffer.add(0, 0.0, {"t": np.zeros(1), "goal": np.zeros(1)}, False)


@pytest.mark.parametrize("n_step", [1, 3])
def test_a_relabelled_reward_is_recomputed_under_the_new_goal_within_its_episode(n_step):
    gamma = 0.5
    buffer = ReplayBuffer(200, SPACE, n_step=n_step, gamma=gamma, seed=1, extras={"achieved": 1})
    fill(buffer, episodes=6, length=5)
    batch = buffer.sample(256, relabelling(fraction=0.5))
    assert 0.3 < batch.relabelled.mean() < 0.7
    goal = batch.obs["goal"][:, 0]
    np.testing.assert_array_equal(goal, batch.next_obs["goal"][:, 0])  # the goal holds over the window
    assert not np.allclose(goal[batch.relabelled], 5.0)
    np.testing.assert_allclose(goal[~batch.relabelled], 5.0)
    episode, t = steps_of(batch.obs["t"][:, 0])
    _, last = steps_of(batch.next_obs["t"][:, 0])
    for i in range(256):  # every reward summed by hand: each step's own achieved value, under the row's goal
        expected = sum(
            gamma**k * -abs(episode[i] + (t[i] + 1 + k) / 10 - goal[i]) for k in range(int(last[i] - t[i]))
        )
        assert batch.reward[i] == pytest.approx(expected, rel=1e-5, abs=1e-6)
    assert (last - t <= n_step).all() and (last <= 5).all()  # never across an episode's end


def test_future_goals_are_what_the_same_episode_achieved_later():
    buffer = ReplayBuffer(200, SPACE, seed=2, extras={"achieved": 1})
    fill(buffer, episodes=6, length=8)
    batch = buffer.sample(256, relabelling(fraction=1.0, future=1.0))
    episode, t = steps_of(batch.obs["t"][:, 0])
    later = np.round((batch.obs["goal"][:, 0] - episode) * 10)  # the step whose achievement is the goal
    assert (later >= t + 1).all() and (later <= np.minimum(t + 4, 8)).all()  # horizon 4, same episode
    assert len(np.unique(later - t)) > 1
    # the goal met exactly: the reward of a transition relabelled with its own achievement is 0
    own = later == t + 1
    np.testing.assert_allclose(batch.reward[own], 0.0, atol=1e-6)


def test_relabelling_is_reproducible_and_the_extras_survive_a_state_round_trip():
    def make() -> ReplayBuffer:
        buffer = ReplayBuffer(50, SPACE, seed=3, extras={"achieved": 1})
        fill(buffer, episodes=9, length=5)  # wraps around: the oldest episodes are gone
        return buffer

    a, b = make(), make()
    batch_a, batch_b = a.sample(32, relabelling(0.5, 0.5)), b.sample(32, relabelling(0.5, 0.5))
    np.testing.assert_array_equal(batch_a.reward, batch_b.reward)
    restored = ReplayBuffer(50, SPACE, seed=0, extras={"achieved": 1})
    restored.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(
        a.sample(32, relabelling()).reward, restored.sample(32, relabelling()).reward
    )
    with pytest.raises(ValueError, match="extras"):
        ReplayBuffer(50, SPACE, extras={"other": 1}).load_state_dict(a.state_dict())


def test_relabelling_misuse_fails_clearly():
    with pytest.raises(ValueError, match="fraction must lie in"):
        relabelling(fraction=1.5)
    with pytest.raises(ValueError, match="achieved_goal"):
        GoalRelabelling("goal", np.zeros(1), np.ones(1), reward, 0.5, future=0.5)
    fill_without = ReplayBuffer(50, SPACE, seed=0)
    fill_without.start_episode({"t": np.zeros(1), "goal": np.zeros(1)})
    fill_without.add(0, 0.0, {"t": np.ones(1), "goal": np.zeros(1)}, False)
    with pytest.raises(KeyError, match="replay extra 'achieved'"):
        fill_without.sample(4, relabelling())


def test_future_goals_outside_the_goal_range_are_clipped_into_it():
    buffer = ReplayBuffer(200, SPACE, seed=4, extras={"achieved": 1})
    fill(buffer, episodes=6, length=8)  # episode e achieves e + t / 10
    narrow = GoalRelabelling(
        "goal", np.full(1, 2.0), np.full(1, 3.0), reward, 1.0, future=1.0, achieved_goal=lambda a: a[:, :1]
    )
    batch = buffer.sample(512, narrow)
    episode, _ = steps_of(batch.obs["t"][:, 0])
    goal = batch.obs["goal"][:, 0]
    assert batch.obs["goal"].dtype == np.float32 and (goal >= 2.0).all() and (goal <= 3.0).all()
    np.testing.assert_allclose(goal[episode <= 1], 2.0)  # achieved at most 1.8: raised to the low end
    np.testing.assert_allclose(goal[episode >= 3], 3.0)  # achieved at least 3.1: lowered to the high end


def test_future_goals_reach_the_newest_step_of_a_running_episode_and_are_drawn_per_row():
    buffer = ReplayBuffer(200, SPACE, seed=5, extras={"achieved": 1})
    fill(buffer, episodes=1, length=3)  # still running: its newest step is the newest slot
    batch = buffer.sample(400, relabelling(fraction=1.0, future=1.0))
    _, t = steps_of(batch.obs["t"][:, 0])
    later = np.round(batch.obs["goal"][:, 0] * 10).astype(int)
    assert set(later[t == 1]) == {2, 3} and set(later[t == 0]) == {1, 2, 3}  # each row draws its own


@pytest.mark.parametrize(("fraction", "share"), [(0.0, 0.0), (1.0, 1.0)])
def test_the_relabelled_share_is_the_fraction(fraction, share):
    buffer = ReplayBuffer(100, SPACE, seed=6, extras={"achieved": 1})
    fill(buffer, episodes=3, length=5)
    assert buffer.sample(128, relabelling(fraction=fraction)).relabelled.mean() == share


def test_relabelling_a_vector_observation_fails_clearly():
    vector = ReplayBuffer(20, gym.spaces.Box(0.0, 1.0, (1,), np.float32), seed=0, extras={"achieved": 1})
    vector.start_episode(np.zeros(1, np.float32), {"achieved": [0.0]})
    vector.add(0, 0.0, np.ones(1, np.float32), False, {"achieved": [1.0]})
    with pytest.raises(KeyError, match="relabelling needs a dict observation with a 'goal' entry"):
        vector.sample(4, relabelling())


def test_future_goals_of_an_episode_longer_than_the_buffer_come_from_later_steps_only():
    buffer = ReplayBuffer(8, SPACE, seed=7, extras={"achieved": 1})
    fill(buffer, episodes=1, length=20)  # one running episode through 8 slots: achieved t / 10
    batch = buffer.sample(400, relabelling(fraction=1.0, future=1.0))
    _, t = steps_of(batch.obs["t"][:, 0])
    later = np.round(batch.obs["goal"][:, 0] * 10).astype(int)
    assert (later >= t + 1).all() and (later <= np.minimum(t + 4, 20)).all()


PAIR = gym.spaces.Dict({"t": SPACE["t"], "goal": gym.spaces.Box(0.0, 10.0, (2,), np.float32)})


def test_a_two_entry_goal_is_relabelled_and_rewarded_entry_by_entry():
    def pair_reward(achieved: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return -np.abs(achieved[:, 0] - goal[:, 0]) - 2 * np.abs(achieved[:, 1] - goal[:, 1])

    buffer = ReplayBuffer(100, PAIR, n_step=2, gamma=0.5, seed=8, extras={"achieved": 2})
    for e in range(4):
        buffer.start_episode({"t": np.array([e * 100.0]), "goal": np.zeros(2)}, {"achieved": [0.0, 0.0]})
        for t in range(1, 6):
            buffer.add(
                0,
                0.0,
                {"t": np.array([e * 100.0 + t]), "goal": np.zeros(2)},
                False,
                extras={"achieved": [e + t / 10, 10 - t]},
            )
    relabel = GoalRelabelling("goal", np.zeros(2), np.full(2, 10.0), pair_reward, 1.0)
    batch = buffer.sample(128, relabel)
    goal = batch.obs["goal"]
    assert (
        goal.shape == (128, 2)
        and len(np.unique(goal[:, 0])) > 100
        and not np.allclose(goal[:, 0], goal[:, 1])
    )
    episode, t = steps_of(batch.obs["t"][:, 0])
    _, last = steps_of(batch.next_obs["t"][:, 0])
    for i in range(128):
        expected = sum(
            0.5**k
            * (
                -abs(episode[i] + (t[i] + 1 + k) / 10 - goal[i, 0])
                - 2 * abs(10 - (t[i] + 1 + k) - goal[i, 1])
            )
            for k in range(int(last[i] - t[i]))
        )
        assert batch.reward[i] == pytest.approx(expected, rel=1e-5, abs=1e-5)


def test_relabelling_a_dict_observation_without_the_goal_fails_clearly():
    no_goal = gym.spaces.Dict({"t": SPACE["t"]})
    buffer = ReplayBuffer(20, no_goal, seed=0, extras={"achieved": 1})
    buffer.start_episode({"t": np.zeros(1)}, {"achieved": [0.0]})
    buffer.add(0, 0.0, {"t": np.ones(1)}, False, {"achieved": [1.0]})
    with pytest.raises(KeyError, match="relabelling needs a dict observation with a 'goal' entry"):
        buffer.sample(4, relabelling())
