"""Hostile and broken input through the real command line (issue 4).

Every case runs ``surfcli`` through click's CliRunner and checks the contract:

* the exit status (2 for usage errors, 1 for everything else);
* one line of message on stderr that names the problem (and the option, file
  or column); an expression error may add the expression and a caret line;
* no Python traceback anywhere;
* every output file that existed before the run (-o, --depth-out, --mesh-out,
  --camera-out) is byte-for-byte unchanged, and no temporary file is left.

Odd but valid input must render.  The rasterizer cases go through the public
API with hand-made cameras and compare against the analytic coverage model of
tests/reference.py.
"""

from __future__ import annotations

import json
import os
import re
import struct
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import surfcli
from surfcli.camera import Camera, look_at, orthographic, perspective
from surfcli.cli import cli
from surfcli.mesh import Mesh, MeshError

MESHES = Path(__file__).resolve().parents[2] / "shared" / "meshes"
if not MESHES.is_dir():
    MESHES = Path("/work/shared/meshes")

SMALL = ["--size", "32x24", "--aa", "1"]
GRID = ["--grid", "9x9"]
SENTINEL = {"png": b"old image, must survive\n", "npy": b"old depth, must survive\n",
            "ply": b"old mesh, must survive\n", "json": b'{"old": "camera, must survive"}\n'}


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture
def outs(tmp_path):
    """Pre-existing output files at every output option; .args, .check()."""
    return Outputs(tmp_path / "outputs")


class Outputs:
    def __init__(self, folder: Path):
        folder.mkdir()
        self.folder = folder
        self.paths = {ext: folder / f"out.{ext}" for ext in SENTINEL}
        for ext, p in self.paths.items():
            p.write_bytes(SENTINEL[ext])
        self.args = ["-o", self.paths["png"], "--depth-out", self.paths["npy"],
                     "--mesh-out", self.paths["ply"], "--camera-out", self.paths["json"]]

    def check(self):
        """Every sentinel unchanged and nothing else (no temp files) in the folder."""
        assert sorted(os.listdir(self.folder)) == sorted(p.name for p in self.paths.values())
        for ext, p in self.paths.items():
            assert p.read_bytes() == SENTINEL[ext], f"{p.name} was changed by a failed run"


def invoke(runner, *args, env=None):
    return runner.invoke(cli, [str(a) for a in args], env=env)


def clean_error(res, code: int, *needles: str, caret: bool = False) -> str:
    """Assert a clean failure; return the message line (without 'Error: ')."""
    text = res.output + (res.stderr or "")
    assert "Traceback" not in text, text
    assert res.exit_code == code, (res.exit_code, text)
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert res.stdout == "", res.stdout
    lines = res.stderr.rstrip("\n").split("\n")
    assert lines[0].startswith("Error: "), res.stderr
    if caret:
        assert len(lines) == 3, res.stderr
        assert lines[2].strip() == "^", res.stderr
    else:
        assert len(lines) == 1, res.stderr
    line = lines[0][len("Error: "):]
    for needle in needles:
        assert needle.lower() in line.lower(), (needle, line)
    assert "internal error" not in line.lower(), line
    return line


def ok(res):
    text = res.output + (res.stderr or "")
    assert res.exit_code == 0, text
    assert "Traceback" not in text
    return res


def png(path) -> np.ndarray:
    import imageio.v3 as iio
    return np.asarray(iio.imread(path, plugin="pillow"))[..., :3]


# ---------------------------------------------------------------------------
# expressions

PWNED = Path("/tmp/surfcli-pwned-marker")

HOSTILE_EXPRESSIONS = [
    # (expression, words the message must contain, 1-based column or None)
    (f"__import__('os').system('touch {PWNED}')", ["attribute access"], 17),
    (f"open('{PWNED}', 'w')", ["unknown function 'open'"], 1),
    ("eval('1+1')", ["unknown function 'eval'"], 1),
    ("exec('import os')", ["unknown function 'exec'"], 1),
    ("x.__class__", ["attribute access", "__class__"], 2),
    ("(1).real", ["attribute access"], 4),
    ("(lambda: 0)()", ["lambda"], 2),
    ("[x for x in (1, 2)]", ["comprehension"], 1),
    ("{x: 1}", ["braces"], 1),
    ("'abc'", ["strings"], 1),
    ("x[0]", ["subscript"], 2),
    ("x = 1", ["assignment"], 3),
    ("(x := 1)", ["assignment"], 4),
    ("x; y", ["single expression"], 2),
    ("sin(x, y)", ["sin takes 1 argument"], 1),
    ("atan2(x)", ["atan2 takes 2 arguments"], 1),
    ("min(x)", ["at least 2"], 1),
    ("sin(x=1)", ["keyword arguments"], 5),
    ("z + 1", ["unknown name 'z'"], 1),
    ("__builtins__", ["unknown name '__builtins__'"], 1),
    ("x if y else 0", ["conditional"], 3),
    ("x is y", ["'is'"], 3),
    ("x in y", ["'in'"], 3),
    ("x ? y", ["'?' without a matching ':'"], 3),
    ("x // 2", ["'//'"], 3),
    ("1j * x", ["complex"], 1),
    ("x *", ["end of expression"], 4),
    ("sin(x", ["never closed"], 4),
    ("x ** * 2", ["invalid syntax"], 6),
]


@pytest.mark.parametrize("expr,words,col", HOSTILE_EXPRESSIONS)
def test_refused_expression(runner, outs, expr, words, col):
    PWNED.unlink(missing_ok=True)
    res = invoke(runner, "plot", expr, *SMALL, *GRID, *outs.args)
    line = clean_error(res, 2, "EXPR", *words, caret=col is not None)
    if col is not None:
        assert f"column {col}" in line
        lines = res.stderr.rstrip("\n").split("\n")
        assert lines[1] == expr and lines[2].index("^") == col - 1
    assert not PWNED.exists(), "the expression was executed"
    outs.check()


def test_refused_param_expression_names_its_argument(runner, outs):
    res = invoke(runner, "param", "u", "__import__('os')", "v", *SMALL, *GRID, *outs.args)
    clean_error(res, 2, "YEXPR", "unknown function '__import__'", caret=True)
    outs.check()


@pytest.mark.parametrize("expr,words", [
    ("x+" * 50_000 + "x", ["too long", "100001", "2000"]),             # a 100 kB expression
    ("(" * 10_000 + "x" + ")" * 10_000, ["too long"]),
    ("(" * 150 + "x" + ")" * 150, ["nested too deeply", "100"]),
    ("-" * 500 + "x", ["nested too deeply"]),
    ("sin(" * 120 + "x" + ")" * 120, ["nested too deeply"]),
])
def test_expression_limits(runner, outs, expr, words):
    t = time.perf_counter()
    res = invoke(runner, "plot", expr, *SMALL, *GRID, *outs.args)
    assert time.perf_counter() - t < 2
    lines = res.stderr.rstrip("\n").split("\n")
    clean_error(res, 2, "EXPR", *words, caret=len(lines) == 3)
    outs.check()


def test_power_tower_is_float_and_nothing_to_draw(runner, outs):
    t = time.perf_counter()
    res = invoke(runner, "plot", "9**9**9**9", *SMALL, *GRID, *outs.args)
    assert time.perf_counter() - t < 5            # float64: inf at once, no big integers
    clean_error(res, 1, "nothing to draw")
    outs.check()
    res = invoke(runner, "plot", "9^9^9^9 * 0 + x", *SMALL, *GRID, *outs.args)
    clean_error(res, 1, "nothing to draw")        # inf * 0 = nan everywhere


@pytest.mark.parametrize("expr", ["nan", "0*x + nan", "1e309*x - 1e309*x", "inf", "sqrt(-1-x^2)",
                                  "log(-1-abs(y))", "x/0*0"])
def test_undefined_everywhere_is_nothing_to_draw(runner, outs, expr):
    res = invoke(runner, "plot", expr, *SMALL, *GRID, *outs.args)
    clean_error(res, 1, "nothing to draw", "undefined")
    outs.check()


def test_param_undefined_everywhere(runner, outs):
    res = invoke(runner, "param", "u", "v", "nan*u", *SMALL, *GRID, *outs.args)
    clean_error(res, 1, "nothing to draw")
    outs.check()


