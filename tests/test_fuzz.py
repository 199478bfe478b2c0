"""Property-based fuzzing of everything surfcli reads (issue 4), with bounded example counts.

* the expression parser, through the real command line on random text, and
  on random syntax trees that mix the language with hostile Python;
* the mesh loader on random bytes (with and without a valid-looking header)
  and on real files from ../shared/meshes with flipped, cut or inserted bytes.

Each case may only end as a valid render or a clean error: the right exit
status, one line on stderr, no traceback, no change to an existing output.
"""

from __future__ import annotations

import ast
import builtins
import os
import struct
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import surfcli
from surfcli.camera import CameraError
from surfcli.cli import cli
from surfcli.mesh import MeshError
from surfcli.sources.expression import ExpressionError, compile_expression
from surfcli.sources.meshfile import MeshLoadError, load_mesh

MESHES = Path(__file__).resolve().parents[2] / "shared" / "meshes"
if not MESHES.is_dir():
    MESHES = Path("/work/shared/meshes")

FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
TINY = ["--grid", "5x4", "--size", "12x9", "--aa", "1"]
OLD = b"an older picture that a failed run must not touch"


@pytest.fixture(scope="module")
def workdir():
    with tempfile.TemporaryDirectory(prefix="surfcli-fuzz-") as d:
        yield Path(d)


def _check_run(res, out: Path) -> None:
    """Exit 0 with a fresh image, or a clean error with the old image intact."""
    text = res.output + (res.stderr or "")
    assert "Traceback" not in text, text
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    if res.exit_code == 0:
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        return
    assert res.exit_code in (1, 2), (res.exit_code, text)
    lines = res.stderr.rstrip("\n").split("\n")
    assert lines[0].startswith("Error: ") and len(lines[0]) > len("Error: "), res.stderr
    if len(lines) > 1:                     # an expression error: the text and a caret under it
        assert len(lines) == 3 and lines[2].strip() == "^", res.stderr
    assert "internal error" not in lines[0], lines[0]
    assert out.read_bytes() == OLD
    leftovers = [n for n in os.listdir(out.parent) if n.startswith(".")]
    assert leftovers == [], leftovers


# ---------------------------------------------------------------------------
# expressions: random text through the command line

ALPHABET = "xyuvzpie0123456789.+-*/%^(),_ []'\"=<>:;#@!&|~`\\{}\t" + "sincoqrtablgfmdh"
WORDS = ["x", "y", "pi", "e", "nan", "inf", "1", "2.5", "1e308", "1e-320", "9", "0", "**", "^", "+", "-",
         "*", "/", "%", "(", ")", ",", " ", "sin", "atan2", "min", "log", "sqrt", "hypot", "__import__",
         "'os'", ".system", "lambda", ":", "[", "]", "if", "else", "for", "in", "=", "==", ";", "#", "\\",
         "\x00", "\n", "é", "ｘ", "𝑥", "\u202e"]


def _printed_trees():
    """Expressions printed from random trees: many valid, many hostile (defined below)."""
    return st.one_of(st.deferred(lambda: trees), st.deferred(lambda: safe_trees)).map(_unparse)


def _unparse(tree) -> str:
    try:
        return ast.unparse(ast.fix_missing_locations(ast.Expression(tree)))
    except Exception:
        return "x"


@FUZZ
@given(st.one_of(st.text(alphabet=ALPHABET, max_size=60),
                 st.lists(st.sampled_from(WORDS), max_size=30).map("".join),
                 st.text(max_size=20),
                 _printed_trees()))
def test_cli_plot_random_text(workdir, text):
    out = workdir / "text.png"
    out.write_bytes(OLD)
    res = CliRunner().invoke(cli, ["plot", *TINY, "-o", str(out), "--", text])
    _check_run(res, out)
    if res.exit_code == 2:
        assert "EXPR" in res.stderr


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.sampled_from(WORDS[:30]), min_size=1, max_size=12).map("".join),
       st.sampled_from(["--u", "--v"]))
def test_cli_param_random_ranges(workdir, text, option):
    out = workdir / "range.png"
    out.write_bytes(OLD)
    res = CliRunner().invoke(cli, ["param", "u", "v", "u*v", *TINY, "-o", str(out), option, f"0:{text}"])
    _check_run(res, out)
    if res.exit_code == 2:
        assert option in res.stderr


# ---------------------------------------------------------------------------
# expressions: random syntax trees, hostile Python included

FUNCS = {"sin": 1, "cos": 1, "exp": 1, "log": 1, "sqrt": 1, "abs": 1, "atan2": 2, "hypot": 2,
         "min": (2, None), "max": (2, None)}
