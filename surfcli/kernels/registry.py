"""Which implementation of the kernels this process uses.

:func:`get` returns a namespace whose attributes are the kernels by name
(``_project``, ``_setup``, ``_raster_band``, ``_resolve``...).  The wrappers
call kernels only through it, so the source of each kernel is written once
(in :mod:`surfcli.kernels.raster` and :mod:`surfcli.kernels.resolve`) while
the machine code may come from Numba's JIT (with its on-disk cache).
"""

from __future__ import annotations

import functools
from types import SimpleNamespace

RASTER_KERNELS = ("_project", "_setup", "_clip", "_setup_sub", "_bin_count", "_bin_fill", "_raster_band")
RESOLVE_KERNELS = ("_resolve",)


@functools.cache
def get() -> SimpleNamespace:
    """The kernels, loaded once per process."""
    from . import raster, resolve
    ns = {name: getattr(raster, name) for name in RASTER_KERNELS}
    ns.update({name: getattr(resolve, name) for name in RESOLVE_KERNELS})
    return SimpleNamespace(kind="jit", **ns)