@pytest.mark.parametrize("expr,rng", [
    ("log(x)", ["--x", "-2:2"]),
    ("1/x", ["--x", "-2:2"]),
    ("sqrt(1-x^2-y^2)", ["--x", "-1.2:1.2", "--y", "-1.2:1.2"]),
    ("log(x^2+y^2)", ["--x", "-1:1", "--y", "-1:1"]),
    ("sqrt(x)*y", []),
    ("1/(x*y)", []),
])
def test_partly_undefined_renders_with_holes(runner, tmp_path, expr, rng):
    out, mesh = tmp_path / "holes.png", tmp_path / "holes.ply"
    ok(invoke(runner, "plot", expr, *rng, "--grid", "17x17", *SMALL, "-o", out, "--mesh-out", mesh))
    drawn = (png(out) != 255).any(axis=-1)
    assert drawn.sum() > 20
    frame = surfcli.plot(expr.replace("^", "**"), x=_rng(rng, "--x"), y=_rng(rng, "--y"), grid=(17, 17),
                         size=(32, 24), aa=1)
    assert 0 < frame.mesh.n_faces < 2 * 16 * 16                      # some triangles dropped: holes
    assert np.isfinite(frame.mesh.vertices[np.unique(frame.mesh.faces)]).all()
    np.testing.assert_array_equal(png(out), frame.color)


def _rng(args, opt):
    if opt in args:
        a, b = args[args.index(opt) + 1].split(":")
        return float(a), float(b)
    return -5.0, 5.0


def test_odd_but_valid_expressions_render(runner, tmp_path):
    for expr in ("---x", "--x^2", "ｘ*y", "0x10*x", "1e-300*x*y + x", "+x", "x**1e-308", "2^-1074*x+y"):
        ok(invoke(runner, "plot", expr, *SMALL, *GRID, "-o", tmp_path / "odd.png"))


# ---------------------------------------------------------------------------
# options

BAD_OPTIONS = [
    # (args, words in the message)
    (["--x", "1:1"], ["--x", "empty"]),
    (["--x", "0:inf"], ["--x", "finite"]),
    (["--x", "nan:1"], ["--x", "finite"]),
    (["--x", "1e308*10:1"], ["--x", "finite"]),
    (["--x", "-1e308:1e308"], ["--x", "too wide"]),
    (["--x", "1:1+1e-15"], ["--x", "too narrow"]),
    (["--y", "1e16:1e16+2"], ["--y", "too narrow"]),
    (["--x", "0:1:2"], ["--x", "':'"]),
    (["--x", "a:b"], ["--x", "unknown name"]),
    (["--x", ""], ["--x"]),
    (["--y", "0:__import__('os')"], ["--y", "__import__"]),
    (["--grid", "1x5"], ["--grid", "at least 2"]),
    (["--grid", "5x0"], ["--grid", "at least 2"]),
    (["--grid", "-3x3"], ["--grid"]),
    (["--grid", "axb"], ["--grid"]),
    (["--grid", "3.5x3"], ["--grid"]),
    (["--grid", "100000x100000"], ["--grid", "limit"]),
    (["--size", "0x10"], ["--size", "at least 1"]),
    (["--size", "10x0"], ["--size", "at least 1"]),
    (["--size", "-5x5"], ["--size"]),
    (["--size", "800"], ["--size", "WIDTHxHEIGHT"]),
    (["--size", "1e3x10"], ["--size"]),
    (["--aa", "0"], ["--aa"]),
    (["--aa", "-1"], ["--aa"]),
    (["--aa", "1.5"], ["--aa"]),
    (["--azimuth", "nan"], ["--azimuth", "finite"]),
    (["--azimuth", "inf"], ["--azimuth", "finite"]),
    (["--elevation", "-inf"], ["--elevation", "finite"]),
    (["--elevation", "abc"], ["--elevation", "not a number"]),
    (["--fov", "0"], ["--fov"]),
    (["--fov", "180"], ["--fov"]),
    (["--fov", "nan"], ["--fov", "finite"]),
    (["--zoom", "0"], ["--zoom"]),
    (["--zoom", "-2"], ["--zoom"]),
    (["--zoom", "1e400"], ["--zoom", "finite"]),
    (["--zoom", "nan"], ["--zoom", "finite"]),
    (["--color", "nan,0,0"], ["--color", "finite"]),
    (["--color", "2,0,0"], ["--color", "[0,1]"]),
    (["--color", "#12345"], ["--color", "hex"]),
    (["--color", "notacolour"], ["--color"]),
    (["--back-color", ""], ["--back-color", "empty"]),
    (["--background", "1,2"], ["--background"]),
    (["--light", ""], ["--light", "empty"]),
    (["--light", "laser 1"], ["--light"]),
    (["--light", "point pos=nan,0,0"], ["--light", "finite"]),
    (["--light", "ambient inf"], ["--light", "finite"]),
    (["--light", "ambient -1"], ["--light", ">= 0"]),
    (["--light", "directional dir=0,0,0"], ["--light", "zero direction"]),
    (["--light", "directional dir=1,1,1 space=mars"], ["--light", "space"]),
    (["--light", "point pos=1,2"], ["--light"]),
    (["--shade", "blinn"], ["--shade"]),
    (["--specular", "1.5"], ["specular", "between 0 and 1"]),
    (["--shininess", "0"], ["shininess", "between 1 and 1000"]),
    (["--colormap", "viridiss"], ["unknown colour map", "viridis"]),
    (["--clim", "1:0", "--colormap", "jet"], ["clim", "reversed"]),
    (["--clim", "0:1"], ["--clim", "--colormap"]),
    (["--colormap", "jet", "--color", "red"], ["--colormap", "--color"]),
    (["--color-by", "q"], ["--color-by", "unknown name"]),
    (["--texture-filter", "cubic"], ["--texture-filter"]),
    (["--texture", "/nonexistent/x.png"], ["texture", "missing"]),
    (["--cull", "sideways"], ["--cull"]),
    (["--threads", "0"], ["--threads"]),
    (["--threads", "100000"], ["--threads"]),
    (["--max-memory", "0"], ["--max-memory", "positive"]),
    (["--max-memory", "-5G"], ["--max-memory"]),
    (["--max-memory", "nan"], ["--max-memory"]),
    (["--max-memory", "lots"], ["--max-memory"]),
    (["--bogus"], ["--bogus"]),
    (["--size"], ["--size"]),
]


@pytest.mark.parametrize("args,words", BAD_OPTIONS, ids=[" ".join(a) for a, _ in BAD_OPTIONS])
def test_bad_option_is_a_usage_error(runner, outs, args, words):
    res = invoke(runner, "plot", "x*y", *GRID, *SMALL, *outs.args, *args)
    clean_error(res, 2, *words, caret="at column" in res.stderr)     # a range is an expression: caret
    outs.check()


@pytest.mark.parametrize("args,words", [
    (["x**1e308"], ["9 of 81 grid points"]),
    (["1e308"], ["cannot frame", "double precision"]),
    (["x*y + 1e20"], ["cannot frame", "double precision"]),
])
def test_unrenderable_grid_is_a_clean_error(runner, outs, args, words):
    # in the data's true proportions (--aspect equal), a plane at 1e308 or a 10-unit bump at 1e20 cannot be framed
    res = invoke(runner, "plot", *args, *GRID, *SMALL, "--aspect", "equal", "--axes", "none", *outs.args)
    clean_error(res, 1, *words)
    outs.check()


@pytest.mark.parametrize("expr", ["1e308", "x*y + 1e20", "-1e308"])
def test_far_offset_graphs_draw_in_a_box(runner, tmp_path, expr):
    """--aspect box (plot's default) scales the data into a box of ordinary size: a plane at 1e308 or a
    bump at 1e20 draws, lit (normals survive the scaling), with its axis labels in the data's values."""
    out, axes = tmp_path / "far.png", tmp_path / "a.json"
    ok(invoke(runner, "plot", expr, *GRID, "--size", "200x150", "--aa", "1", "-o", out, "--axes-out", axes))
    img = png(out).astype(int)
    surface = img[..., 2] > img[..., 0] + 40              # the default colour, #5c9cd6, lit
    assert surface.mean() > 0.1
    assert np.median(img[surface].sum(axis=-1)) > 300     # lit, not black
    import json
    zs = [t["value"] for t in json.loads(axes.read_text())["ticks"] if t["axis"] == "z"]
    assert zs and all(abs(v) > 1e19 for v in zs)


