"""Every Numba-jitted function of surfcli lives in this package.

One decorator policy, :func:`kernel`, applies to all of them:

* ``cache=True`` — compiled machine code is stored on disk, so only the very
  first run on a machine pays for compilation (and an install normally ships
  the same kernels compiled ahead of time, see :mod:`surfcli.kernels.aot`).  Numba keeps the cache next to
  the source (``__pycache__``); where the package folder is read-only (a
  system-wide install) :func:`_cache_dir_fallback` points Numba at a per-user
  folder instead, before Numba is imported.
* ``nogil=True`` and no ``parallel=True`` — kernels release the GIL and the
  caller runs them on a thread pool over independent pieces (vertex ranges,
  face ranges, screen bands).  That keeps each kernel small, serial and
  monomorphic, which makes cold compilation fast and cached loading cheap,
  avoids the known problems of ``parallel=True`` combined with ``cache=True``,
  and makes the output independent of the thread count by construction.
* ``error_model="numpy"`` — no Python-style zero-division checks in hot loops.
* no ``fastmath`` — NaN and infinity must keep IEEE semantics (holes, +inf
  depth clears).

Kernels are ``_underscore`` functions that take only arrays and scalars, write
into preallocated outputs and return counts.  Their documented public
wrappers (``surfcli.raster``, ``surfcli.render``) validate, coerce and allocate.
"""

from __future__ import annotations

import os
import tempfile


def _writable(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".probe", delete=True)
        probe.close()
        return True
    except OSError:
        return False


def _cache_dir_fallback() -> None:
    """Choose a writable Numba cache folder when the package folder is not."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = os.path.dirname(os.path.abspath(__file__))
    if _writable(os.path.join(here, "__pycache__")):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    for candidate in (os.path.join(base, "surfcli", "numba"),
                      os.path.join(tempfile.gettempdir(), f"surfcli-numba-{os.getuid()}")):
        if _writable(candidate):
            os.environ["NUMBA_CACHE_DIR"] = candidate
            return


def kernel(fn):
    """The one Numba policy for every kernel (see the module docstring).

    Numba is imported here, on the first kernel definition, so that a process
    using the ahead-of-time extension (:mod:`surfcli.kernels.registry`) never
    imports it; the cache folder is settled just before.
    """
    _cache_dir_fallback()
    import numba

    if os.environ.get("NUMBA_CACHE_DIR") and not numba.config.CACHE_DIR:
        numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
