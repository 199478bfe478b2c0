"""Load (or, on a cold cache, compile) every kernel once, and say which happened.

The kernels are monomorphic: the wrappers always pass the same dtypes and
layouts, so one tiny call of each, with exactly those types, brings every
kernel in from Numba's on-disk cache (or compiles it) before real work starts.
That keeps JIT time out of the stage timings and lets ``--timings`` print a
separate ``compile:`` line whenever compilation really happened.

With the ahead-of-time extension in use (``registry.get().kind == "aot"``,
see :mod:`surfcli.kernels.aot`) there is nothing to compile or load: the
answer is ``(False, None)`` and neither Numba nor the kernel modules are
imported.
"""

from __future__ import annotations

import time

import numpy as np

from . import registry


def jit_kernels() -> tuple:
    """The JIT dispatchers the warm-up brings in (imports Numba)."""
    ns = registry.get("jit")
    return tuple(getattr(ns, name) for names in registry.KERNELS.values() for name in names)


def __getattr__(name):
    if name == "KERNELS":           # the JIT dispatchers, imported on first use
        return jit_kernels()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _misses(kernels) -> int:
    return sum(sum(k.stats.cache_misses.values()) for k in kernels)


def ensure_compiled() -> tuple[bool, float | None]:
    """(compiled, seconds): seconds is None when the kernels were already loaded."""
    if registry.get().kind == "aot":
        return False, None
    from . import geometry as kg
    from . import resolve as kv
    kernels = jit_kernels()
    if all(k.signatures for k in kernels):
        return False, None
    from ..raster import rasterize
    before = _misses(kernels)
    t = time.perf_counter()
    # one triangle crossing the near plane (exercises clipping) with 3 varyings
    clip = np.array([[-0.5, -0.5, 0.0, 1.0], [0.5, -0.5, 0.0, 1.0], [0.0, 0.5, -3.0, 1.0]])
    faces = np.array([[0, 1, 2]], dtype=np.int32)
    var = np.ones((3, 3), dtype=np.float32)
    res = rasterize(clip[:, :3].copy(), faces, 4, 4, var, var * 0.5, count=True, threads=1,
                    matrix=np.eye(4))
    out = np.empty((2, 2, 3), dtype=np.uint8)
    face = np.zeros((1, 3), dtype=np.float32)
    const = np.zeros(3, dtype=np.float32)
    kv._resolve(res.prim, res.planes, face, face, face, face, kv.MODE_VARYINGS, const, 2, out, 0, 0, 2, 2, 0, 0)
    from ..raster import rasterize_resolved
    rasterize_resolved(clip[:, :3].copy(), faces, 2, 2, 3, np.eye(4), var, var * 0.5, mode=kv.MODE_VARYINGS)
    kg._vertex_normals(clip[:, :3].copy(), faces, np.empty((3, 3), dtype=np.float32))
    kg._valid_faces(clip[:, :3].copy(), faces, np.empty(1, dtype=np.uint8))
    kg._grid_faces(2, 2, False, np.empty((2, 3), dtype=np.int32))
    used = np.ones(3, dtype=np.uint8)
    kg._used_mask(faces, used)
    kg._bounds(clip[:, :3].copy(), used, np.empty(7))
    kg._view_extents(clip[:, :3].copy(), used, np.eye(4), False, np.empty(6))
    kg._weld_positions(clip[:, :3].copy().view(np.int64), 1, np.empty(8, dtype=np.int64), np.empty(3, dtype=np.int64))
    i3 = np.empty(3, dtype=np.int64)
    kg._crease_fans(clip[:, :3].copy(), faces, np.arange(3), 0.5, np.zeros(0, dtype=np.int64),
                    np.zeros(0, dtype=np.int64), True, np.empty(4, dtype=np.int64), i3, i3.copy(), np.empty((3, 3)),
                    i3.copy(), i3.copy())
    from . import lines as kn
    lbuf = np.full((4, 4), -1.0, dtype=np.float32)
    kn._raster_lines(clip[:, :3].copy(), np.eye(4), np.array([[0, 1]], dtype=np.int32), np.zeros(3), 4, 4, 1.0,
                     res.depth, lbuf, True)
    kn._resolve_lines(res.prim, res.planes, face, face, face, face, kv.MODE_VARYINGS, const, 2, lbuf, const, out)
    from . import lighting as kl
    lights = np.zeros((1, kl.LIGHT_COLUMNS))
    kl._shade(clip[:, :3].copy(), np.ones((3, 3), dtype=np.float32), lights, var, var, var.copy(), var.copy(), 0, 3)
    return _misses(kernels) > before, time.perf_counter() - t
