"""Load (or, on a cold cache, compile) every kernel once, and say which happened.

The kernels are monomorphic: the wrappers always pass the same dtypes and
layouts, the ones the manifest (:mod:`surfcli.kernels.manifest`) lists.  So
each JIT dispatcher is asked for exactly its manifest signature before real
work starts, which brings it in from Numba's on-disk cache (or compiles it).
That keeps JIT time out of the stage timings and lets ``--timings`` print a
separate ``compile:`` line whenever compilation really happened.

With the ahead-of-time extension in use (``registry.get().kind == "aot"``,
see :mod:`surfcli.kernels.aot`) there is nothing to compile or load: the
answer is ``(False, None)`` and neither Numba nor the kernel modules are
imported (unless the manifest names JIT-only kernels).
"""

from __future__ import annotations

import time

from . import registry


def jit_kernels() -> tuple:
    """The JIT dispatchers the warm-up brings in (imports Numba)."""
    ns = registry.get("jit")
    return tuple(getattr(ns, name) for name in registry._names())


def __getattr__(name):
    if name == "KERNELS":           # the JIT dispatchers, imported on first use
        return jit_kernels()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _misses(kernels) -> int:
    return sum(sum(k.stats.cache_misses.values()) for k in kernels)


def ensure_compiled() -> tuple[bool, float | None]:
    """(compiled, seconds): seconds is None when the kernels were already loaded."""
    from .manifest import JIT_ONLY, signature
    aot = registry.get().kind == "aot"
    if aot and not JIT_ONLY:
        return False, None
    names = [n for n in registry._names() if not aot or n in JIT_ONLY]
    ns = registry.get("jit")
    kernels = [getattr(ns, n) for n in names]
    if all(k.signatures for k in kernels):
        return False, None
    from numba.core import sigutils
    before = _misses(kernels)
    t = time.perf_counter()
    for name, k in zip(names, kernels):
        args, _ = sigutils.normalize_signature(signature(name))
        k.compile(tuple(args))
    return _misses(kernels) > before, time.perf_counter() - t
