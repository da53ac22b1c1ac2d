"""A run's thread count governs PyTorch's pool; NumPy's BLAS (the agent acts in NumPy) stays on one."""

import torch
from threadpoolctl import threadpool_info, threadpool_limits

from dqn_btom.dqn.threads import use_threads


def blas_threads() -> set[int]:
    return {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}


def test_use_threads_sets_pytorchs_pool_and_keeps_numpys_blas_on_one_thread():
    before = torch.get_num_threads()
    try:
        threadpool_limits(limits=2, user_api="blas")  # as OpenBLAS starts on a 2-core machine
        use_threads(1)
        assert torch.get_num_threads() == 1
        assert blas_threads() == {1}
        threadpool_limits(limits=2, user_api="blas")
        use_threads(2)
        assert torch.get_num_threads() == 2
        assert blas_threads() == {1}  # its idle threads would spin against PyTorch's two
    finally:
        use_threads(before)
