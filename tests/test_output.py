"""Tests for surfcli.output: path checks, writers read back independently, atomicity."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from surfcli import output
from surfcli.mesh import grid_faces
from surfcli.output import (IMAGE_FORMATS, MESH_FORMATS, OutputError, check_output_path,
                            write_depth, write_image, write_json, write_mesh)


def listing(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


def test_image(h=41, w=67) -> np.ndarray:
    """A deterministic test picture: noise over a smooth gradient."""
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([x * 255 // (w - 1), y * 255 // (h - 1), (x + y) % 256], axis=-1)
    return np.ascontiguousarray((img + rng.integers(-3, 4, img.shape)).clip(0, 255).astype(np.uint8))


test_image.__test__ = False   # a helper, not a test


def bumpy_grid(rows=12, cols=17):
    """(vertices (n, 3) float64, faces (m, 3) int32, colors (n, 3) uint8) of a height field."""
    rng = np.random.default_rng(11)
    x, y = np.meshgrid(np.linspace(-1.0, 1.0, cols), np.linspace(-0.5, 0.5, rows))
    z = np.sin(3 * x) * np.cos(2 * y) + rng.normal(0, 1e-3, x.shape)
    vertices = np.column_stack([x.ravel(), y.ravel(), z.ravel()]) + [0.1, 1 / 3, 1e-7]
    colors = rng.integers(0, 256, (len(vertices), 3)).astype(np.uint8)
    return vertices, grid_faces(rows, cols), colors


# ---------------------------------------------------------------------------
# check_output_path

def test_check_output_path_ok(tmp_path):
    p = check_output_path(tmp_path / "out.PNG", ("image",))
    assert p == tmp_path / "out.PNG"
    assert check_output_path(str(tmp_path / "m.tri"), ("image", "mesh")) == tmp_path / "m.tri"
    assert check_output_path(tmp_path / "d.npy", "depth") == tmp_path / "d.npy"
    (tmp_path / "exists.json").write_text("{}")
    assert check_output_path(tmp_path / "exists.json", ("json",)) == tmp_path / "exists.json"
    assert listing(tmp_path) == ["exists.json"]          # nothing created by checking


def test_check_output_path_relative(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert check_output_path("here.png", ("image",)) == Path("here.png")


@pytest.mark.parametrize("name,kinds,needle", [
    ("out.gif", ("image",), ".png"),           # lists the supported ones
    ("out.ply", ("image",), "supported"),
    ("out", ("image",), "no extension"),
    ("out.png", ("mesh",), ".tri"),
    ("missing/out.png", ("image",), "does not exist"),
    ("afile.txt/out.png", ("image",), "not a folder"),
    ("adir.png", ("image",), "directory"),
])
def test_check_output_path_errors(tmp_path, name, kinds, needle):
    (tmp_path / "afile.txt").write_text("x")
    (tmp_path / "adir.png").mkdir()
    before = listing(tmp_path)
    with pytest.raises(OutputError) as err:
        check_output_path(tmp_path / name, kinds)
    msg = str(err.value)
    assert msg.startswith(str(tmp_path / name)) and needle in msg and "\n" not in msg
    assert listing(tmp_path) == before


def test_check_output_path_lists_all_image_formats(tmp_path):
    with pytest.raises(OutputError) as err:
        check_output_path(tmp_path / "x.abc", ("image",))
    for ext in IMAGE_FORMATS:
        assert ext in str(err.value)


def test_check_output_path_non_regular(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    os.mkfifo(tmp_path / "pipe.png")
    with pytest.raises(OutputError, match="not a regular file"):
        check_output_path(tmp_path / "pipe.png", ("image",))


# ---------------------------------------------------------------------------
# images

MAGIC = {".png": b"\x89PNG\r\n\x1a\n", ".jpg": b"\xff\xd8\xff", ".jpeg": b"\xff\xd8\xff",
         ".bmp": b"BM", ".tif": (b"II*\x00", b"MM\x00*"), ".tiff": (b"II*\x00", b"MM\x00*"),
         ".webp": b"RIFF"}


@pytest.mark.parametrize("ext", IMAGE_FORMATS)
def test_write_image_round_trip(tmp_path, ext):
    import imageio.v3 as iio

    img = test_image()
    path = tmp_path / f"pic{ext}"
    write_image(path, img)
    assert listing(tmp_path) == [path.name]
    head = path.read_bytes()[:12]
    magic = MAGIC[ext]
    assert head.startswith(magic if isinstance(magic, tuple) else (magic,))
    back = iio.imread(path, plugin="pillow")
    assert back.shape == img.shape and back.dtype == np.uint8
    if ext in (".jpg", ".jpeg"):
        assert np.abs(back.astype(int) - img).mean() < 2.0
    else:
        np.testing.assert_array_equal(back, img)


# JPEG Annex K luminance table; libjpeg scales it by (200 - 2 q) % for quality q >= 50
ANNEX_K_LUMA = np.array([
    16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55,
    14, 13, 16, 24, 40, 57, 69, 56, 14, 17, 22, 29, 51, 87, 80, 62,
    18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113, 92,
    49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99])


def test_jpeg_quality_95_full_chroma(tmp_path):
    from PIL import Image

    write_image(tmp_path / "q.jpg", test_image(120, 160))
    with Image.open(tmp_path / "q.jpg") as im:
        luma = np.array(im.quantization[0])
        sampling = [(h, v) for _, h, v, _ in im.layer]
    scale = 200 - 2 * 95
    expected = np.clip((ANNEX_K_LUMA * scale + 50) // 100, 1, 255)
    np.testing.assert_array_equal(np.sort(luma), np.sort(expected))
    assert sampling == [(1, 1)] * 3


@pytest.mark.parametrize("ext", [".png", ".tif", ".webp"])
def test_write_image_rgba(tmp_path, ext):
    import imageio.v3 as iio

    rgba = np.random.default_rng(5).integers(0, 256, (9, 13, 4)).astype(np.uint8)
    write_image(tmp_path / f"a{ext}", rgba)
    np.testing.assert_array_equal(iio.imread(tmp_path / f"a{ext}", plugin="pillow"), rgba)


@pytest.mark.parametrize("arr,name", [
    (np.zeros((4, 5, 3), np.float32), "f.png"),
    (np.zeros((4, 5), np.uint8), "g.png"),
    (np.zeros((4, 5, 2), np.uint8), "h.png"),
    (np.zeros((0, 5, 3), np.uint8), "e.png"),
    (np.zeros((4, 5, 4), np.uint8), "a.jpg"),
    (np.zeros((4, 5, 3), np.uint8), "x.ply"),
])
def test_write_image_rejects(tmp_path, arr, name):
    with pytest.raises(OutputError) as err:
        write_image(tmp_path / name, arr)
    assert str(tmp_path / name) in str(err.value)
    assert listing(tmp_path) == []


# ---------------------------------------------------------------------------
# depth and JSON

def test_write_depth_round_trip(tmp_path):
    depth = np.random.default_rng(2).random((7, 9)).astype(np.float64)
    depth[0, 0] = np.inf
    depth[1, 1] = np.nan
    write_depth(tmp_path / "d.npy", depth)
    back = np.load(tmp_path / "d.npy", allow_pickle=False)
    assert back.dtype == np.float32 and back.shape == (7, 9)
    np.testing.assert_array_equal(back, depth.astype(np.float32))
    with pytest.raises(OutputError):
        write_depth(tmp_path / "bad.npy", np.zeros((2, 2, 2)))
    with pytest.raises(OutputError):
        write_depth(tmp_path / "d.png", depth)


def test_write_json_round_trip(tmp_path):
    data = {"size": np.int64(3), "scale": np.float32(0.5), "box": np.arange(3.0),
            "bad": float("nan"), "path": Path("a/b.png"), "nested": [{"ok": np.bool_(True)}, (1, 2)],
            "name": "Sürface"}
    write_json(tmp_path / "s.json", data)
    back = json.loads((tmp_path / "s.json").read_text(encoding="utf-8"))
    assert back == {"size": 3, "scale": 0.5, "box": [0.0, 1.0, 2.0], "bad": None, "path": "a/b.png",
                    "nested": [{"ok": True}, [1, 2]], "name": "Sürface"}
    with pytest.raises(OutputError, match="JSON"):
        write_json(tmp_path / "t.json", {"x": object()})
    assert listing(tmp_path) == ["s.json"]


# ---------------------------------------------------------------------------
# meshes

def test_write_ply_round_trip(tmp_path):
    import trimesh

    v, f, c = bumpy_grid()
    write_mesh(tmp_path / "m.ply", v, f, c)
    header = (tmp_path / "m.ply").read_bytes()[:400]
    assert b"format binary_little_endian 1.0" in header and b"property uchar red" in header
    m = trimesh.load(tmp_path / "m.ply", process=False)
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_array_equal(m.faces, f)
    np.testing.assert_array_equal(m.visual.vertex_colors[:, :3], c)

    write_mesh(tmp_path / "plain.ply", v, f)
    assert b"red" not in (tmp_path / "plain.ply").read_bytes()[:400]
    m = trimesh.load(tmp_path / "plain.ply", process=False)
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_array_equal(m.faces, f)


def read_ply_vertices(path) -> np.ndarray:
    """The vertex records of a binary little-endian PLY file, parsed from its header by hand."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    types = {"double": "<f8", "float": "<f4", "uchar": "u1", "int": "<i4"}
    fields, count = [], None
    for line in data[:end].decode("ascii").splitlines():
        words = line.split()
        if words[:2] == ["element", "vertex"]:
            count = int(words[2])
        elif words[:1] == ["element"]:
            break
        elif words[:1] == ["property"] and count is not None:
            fields.append((words[2], types[words[1]]))
    return np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=end)


