"""The frames an observation stacks: the last few captures, a stride apart, newest last."""

import numpy as np

from dqn_btom.envs.frame_stack import FrameStack


def frame(value: int) -> np.ndarray:
    return np.full((2, 3, 3), value, np.uint8)


def captured(stack: FrameStack, values: list[int]) -> list[np.ndarray]:
    images = []
    for v in values:
        stack.shift()[...] = frame(v)
        images.append(stack.image())
    return images


def test_a_stride_of_one_stacks_the_last_captures():
    stack = FrameStack(2, 3, frames=3)
    stack.fill(frame(0))
    *_, last = captured(stack, [1, 2, 3])
    assert [int(last[0, 0, 3 * k]) for k in range(3)] == [1, 2, 3]


def test_a_stride_skips_the_captures_between_the_stacked_frames():
    stack = FrameStack(2, 3, frames=2, stride=2)
    stack.fill(frame(0))
    images = captured(stack, [1, 2, 3, 4])
    assert [(int(i[0, 0, 0]), int(i[0, 0, 3])) for i in images] == [(0, 1), (0, 2), (1, 3), (2, 4)]
    assert images[-1].shape == (2, 3, 6)


def test_restriding_restarts_the_history_from_the_newest_frame():
    stack = FrameStack(2, 3, frames=2)
    stack.fill(frame(0))
    captured(stack, [5])
    wider = stack.restrided(3)
    assert wider.stride == 3 and wider.history.shape == (4, 2, 3, 3) and np.all(wider.history == 5)
    assert [(int(i[0, 0, 0]), int(i[0, 0, 3])) for i in captured(wider, [6, 7, 8])] == [
        (5, 6),
        (5, 7),
        (5, 8),
    ]


def test_the_image_is_a_copy():
    stack = FrameStack(2, 3, frames=2, stride=2)
    stack.fill(frame(1))
    image = stack.image()
    stack.shift()[...] = frame(9)
    assert np.all(image == 1)
    single = FrameStack(2, 3, frames=1)
    single.fill(frame(4))
    kept = single.image()
    single.newest[...] = 7
    assert np.all(kept == 4)
