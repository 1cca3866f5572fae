"""Keep freed memory in the process for the next large array (glibc's allocator).

glibc serves every allocation above its mmap threshold (at most 32 MB) with a fresh mapping from
the operating system and unmaps it when the array is freed, so the next array of that size is
zero-filled by the kernel page by page again. A 4608 x 3288 render makes dozens of such arrays
(one float32 RGB image is 180 MB), and those page faults took about a third of its time on the
2-core machine of session 14 (docs/synth.md). :func:`retain_freed_memory` turns the mappings off
and raises the trim threshold to 2 GB: large arrays then come from the heap, and freed ones stay
there for the next. The process keeps its peak memory until it ends, which suits batch work
(``reclaim synth``, training, the service) and is why it is not done on import: a program calls
``reclaim.memory.retain_freed_memory()`` once, before its loop (``tests/test_memory.py`` runs it in a
child process).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["retain_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_MAX = -4
_TRIM_BYTES = 2**31 - 1
_done: bool | None = None


def retain_freed_memory() -> bool:
    """Serve large allocations from the heap and keep freed memory for reuse.

    Returns True when glibc took the settings (also on later calls), False where the C library is
    not glibc, it refused them, or the environment has ``RECLAIM_RETAIN_MEMORY=0``.
    """
    global _done
    if _done is not None:
        return _done
    _done = False
    if os.environ.get("RECLAIM_RETAIN_MEMORY", "1").strip() == "0":
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl, macOS, Windows)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    _done = bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, _TRIM_BYTES))
    return _done
