"""The thread pool, the range splitting and the atomic tile queue the render threads share."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from surfcli.workers import MIN_PIECE, Workers, chunks


@pytest.mark.parametrize("n, parts", [(0, 4), (1, 4), (MIN_PIECE - 1, 8), (2 * MIN_PIECE, 8), (10 ** 6, 3),
                                      (10 ** 6, 64)])
def test_chunks_cover_the_range_in_pieces_worth_a_thread(n, parts):
    pieces = chunks(n, parts)
    covered = [i for lo, hi in pieces for i in range(lo, hi)] if n < 10 ** 5 else None
    assert len(pieces) <= max(1, parts)
    if n:
        assert pieces[0][0] == 0 and pieces[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(pieces, pieces[1:]))
        assert len(pieces) == 1 or min(hi - lo for lo, hi in pieces[:-1]) >= MIN_PIECE
    else:
        assert pieces == []
    if covered is not None:
        assert covered == list(range(n))


def test_small_ranges_stay_in_one_piece_and_large_ones_split():
    assert len(chunks(MIN_PIECE, 8)) == 1
    assert len(chunks(8 * MIN_PIECE, 8)) == 8
    assert len(chunks(100, 8, min_piece=1)) == 8


def test_map_runs_the_first_item_on_the_calling_thread_and_keeps_order():
    me = threading.get_ident()
    with Workers(3) as w:
        got = w.map(lambda k: (k, threading.get_ident()), [(k,) for k in range(6)])
    assert [k for k, _ in got] == list(range(6))
    assert got[0][1] == me
    assert any(t != me for _, t in got[1:])


def test_map_waits_for_every_started_item_before_raising():
    running = []
    finished = []
    lock = threading.Lock()

    def job(k):
        with lock:
            running.append(k)
        try:
            if k == 0:
                time.sleep(0.05)              # the others start meanwhile
                raise RuntimeError("first piece failed")
            time.sleep(0.2)
            finished.append(k)
            return k
        finally:
            with lock:
                running.remove(k)

    with Workers(3) as w:
        with pytest.raises(RuntimeError, match="first piece failed"):
            w.map(job, [(k,) for k in range(20)])
    assert running == []                      # nothing is still running once map has raised
    assert finished and len(finished) < 19    # started items finished; no new ones after the failure


def test_map_balances_many_items_over_all_threads():
    """More items than threads: every thread, the caller's too, keeps taking items (a fixed share
    per thread would leave one thread with most of the work)."""
    who = []

    def job(k):
        time.sleep(0.01)
        who.append(threading.current_thread())
        return k

    with Workers(2) as w:
        assert w.map(job, [(k,) for k in range(16)]) == list(range(16))
    counts = sorted(who.count(t) for t in set(who))
    assert len(counts) == 2 and counts[0] >= 5


def test_fetch_add_hands_each_item_to_exactly_one_thread():
    numba = pytest.importorskip("numba")
    from surfcli.kernels.atomic import _fetch_add

    @numba.njit(nogil=True)
    def drain(cursor, n, owner, me):
        taken = 0
        while True:
            i = _fetch_add(cursor, np.int64(1))
            if i >= n:
                return taken
            owner[i] += me                    # each item is written by the one thread that took it
            taken += 1

    n = 4_000_000                             # long enough for the threads to race (a plain
    threads = 4                               # read-add-write loses about a fifth of the takes here)
    cursor = np.zeros(1, dtype=np.int64)
    owner = np.zeros(n, dtype=np.int64)
    drain(np.zeros(1, dtype=np.int64), 1, np.zeros(1, dtype=np.int64), 1)     # compile outside the race
    start = threading.Barrier(threads)       # all threads take from the queue at once

    def run(me):
        start.wait()
        return drain(cursor, n, owner, me)

    with Workers(threads) as w:
        taken = w.map(run, [(1 << k,) for k in range(threads)])
    assert sum(taken) == n
    assert cursor[0] == n + threads           # one failed take per thread at the end
    assert set(np.unique(owner)) <= {1 << k for k in range(threads)}   # never two owners, never none
    assert (owner != 0).all()


def test_workers_share_the_process_pool_and_map_concurrently():
    """Two renders' Workers in two threads at once: both finish, each with its own results, and
    the pool's threads are started once for the process, not per Workers."""
    names = set()

    def job(tag, k):
        time.sleep(0.01)
        names.add(threading.current_thread())          # the objects: a new thread is a new object
        return (tag, k)

    results = {}

    def render(tag):
        with Workers(2) as w:
            results[tag] = w.map(job, [(tag, k) for k in range(6)])

    threads = [threading.Thread(target=render, args=(tag,)) for tag in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert results == {tag: [(tag, k) for k in range(6)] for tag in "ab"}
    pool_threads = {t for t in names if t.name.startswith("surfcli")}
    assert len(pool_threads) == 1            # Workers(2): the caller and one pool thread
    with Workers(2) as w:
        w.map(job, [("c", 0), ("c", 1)])
    assert {t for t in names if t.name.startswith("surfcli")} == pool_threads
