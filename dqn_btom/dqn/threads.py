"""How many CPU threads a run's math uses: PyTorch's pool as asked, NumPy's BLAS always one.

The agent acts in NumPy (dqn/acting.py): batch-1 matrix products, which more threads do not speed up.
OpenBLAS's own pool would start a thread per core, and its idle threads spin while PyTorch's pool
runs the update, slowing both the grid's decisions and training at ``threads=2`` (the default;
docs/notebook/performance.md, "NumPy's BLAS on one thread", has the timings).
"""

from __future__ import annotations

import torch
from threadpoolctl import threadpool_limits


def use_threads(threads: int) -> None:
    """Run PyTorch's intra-op pool on ``threads`` threads and NumPy's BLAS on one, from now on."""
    torch.set_num_threads(threads)
    threadpool_limits(limits=1, user_api="blas")
