"""The torch thread count, a setting everywhere torch runs.

On a 2-core machine with another busy process, 2 torch threads collapse throughput about 10x
(they wait on each other), while 1 thread is unaffected: 1 is the default.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

DEFAULT_THREADS = 1


@contextmanager
def use_threads(threads: int = DEFAULT_THREADS) -> Iterator[None]:
    """Run the block with `threads` torch threads, then restore the previous count."""
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)
