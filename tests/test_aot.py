"""The ahead-of-time kernels (surfcli.kernels._aot) against the JIT ones.

Skipped when the extension is not built (build it with ``pip install -e .``
or ``python setup.py build_ext --inplace``).  Checks that

* both give identical buffers, on random triangles (many need clipping) and
  on whole renders;
* the signature table of surfcli/kernels/aot.py is exactly what the wrappers
  pass, and the registry's guard turns anything else into a TypeError (an
  AOT function has one signature, and pycc's unboxing checks only the item
  size of arrays and crashes when even that differs);
* the AOT functions release the GIL like the JIT ones (nogil=True);
* an extension built from other kernel sources is not used;
* the AOT path imports no Numba.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import threading
import time
import unittest.mock
from types import SimpleNamespace

import numpy as np
import pytest

import surfcli
from surfcli.kernels import aot, registry
from surfcli.raster import rasterize

# the folder holding the surfcli package these tests import (the source tree in
# a development install, site-packages in CI): where the built extension is
PKG_PARENT = os.path.dirname(os.path.dirname(os.path.abspath(surfcli.__file__)))


def _aot_reason():
    module, why = registry._load_aot()
    return why if module is None else ""


pytestmark = pytest.mark.skipif(bool(_aot_reason()), reason=_aot_reason() or "AOT usable")


@pytest.fixture
def use(monkeypatch):
    """use("jit") / use("aot"): what registry.get() (so every wrapper) returns from now on."""
    def select(kind):
        if kind == "jit":
            monkeypatch.setenv("SURFCLI_JIT", "1")
            # the JIT compiles the kernels a test calls as it calls them: the warm-up would
            # compile all of them first (three minutes on a cold cache, most for kernels the
            # test never calls); test_looks checks the warm-up itself
            from surfcli.kernels import warm
            monkeypatch.setattr(warm, "ensure_compiled", lambda: (False, None))
        else:
            monkeypatch.delenv("SURFCLI_JIT", raising=False)
        registry.get.cache_clear()
        assert registry.get().kind == kind
    yield select
    registry.get.cache_clear()


# ------------------------------------------------------------ same outputs

def random_scene(seed, n_tris=60, k=3):
    """Random clip-space triangles: on screen, crossing the near/far planes, w <= 0, huge."""
    rng = np.random.default_rng(seed)
    n = 3 * n_tris
    w = rng.uniform(0.3, 3.0, n)
    clip = np.empty((n, 4))
    clip[:, 0] = rng.uniform(-1.3, 1.3, n) * w
    clip[:, 1] = rng.uniform(-1.3, 1.3, n) * w
    clip[:, 2] = rng.uniform(-0.9, 0.9, n) * w
    clip[:, 3] = w
    kind = rng.integers(0, 5, n)
    clip[kind == 1, 2] = -2.0 * clip[kind == 1, 3]                  # behind the near plane
    clip[kind == 2, 2] = 1.5 * clip[kind == 2, 3]                   # beyond the far plane
    clip[kind == 3, 3] *= -1.0                                      # w < 0
    clip[kind == 4, :2] *= rng.choice([1e3, 1e6], (int((kind == 4).sum()), 1))  # outside the guard band
    faces = rng.permutation(n).reshape(n_tris, 3).astype(np.int32)
    var_f = rng.uniform(-1, 1, (n, k)).astype(np.float32)
    var_b = rng.uniform(-1, 1, (n, k)).astype(np.float32)
    return clip, faces, var_f, var_b


def assert_same(a, b):
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.prim, b.prim)
    np.testing.assert_array_equal(a.varyings, b.varyings)
    if a.count is not None or b.count is not None:
        np.testing.assert_array_equal(a.count, b.count)
    assert a.stats == b.stats


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("cull", ["none", "back"])
def test_random_triangles_identical(use, seed, cull):
    clip, faces, var_f, var_b = random_scene(seed)
    results = {}
    for kind in ("jit", "aot"):
        use(kind)
        results[kind] = rasterize(clip, faces, 61, 47, var_f, var_b, cull=cull, count=True, threads=2)
    assert results["aot"].stats["clipped"] > 0
    assert results["aot"].stats["fragments"] > 0
    assert_same(results["jit"], results["aot"])


def test_no_varyings_no_depth_test_identical(use):
    clip, faces, _, _ = random_scene(11, n_tris=40)
    results = {}
    for kind in ("jit", "aot"):
        use(kind)
        results[kind] = rasterize(clip, faces, 33, 70, depth_test=False, threads=1)
    assert_same(results["jit"], results["aot"])


@pytest.mark.parametrize("shade", ["gouraud", "flat", "none"])
def test_render_identical(use, shade):
    from surfcli.render import RenderSettings, render
    from surfcli.sources.function import graph

    frames = {}
    for kind in ("jit", "aot"):
        use(kind)
        frames[kind] = render(graph("sin(x)*cos(y)", grid=(60, 50)),
                              RenderSettings(size=(96, 64), aa=2, shade=shade, azimuth=30.0, zoom=1.6))
    np.testing.assert_array_equal(frames["jit"].color, frames["aot"].color)
    np.testing.assert_array_equal(frames["jit"].depth, frames["aot"].depth)


def _soup(seed=5):
    """A random-ish closed surface as unshared triangles (an STL file's layout)."""
    from surfcli.sources.function import parametric
    rng = np.random.default_rng(seed)
    torus = parametric("(2+cos(v))*cos(u)", "(2+cos(v))*sin(u)", "sin(v)", (0, 2 * np.pi), (0, 2 * np.pi),
                       grid=(int(rng.integers(8, 20)), int(rng.integers(8, 20))))
    return torus.vertices[torus.faces.reshape(-1)], np.arange(3 * torus.n_faces, dtype=np.int32).reshape(-1, 3)


@pytest.mark.parametrize("crease", [0.0, 30.0, 60.0, 180.0])
def test_crease_normals_identical(use, crease):
    from surfcli.mesh import crease_normals
    vertices, faces = _soup()
    results = {}
    for kind in ("jit", "aot"):
        use(kind)
        results[kind] = crease_normals(vertices, faces, crease)
    for a, b in zip(results["jit"], results["aot"]):
        np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------ the signature table

def wrapper_scenario():
    """Every wrapper, every kernel: three renders (clipping, culling, each shade) and two rasterizations."""
    from surfcli.render import RenderSettings, render
    from surfcli.sources.function import graph

    for shade, cull in (("gouraud", "none"), ("flat", "back"), ("none", "front"), ("phong", "none")):
        render(graph("sin(x)*cos(y)", grid=(30, 30)), RenderSettings(size=(40, 30), shade=shade, cull=cull))
    render(graph("x*y", grid=(9, 9)), RenderSettings(size=(40, 30), style="surface+lines", colormap="viridis"))
    # shadows: an orthographic and a cube map, with transparent casters' lists
    from surfcli.shading import parse_light
    g = graph("sin(x)*cos(y)", grid=(9, 9))
    render(g, RenderSettings(size=(40, 30), shadows=True, floor=True, opacity=0.5,
                             lights=[parse_light("directional dir=1,1,1"), parse_light("point pos=0,0,3")]))
    # transparency: the fragment lists (Phong), layered tiles, a transparent background
    render(g, RenderSettings(size=(40, 30), shade="phong", opacity=0.5))
    render(g, RenderSettings(size=(40, 30), shade="none", opacity=0.5, background=(0, 0, 0, 0)))
    render(graph("x*y", grid=(9, 9)), RenderSettings(size=(40, 30), shadows=True))     # Gouraud's one-kernel path
    # lines in the tile-by-tile path, a background image
    from surfcli.pipeline import constant_program
    from surfcli.raster import LineSet, rasterize_resolved
    lines = LineSet(points=np.array([[-0.5, -0.5, 0.0], [0.5, 0.4, 0.1]]), segments=np.array([[0, 1]], np.int32),
                    code=np.array([1], np.int32), half_width=np.array([1.0]),
                    colors=np.zeros((2, 3), np.float32))
    rasterize_resolved(g.vertices, g.faces, 40, 30, 2, np.eye(4), constant_program((1, 0, 0), (0, 1, 0), (1, 1, 1)),
                       lines=lines, background=np.ones((30, 40, 3), np.float32))
    clip, faces, var_f, var_b = random_scene(3)
    rasterize(clip, faces, 30, 20, var_f, var_b, count=True)
    rasterize(clip, faces, 30, 20, depth_test=False, threads=1)
    from surfcli.mesh import crease_normals
    crease_normals(*_soup())


def test_signature_table_is_what_the_wrappers_pass():
    from numba.core import sigutils

    seen = aot.record_calls(wrapper_scenario, kind="aot")       # (the JIT would compile every kernel: minutes)
    unknown = set(seen) - set(aot.EXPORTS)
    assert not unknown, f"kernels the wrappers call that aot.EXPORTS lacks: {unknown}"
    # kernels no wrapper calls through the registry cannot disagree with the wrappers;
    # the main ones must be seen
    main = {"_project", "_setup", "_clip", "_setup_sub", "_fill_tiles", "_draw_tiles", "_shade_resolve", "_shade",
            "_crease_fans", "_blend_tiles", "_raster_lines", "_setup_lines", "_bin_lines"}
    assert main <= set(aot.EXPORTS) and main <= set(seen)
    wrong = []
    for name, calls in sorted(seen.items()):
        args, ret = sigutils.normalize_signature(aot.signature(name))
        if calls != {(ret, tuple(args))}:
            wrong += [aot.table_row(name, r, a) for r, a in sorted(calls, key=str)]
    assert not wrong, "aot.EXPORTS disagrees with the wrappers; the rows should read:\n" + "\n".join(wrong)


def test_guard_rejects_what_the_table_does_not_say():
    """A wrong dtype, dimension count, layout or argument count is a TypeError, not a crash."""
    ns = registry.get("aot")

    def args_for(params, i, change):
        args = []
        for _, text in params:
            kind = registry._array_type(text)
            args.append(0 if kind is None else np.zeros((2,) * kind[1], dtype=kind[0]))
        args[i] = change(args[i])
        return args

    wrong = (lambda a: a.astype(np.float16),
             lambda a: a[..., None],
             lambda a: np.zeros(a.shape[:-1] + (4,), a.dtype)[..., ::2],
             lambda a: a.tolist())
    for name, (_, _, params) in aot.EXPORTS.items():
        fn = getattr(ns, name)
        for i, (_, text) in enumerate(params):
            if registry._array_type(text) is None:
                with pytest.raises(TypeError, match=name):
                    fn(*args_for(params, i, lambda v: "1"))
                continue
            for change in wrong:
                with pytest.raises(TypeError, match=name):
                    fn(*args_for(params, i, change))
        with pytest.raises(TypeError, match=name):
            fn(*args_for(params, 0, lambda a: a)[:-1])


def test_table_names_the_kernel_parameters():
    aot._check_table({name: getattr(registry.get("jit"), name) for name in aot.EXPORTS})


# ------------------------------------------------------------ the GIL

def long_call(ns, width=4096, layers=8000):
    """(kernel name, args) of the longest kernel call while rasterizing, on one thread,
    a 4096 x 8 strip covered `layers` times: the fill of every pixel, ~0.2 s."""
    x = np.array([-1.0, 1.0, 1.0, -1.0])
    y = np.array([-1.0, -1.0, 1.0, 1.0])
    quad = np.stack([x, y, np.zeros(4), np.ones(4)], axis=1)
    clip = np.concatenate([quad] * layers)
    base = 4 * np.arange(layers, dtype=np.int32)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]]).astype(np.int32)
    var = np.ones((len(clip), 3), dtype=np.float32)
    calls = []

    def timed(name, fn):
        def call(*args):
            own = fresh(args)                  # the inputs as they were before the call
            t = time.perf_counter()
            out = fn(*args)
            calls.append((time.perf_counter() - t, name, own))
            return out
        return call

    shim = SimpleNamespace(kind=ns.kind, **{name: timed(name, getattr(ns, name)) for name in registry._names()})
    with unittest.mock.patch.object(registry, "get", lambda kind=None: shim):
        rasterize(clip, faces, width, 8, var, threads=1)
    _, name, args = max(calls, key=lambda c: c[0])
    return name, args