def test_write_ply_normals_and_texture_coordinates(tmp_path):
    from surfcli.sources.meshfile import load_mesh

    v, f, c = bumpy_grid()
    v[0] = [7.0, 7.0, 7.0]                      # a vertex that no face uses: the reader drops it
    f = f[(f != 0).all(axis=1)]
    rng = np.random.default_rng(5)
    normals = rng.normal(size=v.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    uv = rng.uniform(-0.5, 1.5, (len(v), 2))
    back = rng.integers(0, 256, (len(v), 3)).astype(np.uint8)
    path = tmp_path / "full.ply"
    write_mesh(path, v, f, c, back_colors=back, lit=True, normals=normals, uv=uv)
    rec = read_ply_vertices(path)
    assert rec.dtype.names == ("x", "y", "z", "nx", "ny", "nz", "red", "green", "blue",
                               "back_red", "back_green", "back_blue", "s", "t")
    assert rec.dtype["nx"] == np.float32 and rec.dtype["s"] == np.float32
    np.testing.assert_array_equal(np.column_stack([rec["nx"], rec["ny"], rec["nz"]]), normals.astype(np.float32))
    np.testing.assert_array_equal(np.column_stack([rec["s"], rec["t"]]), uv.astype(np.float32))
    # surfcli's reader (through trimesh) gets everything back, in the file's vertex order
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.vertices, v[1:])
    np.testing.assert_array_equal(mesh.faces, f - 1)
    np.testing.assert_allclose(mesh.normals, normals[1:], atol=1e-6)
    np.testing.assert_array_equal(mesh.uv, uv[1:].astype(np.float32))
    np.testing.assert_array_equal(mesh.colors[:, :3], c[1:])
    np.testing.assert_array_equal(mesh.back_colors[:, :3], back[1:])
    assert mesh.extras["lit"] and mesh.extras["up"] == "z"
    # only texture coordinates
    write_mesh(tmp_path / "st.ply", v, f, uv=uv)
    mesh = load_mesh(tmp_path / "st.ply")
    np.testing.assert_array_equal(mesh.uv[mesh.faces], uv.astype(np.float32)[f])
    assert mesh.materials == () and mesh.colors is None
    # other formats take the arguments and do not store them
    write_mesh(tmp_path / "m.obj", v, f, normals=normals, uv=uv)
    assert b"vt" not in (tmp_path / "m.obj").read_bytes()


