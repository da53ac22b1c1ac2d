"""A run's thread count governs NumPy's BLAS as well as PyTorch (the agent acts in NumPy)."""

import torch
from threadpoolctl import threadpool_info

from dqn_btom.dqn.threads import use_threads


def blas_threads() -> set[int]:
    return {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}


def test_use_threads_sets_pytorch_and_numpys_blas():
    before = torch.get_num_threads()
    try:
        use_threads(1)
        assert torch.get_num_threads() == 1
        assert blas_threads() == {1}
        use_threads(2)
        assert torch.get_num_threads() == 2
        assert blas_threads() == {2}
    finally:
        use_threads(before)
