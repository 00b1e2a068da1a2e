"""Keep freed heap memory for reuse instead of handing it back to the OS after every training step (glibc only).

A 2D training step allocates and frees the same few-MB tensors (fields, forward tangents, residuals) thousands of
times. With glibc's defaults many of them are served by mmap and returned by munmap / heap trimming, so every step
page-faults them in again and the kernel zeroes each page: on the 2-core CPU box, C4 data-free spent ~20 % of its
time in the kernel (`python -m benchmarks.allocator`, README "Benchmarks"). A fixed mmap threshold of 32 MiB (the
largest glibc allows) and a high trim threshold keep those blocks in the heap. The arithmetic is untouched: runs are
bit-identical with and without it. Elsewhere (macOS, Windows, musl) this does nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameter numbers (malloc.h)
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's ceiling for M_MMAP_THRESHOLD on 64-bit
TRIM_THRESHOLD_BYTES = 2**31 - 1


def keep_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds for this process; True if they were set."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