@pytest.mark.parametrize("kw", [{"normals": np.zeros((3, 3))}, {"uv": np.zeros((30, 3))},
                                {"uv": np.array([["a", "b"]] * 204)}])
def test_write_ply_rejects_bad_normals_and_uv(tmp_path, kw):
    v, f, _ = bumpy_grid()
    with pytest.raises(OutputError, match="normals|uv"):
        write_mesh(tmp_path / "bad.ply", v, f, **kw)
    assert not (tmp_path / "bad.ply").exists()


def test_write_obj_round_trip(tmp_path):
    import trimesh

    v, f, c = bumpy_grid()
    write_mesh(tmp_path / "m.obj", v, f, c)
    m = trimesh.load(tmp_path / "m.obj", process=False)
    np.testing.assert_array_equal(m.vertices, v)           # repr floats: exact
    np.testing.assert_array_equal(m.faces, f)
    assert np.abs(m.visual.vertex_colors[:, :3].astype(int) - c).max() <= 1
    lines = (tmp_path / "m.obj").read_text().splitlines()
    first_f = next(line for line in lines if line.startswith("f "))
    assert first_f.split()[1:] == [str(i + 1) for i in f[0]]           # 1-based

    write_mesh(tmp_path / "plain.obj", v, f)
    vline = next(line for line in (tmp_path / "plain.obj").read_text().splitlines() if line.startswith("v "))
    assert len(vline.split()) == 4


