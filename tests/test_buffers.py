"""surfcli.buffers: an image's memory is reused only when nothing can still see it."""

import gc

import numpy as np
import pytest

from surfcli import buffers


@pytest.fixture(autouse=True)
def empty_pool():
    buffers.clear()
    yield
    buffers.clear()


def test_a_dropped_image_is_reused_for_the_next_of_its_size():
    a = buffers.image((40, 50, 3))
    address = a.__array_interface__["data"][0]
    del a
    gc.collect()
    b = buffers.image((40, 50, 3))
    assert b.__array_interface__["data"][0] == address
    assert b.shape == (40, 50, 3) and b.dtype == np.uint8 and b.flags.c_contiguous and b.flags.writeable


def test_memory_a_view_still_sees_is_never_reused():
    a = buffers.image((40, 50, 3))
    a[:] = 7
    views = [a[..., 0], a[1:3], a.reshape(-1), a[::-1, ::2].T]      # (not np.asarray(a): that is a)
    del a
    gc.collect()
    b = buffers.image((40, 50, 3))
    b[:] = 1
    for v in views:
        assert (v == 7).all()
    assert all(v.__array_interface__["data"][0] != b.__array_interface__["data"][0] for v in views[:3])


def test_a_buffer_returns_only_when_its_last_view_is_gone():
    a = buffers.image((8, 8, 3))
    v = a[2:4]
    del a
    gc.collect()
    assert buffers._free == []
    del v
    gc.collect()
    assert len(buffers._free) == 1


def test_other_sizes_dtypes_and_limits():
    a = buffers.image((8, 8, 3))
    del a
    gc.collect()
    c = buffers.image((8, 8, 4))                   # another size: fresh memory, the held one kept
    assert len(buffers._free) == 1
    f = buffers.image((8, 8), np.float32)
    assert f.dtype == np.float32 and f.shape == (8, 8)
    held = [buffers.image((4, 4, 3)) for _ in range(buffers.KEEP + 3)]
    del held
    gc.collect()
    assert len(buffers._free) == buffers.KEEP       # at most KEEP held
    big = buffers.image((buffers.MAX_BYTES + 1,))
    del big, c, f
    gc.collect()
    assert all(n <= buffers.MAX_BYTES for n, _ in buffers._free)
    empty = buffers.image((0, 5, 3))
    assert empty.shape == (0, 5, 3)


def test_renders_in_a_loop_reuse_the_image_and_stay_correct():
    import surfcli
    first = surfcli.plot("sin(x)*cos(y)", size=(64, 48)).color.copy()
    gc.collect()
    for _ in range(3):
        again = surfcli.plot("sin(x)*cos(y)", size=(64, 48)).color
        assert np.array_equal(again, first)
        del again
        gc.collect()
    other = surfcli.plot("x*y", size=(64, 48)).color
    keep = other.copy()
    twin = surfcli.plot("sin(x)*cos(y)", size=(64, 48)).color     # other is alive: not its memory
    assert np.array_equal(other, keep) and np.array_equal(twin, first)


def test_a_finalizer_inside_the_pool_lock_does_not_deadlock(monkeypatch):
    """A garbage collection can run an image's finalizer while the same thread holds the pool's
    lock (any allocation may collect): the lock must let it in.  Run in a thread of its own on
    a fresh lock of the pool's kind, so that a deadlock fails this test and stops nothing else."""
    import threading
    monkeypatch.setattr(buffers, "_lock", buffers._make_lock())
    done = threading.Event()

    def run():
        a = buffers.image((8, 8, 3))
        cycle = [a]
        cycle.append(cycle)             # freed only by the cyclic collector
        del a, cycle
        with buffers._lock:
            gc.collect()                # runs the finalizer here, inside the lock
        done.set()

    threading.Thread(target=run, daemon=True).start()
    assert done.wait(20), "an image's finalizer deadlocked on the pool's lock"
    assert len(buffers._free) == 1


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_a_child_forked_while_the_lock_is_held_can_make_images():
    import multiprocessing
    import threading
    held = threading.Event()
    release = threading.Event()

    def hold():
        with buffers._lock:
            held.set()
            release.wait(30)

    t = threading.Thread(target=hold, daemon=True)
    t.start()
    held.wait(10)
    try:
        ctx = multiprocessing.get_context("fork")
        child = ctx.Process(target=_child_makes_an_image)
        child.start()
        child.join(30)
        alive = child.is_alive()
        if alive:
            child.kill()
    finally:
        release.set()
        t.join(10)
    assert not alive and child.exitcode == 0


def _child_makes_an_image():
    a = buffers.image((4, 4, 3))
    a[:] = 1
    assert a.sum() == 48
