"""Ahead-of-time build of the kernels into the extension module ``surfcli.kernels._aot``.

The extension is compiled with ``numba.pycc`` from the very same functions the
JIT uses (each kernel's ``.py_func`` in the modules the manifest,
:mod:`surfcli.kernels.manifest`, names), so the kernel source exists once.  It is
built at install time by ``setup.py`` (its ``build_ext``) and loaded by
:func:`surfcli.kernels.registry.get`, which falls back to the JIT when the
module is missing, was built from other sources, or ``SURFCLI_JIT=1``.

Why: loading cached JIT kernels needs ``import numba`` (~0.25 s) plus a fixed
~0.5 s to bring up Numba's code generator; the AOT module is a plain C
extension that loads in milliseconds and needs no Numba at all.

What makes the AOT functions behave exactly like the JIT ones:

* **One signature table**, the manifest's (``EXPORTS`` here): for every
  kernel, its parameters (names checked against the Python source at build
  time) and the exact Numba types the wrappers pass: C-contiguous arrays,
  int64/float64/boolean scalars.  An AOT function has one signature, and
  pycc's unboxing checks only the item size of an array (and crashes when even
  that differs), so the registry calls every AOT kernel through a guard that
  checks each argument against this table, and tests/test_aot.py checks the
  table against what the wrappers really pass (:func:`record_calls`; a
  failure prints the rows to paste, see :func:`table_row`).  **A new kernel,
  or a kernel whose parameters change, needs its row in the manifest**; until then the
  build refuses and the package uses the JIT.
* **The same compiler flags**: pycc builds a default ``Flags()`` for its
  exports, which holds the GIL and uses Python's error model.  During the
  build :func:`_kernel_policy_flags` makes pycc's ``Flags`` start from the
  flags the JIT dispatchers compile with (``nogil=True`` -> ``release_gil``,
  ``error_model="numpy"``, ...), parsed by Numba's own option machinery from
  the dispatchers' ``targetoptions``; the build fails (and the package falls
  back to the JIT) if pycc stops using them.  Helper kernels called by the
  exported ones (``_setup_one``, ``_to_byte``, the span helpers) are compiled
  by their JIT dispatchers and linked in, so they carry the same policy.
* **A source hash**: the module exports ``_source_hash()``, a 64-bit hash of
  the files it was built from (:func:`sources`: every module of this package
  but registry.py and warm.py), which the registry compares against the files
  next to it at runtime.

Target CPU: the build host's (``"host"``), because the span loops of the
fill are vectorised and the wider vector units of a current CPU double the
fill rate (a strip covered 2000 times: 0.21 s for the generic x86-64 model,
0.09 s for the host or the JIT).  A wheel built here could be copied to an
older CPU, so the module also exports ``_cpu_mask()``, a bit mask of the
instruction-set extensions of :data:`CPU_FLAGS` the build host has; the
registry uses the module only where the running CPU has all of them (read
from /proc/cpuinfo) and falls back to the JIT elsewhere.
``SURFCLI_AOT_CPU=generic`` (or any LLVM CPU name) at build time overrides;
a generic build needs no flags (mask 0).

This module imports nothing heavy at import time (the registry calls
:func:`source_hash` at runtime): Numba is imported by :func:`build` and
:func:`record_calls` only.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import time

from .manifest import KERNELS as EXPORTS
from .manifest import signature

MODULE_NAME = "_aot"

_HERE = os.path.dirname(os.path.abspath(__file__))

#: modules of this package that are never compiled: they only choose and warm up kernels
NOT_SOURCES = ("registry.py", "warm.py")


def sources(folder: str | None = None) -> list[str]:
    """The files whose text decides the generated code, sorted.

    Every module of this package but :data:`NOT_SOURCES`: the kernels
    the manifest names, the decorator policy (__init__.py), the manifest and this module, and any module they take constants from.
    """
    folder = folder or _HERE
    wanted = {f"{module}.py" for module, _, _ in EXPORTS.values()} | {"__init__.py", "aot.py", "manifest.py"}
    try:
        present = {n for n in os.listdir(folder) if n.endswith(".py") and not n.startswith((".", "_aot"))}
    except OSError:
        present = set()
    return sorted(wanted | (present - set(NOT_SOURCES)))


def source_hash(folder: str | None = None) -> int | None:
    """Signed 64-bit hash of the :func:`sources` in `folder` (None if one is missing)."""
    folder = folder or _HERE
    h = hashlib.sha256()
    for name in sources(folder):
        try:
            with open(os.path.join(folder, name), "rb") as f:
                data = f.read()
        except OSError:
            return None
        h.update(name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return int.from_bytes(h.digest()[:8], "little", signed=True)


#: instruction-set extensions a host build may use (in /proc/cpuinfo spelling)
CPU_FLAGS = ("sse3", "ssse3", "sse4_1", "sse4_2", "popcnt", "avx", "avx2", "fma", "f16c", "bmi1",
             "bmi2", "lzcnt", "movbe", "avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl",
             "avx512vnni", "avx512_bf16", "avx512ifma", "avx512vbmi", "avx512_vbmi2", "avx512_fp16",
             "amx_tile", "neon", "asimd", "sve")


def cpu_mask() -> int | None:
    """Bit mask of the :data:`CPU_FLAGS` this CPU has (None when it cannot be read)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            text = f.read(1 << 20)
    except OSError:
        return None
    have = set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("flags", "Features"):
            have.update(value.split())
    if not have:
        return None
    if "pni" in have:
        have.add("sse3")
    if "abm" in have:
        have.add("lzcnt")
    return sum(1 << i for i, name in enumerate(CPU_FLAGS) if name in have)


