"""The command line through click's CliRunner: every command and option, files read back."""

from __future__ import annotations

import json
import math
import os
import re
from importlib.metadata import version
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

import surfcli
from surfcli.camera import Camera, look_at, orthographic
from surfcli.cli import cli

# the bare surface (no axes, the data's true proportions): these tests look at the surface itself
# (tests/test_axes.py covers plot's default axes and box aspect)
BARE = ["--axes", "none", "--aspect", "equal"]
BARE_KW = dict(axes="none", aspect="equal")
SMALL = ["--size", "40x30", "--aa", "1", *BARE]
GRID = ["--grid", "16x16"]
EXPR = "sin(x)*cos(y)"
TORUS = ["(2+cos(v))*cos(u)", "(2+cos(v))*sin(u)", "sin(v)", "--u", "0:2*pi", "--v", "0:2*pi"]
SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"
if not SHARED.is_dir():
    SHARED = Path("/work/shared/meshes")


@pytest.fixture
def runner():
    return CliRunner()


def run(runner, *args, ok=True):
    res = runner.invoke(cli, [str(a) for a in args])
    if ok:
        assert res.exit_code == 0, (args, res.output, res.exception)
    return res


def img(path) -> np.ndarray:
    a = iio.imread(path, plugin="pillow")
    return a[..., :3] if a.ndim == 3 else a


def plot_png(runner, tmp_path, *args, name="out.png") -> np.ndarray:
    out = tmp_path / name
    run(runner, "plot", EXPR, *GRID, *SMALL, "-o", out, *args)
    return img(out)


def top_camera_file(tmp_path, w=40, h=30) -> Path:
    """A hand-made camera: orthographic, eye at z = 10 looking down, window 2 x 1.5 world units."""
    cam = Camera(w, h, look_at((0, 0, 10), (0, 0, 0), (0, 1, 0)), orthographic(1.0, 0.75, 0.1, 100.0))
    p = tmp_path / "top.json"
    p.write_text(json.dumps(cam.to_dict()))
    return p


def one_line_error(res) -> str:
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, res.output
    assert "Traceback" not in res.output
    return lines[0]


# ---------------------------------------------------------------------------
# -o and image formats

@pytest.mark.parametrize("ext", ["png", "jpg", "bmp", "tiff", "tif"])
def test_output_formats(runner, tmp_path, ext):
    out = tmp_path / f"pic.{ext}"
    run(runner, "plot", EXPR, *GRID, *SMALL, "-o", out)
    a = img(out)
    assert a.shape == (30, 40, 3) and a.dtype == np.uint8
    expected = surfcli.plot(EXPR, grid=(16, 16), size=(40, 30), aa=1, **BARE_KW).color
    if ext == "jpg":
        assert np.abs(a.astype(int) - expected).mean() < 4
    else:
        np.testing.assert_array_equal(a, expected)


def test_output_long_option_and_attached_short(runner, tmp_path):
    run(runner, "plot", EXPR, *GRID, *SMALL, "--output", tmp_path / "a.png")
    run(runner, "plot", EXPR, *GRID, *SMALL, f"-o{tmp_path / 'b.png'}")
    np.testing.assert_array_equal(img(tmp_path / "a.png"), img(tmp_path / "b.png"))


def test_output_bad_extension(runner, tmp_path):
    res = run(runner, "plot", EXPR, *GRID, *SMALL, "-o", tmp_path / "pic.gif", ok=False)
    assert res.exit_code == 2 and ".gif" in res.output
    assert not (tmp_path / "pic.gif").exists()


def test_default_output_names(runner, tmp_path):
    ball = tmp_path / "models" / "ball.stl"
    ball.parent.mkdir()
    import trimesh
    trimesh.creation.icosphere(subdivisions=1).export(ball)
    cwd = tmp_path / "work"
    cwd.mkdir()
    old = os.getcwd()
    os.chdir(cwd)
    try:
        run(runner, "plot", EXPR, *GRID, *SMALL)
        run(runner, "param", *TORUS, "--grid", "12x8", *SMALL)
        run(runner, "render", ball, *SMALL)
    finally:
        os.chdir(old)
    names = sorted(p.name for p in cwd.iterdir())
    assert names == ["ball.png", "param.png", "plot.png"]
    for n in names:
        assert img(cwd / n).shape == (30, 40, 3)
    assert sorted(p.name for p in ball.parent.iterdir()) == ["ball.stl"]


def test_size(runner, tmp_path):
    a = plot_png(runner, tmp_path, "--size", "50x20")
    assert a.shape == (20, 50, 3)
    for bad in ("50", "0x10", "10x", "axb", "-5x5"):
        res = run(runner, "plot", EXPR, "--size", bad, "-o", tmp_path / "x.png", ok=False)
        assert res.exit_code == 2, (bad, res.output)
        assert "--size" in res.output


def test_default_size(runner, tmp_path):
    out = tmp_path / "d.png"
    run(runner, "plot", EXPR, "--grid", "8x8", "--aa", "1", "-o", out)
    assert img(out).shape == (600, 800, 3)


# ---------------------------------------------------------------------------
# shading, aa and the view

def test_shade_values(runner, tmp_path):
    pics = {s: plot_png(runner, tmp_path, "--shade", s, name=f"{s}.png")
            for s in ("gouraud", "flat", "phong", "none")}
    assert not np.array_equal(pics["gouraud"], pics["flat"])
    assert not np.array_equal(pics["gouraud"], pics["phong"])
    assert not np.array_equal(pics["gouraud"], pics["none"])
    assert not np.array_equal(pics["flat"], pics["none"])
    # unlit at aa 1: the surface colour and the background only
    colours = {tuple(c) for c in pics["none"].reshape(-1, 3)}
    assert len(colours) == 2 and (255, 255, 255) in colours
    surface = np.array(next(c for c in colours if c != (255, 255, 255)))
    assert np.abs(surface - [0x5c, 0x9c, 0xd6]).max() <= 1          # the documented default #5c9cd6
    res = run(runner, "plot", EXPR, "--shade", "blinn", "-o", str(tmp_path / "no.png"), ok=False)
    assert res.exit_code == 2 and not (tmp_path / "no.png").exists()


def test_aa(runner, tmp_path):
    a1 = plot_png(runner, tmp_path, "--shade", "none", "--color", "black", name="a1.png")
    a3 = plot_png(runner, tmp_path, "--shade", "none", "--color", "black", "--aa", "3", name="a3.png")
    assert set(np.unique(a1)) == {0, 255}
    mid = (a3 > 0) & (a3 < 255)
    assert mid.any()
    assert not np.array_equal(a1, a3)
    for bad in ("0", "-1", "two"):
        assert run(runner, "plot", EXPR, "--aa", bad, ok=False).exit_code == 2