@pytest.mark.parametrize("args", [["1e-300*x*y"], ["x*y + 1e12"], ["x", "--x", "-1e150:1e150", "--y", "-1e150:1e150"],
                                  ["x*y", "--x", "-1e-150:1e-150", "--y", "-1e-150:1e-150"]])
def test_extreme_but_valid_grid_renders(runner, tmp_path, args):
    out = tmp_path / "extreme.png"
    ok(invoke(runner, "plot", *args, *GRID, *SMALL, "--shade", "none", "--color", "black", "-o", out))
    assert (png(out) == 0).all(axis=-1).sum() > 10


@pytest.mark.parametrize("args,words", [
    (["param", "u", "v", "u*v", "--u", "2:2"], ["--u", "empty"]),
    (["param", "u", "v", "u*v", "--v", "0:1/0"], ["--v", "finite"]),
    (["param", "u", "v", "u*v", "--grid", "1x1"], ["--grid"]),
    (["render", "MESH", "--up", "x"], ["--up"]),
    (["render", "MESH", "--size", "0x0"], ["--size"]),
    (["render", "MESH", "--zoom", "inf"], ["--zoom"]),
    (["frobnicate"], ["no such command"]),
    (["plot"], ["missing argument"]),
    (["param", "u", "v"], ["missing argument"]),
])
def test_bad_arguments_of_every_command(runner, outs, tmp_path, args, words):
    mesh = tmp_path / "m.stl"
    mesh.write_bytes(_stl([[(0, 0, 0), (1, 0, 0), (0, 1, 0)]]))
    args = [mesh if a == "MESH" else a for a in args]
    extra = [*SMALL, *outs.args] if len(args) > 2 and "--size" not in args else []
    res = invoke(runner, *args, *extra)
    clean_error(res, 2, *words)
    outs.check()


@pytest.mark.parametrize("env,words", [
    ({"SURFCLI_MAX_MEMORY": "bogus"}, ["SURFCLI_MAX_MEMORY"]),
    ({"SURFCLI_MAX_MEMORY": "0"}, ["SURFCLI_MAX_MEMORY", "positive"]),
    ({"SURFCLI_THREADS": "many"}, ["SURFCLI_THREADS", "whole number"]),
    ({"SURFCLI_THREADS": "0"}, ["SURFCLI_THREADS"]),
    ({"SURFCLI_THREADS": "99999999"}, ["SURFCLI_THREADS"]),
])
def test_bad_environment_is_a_usage_error(runner, outs, env, words):
    res = invoke(runner, "plot", "x*y", *GRID, *SMALL, *outs.args, env=env)
    clean_error(res, 2, *words)
    outs.check()


# ---------------------------------------------------------------------------
# the resource budget: refused before anything is allocated

BUDGET = re.compile(r"needs about [\d.e+]+ [KMGTPE]?i?B .*budget of [\d.]+ [KMGTPE]?i?B")


@pytest.mark.parametrize("args,words", [
    (["--grid", "100000x100000"], ["100000x100000", "TiB of buffers", "limit"]),
    (["--grid", "7000x7000"], ["7000x7000", "budget"]),
    (["--size", "100000x100000"], ["100000x100000", "budget"]),
    (["--size", "30000x30000"], ["30000x30000", "budget"]),        # the image itself: 6.3 GB
    # lines need whole-frame sample buffers: 100000x100000 samples
    (["--size", "1000x1000", "--aa", "100", "--style", "surface+lines"], ["aa 100", "budget"]),
    (["--aa", "100000000000000000000"], ["limit", "a side"]),
    (["--size", "262145x1"], ["262145", "limit"]),
    (["--size", "100000x2", "--aa", "3"], ["300000", "limit"]),
    (["--max-memory", "1K"], ["budget", "1.0 KiB"]),
    (["--grid", "2000x2000", "--max-memory", "100M"], ["2000x2000", "budget"]),
])
def test_over_budget_is_refused_fast_and_small(runner, outs, args, words):
    base = ["--size", "32x24", "--aa", "1", "--grid", "9x9"]
    tracemalloc.start()
    t = time.perf_counter()
    try:
        res = invoke(runner, "plot", "sin(x)*cos(y)", *base, *outs.args, *args)
        seconds = time.perf_counter() - t
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    line = clean_error(res, 2, *words)
    if "budget" in words:
        assert BUDGET.search(line), line                        # the estimate is in the message
        assert "--max-memory" in line and "SURFCLI_MAX_MEMORY" in line
    assert seconds < 1.0, seconds
    assert peak < 20 << 20, peak                                # nothing big was allocated
    outs.check()


def test_budget_for_param_and_render(runner, outs, tmp_path):
    res = invoke(runner, "param", "u", "v", "u*v", "--grid", "7000x7000", *SMALL, *outs.args)
    clean_error(res, 2, "budget")
    mesh = tmp_path / "tri.stl"
    mesh.write_bytes(_stl([[(0, 0, 0), (1, 0, 0), (0, 1, 0)]]))
    res = invoke(runner, "render", mesh, "--size", "100000x100000", "--aa", "1", *outs.args)
    clean_error(res, 2, "budget")
    outs.check()


def test_budget_can_be_raised(runner, tmp_path):
    # over the default 4 GiB only by the estimate; raising the budget lets the preflight pass
    from surfcli.api import check_plot
    from surfcli.render import BudgetError, RenderSettings
    with pytest.raises(BudgetError):
        check_plot("x*y", grid=(7000, 7000), settings=RenderSettings(size=(32, 24), aa=1))
    check_plot("x*y", grid=(7000, 7000), settings=RenderSettings(size=(32, 24), aa=1, max_memory=64 << 30))
    out = tmp_path / "b.png"
    res = invoke(runner, "plot", "x*y", *GRID, "--size", "300x300", "--aa", "3", "-o", out,
                 env={"SURFCLI_MAX_MEMORY": "1M"})
    clean_error(res, 2, "budget of 1.0 MiB")
    ok(invoke(runner, "plot", "x*y", *GRID, "--size", "300x300", "--aa", "3", "-o", out,
              "--max-memory", "64M", env={"SURFCLI_MAX_MEMORY": "1M"}))      # the option wins
    ok(invoke(runner, "plot", "x*y", *GRID, "--size", "300x300", "--aa", "3", "-o", out,
              env={"SURFCLI_MAX_MEMORY": "64M"}))


def test_deep_expression_counts_in_the_budget():
    from surfcli.api import estimate_grid_bytes
    from surfcli.sources.expression import compile_expression
    flat = compile_expression("x*y", ("x", "y"))
    deep = compile_expression("sin(x)+(sin(x)+(sin(x)+(sin(x)+(sin(x)+sin(y)))))", ("x", "y"))
    assert flat.peak_arrays == 1 and deep.peak_arrays >= 6
    assert estimate_grid_bytes("graph", (1000, 1000), [deep]) > estimate_grid_bytes("graph", (1000, 1000), [flat])


# ---------------------------------------------------------------------------
# mesh files

def _stl(triangles) -> bytes:
    body = b"".join(struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *p) for p in t) + b"\0\0"
                    for t in triangles)
    return b"binary stl".ljust(80, b" ") + struct.pack("<I", len(triangles)) + body


