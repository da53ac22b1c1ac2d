"""DrQ's random shift: edge padding, every offset, its own generator, any aspect ratio."""

import numpy as np
import torch

from dqn_btom.dqn.agent import random_shift


def test_random_shift_handles_non_square_images_and_shifts_content():
    g = torch.Generator().manual_seed(0)
    images = torch.arange(2 * 6 * 10 * 3, dtype=torch.int64).remainder(251).to(torch.uint8).view(2, 6, 10, 3)
    shifted = random_shift(images, 2, g)
    assert shifted.shape == images.shape and shifted.dtype == torch.uint8
    assert not torch.equal(shifted, images)
    zero = random_shift(images, 0, g)
    assert torch.equal(zero, images)


def test_random_shift_crops_an_edge_padded_image_at_every_offset():
    pad, h, w = 2, 5, 7
    images = torch.randint(0, 256, (400, h, w, 3), generator=torch.Generator().manual_seed(1)).to(torch.uint8)
    shifted = random_shift(images, pad, torch.Generator().manual_seed(0)).numpy()
    offsets = set()
    for image, out in zip(images.numpy(), shifted, strict=True):
        padded = np.pad(image, ((pad, pad), (pad, pad), (0, 0)), mode="edge")  # edge pixels repeated
        found = [
            (dy, dx)
            for dy in range(2 * pad + 1)
            for dx in range(2 * pad + 1)
            if np.array_equal(padded[dy : dy + h, dx : dx + w], out)
        ]
        assert found, "every output is a crop of the edge-padded image"
        offsets.add(found[0])
    assert len(offsets) == (2 * pad + 1) ** 2  # every offset, rows and columns drawn independently


def test_random_shift_draws_from_its_own_generator_only():
    images = torch.arange(2 * 6 * 10 * 3).remainder(251).to(torch.uint8).view(2, 6, 10, 3)
    first = random_shift(images, 2, torch.Generator().manual_seed(5))
    torch.manual_seed(123)  # the global generator must not matter
    torch.rand(7)
    second = random_shift(images, 2, torch.Generator().manual_seed(5))
    assert torch.equal(first, second)