@pytest.mark.parametrize("option", [
    ["--azimuth", "10"], ["--elevation", "75"], ["--elevation", "-40"], ["--fov", "70"],
    ["--ortho"], ["--zoom", "1.7"], ["--zoom", "0.5"],
])
def test_view_options_change_the_picture(runner, tmp_path, option):
    base = plot_png(runner, tmp_path, name="base.png")
    other = plot_png(runner, tmp_path, *option, name="other.png")
    assert other.shape == base.shape
    assert not np.array_equal(base, other)
    # and they are the API's options
    kw = {"--azimuth": "azimuth", "--elevation": "elevation", "--fov": "fov", "--zoom": "zoom"}
    if option[0] in kw:
        api = surfcli.plot(EXPR, grid=(16, 16), size=(40, 30), aa=1, **BARE_KW, **{kw[option[0]]: float(option[1])})
    else:
        api = surfcli.plot(EXPR, grid=(16, 16), size=(40, 30), aa=1, ortho=True, **BARE_KW)
    np.testing.assert_array_equal(other, api.color)


@pytest.mark.parametrize("option", [["--fov", "0"], ["--fov", "180"], ["--zoom", "0"], ["--zoom", "-1"],
                                    ["--azimuth", "abc"], ["--elevation", "x"]])
def test_view_options_bad(runner, option):
    assert run(runner, "plot", EXPR, *option, ok=False).exit_code == 2


# ---------------------------------------------------------------------------
# --camera and --camera-out

def test_camera_out_format_and_round_trip(runner, tmp_path):
    cam = tmp_path / "cam.json"
    run(runner, "plot", EXPR, *GRID, *SMALL, "--azimuth", "25", "--elevation", "40",
        "-o", tmp_path / "a.png", "--camera-out", cam, "--depth-out", tmp_path / "a.npy")
    data = json.loads(cam.read_text())
    assert set(data) == {"width", "height", "view", "projection"}
    assert data["width"] == 40 and data["height"] == 30
    for key in ("view", "projection"):
        m = data[key]
        assert isinstance(m, list) and len(m) == 4
        assert all(isinstance(r, list) and len(r) == 4 for r in m)
        assert all(isinstance(x, (int, float)) for r in m for x in r)
    # the eye sits in the direction of azimuth 25, elevation 40 from the object
    view = np.array(data["view"])
    eye = np.linalg.inv(view)[:3, 3]
    d = eye / np.linalg.norm(eye)          # the plot is centred near the origin
    el, az = math.radians(40), math.radians(25)
    assert d @ [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)] > 0.99
    # reading it back reproduces the picture and the depth, and sets the image size
    run(runner, "plot", EXPR, *GRID, "--aa", "1", *BARE, "--camera", cam,
        "-o", tmp_path / "b.png", "--depth-out", tmp_path / "b.npy", "--camera-out", tmp_path / "cam2.json")
    np.testing.assert_array_equal(img(tmp_path / "a.png"), img(tmp_path / "b.png"))
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"))
    assert json.loads((tmp_path / "cam2.json").read_text()) == data


def test_camera_file_is_used_exactly(runner, tmp_path):
    cam = top_camera_file(tmp_path, 40, 30)
    run(runner, "plot", "0", "--x", "-0.5:0.5", "--y", "-0.4:0.4", "--grid", "3x3", "--aa", "1", *BARE,
        "--camera", cam, "-o", tmp_path / "p.png", "--depth-out", tmp_path / "d.npy")
    d = np.load(tmp_path / "d.npy")
    assert d.shape == (30, 40)
    # pixel (i, j) shows x = (2 (i + .5) / 40 - 1), y = 0.75 (1 - 2 (j + .5) / 30) at depth 10
    jj, ii = np.mgrid[0:30, 0:40]
    x = 2 * (ii + 0.5) / 40 - 1
    y = 0.75 * (1 - 2 * (jj + 0.5) / 30)
    inside = (np.abs(x) < 0.45) & (np.abs(y) < 0.35)
    outside = (np.abs(x) > 0.55) | (np.abs(y) > 0.45)
    np.testing.assert_allclose(d[inside], 10.0, rtol=1e-5)
    assert np.all(np.isposinf(d[outside]))


def test_camera_with_param_and_render(runner, tmp_path):
    import trimesh
    ball = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=2).export(ball)
    for cmd in (["param", *TORUS, "--grid", "16x10"], ["render", ball]):
        cam = tmp_path / "c.json"
        run(runner, *cmd, *SMALL, "--azimuth", "70", "-o", tmp_path / "a.png", "--camera-out", cam)
        run(runner, *cmd, "--aa", "1", "--camera", cam, "-o", tmp_path / "b.png")
        np.testing.assert_array_equal(img(tmp_path / "a.png"), img(tmp_path / "b.png"))


@pytest.mark.parametrize("clash", [["--azimuth", "10"], ["--elevation", "10"],
                                   ["--fov", "20"], ["--ortho"], ["--zoom", "2"]])
def test_camera_conflicts_with_view_options(runner, tmp_path, clash):
    cam = top_camera_file(tmp_path)
    res = run(runner, "plot", EXPR, *GRID, "--camera", cam, *clash, "-o", tmp_path / "x.png", ok=False)
    assert res.exit_code == 2
    assert clash[0] in res.output
    assert not (tmp_path / "x.png").exists()


def test_camera_with_size_draws_the_same_view_larger(runner, tmp_path):
    """Preview small, render the same view large: --size with --camera scales the image and keeps
    the view and projection; another aspect ratio is refused, saying why."""
    cam = tmp_path / "c.json"
    run(runner, "plot", EXPR, *GRID, *BARE, "--size", "40x30", "--aa", "1", "--azimuth", "30", "--camera-out", cam,
        "-o", tmp_path / "small.png")
    run(runner, "plot", EXPR, *GRID, *BARE, "--camera", cam, "--size", "160x120", "--aa", "1", "-o",
        tmp_path / "big.png",
        "--camera-out", tmp_path / "big.json")
    big = img(tmp_path / "big.png")
    assert big.shape == (120, 160, 3)
    same = surfcli.plot(EXPR, grid=(16, 16), size=(160, 120), aa=1, azimuth=30, **BARE_KW)
    np.testing.assert_array_equal(big, same.color)          # the framing did not change with the size
    written = json.loads((tmp_path / "big.json").read_text())
    original = json.loads(cam.read_text())
    assert (written["width"], written["height"]) == (160, 120)
    assert written["view"] == original["view"] and written["projection"] == original["projection"]
    res = run(runner, "plot", EXPR, *GRID, "--camera", cam, "--size", "160x100", "-o", tmp_path / "x.png", ok=False)
    assert res.exit_code == 2 and "aspect ratio" in res.output and "4:3" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "x.png").exists()
    # a --size over the limits is the option's fault (a usage error), not the camera file's
    res = run(runner, "plot", EXPR, *GRID, "--camera", cam, "--size", "262144x196608", "-o", tmp_path / "x.png",
              ok=False)
    assert res.exit_code == 2 and "--size" in res.output and not (tmp_path / "x.png").exists()


