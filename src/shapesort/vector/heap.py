"""What lets a process that does nothing but step a vector env keep the memory its steps free.

numpy only, as the rest of the env side.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: glibc's cap on its dynamic mmap threshold (DEFAULT_MMAP_THRESHOLD_MAX, 64-bit): freeing a
#: larger block leaves the thresholds as they were.
GLIBC_MMAP_THRESHOLD_MAX = 32 << 20


def keep_freed_heap(shape: Any, dtype: Any, more: int) -> None:
    """Let the C heap keep what a step frees, rather than hand it back to the OS at every step.

    A step returns fresh arrays (about a megabyte at 4,096 v0 envs), which a loop drops at the
    next step. glibc's malloc returns the free top of its heap to the OS once it passes
    M_TRIM_THRESHOLD (128 kB unless raised), so a loop that did nothing but step took that memory
    back at every step, paying a page fault per 4 kB page. glibc raises the threshold to twice the
    size of any mmapped block it frees (mallopt(3), M_MMAP_THRESHOLD: "dynamic adjustment"), as
    it does in any program that once used a large buffer: this allocates and frees such a block,
    one step's worth. Elsewhere it is a free of memory never touched."""
    nbytes = int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize + more
    np.empty(min(nbytes, GLIBC_MMAP_THRESHOLD_MAX), dtype=np.uint8)
