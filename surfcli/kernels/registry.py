"""Which implementation of the kernels this process uses.

:func:`get` returns a namespace whose attributes are the kernels by name
(``_project``, ``_setup``, ``_draw_tiles``, ``_shade_resolve``...).  The wrappers
call kernels only through it, so the source of each kernel is written once
(in :mod:`surfcli.kernels.raster`, :mod:`surfcli.kernels.fill`, ...; the
manifest :mod:`surfcli.kernels.manifest` lists them) while
the machine code comes from one of two places, named by the namespace's
``kind``:

``"aot"``
    the extension module ``surfcli.kernels._aot``, compiled ahead of time from
    the same functions by ``numba.pycc`` when the package is installed (see
    :mod:`surfcli.kernels.aot`).  Used when it imports, was built from the
    kernel sources now next to it (a hash of them is compiled into it), has
    every kernel, and ``SURFCLI_JIT`` is not ``1``.  This path imports neither
    Numba nor the kernel source modules: that is its whole point (no
    ``import numba``, no code-generator start-up).
``"jit"``
    Numba's dispatchers (with their on-disk cache), in every other case.

``namespace.reason`` says why the JIT was chosen ("" for the AOT).

An AOT function has exactly one signature (the manifest's table) and
pycc's argument unboxing checks nothing but the item size of arrays, and
crashes when even that differs; a dtype, dimension or layout the table does
not expect would read or write the wrong memory.  So every AOT kernel is
called through a guard that checks each argument against the table (about
1 microsecond a call, a few dozen calls a render) and raises TypeError on a
mismatch, where the JIT would quietly have compiled another specialisation.
"""

from __future__ import annotations

import functools
import os
from types import SimpleNamespace

import numpy as np

from .manifest import JIT_ONLY, modules

#: source module (in this package) -> the kernels the wrappers take from it (from the manifest)
KERNELS = modules()

KINDS = ("aot", "jit")


def _names():
    return [name for names in KERNELS.values() for name in names]


def _load_aot():
    """(module, "") when the AOT extension is usable, else (None, why not)."""
    try:
        from . import _aot
    except Exception as exc:  # missing, or built for another Python/NumPy
        return None, f"the AOT extension is not built or does not load ({exc})"
    from .aot import source_hash
    expected = source_hash()
    if expected is None:
        return None, "the kernel sources are not installed, so the AOT build cannot be checked"
    try:
        built = _aot._source_hash()
    except Exception as exc:
        return None, f"the AOT extension has no usable source hash ({exc})"
    if built != expected:
        return None, "the AOT extension was built from other kernel sources (rebuild: pip install .)"
    from .aot import cpu_mask
    try:
        needed = int(_aot._cpu_mask())
    except Exception as exc:
        return None, f"the AOT extension does not say which CPU it was built for ({exc})"
    if needed:
        have = cpu_mask()
        if have is None or needed & ~have:
            return None, "the AOT extension was built for a CPU with features this one lacks"
    missing = [name for name in _names() if name not in JIT_ONLY and not hasattr(_aot, name)]
    if missing:
        return None, f"the AOT extension lacks {', '.join(missing)}"
    return _aot, ""


_INTEGERS = (int, np.integer)
_SCALARS = {"int64": _INTEGERS, "float64": (float, *_INTEGERS, np.floating), "boolean": (bool, *_INTEGERS, np.bool_)}


def _array_type(text: str):
    """"float32[:, ::1]" -> (float32 dtype, 2); None for a scalar type."""
    if not text.endswith("]"):
        return None
    name, dims = text[:-1].split("[", 1)
    dims = [d.strip() for d in dims.split(",")]
    if dims[-1] != "::1" or any(d != ":" for d in dims[:-1]):
        raise ValueError(f"only C-contiguous array types are supported, got {text!r}")
    return np.dtype("bool" if name == "boolean" else name), len(dims)


def _guarded(name: str, fn, params):
    """fn(*args) after checking args against the (parameter, type) table entries."""
    arrays = []
    scalars = []
    for i, (param, text) in enumerate(params):
        kind = _array_type(text)
        if kind is None:
            scalars.append((i, param, text, _SCALARS[text]))
        else:
            arrays.append((i, param, text, kind[0], kind[1]))
    n = len(params)

    def bad(i, param, text, value):
        what = (f"a {value.dtype} array of {value.ndim} dimensions"
                f"{'' if value.flags.c_contiguous else ', not C-contiguous'}"
                if isinstance(value, np.ndarray) else type(value).__name__)
        return TypeError(f"AOT kernel {name}: argument {i} ({param}) must be {text}, got {what} "
                         "(surfcli/kernels/aot.py EXPORTS and the wrapper disagree)")

    def call(*args):
        if len(args) != n:
            raise TypeError(f"AOT kernel {name} takes {n} arguments, got {len(args)}")
        for i, param, text, dtype, ndim in arrays:
            a = args[i]
            if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.ndim == ndim and a.flags.c_contiguous):
                raise bad(i, param, text, a)
        for i, param, text, accepted in scalars:
            if not isinstance(args[i], accepted):
                raise bad(i, param, text, args[i])
        return fn(*args)

    call.__name__ = call.__qualname__ = name
    call.__wrapped__ = fn
    return call


def _aot_namespace(module) -> SimpleNamespace:
    from .manifest import KERNELS as TABLE
    jit = _jit("") if JIT_ONLY else None
    return SimpleNamespace(kind="aot", reason="", **{
        name: getattr(jit, name) if name in JIT_ONLY else _guarded(name, getattr(module, name), TABLE[name][2])
        for name in _names()})


def _jit(reason: str) -> SimpleNamespace:
    import importlib
    ns = {}
    for module, names in KERNELS.items():
        mod = importlib.import_module(f"{__package__}.{module}")
        ns.update({name: getattr(mod, name) for name in names})
    return SimpleNamespace(kind="jit", reason=reason, **ns)


@functools.cache
def get(kind: str | None = None) -> SimpleNamespace:
    """The kernels, loaded once per process (per `kind`).

    kind: None picks the AOT extension when it is usable and ``SURFCLI_JIT``
    is not ``1``, else the JIT; ``"jit"`` forces the JIT; ``"aot"`` demands
    the extension (ImportError saying why when it is not usable).  Tests that
    change ``SURFCLI_JIT`` call ``get.cache_clear()``.
    """
    if kind not in (None, *KINDS):
        raise ValueError(f"kind must be one of {KINDS} or None, got {kind!r}")
    if kind == "jit":
        return _jit("asked for the JIT")
    if kind is None and os.environ.get("SURFCLI_JIT", "").strip() == "1":
        return _jit("SURFCLI_JIT=1")
    module, why = _load_aot()
    if module is None:
        if kind == "aot":
            raise ImportError(why)
        return _jit(why)
    return _aot_namespace(module)