def test_camera_bad_files(runner, tmp_path):
    res = run(runner, "plot", EXPR, "--camera", tmp_path / "missing.json", ok=False)
    assert res.exit_code == 2
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    res = run(runner, "plot", EXPR, *GRID, "--camera", bad, "-o", tmp_path / "x.png", ok=False)
    assert res.exit_code == 1
    line = one_line_error(res)
    assert "bad.json" in line and "json" in line.lower()
    bad.write_text(json.dumps({"width": 40, "height": 30, "view": np.eye(4).tolist()}))
    res = run(runner, "plot", EXPR, *GRID, "--camera", bad, "-o", tmp_path / "x.png", ok=False)
    assert res.exit_code == 1 and "projection" in one_line_error(res)
    assert not (tmp_path / "x.png").exists()


# ---------------------------------------------------------------------------
# lights and colours

def flat_plane(runner, tmp_path, *args) -> np.ndarray:
    cam = top_camera_file(tmp_path)
    out = tmp_path / "plane.png"
    # (lights given without an ambient one keep an ambient term; --ambient 0 leaves only theirs)
    ambient = [] if any("ambient" in str(a) or "diffuse" in str(a) for a in args) else ["--ambient", "0"]
    run(runner, "plot", "0", "--x", "-0.8:0.8", "--y", "-0.6:0.6", "--grid", "17x13", "--aa", "1",
        "--camera", cam, "--color", "white", "-o", out, *ambient, *args)
    return img(out)[15, 20].astype(int)        # the pixel at world (0.025, -0.025)


@pytest.mark.parametrize("light,expected", [
    ("ambient 0.5", 0.5),
    ("diffuse 0.25", 0.25),
    ("directional dir=0,0,1 intensity=0.6 space=world", 0.6),
    ("directional dir=0,3,4 intensity=0.5 space=world", 0.5 * 0.8),
    ("directional dir=0,0,-1 intensity=0.6 space=world", 0.0),
    ("point pos=0.025,-0.025,4 intensity=8 space=world", 0.5),
    ("point pos=0.025,-0.025,-4 intensity=8 space=world", 0.0),
    ("parallel-point dir=0,0,1 at=0,0,2 intensity=2 space=world", 0.5),
    ("directional dir=0,0,1 i=1 color=1,0.5,0 space=world", (1.0, 0.5, 0.0)),
])
def test_light_kinds(runner, tmp_path, light, expected):
    for shade in ("flat", "gouraud"):
        got = flat_plane(runner, tmp_path, "--shade", shade, "--light", light)
        exp = np.rint(np.broadcast_to(np.asarray(expected, float), (3,)) * 255)
        assert np.abs(got - exp).max() <= 1, (shade, light, got, exp)


def test_lights_repeat_and_add(runner, tmp_path):
    got = flat_plane(runner, tmp_path, "--light", "ambient 0.2",
                     "--light", "directional dir=0,0,1 intensity=0.3 space=world",
                     "--light", "parallel-point dir=0,0,1 at=0,0,2 intensity=1 space=world")
    assert np.abs(got - 0.75 * 255).max() <= 1


def test_default_lights_differ_from_given(runner, tmp_path):
    base = plot_png(runner, tmp_path, name="a.png")
    lit = plot_png(runner, tmp_path, "--light", "ambient 0.3", name="b.png")
    assert not np.array_equal(base, lit)


@pytest.mark.parametrize("spec", ["laser 1", "directional intensity=1", "point pos=1,2", "ambient -1",
                                  "directional dir=0,0,0", "ambient 0.5 dir=1,0,0", "", "point pos=0,0,1 space=moon"])
def test_bad_light(runner, spec):
    res = run(runner, "plot", EXPR, "--light", spec, ok=False)
    assert res.exit_code == 2, (spec, res.output)
    assert "--light" in res.output and "light" in res.output.lower()
    assert "Traceback" not in res.output


def test_colors(runner, tmp_path):
    a = plot_png(runner, tmp_path, "--shade", "none", "--color", "red", "--background", "blue")
    colours = {tuple(c) for c in a.reshape(-1, 3)}
    assert colours == {(255, 0, 0), (0, 0, 255)}
    assert tuple(a[0, 0]) == (0, 0, 255)
    b = plot_png(runner, tmp_path, "--shade", "none", "--color", "#ff8000", "--background", "0,1,0")
    assert {tuple(c) for c in b.reshape(-1, 3)} == {(255, 128, 0), (0, 255, 0)}


def test_back_color(runner, tmp_path):
    # seen from below, a gentle graph shows only its inner side
    out = tmp_path / "below.png"
    run(runner, "plot", "0.1*x*y", *GRID, *SMALL, "--elevation", "-60", "--shade", "none",
        "--color", "red", "--back-color", "lime", "-o", out)
    assert {tuple(c) for c in img(out).reshape(-1, 3)} == {(0, 255, 0), (255, 255, 255)}
    run(runner, "plot", "0.1*x*y", *GRID, *SMALL, "--elevation", "60", "--shade", "none",
        "--color", "red", "--back-color", "lime", "-o", out)
    assert {tuple(c) for c in img(out).reshape(-1, 3)} == {(255, 0, 0), (255, 255, 255)}


@pytest.mark.parametrize("option", ["--color", "--back-color", "--background"])
@pytest.mark.parametrize("value", ["notacolour", "1,2,3", "#12", "0.5,0.5"])
def test_bad_colors(runner, option, value):
    res = run(runner, "plot", EXPR, option, value, ok=False)
    assert res.exit_code == 2
    assert option in res.output and value in res.output


def test_cull(runner, tmp_path):
    # steeply from above every triangle of the graph shows its outer side
    none = plot_png(runner, tmp_path, "--cull", "none", "--elevation", "80", name="n.png")
    back = plot_png(runner, tmp_path, "--cull", "back", "--elevation", "80", name="b.png")
    front = plot_png(runner, tmp_path, "--cull", "front", "--elevation", "80", name="f.png")
    np.testing.assert_array_equal(none, back)
    assert np.all(front == 255)                      # which front culling removes
    below = plot_png(runner, tmp_path, "--cull", "back", "--elevation", "-60", name="u.png")
    assert np.all(below == 255)
    assert run(runner, "plot", EXPR, "--cull", "sideways", ok=False).exit_code == 2


# ---------------------------------------------------------------------------
# --depth-out and --mesh-out

def test_depth_out(runner, tmp_path):
    out = tmp_path / "d.npy"
    a = plot_png(runner, tmp_path, "--depth-out", out, "--background", "black", "--shade", "none")
    d = np.load(out)
    assert d.dtype == np.float32 and d.shape == (30, 40)
    bg = np.all(a == 0, axis=-1)
    assert bg.any() and (~bg).any()
    assert np.all(np.isposinf(d[bg]))
    assert np.all(np.isfinite(d[~bg])) and np.all(d[~bg] > 0)
    api = surfcli.plot(EXPR, grid=(16, 16), size=(40, 30), aa=1, **BARE_KW)
    np.testing.assert_array_equal(d, api.depth)
    res = run(runner, "plot", EXPR, "--depth-out", tmp_path / "d.txt", ok=False)
    assert res.exit_code == 2


MESH_GRID = (10, 8)