def test_write_stl_round_trip(tmp_path):
    import trimesh

    v, f, c = bumpy_grid()
    write_mesh(tmp_path / "m.stl", v, f, c)
    data = (tmp_path / "m.stl").read_bytes()
    assert not data[:80].lstrip().lower().startswith(b"solid")
    assert len(data) == 84 + 50 * len(f)
    m = trimesh.load(tmp_path / "m.stl", process=False)
    np.testing.assert_allclose(m.vertices.reshape(-1, 3, 3), v[f], atol=1e-6)
    # facet normals: the seed's formula, computed here independently in float64
    rec = np.frombuffer(data, offset=84, dtype=np.dtype([("n", "<f4", (3,)), ("v", "<f4", (9,)), ("a", "<u2")]))
    p1, p2, p3 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(p2 - p1, p3 - p1)
    np.testing.assert_allclose(rec["n"], cross / np.linalg.norm(cross, axis=1, keepdims=True), atol=1e-6)


def test_write_stl_degenerate_face_gets_zero_normal(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 1, 3]], dtype=np.int32)
    write_mesh(tmp_path / "d.stl", v, f)
    rec = np.frombuffer((tmp_path / "d.stl").read_bytes(), offset=84,
                        dtype=np.dtype([("n", "<f4", (3,)), ("v", "<f4", (9,)), ("a", "<u2")]))
    np.testing.assert_array_equal(rec["n"], [[0, 0, 0], [0, 0, 1]])


def test_write_tri_round_trip(tmp_path):
    from surfcli.sources.meshfile import load_mesh

    v, f, c = bumpy_grid()
    write_mesh(tmp_path / "m.tri", v, f, c)
    text = (tmp_path / "m.tri").read_text()
    assert text.startswith("#") and "1-based" in text.splitlines()[0]
    rows = [line for line in text.splitlines() if line and not line.startswith("#")]
    assert rows[0] == str(len(v)) and rows[1].split()[0] == "1"
    assert rows[1 + len(v)] == str(len(f))
    mesh = load_mesh(tmp_path / "m.tri", up="z")
    np.testing.assert_array_equal(mesh.vertices, v)
    np.testing.assert_array_equal(mesh.faces, f)


@pytest.mark.parametrize("ext", MESH_FORMATS)
def test_write_mesh_rejects_bad_input(tmp_path, ext):
    v, f, c = bumpy_grid()
    bad = f.copy()
    bad[0, 0] = len(v)
    for args in [(v, bad), (v[:, :2], f), (v, f.astype(float)), (v, f, c[:-1]), (v, f, c.astype(float))]:
        with pytest.raises(OutputError) as err:
            write_mesh(tmp_path / f"m{ext}", *args)
        assert str(tmp_path / f"m{ext}") in str(err.value)
    assert listing(tmp_path) == []


def test_write_empty_mesh(tmp_path):
    write_mesh(tmp_path / "e.ply", np.zeros((0, 3)), np.zeros((0, 3), np.int32))
    data = (tmp_path / "e.ply").read_bytes()
    assert b"element vertex 0\n" in data and b"element face 0\n" in data
    assert data.endswith(b"end_header\n")
    write_mesh(tmp_path / "e.stl", np.zeros((0, 3)), np.zeros((0, 3), np.int32))
    assert (tmp_path / "e.stl").stat().st_size == 84


# ---------------------------------------------------------------------------
# atomicity

