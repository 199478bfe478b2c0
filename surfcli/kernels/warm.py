"""Load (or, on a cold cache, compile) every kernel once, and say which happened.

The kernels are monomorphic: the wrappers always pass the same dtypes and
layouts, so one tiny call of each, with exactly those types, brings every
kernel in from Numba's on-disk cache (or compiles it) before real work starts.
That keeps JIT time out of the stage timings and lets ``--timings`` print a
separate ``compile:`` line whenever compilation really happened.
"""

from __future__ import annotations

import time

import numpy as np

from . import raster as kr
from . import resolve as kv

KERNELS = (kr._project, kr._setup_one, kr._setup, kr._clip, kr._setup_sub, kr._bin_count,
           kr._bin_fill, kr._raster_band, kv._resolve, kv._to_byte)


def _misses() -> int:
    return sum(sum(k.stats.cache_misses.values()) for k in KERNELS)


def ensure_compiled() -> tuple[bool, float | None]:
    """(compiled, seconds): seconds is None when the kernels were already loaded."""
    if all(k.signatures for k in KERNELS):
        return False, None
    from ..raster import rasterize
    before = _misses()
    t = time.perf_counter()
    # one triangle crossing the near plane (exercises clipping) with 3 varyings
    clip = np.array([[-0.5, -0.5, 0.0, 1.0], [0.5, -0.5, 0.0, 1.0], [0.0, 0.5, -3.0, 1.0]])
    faces = np.array([[0, 1, 2]], dtype=np.int32)
    var = np.ones((3, 3), dtype=np.float32)
    res = rasterize(clip, faces, 4, 4, var, var * 0.5, count=True, threads=1)
    out = np.empty((2, 2, 3), dtype=np.uint8)
    face = np.zeros((1, 3), dtype=np.float32)
    const = np.zeros(3, dtype=np.float32)
    kv._resolve(res.prim, res.varyings, face, face, const, const, kv.MODE_VARYINGS, const, 2, out, 0, 2)
    return _misses() > before, time.perf_counter() - t