def graph_vertices():
    xs = np.linspace(-5, 5, MESH_GRID[0])
    ys = np.linspace(-5, 5, MESH_GRID[1])
    X, Y = np.meshgrid(xs, ys)
    return np.column_stack([X.ravel(), Y.ravel(), (np.sin(X) * np.cos(Y)).ravel()])


def write_mesh_out(runner, tmp_path, ext, *args) -> Path:
    out = tmp_path / f"m.{ext}"
    run(runner, "plot", EXPR, "--grid", f"{MESH_GRID[0]}x{MESH_GRID[1]}", *SMALL, "--mesh-out", out,
        "-o", tmp_path / "m.png", *args)
    return out


N_V = MESH_GRID[0] * MESH_GRID[1]
N_F = 2 * (MESH_GRID[0] - 1) * (MESH_GRID[1] - 1)


def same_point_set(a, b):
    a = np.unique(np.round(np.asarray(a, float), 5), axis=0)
    b = np.unique(np.round(np.asarray(b, float), 5), axis=0)
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, atol=2e-5)


def test_mesh_out_ply_with_gouraud_colours(runner, tmp_path):
    import trimesh
    out = write_mesh_out(runner, tmp_path, "ply", "--shade", "gouraud")
    m = trimesh.load(out, process=False)
    assert len(m.vertices) == N_V and len(m.faces) == N_F
    same_point_set(m.vertices, graph_vertices())
    # the outer side's Gouraud colours, as the API computes them
    frame = surfcli.plot(EXPR, grid=MESH_GRID, size=(40, 30), aa=1, **BARE_KW)
    assert frame.mesh.n_vertices == N_V and frame.mesh.n_faces == N_F
    expected = np.rint(np.clip(frame.vertex_colors, 0, 1) * 255).astype(int)
    got = np.asarray(m.visual.vertex_colors)[:, :3].astype(int)
    order = [int(np.argmin(np.linalg.norm(frame.mesh.vertices - v, axis=1))) for v in m.vertices]
    assert np.abs(got - expected[order]).max() <= 1
    # the faces keep the winding: outer side up for a graph
    p = np.asarray(m.vertices)[np.asarray(m.faces)]
    assert np.all(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] > 0)
    header = out.read_bytes().split(b"end_header")[0]
    assert b"red" in header


def test_mesh_out_ply_flat_has_no_colours(runner, tmp_path):
    out = write_mesh_out(runner, tmp_path, "ply", "--shade", "flat")
    header = out.read_bytes().split(b"end_header")[0]
    assert b"element vertex %d" % N_V in header and b"element face %d" % N_F in header
    assert b"red" not in header


@pytest.mark.parametrize("ext,name", [("ply", "bunny.ply"), ("obj", "torus.STL")])
def test_mesh_out_round_trip_draws_the_same_picture(runner, tmp_path, ext, name):
    """render bunny.ply --mesh-out out.ply, then render out.ply: the same bunny, upright (the file
    says it is Z-up) and as bright (its colours say they are lit: not lit a second time), up to one
    level (the colours are stored in 8 bits).  The file keeps the lit colours other tools read.
    (OBJ has no inner-side colours: a closed torus, whose inside is never seen.)"""
    import trimesh
    out = tmp_path / f"out.{ext}"
    opts = ["--size", "160x120", "--aa", "2"]
    run(runner, "render", SHARED / name, *opts, "--mesh-out", out, "-o", tmp_path / "a.png")
    run(runner, "render", out, *opts, "-o", tmp_path / "b.png")
    a, b = img(tmp_path / "a.png").astype(int), img(tmp_path / "b.png").astype(int)
    assert np.abs(a - b).max() <= 1
    frame = surfcli.render_file(SHARED / name, size=(160, 120), aa=2)
    m = trimesh.load(out, process=False)
    np.testing.assert_allclose(np.asarray(m.vertices), frame.mesh.vertices[np.unique(frame.mesh.faces)],
                               rtol=1e-6, atol=1e-12)
    lit = np.rint(np.clip(frame.vertex_colors[np.unique(frame.mesh.faces)], 0, 1) * 255)
    assert np.abs(np.asarray(m.visual.vertex_colors)[:, :3] - lit).max() <= 1
    # and a new view of the file: the same as a new view of the original, colours aside
    run(runner, "render", out, *opts, "--azimuth", "40", "--shade", "none", "--depth-out", tmp_path / "b.npy",
        "-o", tmp_path / "b2.png")
    run(runner, "render", SHARED / name, *opts, "--azimuth", "40", "--depth-out", tmp_path / "a.npy",
        "-o", tmp_path / "a2.png")
    np.testing.assert_allclose(np.load(tmp_path / "b.npy"), np.load(tmp_path / "a.npy"), rtol=1e-5)


def test_mesh_out_round_trip_keeps_the_inner_sides_colours(runner, tmp_path):
    """A helicoid, orange inside: PLY keeps the inner side's lit colours too (back_red, ...)."""
    out = tmp_path / "h.ply"
    helicoid = ["u*cos(v)", "u*sin(v)", "v/3", "--u", "-1:1", "--v", "0:4*pi", "--back-color", "orange",
                "--size", "120x90", "--aa", "1"]
    run(runner, "param", *helicoid, "--mesh-out", out, "-o", tmp_path / "a.png")
    header = out.read_bytes().split(b"end_header")[0]
    assert b"comment surfcli up=z" in header and b"comment surfcli colors=lit" in header
    assert b"property uchar back_red" in header
    run(runner, "render", out, "--size", "120x90", "--aa", "1", "-o", tmp_path / "b.png")
    a, b = img(tmp_path / "a.png").astype(int), img(tmp_path / "b.png").astype(int)
    assert (np.abs(a - (255, 165, 0)).sum(axis=2) < 200).sum() > 100, "test bug: no inner side seen"
    assert np.abs(a - b).max() <= 1
    # --color replaces the file's colours and lights them again; --up y still turns the file
    run(runner, "render", out, "--size", "120x90", "--aa", "1", "--color", "white", "-o", tmp_path / "c.png")
    assert np.abs(img(tmp_path / "c.png").astype(int) - b).max() > 20
    m = surfcli.load(out, up="y")
    assert m.extras["up"] == "y" and m.extras.get("lit")


@pytest.mark.parametrize("ext", ["stl", "tri", "ply"])
def test_mesh_out_without_colours_round_trips_upright(runner, tmp_path, ext):
    out = tmp_path / f"m.{ext}"
    run(runner, "render", SHARED / "bunny.ply", "--shade", "flat", *SMALL, "--mesh-out", out,
        "-o", tmp_path / "a.png")
    m = surfcli.load(out)
    assert m.extras["up"] == "z" and not m.extras.get("lit")
    original = surfcli.load(SHARED / "bunny.ply")
    np.testing.assert_allclose(m.bounds(), original.bounds(), rtol=1e-5, atol=1e-6)


