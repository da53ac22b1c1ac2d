"""How many CPU threads a run's math uses: PyTorch's and NumPy's BLAS alike.

The agent acts in NumPy (dqn/acting.py), whose OpenBLAS would otherwise start a thread per core: with
two runs on two cores those threads wait on each other, and a decision of the grid's ACC takes 5 ms
instead of 1 (measured with the test suite running beside it, docs/performance.md).
"""

from __future__ import annotations

import torch
from threadpoolctl import threadpool_limits


def use_threads(threads: int) -> None:
    """Run PyTorch's intra-op pool and NumPy's BLAS on ``threads`` threads from now on."""
    torch.set_num_threads(threads)
    threadpool_limits(limits=threads, user_api="blas")
