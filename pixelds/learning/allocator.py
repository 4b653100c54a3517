"""Keep freed memory in the process (glibc), so training steps stop page-faulting their tensors afresh.

PyTorch's CPU allocator does not cache; glibc serves every block above its mmap threshold with a fresh
mmap and gives it back on free, and trims the heap top, so each update of a Q-map network maps, faults in
and unmaps its large activations again. Here that made half of a training run's CPU time kernel time
(``top``: 50% sy). Setting ``M_MMAP_MAX = 0`` (large blocks from the heap) and a huge
``M_TRIM_THRESHOLD`` (never give the heap back) once at start-up is what the PyTorch CPU tuning guide's
jemalloc/tcmalloc advice achieves, without another library. Memory freed stays with the process, so its
resident size is its peak; a no-op where glibc is not the C library.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4

_done = False


def retain_freed_memory() -> bool:
    """Apply the two glibc settings to this process (once); whether they were applied."""
    global _done
    if _done:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, 2**31 - 1))
    _done = ok
    return ok