def test_mesh_out_marks_cannot_be_posed_by_data():
    from surfcli.sources.meshfile import surfcli_marks
    assert surfcli_marks(b"ply\nformat ascii 1.0\ncomment surfcli up=z\nend_header\n", ".ply") == {"up": "z"}
    assert surfcli_marks(b"ply\nformat ascii 1.0\nend_header\ncomment surfcli up=z\n", ".ply") == {}
    assert surfcli_marks(b"# surfcli up=z\n# surfcli colors=lit\nv 0 0 0\n", ".obj") == {"up": "z", "colors": "lit"}
    assert surfcli_marks(b"v 0 0 0\n# surfcli up=z\n", ".obj") == {}
    assert surfcli_marks(b"# surfcli up=x\n", ".obj") == {}


def test_mesh_out_obj(runner, tmp_path):
    out = write_mesh_out(runner, tmp_path, "obj")
    lines = out.read_text().splitlines()
    v = [ln.split()[1:4] for ln in lines if ln.startswith("v ")]
    f = [ln.split()[1:] for ln in lines if ln.startswith("f ")]
    assert len(v) == N_V and len(f) == N_F
    same_point_set(np.array(v, float), graph_vertices())
    idx = np.array([[int(t.split("/")[0]) for t in row] for row in f])
    assert idx.min() == 1 and idx.max() == N_V
    import trimesh
    m = trimesh.load(out, process=False)
    assert len(m.faces) == N_F


