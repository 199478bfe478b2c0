"""Every Numba-jitted function of surfcli lives in this package.

One decorator policy, :func:`kernel`, applies to all of them:

* ``cache=True`` — compiled machine code is stored on disk, so only the very
  first run on a machine pays for compilation (and an install normally ships
  the same kernels compiled ahead of time, see :mod:`surfcli.kernels.aot`).  Numba keeps the cache next to
  the source (``__pycache__``); where the package folder is read-only (a
  system-wide install) :func:`_cache_dir_fallback` points Numba at a per-user
  folder instead, before Numba is imported.  Numba checks a cached kernel
  against its own source file only, not the files of the kernels it calls, so
  :func:`_drop_stale_cache` empties the cache of these modules whenever any
  of their sources changed (a hash of them is kept beside the cache).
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

import functools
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


STAMP = "surfcli-kernel-sources.hash"


def _cache_folders() -> list[str]:
    """The folders that hold this package's Numba cache files."""
    here = os.path.dirname(os.path.abspath(__file__))
    user = os.environ.get("NUMBA_CACHE_DIR")
    if not user:
        return [os.path.join(here, "__pycache__")]
    # Numba's user-provided locator: <NUMBA_CACHE_DIR>/<source folder name>_<hash>/...
    prefix = os.path.basename(here) + "_"
    try:
        return [os.path.join(root, d) for root, dirs, _ in os.walk(user) for d in dirs if d.startswith(prefix)]
    except OSError:
        return []


@functools.cache
def _drop_stale_cache() -> None:
    """Remove this package's cached kernels when the kernel sources changed since they were cached."""
    from .aot import source_hash
    digest = source_hash()
    if digest is None:
        return
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                              "__pycache__")
    stamp = os.path.join(base, STAMP)
    try:
        with open(stamp, encoding="ascii") as f:
            if f.read().strip() == str(digest):
                return
    except OSError:
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    modules = {n[:-3] for n in os.listdir(here) if n.endswith(".py")}
    for folder in _cache_folders():
        try:
            names = os.listdir(folder)
        except OSError:
            continue
        for name in names:
            if name.endswith((".nbi", ".nbc")) and name.split(".", 1)[0] in modules:
                try:
                    os.remove(os.path.join(folder, name))
                except OSError:
                    pass
    try:
        os.makedirs(base, exist_ok=True)
        with open(stamp, "w", encoding="ascii") as f:
            f.write(str(digest))
    except OSError:
        pass


def kernel(fn=None, *, inline=False):
    """The one Numba policy for every kernel (see the module docstring).

    ``@kernel(inline=True)`` marks a small helper that Numba inlines into its
    callers before compiling them.  A call that is left in the code returns a
    status the caller must check, and that error path keeps Numba from
    pruning the caller's reference counts: every array the caller takes is
    then counted (two atomic operations) on every call of the caller.

    Numba is imported here, on the first kernel definition, so that a process
    using the ahead-of-time extension (:mod:`surfcli.kernels.registry`) never
    imports it; the cache folder is settled just before.
    """
    _cache_dir_fallback()
    _drop_stale_cache()
    import numba

    if os.environ.get("NUMBA_CACHE_DIR") and not numba.config.CACHE_DIR:
        numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    options = {"inline": "always"} if inline else {}
    return numba.njit(cache=True, nogil=True, error_model="numpy", **options)(fn)