def _ply(vertices, faces) -> bytes:
    head = ("ply\nformat ascii 1.0\n"
            f"element vertex {len(vertices)}\nproperty double x\nproperty double y\nproperty double z\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    rows = [" ".join(repr(float(c)) for c in v) for v in vertices]
    rows += [f"{len(f)} " + " ".join(str(i) for i in f) for f in faces]
    return (head + "\n".join(rows) + "\n").encode()


SQUARE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
BILLION_PLY = (b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n"
               b"property float x\nproperty float y\nproperty float z\nelement face 1000000000\n"
               b"property list uchar int vertex_indices\nend_header\n" + b"\0" * 64)


def _broken_files():
    rng = np.random.default_rng(4)
    junk = rng.bytes(4096)
    cases = [   # (file name, bytes, words)
        ("empty.ply", b"", ["empty"]),
        ("empty.obj", b"", ["empty"]),
        ("empty.glb", b"", ["empty"]),
        ("random.ply", junk, ["not a PLY"]),
        ("random.obj", junk, ["binary data"]),
        ("random.off", junk, ["binary data"]),
        ("random.gltf", junk, ["binary data"]),
        ("random.tri", junk, ["binary data"]),
        ("random.glb", junk, ["glTF"]),
        ("random.stl", b"\xff" * 80 + junk, ["STL"]),
        ("text.ply", b"hello\nworld\n" * 10, ["not a PLY"]),
        ("text.obj", b"hello\nworld\n" * 10, ["no triangles"]),
        ("text.stl", b"hello world, this is not a mesh\n" * 10, ["STL"]),
        ("text.off", b"hello\nworld\n" * 10, ["OFF"]),
        ("text.glb", b"hello\nworld\n" * 10, ["glTF"]),
        ("text.gltf", b"hello\nworld\n" * 10, ["glTF"]),
        ("text.tri", b"hello\nworld\n" * 10, ["line 1"]),
        ("billion.ply", BILLION_PLY, ["1000000000", "truncated"]),
        ("billion.stl", b"\0" * 80 + struct.pack("<I", 10**9) + b"\0" * 100, ["1000000000", "truncated"]),
        ("billion.off", b"OFF\n1000000000 1000000000 0\n0 0 0\n", ["OFF"]),
        ("header.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n", ["end_header"]),
        ("model.3mf", b"anything", ["unsupported", ".3mf", ".obj"]),
        ("model", b"anything", ["unsupported", "no extension"]),
        ("points.ply", _ply(SQUARE, []), ["point cloud"]),
        ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", ["point cloud"]),
        ("oor.ply", _ply(SQUARE, [[0, 1, 7], [4, 5, 6]]), ["all 2 faces were invalid", "out of range"]),
        ("neg.ply", _ply(SQUARE, [[-1, 1, 2], [0, -7, 2]]), ["out of range"]),
        ("oor.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\nf -9 1 2\n", ["out of range"]),
        ("oor.tri", b"3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n1\n1 1 2 99999999999999999999999\n", ["out of range"]),
        ("nan.ply", _ply([(0, 0, 0), (1, 0, 0), (float("nan"), 1, 0)], [[0, 1, 2]]), ["NaN or infinite"]),
        ("inf.ply", _ply([(0, 0, 0), (1, 0, 0), (float("-inf"), 1, 0)], [[0, 1, 2]]), ["NaN or infinite"]),
        ("degenerate.ply", _ply([(0, 0, 0), (1, 0, 0), (2, 0, 0)], [[0, 1, 2], [0, 0, 1]]),
         ["zero area", "repeated corner"]),
        ("huge.ply", _ply([(0, 0, 0), (1e308, 0, 0), (0, 1e308, 0)], [[0, 1, 2]]), ["double precision"]),
        ("maxfloat.stl", _stl([[(0, 0, 0), (3.4e38, 0, 0), (0, 3.4e38, 0)]]), []),
    ]
    for name in ("bunny.ply", "fandisk.obj", "torus.STL", "Duck.glb", "suzanne.ply"):
        src = MESHES / name
        if src.exists():
            data = src.read_bytes()
            if not name.endswith(".obj"):        # a cut OBJ is still valid OBJ
                cases.append((f"half-{name}", data[: len(data) // 2], ["truncated"]))
            cases.append((f"head-{name}", data[:150], []))
    return cases


BROKEN = _broken_files()


@pytest.mark.parametrize("name,data,words", BROKEN, ids=[c[0] for c in BROKEN])
def test_broken_mesh_file(runner, outs, tmp_path, name, data, words):
    path = tmp_path / name
    path.write_bytes(data)
    t = time.perf_counter()
    res = invoke(runner, "render", path, *SMALL, *outs.args)
    assert time.perf_counter() - t < 5
    if name == "maxfloat.stl" and res.exit_code == 0:      # float32 limits fit in float64: may render
        return
    line = clean_error(res, 1, str(path), *words)
    assert len(line) < 400
    outs.check()
    assert path.read_bytes() == data


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_mesh_path_that_is_not_a_file(runner, outs, tmp_path, kind):
    path = tmp_path / "thing.ply"
    if kind == "directory":
        path.mkdir()
    res = invoke(runner, "render", path, *SMALL, *outs.args)
    clean_error(res, 2, "thing.ply", "does not exist" if kind == "missing" else "directory")
    outs.check()


@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
def test_mesh_path_that_is_not_a_regular_file(runner, outs, tmp_path, kind):
    path = tmp_path / "special.ply"
    if kind == "fifo":
        os.mkfifo(path)                 # reading it would block forever
    else:
        path.symlink_to("/dev/zero")    # reading it would never end
    t = time.perf_counter()
    clean_error(invoke(runner, "render", path, *SMALL, *outs.args), 1, "special.ply", "not a regular file")
    assert time.perf_counter() - t < 5
    outs.check()


@pytest.mark.parametrize("uri", ["/etc/passwd", "../../../../../../etc/passwd"])
def test_gltf_cannot_read_files_outside_its_folder(runner, outs, tmp_path, uri):
    path = tmp_path / "escape.gltf"
    path.write_text(json.dumps({
        "asset": {"version": "2.0"}, "buffers": [{"uri": uri, "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}))
    clean_error(invoke(runner, "render", path, *SMALL, *outs.args), 1, "escape.gltf")
    outs.check()


def test_unreadable_mesh_file(runner, outs, tmp_path, monkeypatch):
    path = tmp_path / "secret.ply"
    path.write_bytes(_ply(SQUARE, [[0, 1, 2]]))
    if os.geteuid() != 0:
        path.chmod(0)
        try:
            res = invoke(runner, "render", path, *SMALL, *outs.args)
            clean_error(res, 2, "secret.ply", "not readable")
        finally:
            path.chmod(0o644)
    # as root (or past click's check) the loader itself must refuse cleanly
    from surfcli.sources import meshfile

    def deny(*args, **kwargs):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(meshfile, "open", deny, raising=False)
    res = invoke(runner, "render", path, *SMALL, *outs.args)
    clean_error(res, 1, "secret.ply", "permission denied")
    outs.check()


def test_chmod_000_mesh_as_non_root(runner, outs, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root reads files whatever their mode; covered by test_unreadable_mesh_file")
    path = tmp_path / "locked.ply"
    path.write_bytes(_ply(SQUARE, [[0, 1, 2]]))
    path.chmod(0)
    try:
        res = invoke(runner, "render", path, *SMALL, *outs.args)
        clean_error(res, 2, "locked.ply")
    finally:
        path.chmod(0o644)
    outs.check()


def _render_cli(runner, path, tmp_path, *extra):
    out = tmp_path / f"{path.stem}-ok.png"
    ok(invoke(runner, "render", path, *SMALL, "--shade", "flat", "--up", "z", "-o", out, *extra))
    return png(out)


@pytest.mark.parametrize("name,vertices,faces,valid", [
    ("oor", SQUARE, [[0, 1, 2], [0, 2, 9], [2, 3, 0]], [[0, 1, 2], [2, 3, 0]]),
    ("negative", SQUARE, [[0, 1, 2], [-1, 2, 3], [2, 3, 0]], [[0, 1, 2], [2, 3, 0]]),
    ("nan", SQUARE + [(float("nan"), 0, 0)], [[0, 1, 2], [4, 1, 2], [2, 3, 0]], [[0, 1, 2], [2, 3, 0]]),
    ("inf", SQUARE + [(0, float("inf"), 0)], [[0, 1, 2], [2, 3, 4], [2, 3, 0]], [[0, 1, 2], [2, 3, 0]]),
    ("degenerate", SQUARE + [(2, 2, 0)], [[0, 1, 2], [0, 2, 4], [1, 1, 3], [2, 3, 0]],
     [[0, 1, 2], [2, 3, 0]]),
    ("huge-and-small", SQUARE + [(1e308, 0, 0), (0, 1e308, 0)], [[0, 1, 2], [4, 5, 0], [2, 3, 0]],
     [[0, 1, 2], [2, 3, 0]]),
])
def test_mesh_renders_what_is_valid(runner, tmp_path, name, vertices, faces, valid):
    bad = tmp_path / f"{name}.ply"
    bad.write_bytes(_ply(vertices, faces))
    good = tmp_path / f"{name}-good.ply"
    good.write_bytes(_ply(SQUARE, valid))
    a = _render_cli(runner, bad, tmp_path)
    b = _render_cli(runner, good, tmp_path)
    assert (a != 255).any()
    np.testing.assert_array_equal(a, b)


def test_point_cloud_with_colours_and_normals(runner, outs, tmp_path):
    path = tmp_path / "cloud.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
                    "end_header\n0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n")
    clean_error(invoke(runner, "render", path, *SMALL, *outs.args), 1, "cloud.ply", "point cloud")
    outs.check()


@pytest.mark.parametrize("scale", [2.0 ** -100, 2.0 ** 100, 2.0 ** 200])     # exact binary scalings
def test_mesh_at_extreme_but_valid_scales_renders(runner, tmp_path, scale):
    base = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0.5)], float)
    faces = [[0, 1, 2], [2, 3, 0]]
    a, b = tmp_path / "unit.ply", tmp_path / "scaled.ply"
    a.write_bytes(_ply(base, faces))
    b.write_bytes(_ply(base * scale, faces))
    np.testing.assert_array_equal(_render_cli(runner, a, tmp_path), _render_cli(runner, b, tmp_path))


@pytest.mark.parametrize("ortho", [False, True])
@pytest.mark.parametrize("scale", [2.0 ** -500, 2.0 ** -330, 2.0 ** 330, 2.0 ** 500])   # ~3e-151 .. 3e150
def test_mesh_at_scales_near_the_float_limits_renders(scale, ortho):
    """Exact binary scalings of a mesh give the same picture (and depths scaled alike)."""
    base = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0.5)], float)
    faces = np.array([[0, 1, 2], [2, 3, 0]])
    ref = surfcli.render_mesh(Mesh(base, faces), size=(32, 24), aa=1, shade="flat", ortho=ortho)
    got = surfcli.render_mesh(Mesh(base * scale, faces), size=(32, 24), aa=1, shade="flat", ortho=ortho)
    assert (ref.color != 255).any()
    np.testing.assert_array_equal(got.color, ref.color)
    drawn = np.isfinite(ref.depth)
    np.testing.assert_array_equal(np.isfinite(got.depth), drawn)       # beyond float32: saturated, not inf
    limit = np.finfo(np.float32)
    expected = np.clip(ref.depth[drawn].astype(np.float64) * scale, 0, limit.max)
    normal = expected > limit.tiny
    np.testing.assert_allclose(got.depth[drawn][normal], expected[normal], rtol=1e-5)


@pytest.mark.parametrize("offset", [1e16, 1e100, 1e308])
def test_mesh_far_from_the_origin_is_a_clean_error(runner, outs, tmp_path, offset):
    path = tmp_path / "far.ply"
    path.write_bytes(_ply([(offset, offset, 0), (offset + offset * 1e-15, offset, 0), (offset, offset, offset * 2e-15)],
                          [[0, 1, 2]]))
    res = invoke(runner, "render", path, *SMALL, *outs.args)
    if res.exit_code == 0:
        return                      # renderable after all; a wrong picture is caught elsewhere
    clean_error(res, 1, "double precision")
    outs.check()


# ---------------------------------------------------------------------------
# camera files

def _camera_dict():
    view = look_at((3.0, -4.0, 2.5), (0, 0, 0), (0, 0, 1))
    return Camera(32, 24, view, perspective(35, 32 / 24, 0.5, 50)).to_dict()


def _with(**changes):
    d = _camera_dict()
    for k, v in changes.items():
        if v is KeyError:
            del d[k]
        else:
            d[k] = v
    return json.dumps(d)


CAMERA_CASES = [
    ("empty", "", ["malformed JSON"]),
    ("truncated", _with()[:40], ["malformed JSON"]),
    ("not-json", "width: 32", ["malformed JSON"]),
    ("deep", "[" * 100_000 + "]" * 100_000, ["malformed JSON"]),
    ("array", "[1, 2, 3]", ["JSON object"]),
    ("no-view", _with(view=KeyError), ["missing key", "view"]),
    ("no-size", _with(width=KeyError, height=KeyError), ["missing keys", "width", "height"]),
    ("view-3x4", _with(view=np.eye(4)[:3].tolist()), ["view", "4x4"]),
    ("proj-4x3", _with(projection=np.eye(4)[:, :3].tolist()), ["projection", "4x4"]),
    ("ragged", _with(view=[[1, 0, 0, 0], [0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), ["view", "4x4"]),
    ("flat", _with(view=list(range(16))), ["view", "4x4"]),
    ("scalar", _with(projection=1), ["projection", "4x4"]),
    ("strings", _with(view=[["1"] * 4] * 4), ["view", "numbers"]),
    ("bools", _with(view=[[True] * 4] * 4), ["view", "numbers"]),
    ("nan", _with().replace(repr(_camera_dict()["view"][0][0]), "NaN", 1), ["view", "non-finite"]),
    ("infinity", _with().replace(repr(_camera_dict()["projection"][0][0]), "-Infinity", 1),
     ["projection", "non-finite"]),
    ("overflow", _with(view=[[1e999, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
     .replace("Infinity", "1e999"), ["view", "non-finite"]),
    ("singular-zero", _with(projection=np.zeros((4, 4)).tolist()), ["projection", "singular"]),
    ("singular-rank3", _with(view=[[1, 0, 0, 0], [2, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), ["view", "singular"]),
    ("singular-proj", _with(projection=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 0]]),
     ["projection", "singular"]),
    ("near-singular", _with(projection=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1e-17], [0, 0, 1, 0]]),
     ["projection", "singular"]),
    ("projective-view", _with(view=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]), ["view", "last row"]),
    ("width-0", _with(width=0), ["width", "at least 1"]),
    ("height-neg", _with(height=-24), ["height", "at least 1"]),
    ("width-frac", _with(width=31.5), ["width", "whole number"]),
    ("width-str", _with(width="32"), ["width", "whole number"]),
    ("width-bool", _with(width=True), ["width", "whole number"]),
    ("width-null", _with(width=None), ["width", "whole number"]),
    ("width-inf", _with(width=1e999).replace("Infinity", "1e999"), ["width", "whole number"]),
    ("width-huge", _with(width=10 ** 30), ["width", "limit"]),
    ("over-budget", _with(width=100_000, height=100_000), ["budget"]),
    ("side-limit", _with(width=300_000, height=1), ["width", "limit"]),
]


@pytest.mark.parametrize("name,text,words", CAMERA_CASES, ids=[c[0] for c in CAMERA_CASES])
def test_bad_camera_file(runner, outs, tmp_path, name, text, words):
    cam = tmp_path / f"{name}.json"
    cam.write_text(text)
    res = invoke(runner, "plot", "x*y", *GRID, "--aa", "1", "--camera", cam, *outs.args)
    line = clean_error(res, 1, cam.name, *words)
    assert len(line) < 400
    outs.check()


def test_camera_file_binary_and_directory(runner, outs, tmp_path):
    cam = tmp_path / "bin.json"
    cam.write_bytes(b"\xff\xfe\x00\x01garbage")
    clean_error(invoke(runner, "plot", "x", *GRID, "--camera", cam, *outs.args), 1, "bin.json", "not a text")
    clean_error(invoke(runner, "plot", "x", *GRID, "--camera", tmp_path, *outs.args), 2, "--camera")
    clean_error(invoke(runner, "plot", "x", *GRID, "--camera", tmp_path / "none.json", *outs.args), 2,
                "--camera", "does not exist")
    outs.check()


def test_camera_over_budget_with_aa(runner, outs, tmp_path):
    cam = tmp_path / "big.json"
    cam.write_text(_with(width=12000, height=9000))             # the image alone is 0.7 GiB
    clean_error(invoke(runner, "plot", "x", *GRID, "--aa", "2", "--camera", cam, "--max-memory", "500M", *outs.args),
                1, "big.json", "budget")
    clean_error(invoke(runner, "plot", "x", *GRID, "--aa", "80", "--camera", cam, *outs.args), 1, "big.json", "limit")
    outs.check()


@pytest.mark.parametrize("scale", [2.0 ** -600, 2.0 ** 600])
def test_camera_matrices_are_used_up_to_scale(runner, tmp_path, scale):
    """A homogeneous matrix times any nonzero number is the same camera: same picture."""
    d = _camera_dict()
    ref = tmp_path / "ref.json"
    ref.write_text(json.dumps(d))
    odd = tmp_path / "odd.json"
    odd.write_text(json.dumps({**d, "view": (np.array(d["view"]) * scale).tolist(),
                               "projection": (np.array(d["projection"]) * scale).tolist()}))
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    ok(invoke(runner, "plot", "x*y/5", *GRID, "--aa", "1", "--camera", ref, "-o", a))
    ok(invoke(runner, "plot", "x*y/5", *GRID, "--aa", "1", "--camera", odd, "-o", b))
    assert (png(a) != 255).any()
    np.testing.assert_array_equal(png(a), png(b))


def test_camera_with_utf8_bom_is_read(runner, tmp_path):
    cam = tmp_path / "bom.json"
    cam.write_bytes(b"\xef\xbb\xbf" + _with().encode())
    ok(invoke(runner, "plot", "x*y", *GRID, "--aa", "1", "--camera", cam, "-o", tmp_path / "bom.png"))


# ---------------------------------------------------------------------------
# output paths

@pytest.mark.parametrize("option,name,supported", [
    ("-o", "pic.gif", ".png, .jpg, .jpeg, .bmp, .tif, .tiff, .webp"),
    ("-o", "pic", ".png"),
    ("-o", "pic.PNG.txt", ".webp"),
    ("--depth-out", "d.txt", ".npy"),
    ("--depth-out", "d.png", ".npy"),
    ("--mesh-out", "m.gltf", ".ply, .obj, .stl, .tri"),
    ("--mesh-out", "m.png", ".ply"),
    ("--camera-out", "c.yaml", ".json"),
])
def test_unknown_output_extension_checked_before_rendering(runner, outs, tmp_path, monkeypatch,
                                                           option, name, supported):
    import surfcli.api

    def never(*args, **kwargs):
        raise AssertionError("rendering started before the output format was checked")
    monkeypatch.setattr(surfcli.api, "_warm", never)
    monkeypatch.setattr(surfcli.api, "render", never)
    args = list(outs.args)
    i = args.index("-o" if option == "-o" else option)
    args[i + 1] = tmp_path / name
    res = invoke(runner, "plot", "x*y", *GRID, *SMALL, *args)
    clean_error(res, 2, option if option != "-o" else "--output", "unsupported", "supported:", supported)
    assert not (tmp_path / name).exists()
    outs.check()


@pytest.mark.parametrize("option", ["-o", "--depth-out", "--mesh-out", "--camera-out"])
def test_output_in_missing_folder_or_a_directory(runner, outs, tmp_path, option):
    ext = {"-o": "png", "--depth-out": "npy", "--mesh-out": "ply", "--camera-out": "json"}[option]
    args = list(outs.args)
    i = args.index(option)
    args[i + 1] = tmp_path / "no" / "such" / f"x.{ext}"
    clean_error(invoke(runner, "plot", "x*y", *GRID, *SMALL, *args), 2, "does not exist")
    folder = tmp_path / f"folder.{ext}"
    folder.mkdir()
    args[i + 1] = folder
    clean_error(invoke(runner, "plot", "x*y", *GRID, *SMALL, *args), 2, "directory")
    args[i + 1] = ""
    clean_error(invoke(runner, "plot", "x*y", *GRID, *SMALL, *args), 2)
    assert not (tmp_path / "no").exists() and not (Path.cwd() / "plot.png").exists()
    outs.check()


def test_two_outputs_naming_one_file(runner, tmp_path):
    depth = tmp_path / "d.npy"
    depth.write_bytes(b"old")
    alias = tmp_path / "alias.json"
    os.link(depth, alias)                     # one file, two names, two output options
    res = invoke(runner, "plot", "x*y", *GRID, *SMALL, "-o", tmp_path / "a.png", "--depth-out", depth,
                 "--camera-out", alias)
    clean_error(res, 2, "--depth-out", "--camera-out", "same file")
    assert depth.read_bytes() == b"old" and sorted(os.listdir(tmp_path)) == ["alias.json", "d.npy"]


def _image_encoder_fails(monkeypatch, exc):
    import surfcli.output

    def fail(f, *args, **kwargs):
        f.write(b"\x89PNG half a picture")
        raise exc
    monkeypatch.setattr(surfcli.output, "_encode", fail)


def test_failed_encoder_leaves_every_old_file(runner, outs, monkeypatch):
    _image_encoder_fails(monkeypatch, OSError(28, "No space left on device"))
    res = invoke(runner, "plot", "x*y", *GRID, *SMALL, *outs.args)
    clean_error(res, 1, "out.png", "No space left on device")
    outs.check()


def test_failed_later_write_leaves_the_image_too(runner, outs, monkeypatch):
    """All or nothing: the image is written first, the depth fails, the image must not change."""
    import surfcli.output

    def fail(f, *args, **kwargs):
        f.write(b"\x93NUMPY half")
        raise OSError(5, "Input/output error")
    monkeypatch.setattr(surfcli.output.np, "save", fail)
    res = invoke(runner, "plot", "x*y", *GRID, *SMALL, *outs.args)
    clean_error(res, 1, "out.npy", "Input/output error")
    outs.check()


def test_interrupted_write_leaves_every_old_file(runner, outs, monkeypatch):
    _image_encoder_fails(monkeypatch, KeyboardInterrupt())
    res = invoke(runner, "plot", "x*y", *GRID, *SMALL, *outs.args)
    assert res.exit_code == 1 and "Traceback" not in res.output + res.stderr
    assert "Aborted" in res.stderr
    outs.check()


def test_failed_run_creates_no_new_files(runner, tmp_path, monkeypatch):
    _image_encoder_fails(monkeypatch, RuntimeError("encoder exploded"))
    folder = tmp_path / "new"
    folder.mkdir()
    args = ["-o", folder / "a.png", "--depth-out", folder / "a.npy", "--mesh-out", folder / "a.obj",
            "--camera-out", folder / "a.json"]
    clean_error(invoke(runner, "plot", "x*y", *GRID, *SMALL, *args), 1, "encoder exploded")
    assert os.listdir(folder) == []


def test_successful_run_after_failure_writes_everything(runner, outs):
    ok(invoke(runner, "plot", "x*y", *GRID, *SMALL, *outs.args))
    for ext, p in outs.paths.items():
        assert p.read_bytes() != SENTINEL[ext]
    assert sorted(os.listdir(outs.folder)) == sorted(p.name for p in outs.paths.values())


@pytest.mark.parametrize("option", ["--mesh-out", "--depth-out", "--camera-out", "-o"])
@pytest.mark.parametrize("how", ["same", "dot", "symlink", "hardlink"])
def test_never_overwrites_the_input_mesh(runner, tmp_path, monkeypatch, option, how):
    monkeypatch.chdir(tmp_path)
    mesh = tmp_path / "input.ply"
    data = _ply(SQUARE, [[0, 1, 2], [2, 3, 0]])
    mesh.write_bytes(data)
    target = {"same": mesh, "dot": Path(".") / "input.ply", "symlink": tmp_path / "link.ply",
              "hardlink": tmp_path / "hard.ply"}[how]
    if how == "symlink":
        target.symlink_to(mesh)
    elif how == "hardlink":
        os.link(mesh, target)
    args = ["-o", tmp_path / "pic.png"] if option != "-o" else []
    res = invoke(runner, "render", mesh, *SMALL, *args, option, target)
    hint = "--output" if option == "-o" else option
    if option == "--mesh-out":
        clean_error(res, 2, hint, "overwrite the input")
    else:                       # a mesh file's name is never a valid image, depth or camera name
        clean_error(res, 2, hint, "unsupported output type")
    assert mesh.read_bytes() == data
    assert sorted(os.listdir(tmp_path)) == sorted(["input.ply"] + ([target.name] if how in ("symlink", "hardlink")
                                                                     else []))


def test_never_overwrites_the_input_camera(runner, tmp_path):
    cam = tmp_path / "cam.json"
    cam.write_text(_with())
    before = cam.read_bytes()
    res = invoke(runner, "plot", "x*y", *GRID, "--camera", cam, "--camera-out", cam, "-o", tmp_path / "a.png")
    clean_error(res, 2, "--camera-out", "overwrite the input")
    assert cam.read_bytes() == before


def test_debug_shows_the_traceback(runner, tmp_path):
    bad = tmp_path / "bad.ply"
    bad.write_bytes(b"ply\nnonsense\n")
    res = invoke(runner, "render", bad, *SMALL, "--debug", "-o", tmp_path / "x.png")
    assert res.exit_code != 0 and res.exception is not None and not isinstance(res.exception, SystemExit)


# ---------------------------------------------------------------------------
# the rasterizer under stress, through the public API

W, H = 32, 24
EYE = (0.3, 0.2, 5.0)
VIEW = look_at(EYE, (0, 0, 0), (0, 1, 0))
PERSP = perspective(60, W / H, 0.5, 50)
ORTHO = orthographic(3.0, 2.25, 0.5, 50)


def _oracle(proj, triangles_h):
    """(covered, definite) of the union of homogeneous world triangles, from reference.py."""
    from reference import definite_cover
    covered = np.zeros((H, W), bool)
    definite = np.ones((H, W), bool)
    for tri in triangles_h:
        clip = (proj @ VIEW @ np.asarray(tri, float).T).T
        c, d, _, _, _ = definite_cover(clip, W, H)
        covered |= c
        definite &= d | c                    # a sample definitely inside one triangle is covered
    return covered, definite


def _hom(points):
    return [list(map(float, p)) + [1.0] for p in points]


ENORMOUS_ORACLE = [[[-1e4, -1e4, 0, 1], [1e4, -1e4, 0, 1], [0, 1e4, 0, 1]]]

STRESS = [
    # (name, world vertices, faces, homogeneous corners per face for the oracle or None)
    ("plain", [(-1, -1, 0), (1, -1, 0), (0, 1, 0)], [[0, 1, 2]], None),
    ("vertex-at-eye", [EYE, (1, -1, 0), (-1, 1, 0.2)], [[0, 1, 2]], None),
    ("two-at-eye", [EYE, EYE, (-1, 1, 0)], [[0, 1, 2]], None),
    ("vertex-behind", [(0.5, 0.3, 9), (1, -1, 0), (-1, 1, 0)], [[0, 1, 2]], None),
    ("all-behind", [(0.5, 0.3, 8), (1, -1, 9), (-1, 1, 6)], [[0, 1, 2]], None),
    ("behind-covering", [(-50, -50, 6), (50, -50, 6), (0, 50, 6)], [[0, 1, 2]], None),
    # enormous triangles contain the whole view footprint (far = 50): the oracle is a 1e4 one
    ("enormous-1e6", [(-1e6, -1e6, 0), (1e6, -1e6, 0), (0, 1e6, 0)], [[0, 1, 2]], ENORMOUS_ORACLE),
    ("enormous-1e17", [(-1e17, -1e17, 0), (1e17, -1e17, 0), (0, 1e17, 0)], [[0, 1, 2]], ENORMOUS_ORACLE),
    ("enormous-1e18", [(-1e18, -1e18, 0), (1e18, -1e18, 0), (0, 1e18, 0)], [[0, 1, 2]], ENORMOUS_ORACLE),
    ("enormous-1e30", [(-1e30, -1e30, 0), (1e30, -1e30, 0), (0, 1e30, 0)], [[0, 1, 2]], ENORMOUS_ORACLE),
    ("enormous-1e60", [(-1e60, -1e60, 0), (1e60, -1e60, 0), (0, 1e60, 0)], [[0, 1, 2]], ENORMOUS_ORACLE),
    # the same, tilted (the plane z = x / 2), raised (z = 1) and upright (x = 0.5): corners exact in float64
    ("enormous-tilted-1e18", [(-1e18, -1e18, -5e17), (1e18, -1e18, 5e17), (0, 1e18, 0)], [[0, 1, 2]],
     [_hom([(-1e4, -1e4, -5e3), (1e4, -1e4, 5e3), (0, 1e4, 0)])]),
    ("enormous-tilted-1e60", [(-1e60, -1e60, -5e59), (1e60, -1e60, 5e59), (0, 1e60, 0)], [[0, 1, 2]],
     [_hom([(-1e4, -1e4, -5e3), (1e4, -1e4, 5e3), (0, 1e4, 0)])]),
    ("enormous-raised-1e30", [(-1e30, -1e30, 1), (1e30, -1e30, 1), (0, 1e30, 1)], [[0, 1, 2]],
     [_hom([(-1e4, -1e4, 1), (1e4, -1e4, 1), (0, 1e4, 1)])]),
    ("enormous-upright-1e40", [(0.5, -1e40, -1e40), (0.5, 1e40, -1e40), (0.5, 0, 1e40)], [[0, 1, 2]],
     [_hom([(0.5, -1e4, -1e4), (0.5, 1e4, -1e4), (0.5, 0, 1e4)])]),
    ("enormous-quad-1e50", [(-1e50, -1e50, 0), (1e50, -1e50, 0), (1e50, 1e50, 0), (-1e50, 1e50, 0)],
     [[0, 1, 2], [0, 2, 3]], [_hom([(-1e4, -1e4, 0), (1e4, -1e4, 0), (1e4, 1e4, 0)]),
                              _hom([(-1e4, -1e4, 0), (1e4, 1e4, 0), (-1e4, 1e4, 0)])]),
    ("to-infinity-1e20", [(0, 0, 0), (0, 1, 0), (1e20, 0, 0)], [[0, 1, 2]],
     [[[0, 0, 0, 1], [0, 1, 0, 1], [1, 0, 0, 0]]]),
    ("to-infinity-1e300", [(0, 0, 0), (0, 1, 0), (1e300, 0, 0)], [[0, 1, 2]],
     [[[0, 0, 0, 1], [0, 1, 0, 1], [1, 0, 0, 0]]]),
    ("to-infinity-max", [(0, 0, 0), (0, 1, 0), (1.7976931348623157e308, 0, 0)], [[0, 1, 2]],
     [[[0, 0, 0, 1], [0, 1, 0, 1], [1, 0, 0, 0]]]),
    ("into-the-distance", [(-1, 0, 0), (1, 0, 0), (0, 0, -1e20)], [[0, 1, 2]],
     [[[-1, 0, 0, 1], [1, 0, 0, 1], [0, 0, -1, 0]]]),
    ("sliver", [(-1, -1e-9, 0), (1, -1e-9, 0), (0, 1e-9, 0)], [[0, 1, 2]], None),
    ("needle", [(-2, 0, 0), (2, 0, 0), (2, 1e-12, 0), (-2, 0.5, 0), (2, 0.5, 0), (0, 1, 0)],
     [[0, 1, 2], [3, 4, 5]], None),
    ("degenerate-among-good", [(-1, 0, 0), (1, 0, 0), (0.3, 0, 0), (-1, -1, 0), (1, -1, 0), (0, 1, 0)],
     [[0, 1, 2], [3, 4, 5]], None),
    ("denormal-depths", [(-1, -1, -1e-310), (1, -1, 1e-310), (0, 1, 5e-324)], [[0, 1, 2]], None),
    ("many-overlapping", [(-3, -3, 0), (3, -3, 0), (0, 3, 0)] * 300, [[3 * i, 3 * i + 1, 3 * i + 2] for i in range(300)],
     None),
]


STRESS_CASES = [pytest.param(*case, projection, id=f"{case[0]}-{projection}")
                for case in STRESS for projection in ("persp", "ortho")]


@pytest.mark.parametrize("name,vertices,faces,homog,projection", STRESS_CASES)
def test_rasterizer_stress(name, vertices, faces, homog, projection):
    """Coverage must match the analytic model on every unambiguous pixel."""
    proj = PERSP if projection == "persp" else ORTHO
    cam = Camera(W, H, VIEW, proj)
    v = np.array(vertices, float)
    f = np.array(faces)
    if homog is None:
        homog = [_hom(v[face]) for face in f]
    covered, definite = _oracle(proj, homog)
    t = time.perf_counter()
    try:
        frame = surfcli.render_mesh(Mesh(v, f), camera=cam, aa=1, shade="none", color=(0, 0, 0))
    except MeshError as exc:         # a clean refusal is allowed only where the coordinates overflow
        assert "nothing to draw" in str(exc)
        assert np.abs(v).max() > 1e150 or not covered.any(), (name, str(exc))
        return
    assert time.perf_counter() - t < 5
    color = frame.color
    drawn = (color != 255).any(axis=-1)
    assert ((color == 0).all(-1) | (color == 255).all(-1)).all(), "pixels of a colour no triangle has"
    np.testing.assert_array_equal(np.isfinite(frame.depth), drawn)
    assert not (drawn & ~covered & definite).any(), f"{name}: drew where nothing is"
    assert not (~drawn & covered & definite).any(), f"{name}: missed covered pixels"
    d = frame.depth[drawn]
    assert np.isfinite(d).all() and (d > 0).all()        # in front of the eye


def test_stress_gouraud_and_aa_have_no_garbage():
    """Shaded and supersampled: every drawn value comes from the lit colours; background stays exact."""
    cam = Camera(W, H, VIEW, PERSP)
    v = np.array([(0.5, 0.3, 9), (1, -1, 0), (-1, 1, 0), (-1e6, -1e6, -2), (1e6, -1e6, -2), (0, 1e6, -2)])
    f = np.array([[0, 1, 2], [3, 4, 5]])
    for shade in ("gouraud", "flat"):
        frame = surfcli.render_mesh(Mesh(v, f), camera=cam, aa=3, shade=shade, background=(1, 0, 1))
        assert frame.color.dtype == np.uint8 and frame.color.shape == (H, W, 3)
        assert np.isfinite(frame.depth[np.isfinite(frame.depth)]).all()
        assert (frame.color != (255, 0, 255)).any(axis=-1).all()      # the big triangle is everywhere


# far triangles through the whole pipeline: clipped exactly (surfcli.exactclip)
HUGE_PLANE = np.array([(-1e30, -1e30, 0), (1e30, -1e30, 0), (0, 1e30, 0)])     # z = 0, corners 1e30 away
SMALL_PLANE = HUGE_PLANE / 1e26                                                # the same plane, 1e4 across


def _far_and_small(**options):
    cam = Camera(W, H, VIEW, PERSP)
    far = surfcli.render_mesh(Mesh(HUGE_PLANE, [[0, 1, 2]]), camera=cam, **options)
    small = surfcli.render_mesh(Mesh(SMALL_PLANE, [[0, 1, 2]]), camera=cam, **options)
    assert far.stats["exact_clipped"] == 1 and small.stats["exact_clipped"] == 0
    return far, small


@pytest.mark.parametrize("shade", ["gouraud", "flat"])
@pytest.mark.parametrize("aa", [1, 3])
def test_far_triangle_looks_like_a_small_one_in_its_plane(shade, aa):
    """Lit, supersampled, with a depth map: the same picture as the 1e4 triangle in the same plane."""
    far, small = _far_and_small(aa=aa, shade=shade)
    assert np.abs(far.color.astype(int) - small.color).max() <= 1
    np.testing.assert_array_equal(np.isfinite(far.depth), np.isfinite(small.depth))
    drawn = np.isfinite(small.depth)
    assert drawn.sum() > 200
    np.testing.assert_allclose(far.depth[drawn], small.depth[drawn], rtol=1e-5)


def test_far_triangle_interpolates_its_vertex_colours():
    """The visible part lies at barycentrics (1/4, 1/4, 1/2) of the corners, to 1e-28."""
    rgba = np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]], np.uint8)
    cam = Camera(W, H, VIEW, PERSP)
    frame = surfcli.render_mesh(Mesh(HUGE_PLANE, [[0, 1, 2]], colors=rgba), camera=cam, aa=1, shade="none")
    drawn = np.isfinite(frame.depth)
    assert drawn.sum() > 200
    assert np.abs(frame.color[drawn].astype(int) - (64, 64, 128)).max() <= 1


@pytest.mark.parametrize("cull", ["back", "front"])
@pytest.mark.parametrize("hidden", ["zbuffer", "painter", "none"])
def test_far_triangle_culls_by_its_facing(cull, hidden):
    """Seen from above (+z), the counter-clockwise plane is front-facing: culled only with cull=front."""
    far, small = _far_and_small(aa=1, shade="none", color=(0, 0, 0), cull=cull, hidden=hidden)
    np.testing.assert_array_equal(far.color, small.color)
    assert (far.color == 0).all(-1).any() == (cull == "back")
    assert far.stats["culled"] >= (cull == "front")


def test_far_quad_is_watertight():
    """Two far triangles sharing the diagonal through the view cover every pixel of the plane once."""
    from surfcli.raster import rasterize
    quad = np.array([(-1e40, -1e40, 0), (1e40, -1e40, 0), (1e40, 1e40, 0), (-1e40, 1e40, 0)])
    for faces in ([[0, 1, 2], [0, 2, 3]], [[0, 1, 3], [1, 2, 3]]):
        res = rasterize(quad, faces, W, H, matrix=PERSP @ VIEW, count=True)
        assert res.stats["exact_clipped"] == 2
        covered, definite = _oracle(PERSP, [_hom([(-1e4, -1e4, 0), (1e4, -1e4, 0), (1e4, 1e4, 0), (-1e4, 1e4, 0)])[:3],
                                           _hom([(-1e4, -1e4, 0), (1e4, 1e4, 0), (-1e4, 1e4, 0)])])
        assert res.count.max() == 1, "the two halves overlap"
        assert not ((res.count == 0) & covered & definite).any(), "a crack between the halves"
        assert (res.count == 1).sum() >= (covered & definite).sum() > 200


def test_far_lines_are_clipped_exactly():
    """The wireframe of a far triangle draws its edge through the view where the 1e4 one does."""
    base = np.array([(-1, 0, 0), (1, 0, 0), (0, 1, 0)])
    cam = Camera(64, 48, VIEW, perspective(60, 64 / 48, 0.5, 50))
    red = []
    for s in (1e4, 1e20, 1e45):
        frame = surfcli.render_mesh(Mesh(base * s, [[0, 1, 2]]), camera=cam, aa=1, shade="none",
                                    style="wireframe", line_color=(1, 0, 0), hide_lines=False)
        red.append((frame.color == (255, 0, 0)).all(-1))
    assert red[0].sum() > 40
    np.testing.assert_array_equal(red[1], red[0])
    np.testing.assert_array_equal(red[2], red[0])


def test_far_faces_beyond_the_cap_are_bounded(monkeypatch):
    """Past MAX_EXACT_FACES far faces, the farthest are clipped exactly and the rest by the float clipper."""
    import surfcli.exactclip as exactclip
    monkeypatch.setattr(exactclip, "MAX_EXACT_FACES", 2)
    scales = [1e20, 1e40, 1e30, 1e50, 1e25]
    v = np.vstack([HUGE_PLANE / 1e30 * s for s in scales])
    f = np.arange(len(v)).reshape(-1, 3)
    from surfcli.raster import rasterize
    res = rasterize(v, f, W, H, matrix=PERSP @ VIEW)
    assert res.stats["exact_clipped"] == 2 and res.stats["clipped"] == 5
    drawn = set(np.unique(res.prim[res.prim >= 0]) // 2)
    assert drawn & {1, 3} and drawn <= set(range(5))          # the exactly clipped ones show


def test_far_ground_plane_from_a_file_renders_through_the_cli(runner, tmp_path):
    """A PLY ground plane with corners 1e30 away, seen through a camera file: drawn, and counted."""
    cam = tmp_path / "cam.json"
    cam.write_text(Camera(W, H, VIEW, PERSP).to_json())
    pictures = {}
    for name, plane in (("far", HUGE_PLANE), ("small", SMALL_PLANE)):
        mesh = tmp_path / f"{name}.ply"
        mesh.write_bytes(_ply(plane, [[0, 1, 2]]))
        out = tmp_path / f"{name}.png"
        res = invoke(runner, "render", mesh, "--camera", cam, "--up", "z", "--aa", "1", "--stats", "-o", out)
        ok(res)
        assert f"exact_clipped: {int(name == 'far')}" in res.stderr.splitlines()
        pictures[name] = png(out)
    assert (pictures["small"] != 255).any(axis=-1).sum() > 200
    assert np.abs(pictures["far"].astype(int) - pictures["small"]).max() <= 1


def test_far_lines_at_the_float_limits_warn_nothing():
    """Line styles on points so far away that |eye - p|^2 overflows: no numpy warning reaches the API user."""
    import warnings
    v = np.array([(1e154, 1e154, 1e154), (1.0000001e154, 1e154, 1e154), (1e154, 1.0000001e154, 1e154),
                  (-1, -1, 0), (1, -1, 0), (0, 1, 0)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for style in ("wireframe", "surface+wireframe"):
            frame = surfcli.render_mesh(Mesh(v, [[0, 1, 2], [3, 4, 5]]), camera=Camera(W, H, VIEW, PERSP), aa=1,
                                        shade="none", color=(0, 0, 0), style=style, line_color=(1, 0, 0))
            assert frame.stats["lines"] == 6 and (frame.color == (255, 0, 0)).all(-1).any()
