"""Thread-count policy and the thread pool that runs nogil kernels on pieces.

Kernels never share output pixels between concurrently running pieces
(vertex ranges, face ranges, screen bands), so results do not depend on the
number of threads.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

MAX_THREADS = 1024         # more would only cost thread start-up: the work is split at most this fine


def thread_count(threads: int | None = None) -> int:
    """Threads to use: the argument, else $SURFCLI_THREADS, else the usable cores."""
    if threads is None:
        env = os.environ.get("SURFCLI_THREADS", "").strip()
        if env:
            try:
                threads = int(env)
            except ValueError:
                raise ValueError(f"SURFCLI_THREADS must be a whole number, got {env!r}") from None
    if threads is None:
        try:
            threads = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            threads = os.cpu_count() or 1
    if threads < 1:
        raise ValueError(f"the thread count must be at least 1, got {threads}")
    return min(int(threads), MAX_THREADS)


#: items (vertices, faces) below which a piece is not worth a thread: handing a piece to a
#: pool thread and back costs about 0.1 ms, the time to project some 10,000 vertices
MIN_PIECE = 8192


def chunks(n: int, parts: int, min_piece: int = MIN_PIECE) -> list[tuple[int, int]]:
    """Split range(n) into at most `parts` contiguous (lo, hi) pieces of at least `min_piece`
    items each (one piece when n is smaller)."""
    parts = max(1, min(parts, n // max(1, min_piece)))
    step = -(-n // parts) if n else 0
    return [(lo, min(n, lo + step)) for lo in range(0, n, step)] if n else []


#: the process's thread pools by size, made on first use and kept: starting a thread costs
#: about 0.3 ms here, paid once instead of on every render
_POOLS: dict[int, ThreadPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()


def _forget_pools() -> None:
    """In a forked child the parent's pool threads do not exist: start afresh."""
    global _POOLS_LOCK
    _POOLS.clear()
    _POOLS_LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pools)


def _pool(size: int) -> ThreadPoolExecutor:
    with _POOLS_LOCK:
        pool = _POOLS.get(size)
        if pool is None:
            pool = _POOLS[size] = ThreadPoolExecutor(max_workers=size, thread_name_prefix="surfcli")
        return pool


class Workers:
    """Runs callables on `threads` threads (inline when threads == 1).

    The threads beyond the caller's come from a pool shared by the process (one per size),
    so several Workers, also in several threads at once, may map concurrently; their
    items never wait for one another.
    """

    def __init__(self, threads: int | None = None):
        self.threads = thread_count(threads)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Nothing to release (the pool is the process's); kept for the context manager."""

    def map(self, fn, items):
        """[fn(*item) for item in items], run concurrently; results in item order.

        The calling thread (which would otherwise only wait) and threads-1 pool threads take
        the items one at a time as they become free, the caller starting with the first.
        After an item raises, no new item is started; every started item has finished when
        map returns or raises, so no piece is still writing into shared buffers afterwards.
        """
        items = list(items)
        if self.threads == 1 or len(items) <= 1:
            return [fn(*it) for it in items]
        results = [None] * len(items)
        taken = [1]                      # item 0 is the caller's
        failed = []
        lock = threading.Lock()

        def take() -> int:
            with lock:
                if failed or taken[0] >= len(items):
                    return -1
                k = taken[0]
                taken[0] += 1
                return k

        def run(k: int) -> None:
            while k >= 0:
                try:
                    results[k] = fn(*items[k])
                except BaseException as exc:
                    with lock:
                        failed.append(exc)
                    return
                k = take()

        def helper() -> None:
            run(take())

        pool = _pool(self.threads - 1)
        helpers = [pool.submit(helper) for _ in range(min(self.threads - 1, len(items) - 1))]
        try:
            run(0)
        finally:
            for h in helpers:
                h.result()               # waits for every started item
        if failed:
            raise failed[0]
        return results