SAFE_NAMES = ["x", "y", "pi", "e", "nan", "inf"]
BAD_NAMES = ["z", "os", "__import__", "__builtins__", "open", "eval", "sin", "True", "None_"]
SAFE_OPS = [ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Mod, ast.Pow]
SAFE_COMPARE = (ast.Eq, ast.NotEq, ast.Lt, ast.LtE, ast.Gt, ast.GtE)
BAD_OPS = [ast.FloorDiv, ast.LShift, ast.BitOr, ast.BitAnd, ast.MatMult]

leaf = st.one_of(
    st.sampled_from(SAFE_NAMES + BAD_NAMES).map(lambda n: ast.Name(id=n, ctx=ast.Load())),
    st.integers(0, 10**6).map(lambda v: ast.Constant(v)),
    st.floats(0, 1e300, allow_nan=False).map(lambda v: ast.Constant(v)),
    st.sampled_from(["s", "touch /tmp/x", b"b", True, None, 1j, ...]).map(lambda v: ast.Constant(v)),
)


def _node(children):
    name = st.sampled_from(list(FUNCS) + ["getattr", "print", "__import__", "exec"])
    return st.one_of(
        st.builds(lambda op, a, b: ast.BinOp(a, op(), b), st.sampled_from(SAFE_OPS + BAD_OPS), children, children),
        st.builds(lambda op, a: ast.UnaryOp(op(), a), st.sampled_from([ast.USub, ast.UAdd, ast.Not, ast.Invert]),
                  children),
        st.builds(lambda f, args: ast.Call(ast.Name(id=f, ctx=ast.Load()), args, []), name,
                  st.lists(children, max_size=3)),
        st.builds(lambda a: ast.Call(ast.Name(id="sin", ctx=ast.Load()), [a], [ast.keyword("x", a)]), children),
        st.builds(lambda a, attr: ast.Attribute(a, attr, ast.Load()), children,
                  st.sampled_from(["real", "__class__", "system", "T"])),
        st.builds(lambda a, b: ast.Subscript(a, b, ast.Load()), children, children),
        st.builds(lambda a: ast.Lambda(ast.arguments([], [], None, [], [], None, []), a), children),
        st.builds(lambda op, a, b: ast.Compare(a, [op()], [b]),
                  st.sampled_from([ast.Lt, ast.GtE, ast.NotEq, ast.Is, ast.In, ast.NotIn]), children, children),
        st.builds(lambda a, b, c: ast.Compare(a, [ast.Lt(), ast.LtE()], [b, c]), children, children, children),
        st.builds(lambda op, a, b: ast.BoolOp(op(), [a, b]), st.sampled_from([ast.And, ast.Or]), children, children),
        st.builds(lambda op, a: ast.UnaryOp(op(), a), st.sampled_from([ast.Not, ast.Invert]), children),
        st.builds(lambda a, b, c: ast.IfExp(a, b, c), children, children, children),
        st.builds(lambda a: ast.ListComp(a, [ast.comprehension(ast.Name("x", ast.Store()), a, [], 0)]), children),
        st.builds(lambda a, b: ast.Tuple([a, b], ast.Load()), children, children),
        st.builds(lambda a: ast.NamedExpr(ast.Name("x", ast.Store()), a), children),
    )


trees = st.recursive(leaf, _node, max_leaves=10)


def _safe_node(children):
    return st.one_of(
        st.builds(lambda op, a, b: ast.BinOp(a, op(), b), st.sampled_from(SAFE_OPS), children, children),
        st.builds(lambda a: ast.UnaryOp(ast.USub(), a), children),
        st.builds(lambda f, a: ast.Call(ast.Name(id=f, ctx=ast.Load()), [a], []),
                  st.sampled_from(["sin", "cos", "exp", "log", "sqrt", "abs"]), children),
        st.builds(lambda f, a, b: ast.Call(ast.Name(id=f, ctx=ast.Load()), [a, b], []),
                  st.sampled_from(["atan2", "hypot", "min", "max"]), children, children),
    )


safe_trees = st.recursive(
    st.one_of(st.sampled_from(SAFE_NAMES).map(lambda n: ast.Name(id=n, ctx=ast.Load())),
              st.sampled_from([0, 1, 2, 0.5, 10, 1e300, 1e-300]).map(ast.Constant)),
    _safe_node, max_leaves=8)