def test_mesh_out_stl(runner, tmp_path):
    out = write_mesh_out(runner, tmp_path, "stl")
    data = out.read_bytes()
    n = int(np.frombuffer(data[80:84], "<u4")[0])
    assert n == N_F and len(data) == 84 + 50 * n
    rec = np.frombuffer(data[84:], dtype=np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    same_point_set(rec["v"].reshape(-1, 3), graph_vertices())
    tri = rec["v"].astype(float)
    c = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    np.testing.assert_allclose(rec["n"], c / np.linalg.norm(c, axis=1, keepdims=True), atol=1e-5)
    import trimesh
    m = trimesh.load(out)
    assert len(m.faces) == N_F and len(m.vertices) == N_V


def test_mesh_out_tri(runner, tmp_path):
    out = write_mesh_out(runner, tmp_path, "tri")
    rows = [ln.split() for ln in out.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    nv = int(rows[0][0])
    assert nv == N_V
    verts = np.array([[float(x) for x in r[1:4]] for r in rows[1:1 + nv]])
    assert [int(r[0]) for r in rows[1:1 + nv]] == list(range(1, nv + 1))
    nf = int(rows[1 + nv][0])
    assert nf == N_F and len(rows) == 2 + nv + nf
    faces = np.array([[int(x) for x in r[1:4]] for r in rows[2 + nv:]]) - 1
    assert faces.min() == 0 and faces.max() == nv - 1
    same_point_set(verts, graph_vertices())
    p = verts[faces]
    assert np.all(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] > 0)


def test_mesh_out_with_holes(runner, tmp_path):
    out = tmp_path / "h.obj"
    run(runner, "plot", "log(x)", "--x", "-1:1", "--y", "-1:1", "--grid", "10x4", *SMALL,
        "--mesh-out", out, "-o", tmp_path / "h.png")
    lines = out.read_text().splitlines()
    v = np.array([ln.split()[1:4] for ln in lines if ln.startswith("v ")], float)
    f = [ln for ln in lines if ln.startswith("f ")]
    assert np.all(np.isfinite(v)) and np.all(v[:, 0] > 0)
    assert len(f) == 2 * 4 * 3                # x > 0 on 5 of the 10 columns: 4 cells a row, 3 rows


def test_mesh_out_is_before_culling(runner, tmp_path):
    out = write_mesh_out(runner, tmp_path, "ply", "--cull", "front", "--elevation", "80")
    assert np.all(img(tmp_path / "m.png") == 255)           # every triangle culled ...
    header = out.read_bytes().split(b"end_header")[0]
    assert b"element face %d" % N_F in header               # ... but all of them written


def test_option_equals_forms(runner, tmp_path):
    run(runner, "plot", "-x*y", "--x=-2:2", "--y=-1:1", "--grid=8x8", "--size=40x30", "--aa=1", "--axes=none",
        "--aspect=equal",
        f"--output={tmp_path / 'eq.png'}")
    api = surfcli.plot("-x*y", x=(-2, 2), y=(-1, 1), grid=(8, 8), size=(40, 30), aa=1, **BARE_KW)
    np.testing.assert_array_equal(img(tmp_path / "eq.png"), api.color)


def test_mesh_out_bad_extension(runner, tmp_path):
    res = run(runner, "plot", EXPR, "--mesh-out", tmp_path / "m.xyz", ok=False)
    assert res.exit_code == 2 and "--mesh-out" in res.output


# ---------------------------------------------------------------------------
# --timings, --threads, --max-memory, --debug

TIMING_LINE = re.compile(r"^([A-Za-z][\w-]*): (\d+(\.\d+)?([eE][-+]?\d+)?)$")


def test_timings(runner, tmp_path):
    surfcli.plot("x", grid=(3, 3), size=(8, 6), aa=1, **BARE_KW)          # the kernels are loaded by now
    res = run(runner, "plot", EXPR, *GRID, *SMALL, "-o", tmp_path / "t.png", "--timings")
    lines = res.stderr.strip().splitlines()
    names = []
    for ln in lines:
        m = TIMING_LINE.match(ln)
        assert m, ln
        assert float(m.group(2)) >= 0
        names.append(m.group(1))
    assert "raster" in names and "shade" in names
    assert "compile" not in names and "jit-load" not in names     # nothing was compiled this time
    assert res.stdout == ""
    quiet = run(runner, "plot", EXPR, *GRID, *SMALL, "-o", tmp_path / "t.png")
    assert quiet.stderr == "" and quiet.stdout == ""


def test_timings_render_and_param(runner, tmp_path):
    import trimesh
    ball = tmp_path / "ball.off"
    trimesh.creation.icosphere(subdivisions=1).export(ball)
    for cmd in (["render", ball], ["param", *TORUS, "--grid", "12x8"]):
        res = run(runner, *cmd, *SMALL, "-o", tmp_path / "t.png", "--timings")
        names = [TIMING_LINE.match(ln).group(1) for ln in res.stderr.strip().splitlines()]
        assert "raster" in names and "shade" in names


STAT_LINE = re.compile(r"^([a-z][\w-]*): (\d+)$")


def stats_of(res) -> dict:
    out = {}
    for ln in res.stderr.strip().splitlines():
        m = STAT_LINE.match(ln)
        assert m, ln
        out[m.group(1)] = int(m.group(2))
    return out


def test_stats_reports_culled_triangles(runner, tmp_path):
    ball = ["param", "cos(u)*cos(v)", "sin(u)*cos(v)", "sin(v)", "--u", "0:2*pi", "--v", "-pi/2:pi/2",
            "--grid", "17x9", *SMALL, "-o", tmp_path / "s.png"]
    plain = stats_of(run(runner, *ball, "--stats"))
    culled = stats_of(run(runner, *ball, "--stats", "--cull", "back"))
    assert {"triangles", "culled", "clipped", "drawn", "fragments", "vertices"} <= set(plain)
    assert plain["culled"] == 0 and plain["triangles"] == culled["triangles"] <= 2 * 16 * 8   # poles dropped
    assert 0.3 * culled["triangles"] < culled["culled"] < 0.7 * culled["triangles"]
    assert culled["drawn"] + culled["culled"] <= culled["triangles"]
    assert culled["drawn"] < plain["drawn"] <= plain["triangles"]
    assert culled["fragments"] < plain["fragments"]
    # with --timings too, each kind of line keeps its own format
    both = run(runner, *ball, "--stats", "--timings").stderr.strip().splitlines()
    assert any(ln.startswith("culled: ") for ln in both) and any(ln.startswith("raster: ") for ln in both)
    assert all(TIMING_LINE.match(ln) for ln in both)
    assert run(runner, *ball).stderr == ""


@pytest.mark.parametrize("cmd", [["plot", EXPR, *GRID], ["param", *TORUS, "--grid", "12x8"]])
def test_hidden_option(runner, tmp_path, cmd):
    out = {}
    for hidden in ("zbuffer", "painter", "none"):
        out[hidden] = tmp_path / f"{hidden}.png"
        run(runner, *cmd, *SMALL, "--hidden", hidden, "--shade", "flat", "-o", out[hidden])
    kind = cmd[0]
    args = ((EXPR,) if kind == "plot" else TORUS[:3])
    kw = dict(grid=(16, 16)) if kind == "plot" else dict(u=(0, 2 * math.pi), v=(0, 2 * math.pi), grid=(12, 8))
    for hidden, path in out.items():
        frame = getattr(surfcli, kind)(*args, size=(40, 30), aa=1, shade="flat", hidden=hidden, **BARE_KW, **kw)
        np.testing.assert_array_equal(img(path), frame.color)
    default = plot_png(runner, tmp_path, name="d.png") if kind == "plot" else None
    if default is not None:
        np.testing.assert_array_equal(default, plot_png(runner, tmp_path, "--hidden", "zbuffer", name="z.png"))
    res = run(runner, *cmd, "--hidden", "sorted", ok=False)
    assert res.exit_code == 2 and "--hidden" in res.output


def test_hidden_with_render_and_even_aa_depth(runner, tmp_path):
    import trimesh
    ball = tmp_path / "ball.off"
    trimesh.creation.icosphere(subdivisions=2).export(ball)
    for hidden in ("zbuffer", "painter"):
        run(runner, "render", ball, "--size", "40x30", "--aa", "2", "--hidden", hidden,
            "--depth-out", tmp_path / f"{hidden}.npy", "-o", tmp_path / f"{hidden}.png")
    z, p = np.load(tmp_path / "zbuffer.npy"), np.load(tmp_path / "painter.npy")
    np.testing.assert_array_equal(np.isfinite(z), np.isfinite(p))
    assert np.allclose(z[np.isfinite(z)], p[np.isfinite(p)], rtol=1e-5)


@pytest.mark.parametrize("style", ["surface", "wireframe", "lines", "surface+lines", "surface+wireframe"])
def test_style_options(runner, tmp_path, style):
    import trimesh
    ball = tmp_path / "ball.off"
    trimesh.creation.icosphere(subdivisions=1).export(ball)
    line_opts = ["--style", style, "--lines", "4x3", "--line-color", "red", "--line-width", "2",
                 "--fill", "yellow", "--depth-cue", "0.3"]
    for cmd in (["plot", EXPR, *GRID], ["param", *TORUS, "--grid", "12x8"], ["render", ball]):
        out = tmp_path / f"{cmd[0]}.png"
        run(runner, *cmd, *SMALL, *line_opts, "-o", out)
        kind = cmd[0]
        kw = dict(size=(40, 30), aa=1, style=style, lines=(4, 3), line_color="red", line_width=2.0, **BARE_KW,
                  fill="yellow", depth_cue=0.3)
        if kind == "plot":
            frame = surfcli.plot(EXPR, grid=(16, 16), **kw)
        elif kind == "param":
            frame = surfcli.param(*TORUS[:3], u=(0, 2 * math.pi), v=(0, 2 * math.pi), grid=(12, 8), **kw)
        else:
            frame = surfcli.render_file(ball, **kw)
        np.testing.assert_array_equal(img(out), frame.color)
        if style != "surface":
            assert (frame.color[..., 0] > 150).any() and (frame.color[..., 2] < 100).any()


def test_style_option_errors(runner, tmp_path):
    for bad in (["--style", "dots"], ["--lines", "3"], ["--lines", "0x0"], ["--line-width", "0"],
                ["--depth-cue", "1.5"], ["--line-color", "nocolour"], ["--fill", "nocolour"]):
        res = run(runner, "plot", EXPR, *GRID, *SMALL, *bad, "-o", tmp_path / "x.png", ok=False)
        assert res.exit_code == 2, bad
        assert not (tmp_path / "x.png").exists()
    view = ["--elevation", "8", "--size", "160x120"]
    a = plot_png(runner, tmp_path, "--style", "wireframe", *view, name="h.png")
    b = plot_png(runner, tmp_path, "--style", "wireframe", "--no-hide-lines", *view, name="n.png")
    c = plot_png(runner, tmp_path, "--style", "wireframe", "--hide-lines", *view, name="d.png")
    np.testing.assert_array_equal(a, c)                      # hiding is the default
    assert (b < 128).all(axis=2).sum() > (a < 128).all(axis=2).sum()


def test_threads(runner, tmp_path):
    a = plot_png(runner, tmp_path, "--threads", "1", "--aa", "3", name="t1.png")
    b = plot_png(runner, tmp_path, "--threads", "2", "--aa", "3", name="t2.png")
    np.testing.assert_array_equal(a, b)
    assert run(runner, "plot", EXPR, "--threads", "0", ok=False).exit_code == 2


def test_max_memory(runner, tmp_path):
    res = run(runner, "plot", EXPR, *GRID, *SMALL, "--max-memory", "1K", "-o", tmp_path / "m.png", ok=False)
    assert res.exit_code == 2          # sizes over the budget are usage errors (issue 4)
    line = one_line_error(res)
    assert re.search(r"\d+(\.\d+)? ?(B|KiB|MiB|GiB|KB|MB|GB|bytes)", line), line      # the estimate
    assert "budget" in line.lower() or "memory" in line.lower()
    assert not (tmp_path / "m.png").exists()
    run(runner, "plot", EXPR, *GRID, *SMALL, "--max-memory", "1G", "-o", tmp_path / "m.png")
    assert (tmp_path / "m.png").exists()
    assert run(runner, "plot", EXPR, "--max-memory", "lots", ok=False).exit_code == 2


def test_debug_flag(runner, tmp_path):
    run(runner, "plot", EXPR, *GRID, *SMALL, "--debug", "-o", tmp_path / "d.png")
    garbage = tmp_path / "junk.ply"
    garbage.write_bytes(b"this is not a mesh\n" * 10)
    res = run(runner, "render", garbage, *SMALL, "--debug", "-o", tmp_path / "j.png", ok=False)
    assert res.exit_code != 0
    assert res.exception is not None and not isinstance(res.exception, SystemExit)   # the real error


# ---------------------------------------------------------------------------
# help and version

@pytest.mark.parametrize("cmd", ["plot", "param", "render"])
def test_help(runner, cmd):
    for flag in ("--help", "-h"):
        res = run(runner, cmd, flag)
        assert "Examples" in res.output and f"surfcli {cmd}" in res.output
        for opt in ("--output", "--size", "--shade", "--aa", "--azimuth", "--elevation", "--fov", "--ortho",
                    "--zoom", "--camera", "--camera-out", "--light", "--color", "--back-color", "--background",
                    "--cull", "--hidden", "--depth-out", "--mesh-out", "--timings", "--stats", "--threads",
                    "--max-memory", "--style", "--lines", "--line-color", "--line-width", "--hide-lines",
                    "--no-hide-lines", "--fill", "--depth-cue"):
            assert opt in res.output, (cmd, opt)
    extra = {"plot": ["--x", "--y", "--grid"], "param": ["--u", "--v", "--grid"], "render": ["--up"]}[cmd]
    for opt in extra:
        assert opt in res.output


def test_top_level_help_and_version(runner):
    res = run(runner, "--help")
    for cmd in ("plot", "param", "render"):
        assert cmd in res.output
    res = run(runner, "--version")
    assert version("surfcli") in res.output
    assert run(runner, "frobnicate", ok=False).exit_code == 2


# ---------------------------------------------------------------------------
# expressions

@pytest.mark.parametrize("expr", ["-x^2-y^2", "-cos(x)", "-hypot(x,y)", "-exp(-(x^2+y^2)/8)", "-sin(x)*y", "-e*x"])
def test_expression_starting_with_minus(runner, tmp_path, expr):
    out = tmp_path / "neg.png"
    # options before and after the expression
    run(runner, "plot", "--grid", "12x12", expr, *SMALL, "-o", out)
    py = expr.replace("^", "**")
    api = surfcli.plot(py, grid=(12, 12), size=(40, 30), aa=1, **BARE_KW)
    np.testing.assert_array_equal(img(out), api.color)
    run(runner, "plot", "--grid", "12x12", *SMALL, "-o", tmp_path / "dd.png", "--", expr)
    np.testing.assert_array_equal(img(tmp_path / "dd.png"), api.color)


def test_param_expressions_starting_with_minus(runner, tmp_path):
    out = tmp_path / "p.png"
    run(runner, "param", "-cos(u)*cos(v)", "-sin(u)*cos(v)", "-sin(v)", "--u", "0:2*pi",
        "--v", "-pi/2:pi/2", "--grid", "16x9", *SMALL, "-o", out)
    api = surfcli.param("-cos(u)*cos(v)", "-sin(u)*cos(v)", "-sin(v)", u=(0, 2 * math.pi),
                        v=(-math.pi / 2, math.pi / 2), grid=(16, 9), size=(40, 30), aa=1)
    np.testing.assert_array_equal(img(out), api.color)


@pytest.mark.parametrize("expr,col", [("sin(x)+foo(x)", 8), ("x*(y+", 3), ("x + z", 5),
                                      ("__import__('os')", 1)])
def test_bad_expression(runner, expr, col):
    res = run(runner, "plot", expr, ok=False)
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    lines = res.output.splitlines()
    k = next(i for i, ln in enumerate(lines) if ln == expr)
    caret = lines[k + 1]
    assert caret.strip() == "^"
    assert caret.index("^") == col - 1
    assert f"column {col}" in res.output


def test_bad_param_expression(runner):
    res = run(runner, "param", "cos(u)", "sin(x)", "v", ok=False)
    assert res.exit_code == 2
    assert "'x'" in res.output and "column 5" in res.output and "YEXPR" in res.output


@pytest.mark.parametrize("cmd,opt,value", [
    ("plot", "--x", "1:1"), ("plot", "--x", "a:b"), ("plot", "--x", "0:inf"), ("plot", "--y", "3"),
    ("plot", "--y", "1:2:3"), ("plot", "--x", "0:1/0"), ("param", "--u", "2:2"), ("param", "--v", "x:1"),
])
def test_bad_range(runner, cmd, opt, value):
    args = [EXPR] if cmd == "plot" else ["u", "v", "u*v"]
    res = run(runner, cmd, *args, opt, value, ok=False)
    assert res.exit_code == 2, res.output
    assert opt in res.output and "Traceback" not in res.output


def test_ranges_are_used(runner, tmp_path):
    out = tmp_path / "m.tri"
    run(runner, "plot", "x*y", "--x", "-pi/2:2*pi", "--y", "-1:e", "--grid", "3x4", *SMALL,
        "--mesh-out", out, "-o", tmp_path / "m.png")
    rows = [ln.split() for ln in out.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    v = np.array([[float(x) for x in r[1:4]] for r in rows[1:13]])
    np.testing.assert_allclose(v[:, 0].min(), -math.pi / 2)
    np.testing.assert_allclose(v[:, 0].max(), 2 * math.pi)
    np.testing.assert_allclose(v[:, 1].min(), -1)
    np.testing.assert_allclose(v[:, 1].max(), math.e)
    np.testing.assert_allclose(v[:, 2], v[:, 0] * v[:, 1], atol=1e-12)
    assert len(np.unique(v[:, 0])) == 3 and len(np.unique(v[:, 1])) == 4


@pytest.mark.parametrize("grid", ["1x5", "5x1", "5", "0x0", "axb"])
def test_bad_grid(runner, grid):
    res = run(runner, "plot", EXPR, "--grid", grid, ok=False)
    assert res.exit_code == 2 and "--grid" in res.output


def test_undefined_everywhere(runner, tmp_path):
    res = run(runner, "plot", "sqrt(-1-x^2)", *SMALL, "-o", tmp_path / "n.png", ok=False)
    assert res.exit_code == 1
    assert "nothing to draw" in one_line_error(res)
    assert not (tmp_path / "n.png").exists()


# ---------------------------------------------------------------------------
# param and render

def test_param_torus(runner, tmp_path):
    out = tmp_path / "torus.png"
    run(runner, "param", *TORUS, "--grid", "24x12", *SMALL, "-o", out)
    api = surfcli.param(*TORUS[:3], u=(0, 2 * math.pi), v=(0, 2 * math.pi), grid=(24, 12), size=(40, 30), aa=1)
    np.testing.assert_array_equal(img(out), api.color)
    assert (img(out) != 255).any(axis=-1).sum() > 200


def test_render_missing_file(runner, tmp_path):
    res = run(runner, "render", tmp_path / "nope.ply", ok=False)
    assert res.exit_code == 2 and "nope.ply" in res.output


def test_render_garbage_file(runner, tmp_path):
    garbage = tmp_path / "junk.ply"
    garbage.write_bytes(b"this is not a mesh\n" * 10)
    res = run(runner, "render", garbage, *SMALL, "-o", tmp_path / "j.png", ok=False)
    assert res.exit_code == 1
    line = one_line_error(res)
    assert "junk.ply" in line
    # a broken input file is the user's problem, not a crash of surfcli
    assert "internal error" not in line.lower()
    assert not (tmp_path / "j.png").exists()
    stl = tmp_path / "junk.stl"
    stl.write_bytes(b"\x00" * 80 + b"\xff\xff\x00\x00" + b"\x01" * 30)
    res = run(runner, "render", stl, *SMALL, "-o", tmp_path / "j.png", ok=False)
    assert res.exit_code == 1 and "junk.stl" in one_line_error(res)


def test_mesh_out_refuses_to_overwrite_input(runner, tmp_path):
    import trimesh
    ball = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=1).export(ball)
    before = ball.read_bytes()
    res = run(runner, "render", ball, *SMALL, "--mesh-out", ball, "-o", tmp_path / "b.png", ok=False)
    assert res.exit_code == 2 and "overwrite" in res.output
    assert ball.read_bytes() == before
    # the same file through another spelling of its path
    res = run(runner, "render", ball, *SMALL, "--mesh-out", tmp_path / "." / "ball.ply", ok=False)
    assert res.exit_code == 2
    assert ball.read_bytes() == before


def test_render_up_axis(runner, tmp_path):
    import trimesh
    box = trimesh.creation.box(extents=(3.0, 1.0, 0.4))
    path = tmp_path / "box.obj"
    box.export(path)
    pics = {}
    for up in ("auto", "y", "z"):
        out = tmp_path / f"{up}.png"
        run(runner, "render", path, *SMALL, "--up", up, "-o", out)
        pics[up] = img(out)
    assert not np.array_equal(pics["y"], pics["z"])
    np.testing.assert_array_equal(pics["auto"], pics["y"])          # OBJ is Y-up by default
    assert run(runner, "render", path, "--up", "x", ok=False).exit_code == 2


def test_render_matches_api(runner, tmp_path):
    import trimesh
    path = tmp_path / "t.stl"
    trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=12).export(path)
    out = tmp_path / "t.png"
    run(runner, "render", path, *SMALL, "--shade", "flat", "--azimuth", "10", "-o", out,
        "--mesh-out", tmp_path / "t2.ply")
    api = surfcli.render_file(path, size=(40, 30), aa=1, shade="flat", azimuth=10)
    np.testing.assert_array_equal(img(out), api.color)
    m = trimesh.load(tmp_path / "t2.ply", process=False)
    assert len(m.faces) == api.mesh.n_faces