def _constant_function(value: int):
    """A function of no arguments returning `value` (frozen into the machine code)."""
    def _source_hash():
        return value
    return _source_hash


@contextlib.contextmanager
def _kernel_policy_flags(targetdescr, targetoptions):
    """Make pycc compile its exports with the JIT kernels' flags.

    ``numba.pycc.compiler`` builds one ``Flags()`` for its exports and then
    sets what pycc itself needs (no_compile, nrt, wrappers).  While this is
    active that ``Flags`` starts from the flags a JIT dispatcher with
    `targetoptions` uses.  Yields the list of Flags objects pycc created.
    """
    from numba.pycc import compiler as pycc_compiler

    original = getattr(pycc_compiler, "Flags", None)
    if original is None:
        raise RuntimeError("numba.pycc.compiler.Flags is gone: cannot set the kernel flags")
    made = []

    class KernelPolicyFlags(original):
        __slots__ = ()

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            targetdescr.options.parse_as_flags(self, targetoptions)
            made.append(self)

    pycc_compiler.Flags = KernelPolicyFlags
    try:
        yield made
    finally:
        pycc_compiler.Flags = original


def _check_table(kernels) -> None:
    import inspect

    from . import registry

    wanted = {name for names in registry.KERNELS.values() for name in names}
    if set(EXPORTS) != wanted:
        raise RuntimeError(f"aot.EXPORTS {sorted(EXPORTS)} != the registry's kernels {sorted(wanted)}")
    for name, (module, _, params) in EXPORTS.items():
        if name not in registry.KERNELS.get(module, ()):
            raise RuntimeError(f"aot.EXPORTS takes {name} from {module}.py, the registry does not")
        names = tuple(inspect.signature(kernels[name].py_func).parameters)
        if names != tuple(p for p, _ in params):
            raise RuntimeError(f"aot.EXPORTS[{name!r}] lists parameters {tuple(p for p, _ in params)}, "
                               f"the kernel takes {names}")


def build(output_dir: str | None = None, output_file: str | None = None,
          target_cpu: str | None = None, verbose: bool = False) -> str:
    """Compile ``_aot`` into output_dir/output_file (default: next to this file). Returns its path."""
    import importlib

    from numba.pycc import CC

    digest = source_hash()          # before the kernels are imported: the code is at least this new
    if digest is None:
        raise RuntimeError(f"kernel sources {sources()} not found in {_HERE}")
    kernels = {name: getattr(importlib.import_module(f"{__package__}.{module}"), name)
               for name, (module, _, _) in EXPORTS.items()}
    _check_table(kernels)
    options = {repr(sorted(k.targetoptions.items())) for k in kernels.values()}
    if len(options) != 1:
        raise RuntimeError(f"the kernels do not share one decorator policy: {options}")
    first = next(iter(kernels.values()))
    targetoptions = dict(first.targetoptions)
    if targetoptions.get("parallel"):
        raise RuntimeError("parallel=True kernels cannot be compiled ahead of time")

    cc = CC(MODULE_NAME, source_module=sys.modules[__name__])
    cc.verbose = verbose
    if output_dir:
        cc.output_dir = output_dir
    if output_file:
        cc.output_file = output_file
    if target_cpu is None:
        target_cpu = os.environ.get("SURFCLI_AOT_CPU", "") or "host"
    if target_cpu == "generic":
        target_cpu = ""
    mask = 0
    if target_cpu:
        mask = cpu_mask()
        if mask is None:
            raise RuntimeError("cannot read this CPU's features (/proc/cpuinfo) for a host build; "
                               "set SURFCLI_AOT_CPU=generic")
    cc.target_cpu = target_cpu
    from .manifest import JIT_ONLY
    for name, kernel in kernels.items():
        if name not in JIT_ONLY:
            cc.export(name, signature(name))(kernel.py_func)
    cc.export("_source_hash", "int64()")(_constant_function(digest))
    cc.export("_cpu_mask", "int64()")(_constant_function(mask))

    path = os.path.join(cc.output_dir, cc.output_file)
    with _kernel_policy_flags(first.targetdescr, targetoptions) as made:
        cc.compile()
    problem = None
    if not made or not all(f.release_gil == bool(targetoptions.get("nogil")) and
                           f.error_model == targetoptions.get("error_model", "python")
                           for f in made):
        problem = ("pycc did not compile with the kernel flags (nogil, error model): "
                   "this numba version is not supported for the AOT build")
    elif source_hash() != digest:
        problem = "the kernel sources changed during the build"
    if problem:
        with contextlib.suppress(OSError):
            os.remove(path)
        raise RuntimeError(problem)
    return path


