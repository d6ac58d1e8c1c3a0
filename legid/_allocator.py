"""Keep freed memory for reuse in the command-line tools (glibc; import before numpy).

The analysis makes many short-lived arrays of 0.1–30 MB (a chunk's rows, their copies per
IMU-bias variant and joint). glibc's malloc serves large requests by ``mmap`` and returns
freed memory to the system, so every such array is faulted in page by page again: on this
project's machines that was 2 ms per 1 MB array, 8× the time to fill it, and about a tenth of a
whole analysis (``docs/benchmarks.md``, Scale). Raising the mmap and trim thresholds keeps freed
memory in the heap, where the next array of the same size reuses it. The peak memory stays
what the arrays alive at once need (plus fragmentation). A user's own ``MALLOC_MMAP_THRESHOLD_``
or ``MALLOC_TRIM_THRESHOLD_`` wins; elsewhere than on glibc nothing changes.
"""

import ctypes
import os

#: Allocations below this many bytes come from the heap (glibc's largest documented value).
MMAP_THRESHOLD = 32 * 2**20
#: Free memory at the top of the heap is returned to the system only above this many bytes.
TRIM_THRESHOLD = 512 * 2**20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def keep_freed_memory() -> bool:
    """Set the thresholds (unless the environment sets them); whether glibc took them."""
    if "MALLOC_MMAP_THRESHOLD_" in os.environ or "MALLOC_TRIM_THRESHOLD_" in os.environ:
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt  # this process's C library
    except (OSError, AttributeError):  # not glibc
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))


keep_freed_memory()