@pytest.mark.parametrize("name", ["fandisk.obj", "torus.STL", "suzanne.ply", "Duck.glb", "cycloidal.ply"])
def test_render_shared_meshes(runner, tmp_path, name):
    path = SHARED / name
    if not path.exists():
        pytest.skip(f"{path} is missing")
    w, h = 64, 48
    out = tmp_path / "shared.png"
    dep = tmp_path / "shared.npy"
    run(runner, "render", path, "--size", f"{w}x{h}", "--aa", "1", "-o", out, "--depth-out", dep)
    a = img(out)
    d = np.load(dep)
    assert a.shape == (h, w, 3) and d.shape == (h, w)
    drawn = np.isfinite(d)
    assert drawn.sum() > 0.08 * w * h, drawn.sum()
    rows = np.flatnonzero(drawn.any(axis=1))
    cols = np.flatnonzero(drawn.any(axis=0))
    assert rows[0] >= 1 and cols[0] >= 1 and rows[-1] <= h - 2 and cols[-1] <= w - 2
    assert np.all(a[~drawn] == 255)
    assert len({tuple(c) for c in a[drawn]}) > 5          # shaded, not a silhouette


def test_render_crease_option(runner, tmp_path):
    """--crease reaches the loader: 0 shows the STL torus's facets, the default shades it smoothly."""
    path = SHARED / "torus.STL"
    if not path.exists():
        pytest.skip(f"{path} is missing")
    from surfcli.mesh import DEFAULT_CREASE
    from surfcli.cli import CREASE
    assert CREASE == DEFAULT_CREASE
    pictures = {}
    for crease in ("0", None, "180"):
        out = tmp_path / f"torus-{crease}.png"
        extra = [] if crease is None else ["--crease", crease]
        res = run(runner, "render", path, "--size", "96x72", "--aa", "1", "--stats", "-o", out, *extra)
        vertices = int(next(line.split()[1] for line in res.stderr.splitlines() if line.startswith("vertices:")))
        pictures[crease] = img(out).astype(int), vertices
    (faceted, n0), (smooth, n1), (smoothest, n2) = pictures["0"], pictures[None], pictures["180"]
    assert n1 == n2 < n0                       # welded, and no torus edge is sharper than 60 degrees
    assert np.abs(smooth - smoothest).max() <= 1
    assert np.abs(smooth - faceted).max() > 8
    assert "--crease DEGREES" in run(runner, "render", "--help").output


