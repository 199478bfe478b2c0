"""Image buffers whose memory is reused once the arrays made from them are gone.

A 1920x1080 RGB image is 6 MB.  Allocated afresh for every render, its pages
are new to the process each time, and the first write to each page is a page
fault: about 1 ms of a 10 ms frame on this project's machines.  Renders in a
loop (a benchmark, a batch, a turntable) hand their images back as soon as
the caller drops them, so :func:`image` keeps the memory of a few dropped
images and gives it to the next render of the same size.

An array from :func:`image` is an ordinary numpy array owned by its caller:
its memory returns here only when it and every view of it are garbage, so
nothing the caller can still see is ever reused.  At most :data:`KEEP`
buffers of at most :data:`MAX_BYTES` each are held.
"""

from __future__ import annotations

import os
import threading
import weakref

import numpy as np

KEEP = 2                       # dropped buffers held for reuse
MAX_BYTES = 64 << 20           # larger images are not held

_free: list = []               # (nbytes, uint8 buffer) of dropped images, newest last
# re-entrant: a finalizer (_release) can run inside any allocation, also one made while the
# lock is held by the same thread
_make_lock = threading.RLock
_lock = _make_lock()


def image(shape, dtype=np.uint8) -> np.ndarray:
    """An uninitialised C-contiguous array of this shape and dtype, made from a dropped image's
    memory of the same size when one is held."""
    dtype = np.dtype(dtype)
    nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if not 0 < nbytes <= MAX_BYTES:
        return np.empty(shape, dtype=dtype)
    buf = None
    with _lock:
        for k in range(len(_free) - 1, -1, -1):
            if _free[k][0] == nbytes:
                buf = _free.pop(k)[1]
                break
    if buf is None:
        buf = np.empty(nbytes, dtype=np.uint8)
    # every array made from this memory (the image, the caller's views of it) keeps `flat`
    # alive: numpy collapses a view's base to the first array that owns its data or whose
    # base is not an array, and flat's base is a memoryview.  So flat dies last.
    flat = np.frombuffer(memoryview(buf), dtype=dtype)
    weakref.finalize(flat, _release, nbytes, buf)
    return flat.reshape(shape)


def _release(nbytes: int, buf: np.ndarray) -> None:
    item = (nbytes, buf)
    with _lock:
        _free.append(item)
        del _free[:-KEEP]


def clear() -> None:
    """Drop the held buffers (their memory goes back to the allocator)."""
    with _lock:
        _free.clear()


def _after_fork() -> None:
    """A forked child starts with a free lock (the parent's may have been held by another
    thread at the fork) and holds no buffers."""
    global _lock
    _lock = _make_lock()
    _free.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)