def test_failed_image_encode_keeps_old_file(tmp_path, monkeypatch):
    target = tmp_path / "out.png"
    target.write_bytes(b"old picture")

    def half_then_fail(f, *args, **kwargs):
        f.write(b"\x89PNG partial data")
        raise RuntimeError("encoder exploded")

    monkeypatch.setattr(output, "_encode", half_then_fail)
    with pytest.raises(OutputError) as err:
        write_image(target, test_image())
    assert str(target) in str(err.value) and "encoder exploded" in str(err.value)
    assert target.read_bytes() == b"old picture"
    assert listing(tmp_path) == ["out.png"]


@pytest.mark.parametrize("ext", MESH_FORMATS)
def test_failed_mesh_write_keeps_old_file(tmp_path, monkeypatch, ext):
    target = tmp_path / f"out{ext}"
    target.write_bytes(b"old mesh")
    v, f, c = bumpy_grid()

    def fail(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(output.os, "fsync", fail)          # after the data went to the temp file
    with pytest.raises(OutputError, match="No space left") as err:
        write_mesh(target, v, f, c)
    assert str(err.value).startswith(str(target))
    assert target.read_bytes() == b"old mesh"
    assert listing(tmp_path) == [target.name]


def test_failed_replace_removes_temp(tmp_path, monkeypatch):
    target = tmp_path / "out.json"

    def fail(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(output.os, "replace", fail)
    with pytest.raises(OutputError, match="Permission denied"):
        write_json(target, {"a": 1})
    assert listing(tmp_path) == []


def test_interrupt_removes_temp_and_propagates(tmp_path, monkeypatch):
    target = tmp_path / "d.npy"
    target.write_bytes(b"old")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_depth(target, np.zeros((2, 2)))
    assert target.read_bytes() == b"old"
    assert listing(tmp_path) == ["d.npy"]


def test_temp_file_lives_next_to_target(tmp_path, monkeypatch):
    seen = []
    real_replace = os.replace

    def spy(src, dst):
        seen.append((Path(src), Path(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(output.os, "replace", spy)
    write_image(tmp_path / "pic.jpg", test_image())
    (src, dst), = seen
    assert src.parent == dst.parent == tmp_path
    assert src.name.startswith(".pic.jpg.") and src.suffix == ".jpg"


def test_file_modes(tmp_path):
    mask = os.umask(0o022)
    try:
        write_json(tmp_path / "new.json", [1])
        assert stat.S_IMODE((tmp_path / "new.json").stat().st_mode) == 0o644
        old = tmp_path / "old.json"
        old.write_text("[]")
        old.chmod(0o600)
        write_json(old, [2])
        assert stat.S_IMODE(old.stat().st_mode) == 0o600
        assert json.loads(old.read_text()) == [2]
    finally:
        os.umask(mask)


def test_overwrite_replaces_content(tmp_path):
    import imageio.v3 as iio

    img = test_image()
    write_image(tmp_path / "x.png", np.zeros_like(img))
    write_image(tmp_path / "x.png", img)
    np.testing.assert_array_equal(iio.imread(tmp_path / "x.png"), img)
    assert listing(tmp_path) == ["x.png"]


def test_png_level_trades_speed_for_size(tmp_path):
    """PNG files are written at zlib level 1 by default; --png-level 9 gives a smaller file with the
    same pixels, 0 a larger one; a level outside 0..9 is a usage error; with --turntable it is refused."""
    import imageio.v3 as iio
    from click.testing import CliRunner
    from surfcli.cli import cli
    sizes = {}
    for level in (None, 0, 9):
        out = tmp_path / f"p{level}.png"
        args = ["plot", "sin(x)*cos(y)", "--size", "320x240", "--grid", "40x40", "-o", str(out)]
        r = CliRunner().invoke(cli, args + ([] if level is None else ["--png-level", str(level)]))
        assert r.exit_code == 0, r.output
        sizes[level] = out.stat().st_size
    assert sizes[9] < sizes[None] < sizes[0]
    assert np.array_equal(iio.imread(tmp_path / "p9.png"), iio.imread(tmp_path / "pNone.png"))
    r = CliRunner().invoke(cli, ["plot", "x", "--png-level", "10", "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "--png-level" in r.output
    r = CliRunner().invoke(cli, ["plot", "x", "--turntable", "2", "--png-level", "3", "-o", str(tmp_path / "f{index}.png")])
    assert r.exit_code == 2 and "--png-level" in r.output
    from surfcli.output import check_png_level
    with pytest.raises(ValueError):
        check_png_level(-1)