def _valid(node) -> bool:
    """The language's whitelist, written independently of surfcli."""
    if isinstance(node, ast.BinOp):
        return type(node.op) in SAFE_OPS and _valid(node.left) and _valid(node.right)
    if isinstance(node, ast.UnaryOp):
        return isinstance(node.op, (ast.USub, ast.UAdd, ast.Not)) and _valid(node.operand)
    if isinstance(node, ast.Compare):           # comparisons, chained as in Python
        return (all(isinstance(op, SAFE_COMPARE) for op in node.ops)
                and _valid(node.left) and all(_valid(c) for c in node.comparators))
    if isinstance(node, ast.BoolOp):            # and / or
        return all(_valid(v) for v in node.values)
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCS or node.keywords:
            return False
        arity = FUNCS[node.func.id]
        low, high = arity if isinstance(arity, tuple) else (arity, arity)
        if len(node.args) < low or (high is not None and len(node.args) > high):
            return False
        return all(_valid(a) for a in node.args)
    if isinstance(node, ast.Name):
        return node.id in SAFE_NAMES
    if isinstance(node, ast.Constant):
        return type(node.value) in (int, float)
    return False


def _depth(node) -> int:
    return 1 + max((_depth(c) for c in ast.iter_child_nodes(node)), default=0)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.one_of(trees, safe_trees))
def test_random_syntax_trees_follow_the_whitelist(tree):
    try:
        text = ast.unparse(ast.fix_missing_locations(ast.Expression(tree)))
    except Exception:                       # a tree Python itself cannot print
        assume(False)
    assume(len(text) <= 300 and _depth(tree) <= 40)
    try:                                    # what Python makes of the printed text
        reparsed = ast.parse(text, mode="eval").body
    except (SyntaxError, ValueError):
        reparsed = None
    expected = reparsed is not None and _valid(reparsed)
    called = []
    saved = {name: getattr(builtins, name) for name in ("eval", "exec", "compile")}

    def spy(name):
        def refuse(*args, **kwargs):
            flags = kwargs.get("flags", args[3] if len(args) > 3 else 0)
            if name == "compile" and flags & ast.PyCF_ONLY_AST:
                return saved["compile"](*args, **kwargs)     # ast.parse: a tree, no code object
            called.append(name)
            raise AssertionError(f"{name} called")
        return refuse
    try:
        for name in saved:
            setattr(builtins, name, spy(name))
        try:
            expr = compile_expression(text, ("x", "y"))
        except ExpressionError as err:
            assert not expected, (text, str(err))
            assert "\n" not in str(err) and (err.col is None or 0 <= err.col <= len(text))
        else:
            assert expected, text
            value = expr(x=np.linspace(-2, 2, 5)[:, None], y=np.linspace(-1, 3, 3)[None, :])
            assert value.shape == (5, 3) and value.dtype == np.float64
    finally:
        for name, fn in saved.items():
            setattr(builtins, name, fn)
    assert called == []


# ---------------------------------------------------------------------------
# the mesh loader

EXTS = [".ply", ".obj", ".stl", ".off", ".glb", ".gltf", ".tri"]
PREFIXES = [b"", b"ply\nformat ascii 1.0\n", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n",
            b"solid x\n facet normal 0 0 1\n", b"OFF\n", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf ",
            b"3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n", b'{"asset": {"version": "2.0"}, ',
            b"glTF" + struct.pack("<II", 2, 64) + struct.pack("<I", 20) + b"JSON"]


def _load_and_render(path: Path) -> str:
    """'ok' or the one-line error; anything else fails the test."""
    try:
        mesh = load_mesh(path)
    except MeshLoadError as err:
        msg = str(err)
        assert msg.startswith(str(path) + ":"), msg
        assert "\n" not in msg and len(msg) < 500, msg
        return msg
    assert mesh.vertices.shape[1] == 3 and mesh.n_faces > 0
    assert (mesh.faces >= 0).all() and (mesh.faces < mesh.n_vertices).all()
    assert np.isfinite(mesh.vertices[np.unique(mesh.faces)]).all()
    try:
        frame = surfcli.render_mesh(mesh, size=(16, 12), aa=1)
    except (MeshError, CameraError) as err:
        assert "\n" not in str(err)
        return str(err)
    assert frame.color.shape == (12, 16, 3) and frame.color.dtype == np.uint8
    d = frame.depth
    assert (np.isinf(d) | (np.isfinite(d) & (d > 0))).all()
    return "ok"


@FUZZ
@given(st.sampled_from(EXTS), st.sampled_from(PREFIXES), st.binary(max_size=3000))
def test_loader_random_bytes(workdir, ext, prefix, data):
    path = workdir / f"random{ext}"
    path.write_bytes(prefix + data)
    _load_and_render(path)


SOURCES = ["bunny.ply", "fandisk.obj", "torus.STL", "Duck.glb", "suzanne.ply"]
_DATA: dict = {}