def record_calls(scenario, kind: str = "jit") -> dict:
    """Run scenario() on the JIT (or the ahead-of-time) kernels; return {kernel: {(return type, arg
    types), ...}}.

    The types are Numba's (``numba.typeof`` of each argument; the return type
    from the JIT's own inference, or with ``kind="aot"`` the type of the value
    returned, none for void: no kernel is compiled then).  Imports Numba; used
    by tests/test_aot.py to check :data:`EXPORTS` against what the wrappers
    really pass.
    """
    import unittest.mock
    from types import SimpleNamespace

    import numba

    from . import registry

    kernels = registry.get(kind)
    seen: dict = {}

    def recording(name, fn):
        def call(*args):
            types = tuple(numba.typeof(a) for a in args)
            out = fn(*args)
            ret = fn.overloads[types].signature.return_type if kind == "jit" else (
                numba.types.none if out is None else numba.typeof(out))
            seen.setdefault(name, set()).add((ret, types))
            return out
        return call

    ns = SimpleNamespace(kind=kind, reason="recording",
                         **{name: recording(name, getattr(kernels, name)) for name in registry._names()})
    real = registry.get
    with unittest.mock.patch.object(registry, "get", lambda kind=None: ns if kind is None else real(kind)):
        scenario()
    return seen


def table_type(t) -> str:
    """A Numba type written as in :data:`EXPORTS` ("float64[:, ::1]", "int64", "UniTuple(int64, 3)")."""
    from numba.core import types

    if isinstance(t, types.Array):
        dims = [":"] * t.ndim
        if t.layout == "C" and t.ndim:
            dims[-1] = "::1"
        dtype = "boolean" if isinstance(t.dtype, types.Boolean) else str(t.dtype)
        return f"{dtype}[{', '.join(dims)}]" + ("" if t.layout == "C" else f"  # layout {t.layout}!")
    if isinstance(t, types.UniTuple):
        return f"UniTuple({table_type(t.dtype)}, {t.count})"
    if isinstance(t, types.NoneType):
        return "void"
    if isinstance(t, types.Boolean):
        return "boolean"
    return str(t)


def table_row(name: str, ret, args) -> str:
    """The :data:`EXPORTS` row for kernel `name` called with Numba types `args`, returning `ret`."""
    import importlib
    import inspect

    module = EXPORTS[name][0] if name in EXPORTS else "?"
    params = ("?",) * len(args)
    if module != "?":
        fn = getattr(importlib.import_module(f"{__package__}.{module}"), name)
        params = tuple(inspect.signature(fn.py_func).parameters)
    pairs = ", ".join(f'("{p}", "{table_type(t)}")' for p, t in zip(params, args))
    return f'"{name}": ("{module}", "{table_type(ret)}", ({pairs})),'


def main(argv=None) -> int:
    """``build`` from the command line: [output path].  Used by setup.py."""
    argv = sys.argv[1:] if argv is None else list(argv)
    kwargs = {}
    if argv:
        kwargs["output_dir"], kwargs["output_file"] = os.path.split(os.path.abspath(argv[0]))
    t = time.perf_counter()
    path = build(**kwargs)
    cpu = os.environ.get("SURFCLI_AOT_CPU", "") or "host"
    print(f"built {path} ({cpu} CPU) in {time.perf_counter() - t:.1f} s")
    return 0