@pytest.mark.parametrize("name", ["suzanne.ply", "fandisk.obj", "Duck.glb"])
def test_explicit_crease_replaces_the_files_normals(runner, tmp_path, name):
    """An explicit --crease recomputes normals from the geometry even where the file has its own;
    without it the file's normals are kept."""
    path = SHARED / name
    kept = surfcli.load(path)
    assert kept.normals is not None and not kept.extras.get("file_normals_replaced"), "test bug: no normals"
    faceted = surfcli.load(path, crease=0)
    assert faceted.extras.get("file_normals_replaced") and faceted.extras["crease"] == 0.0
    t = faceted.vertices[faceted.faces]
    own = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    ok = np.linalg.norm(own, axis=1) > 1e-12 * np.abs(t).max() ** 2
    own = own[ok] / np.linalg.norm(own[ok], axis=1, keepdims=True)
    for k in range(3):           # crease 0: every corner has its own face's normal
        np.testing.assert_allclose(faceted.normals[faceted.faces[ok, k]], own, atol=1e-5)
    pictures = []
    for extra in ([], ["--crease", "0"]):
        out = tmp_path / f"p{len(extra)}.png"
        run(runner, "render", path, "--size", "96x72", "--aa", "1", "-o", out, *extra)
        pictures.append(img(out).astype(int))
    assert np.abs(pictures[0] - pictures[1]).max() > 8
    help_text = " ".join(run(runner, "render", "--help").output.split())
    assert "replaces the file's own vertex normals" in help_text


@pytest.mark.parametrize("value", ["-1", "180.5", "nan", "inf", "sharp"])
def test_render_crease_rejects_bad_angles(runner, tmp_path, value):
    path = SHARED / "torus.STL"
    res = run(runner, "render", path, "--crease", value, "-o", tmp_path / "x.png", ok=False)
    assert res.exit_code == 2 and "--crease" in res.stderr and "Traceback" not in res.output
    assert not (tmp_path / "x.png").exists()