def _source(name: str) -> bytes:
    if name not in _DATA:
        p = MESHES / name
        if not p.exists():
            pytest.skip(f"{p} is missing")
        _DATA[name] = p.read_bytes()
    return _DATA[name]


@st.composite
def mutated(draw):
    name = draw(st.sampled_from(SOURCES))
    data = bytearray(_source(name))
    n = len(data)
    head = draw(st.booleans())           # headers are where parsers trust counts
    where = st.integers(0, min(n - 1, 1024) if head else n - 1)
    kind = draw(st.sampled_from(["flip", "truncate", "insert", "overwrite"]))
    if kind == "flip":
        for _ in range(draw(st.integers(1, 16))):
            i = draw(where)
            data[i] ^= 1 << draw(st.integers(0, 7))
    elif kind == "truncate":
        data = data[:draw(where)]
    elif kind == "insert":
        i = draw(where)
        data[i:i] = draw(st.binary(min_size=1, max_size=64))
    else:
        i = draw(where)
        chunk = draw(st.sampled_from([b"\xff\xff\xff\x7f", b"\x00\x00\x00\x00", b"nan ", b"1e308 ",
                                      b"-1 ", b"4294967295", b"999999999", b"\x00\x00\xc0\x7f"]))
        data[i:i + len(chunk)] = chunk
    return name, kind, bytes(data)


@FUZZ
@given(mutated())
def test_loader_mutated_real_files(workdir, case):
    name, kind, data = case
    path = workdir / f"mutated-{name}"
    path.write_bytes(data)
    _load_and_render(path)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(mutated())
def test_cli_render_mutated_real_files(workdir, case):
    name, kind, data = case
    path = workdir / f"cli-{name}"
    path.write_bytes(data)
    out = workdir / "mutated.png"
    out.write_bytes(OLD)
    res = CliRunner().invoke(cli, ["render", str(path), "--size", "16x12", "--aa", "1", "-o", str(out)])
    _check_run(res, out)
    if res.exit_code:
        assert res.exit_code == 1 and path.name in res.stderr


# ---------------------------------------------------------------------------
# far triangles: random planes through the origin, corners 2^k times a small
# integer triangle around it (exact in float64), random eyes; the picture must
# be the analytic one of the same triangle at a size double precision handles

_small_int = st.integers(-8, 8)


@st.composite
def far_scene(draw):
    c0 = np.array([draw(_small_int) for _ in range(3)], float)
    c1 = np.array([draw(_small_int) for _ in range(3)], float)
    a, b = draw(st.integers(1, 4)), draw(st.integers(1, 4))
    corners = np.array([c0, c1, -(a * c0 + b * c1)])               # the origin is inside, at weights (a, b, 1)
    area = np.linalg.norm(np.cross(corners[1] - corners[0], corners[2] - corners[0]))
    assume(area > 1.0)
    direction = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
    assume(np.linalg.norm(direction) > 0.2)
    eye = direction / np.linalg.norm(direction) * draw(st.floats(2.0, 8.0))
    target = np.array([draw(st.floats(-0.5, 0.5)) for _ in range(3)])
    return corners, draw(st.integers(60, 480)), eye, target, draw(st.booleans())


@FUZZ
@given(far_scene())
def test_far_triangles_match_the_analytic_picture(scene):
    from reference import definite_cover
    from surfcli.camera import Camera, look_at, orthographic, perspective
    from surfcli.mesh import Mesh
    corners, k, eye, target, ortho = scene
    W, H = 24, 18
    up = (0, 0, 1) if abs(eye[2]) < 0.9 * np.linalg.norm(eye) else (0, 1, 0)
    view = look_at(eye, target, up)
    proj = orthographic(4.0, 3.0, 0.5, 50) if ortho else perspective(60, W / H, 0.5, 50)
    frame = surfcli.render_mesh(Mesh(np.ldexp(corners, k), [[0, 1, 2]]), camera=Camera(W, H, view, proj),
                                aa=1, shade="none", color=(0, 0, 0))
    # the same plane, corners 2^20 times the integer ones: contains the view's footprint, and float64 is exact enough
    oracle = np.c_[np.ldexp(corners, 20), np.ones(3)]
    covered, definite, _, _, _ = definite_cover((proj @ view @ oracle.T).T, W, H)
    drawn = np.isfinite(frame.depth)
    assert ((frame.color == 0).all(-1) == drawn).all() and ((frame.color == 255).all(-1) == ~drawn).all()
    assert not ((drawn != covered) & definite).any(), f"k={k}: {((drawn != covered) & definite).sum()} pixels wrong"