def fresh(args):
    return tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)


def progress_ratio(fn, args):
    """Pure-Python progress of another thread during fn(*args), relative to its free rate."""
    box = [0, False]

    def spin():
        while not box[1]:
            box[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        c0, t0 = box[0], time.perf_counter()
        time.sleep(0.2)
        free = (box[0] - c0) / (time.perf_counter() - t0)
        own = fresh(args)
        c0, t0 = box[0], time.perf_counter()
        fn(*own)
        during = (box[0] - c0) / (time.perf_counter() - t0)
    finally:
        box[1] = True
        t.join()
    return during / free


def test_aot_releases_the_gil():
    """Another Python thread keeps running during one long AOT call.

    A call that holds the GIL stops it completely (see the control below).
    Progress, not the wall time of two concurrent calls, is what is checked:
    it does not depend on a second core being free of other work.
    """
    ns = registry.get("aot")
    name, args = long_call(ns)
    fn = getattr(ns, name)
    t = time.perf_counter()
    fn(*fresh(args))
    assert time.perf_counter() - t > 0.05, f"{name}: the call is too short to tell"
    ratio = max(progress_ratio(fn, args) for _ in range(3))
    assert ratio > 0.25, f"another thread ran at {ratio:.0%} of its speed during an AOT {name} call"


def test_gil_check_tells_a_gil_holding_kernel():
    """Control: the same kernel compiled without nogil stops the other thread."""
    import numba
    name, args = long_call(registry.get("aot"))
    holding = numba.njit(error_model="numpy")(getattr(registry.get("jit"), name).py_func)
    holding(*fresh(args))
    ratio = min(progress_ratio(holding, args) for _ in range(2))
    assert ratio < 0.12, f"another thread ran at {ratio:.0%} during a GIL-holding {name} call"


@pytest.mark.skipif(os.environ.get("SURFCLI_TIMING_TESTS") != "1" or (os.cpu_count() or 1) < 2,
                    reason="wall-time test: needs two idle cores, run with SURFCLI_TIMING_TESTS=1")
def test_aot_calls_run_in_parallel():
    ns = registry.get("aot")
    name, args = long_call(ns)
    fn = getattr(ns, name)
    fn(*fresh(args))
    ratios = []
    for _ in range(5):
        one_args = fresh(args)
        t = time.perf_counter()
        fn(*one_args)
        one = time.perf_counter() - t
        pair = [fresh(args), fresh(args)]
        threads = [threading.Thread(target=fn, args=a) for a in pair]
        t = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        ratios.append((time.perf_counter() - t) / one)
        for a, b in zip(pair[0], one_args):
            if isinstance(a, np.ndarray):
                np.testing.assert_array_equal(a, b)
    assert min(ratios) < 1.5, f"two concurrent AOT {name} calls took {min(ratios):.2f}x one call"


# ------------------------------------------------------------ choosing the kernels

def test_kinds(use):
    use("aot")
    assert registry.get().reason == ""
    use("jit")
    assert registry.get().reason == "SURFCLI_JIT=1"
    assert registry.get("aot").kind == "aot"
    with pytest.raises(ValueError):
        registry.get("fast")


def test_stale_hash_falls_back_to_jit(monkeypatch):
    monkeypatch.delenv("SURFCLI_JIT", raising=False)
    monkeypatch.setattr(aot, "source_hash", lambda folder=None: 12345)
    registry.get.cache_clear()
    try:
        ns = registry.get()
        assert ns.kind == "jit"
        assert "other kernel sources" in ns.reason
        with pytest.raises(ImportError, match="other kernel sources"):
            registry.get("aot")
    finally:
        registry.get.cache_clear()


def _run(code, cwd, **env):
    full = dict(os.environ, **env)
    full.pop("SURFCLI_JIT", None)
    full["PYTHONPATH"] = cwd
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, env=full,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_edited_kernel_source_falls_back_to_jit(tmp_path):
    """A copy of the package with the built extension: used as is, not once a kernel file changes."""
    shutil.copytree(os.path.join(PKG_PARENT, "surfcli"), tmp_path / "surfcli",
                    ignore=shutil.ignore_patterns("__pycache__"))
    code = """
        import surfcli.kernels.registry as r
        ns = r.get()
        print(r.__file__); print(ns.kind); print(ns.reason)
    """
    out = _run(code, str(tmp_path)).splitlines()
    assert out[0].startswith(str(tmp_path)) and out[1] == "aot", out
    with open(tmp_path / "surfcli" / "kernels" / "raster.py", "a") as f:
        f.write("\n# edited after the build\n")
    out = _run(code, str(tmp_path)).splitlines()
    assert out[1] == "jit" and "other kernel sources" in out[2], out


# ------------------------------------------------------------ no Numba on the AOT path

KERNEL_MODULES = tuple(f"surfcli.kernels.{m}" for m in registry.KERNELS)

_NUMBA_FREE = """
    import sys
    {setup}
    before = {{m for m in sys.modules if m.split(".")[0] == "numba"}}
    {action}
    after = {{m for m in sys.modules if m.split(".")[0] == "numba"}}
    kernels = sorted(m for m in sys.modules if m in {modules!r})
    print(len(before), len(after), ",".join(kernels) or "-")
"""


def test_get_imports_no_numba_and_no_kernel_module():
    """registry.get() on the AOT path loads neither Numba nor the JIT kernel modules."""
    out = _run(_NUMBA_FREE.format(setup="import surfcli.kernels.registry as r",
                                  action="assert r.get().kind == 'aot'", modules=KERNEL_MODULES),
               PKG_PARENT).split()
    assert out[0] == out[1], f"get() imported {int(out[1]) - int(out[0])} numba modules"
    assert out[2] == "-", f"get() imported {out[2]}"


@pytest.mark.parametrize("action", [
    "import surfcli.kernels.registry as r; assert r.get().kind == 'aot'",
    "from surfcli.sources.function import graph; from surfcli.render import render; "
    "render(graph('sin(x)*cos(y)', grid=(20, 20)))",
])
def test_aot_process_imports_no_numba(action):
    out = _run(_NUMBA_FREE.format(setup="", action=action, modules=KERNEL_MODULES), PKG_PARENT).split()
    assert out[1] == "0", f"{out[1]} numba modules imported on the AOT path"
    assert out[2] == "-"
