"""Tests for surfcli.sources.meshfile: reading real and broken mesh files."""

from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from surfcli.sources import meshfile
from surfcli.sources.meshfile import SUPPORTED, MeshLoadError, default_up, load_mesh

MESHES = Path("/work/shared/meshes")


def sample(name: str) -> Path:
    p = MESHES / name
    if not p.exists():
        pytest.skip(f"sample mesh {name} missing")
    return p


def y_to_z(v: np.ndarray) -> np.ndarray:
    """The expected up-axis change written out independently: (x, y, z) -> (x, -z, y)."""
    v = np.asarray(v, dtype=np.float64)
    return np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])


def unit_face_normals(vertices, faces) -> np.ndarray:
    t = vertices[faces]
    c = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return c / np.linalg.norm(c, axis=1, keepdims=True)


def signed_volume(vertices, faces) -> float:
    t = vertices[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def trimesh_geometry(path):
    """What trimesh itself makes of the file, flattened with its own scene code."""
    import trimesh

    loaded = trimesh.load(str(path), process=False)
    if isinstance(loaded, trimesh.Scene):
        if hasattr(loaded, "to_geometry"):
            return loaded.to_geometry()
        return loaded.dump(concatenate=True)
    return loaded


def nondegenerate_count(vertices, faces) -> int:
    t = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    c = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return int((np.einsum("ij,ij->i", c, c) > 0).sum())


def ply_header(path: Path) -> tuple[list[str], int]:
    data = path.read_bytes()
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    return data[:end].decode("ascii").splitlines(), end


# ---------------------------------------------------------------------------
# the sample meshes

SAMPLES = [
    ("bunny.ply", "y"), ("fandisk.obj", "y"), ("torus.STL", "z"), ("suzanne.ply", "y"),
    ("capsule.obj", "y"), ("fuze.obj", "y"), ("cycloidal.ply", "y"), ("Duck.glb", "y"),
    ("busted.STL", "z"),
]


@pytest.mark.parametrize("name,up", SAMPLES)
def test_sample_loads_with_trimesh_face_count(name, up):
    path = sample(name)
    mesh = load_mesh(path)
    ref = trimesh_geometry(path)
    # every non-degenerate triangle trimesh sees survives; degenerate ones are dropped
    assert mesh.n_faces == nondegenerate_count(ref.vertices, ref.faces)
    assert mesh.n_faces > 0
    assert mesh.faces.dtype == np.int32 and mesh.vertices.dtype == np.float64
    assert mesh.faces.min() >= 0 and mesh.faces.max() < mesh.n_vertices
    assert np.isfinite(mesh.vertices).all()
    assert mesh.extras["up"] == up
    assert mesh.name == name
    # same surface: total area matches trimesh's (rotation and cleaning keep areas)
    assert np.linalg.norm(mesh.face_cross(), axis=1).sum() / 2 == pytest.approx(ref.area, rel=1e-5)


def test_readme_triangle_counts():
    # the README's counts; capsule's 200 pole triangles are degenerate and dropped
    expected = {"bunny.ply": 16301, "fandisk.obj": 5750, "torus.STL": 8700, "suzanne.ply": 968,
                "fuze.obj": 1000, "cycloidal.ply": 43368, "Duck.glb": 4212, "busted.STL": 3878,
                "capsule.obj": 10200 - 200}
    for name, count in expected.items():
        assert load_mesh(sample(name)).n_faces == count, name


def test_duck_scene_node_transform_applied():
    path = sample("Duck.glb")
    import trimesh

    scene = trimesh.load(str(path), process=False)
    assert isinstance(scene, trimesh.Scene)
    raw = next(iter(scene.geometry.values()))
    flat = trimesh_geometry(path)
    # the node transform matters (it scales the duck by 0.01)
    assert not np.allclose(raw.bounds, flat.bounds, rtol=0.1)

    as_z = load_mesh(path, up="z")
    np.testing.assert_allclose(as_z.bounds(), flat.bounds, rtol=1e-6, atol=1e-9)
    as_y = load_mesh(path)                       # auto: glTF is Y-up
    rotated = y_to_z(flat.vertices)
    np.testing.assert_allclose(as_y.bounds(), [rotated.min(0), rotated.max(0)], rtol=1e-6, atol=1e-9)


def test_duck_normals_transformed_and_unit():
    mesh = load_mesh(sample("Duck.glb"))
    assert mesh.normals is not None
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5)
    # the file's normals agree with the geometry's own (area-averaged) normals
    t = mesh.vertices[mesh.faces]
    cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    avg = np.zeros_like(mesh.vertices)
    for corner in range(3):
        np.add.at(avg, mesh.faces[:, corner], cross)
    avg /= np.linalg.norm(avg, axis=1, keepdims=True)
    dots = np.einsum("ij,ij->i", mesh.normals, avg)
    assert np.median(dots) > 0.95


def test_suzanne_normals_and_uv_from_file():
    path = sample("suzanne.ply")
    header, _ = ply_header(path)
    n_vertex = int(next(line.split()[2] for line in header if line.startswith("element vertex")))
    data = np.loadtxt(path, skiprows=len(header), max_rows=n_vertex)
    mesh = load_mesh(path, up="z")      # the file's own axes
    assert mesh.n_vertices == n_vertex
    np.testing.assert_allclose(mesh.vertices, data[:, 0:3], atol=1e-6)
    expected_n = data[:, 3:6] / np.linalg.norm(data[:, 3:6], axis=1, keepdims=True)
    np.testing.assert_allclose(mesh.normals, expected_n, atol=1e-5)
    np.testing.assert_allclose(mesh.uv, data[:, 6:8], atol=1e-6)
    # UV only, no texture file: trimesh's grey placeholder is not a material
    assert mesh.materials == () and mesh.face_material is None
    assert "texture_warnings" not in mesh.extras


def test_no_normals_when_file_has_none_and_no_crease():
    assert load_mesh(sample("bunny.ply"), crease=None).normals is None
    assert load_mesh(sample("torus.STL"), crease=None).normals is None


# ---------------------------------------------------------------- crease normals

def _cube_soup():
    """A unit cube as 12 triangles that share no vertices (as in an STL file), outward CCW."""
    quads = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 4, 7, 3]]
    corners = np.array([(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)[[0, 1, 3, 2, 4, 5, 7, 6]]
    tris = [[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]
    soup = corners[np.array(tris).reshape(-1)]
    return soup, np.arange(len(soup)).reshape(-1, 3)


def _face_normals(v, f):
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_crease_keeps_a_cubes_edges_sharp():
    from surfcli.mesh import crease_normals
    v, f = _cube_soup()
    fn = _face_normals(v, f)
    assert np.all(np.einsum("ij,ij->i", fn, v[f].mean(axis=1) - 0.5) > 0), "test bug: not outward"
    for crease in (0.0, 30.0, 60.0, 89.0):
        source, faces, normals = crease_normals(v, f, crease)
        assert len(source) == 24, "one vertex per cube corner and side"
        np.testing.assert_allclose(v[source][faces], v[f])            # same triangles
        np.testing.assert_allclose(normals[faces], np.repeat(fn[:, None], 3, axis=1), atol=1e-6)


def test_crease_180_smooths_everything_welded():
    from surfcli.mesh import crease_normals
    v, f = _cube_soup()
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])

    def by_hand(p):      # area-weighted: the sum of the cross products of the triangles with a corner at p
        s = sum(cross[t] for t in range(len(f)) if (v[f[t]] == p).all(axis=1).any())
        return s / np.linalg.norm(s)

    source, faces, normals = crease_normals(v, f, 180.0)
    assert len(source) == 8
    np.testing.assert_allclose(normals, [by_hand(p) for p in v[source]], atol=1e-6)
    assert (np.einsum("ij,ij->i", normals, v[source] - 0.5) > 0.8).all()      # pointing out of the corner
    # without welding (vertices that carry attributes) each input vertex stays its own
    source, faces, normals = crease_normals(v, f, 180.0, weld=False)
    assert len(source) == len(v) and sorted(source) == list(range(len(v)))
    np.testing.assert_allclose(normals, [by_hand(p) for p in v[source]], atol=1e-6)


@pytest.mark.parametrize("segments", [12, 48])
def test_crease_smooths_a_faceted_torus_like_its_true_normals(segments):
    from surfcli.mesh import crease_normals
    R, r = 2.0, 0.7
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, segments, endpoint=False),
                       np.linspace(0, 2 * np.pi, segments, endpoint=False), indexing="ij")
    grid = np.stack([(R + r * np.cos(w)) * np.cos(u), (R + r * np.cos(w)) * np.sin(u), r * np.sin(w)], -1)
    i, j = np.meshgrid(np.arange(segments), np.arange(segments), indexing="ij")
    a, b = i * segments + j, ((i + 1) % segments) * segments + j
    c, d = ((i + 1) % segments) * segments + (j + 1) % segments, i * segments + (j + 1) % segments
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    points = grid.reshape(-1, 3)
    soup = points[tris.reshape(-1)]                                    # unshared, like STL
    source, faces, normals = crease_normals(soup, np.arange(len(soup)).reshape(-1, 3), 60.0)
    assert len(source) == segments * segments, "welded back to one vertex per grid point"
    p = soup[source]
    centre = np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], -1)
    centre *= (R / np.linalg.norm(centre, axis=1))[:, None]
    true = (p - centre) / r
    error = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", normals, true), -1, 1)))
    assert error.max() < (2.0 if segments == 48 else 8.0), error.max()
    # the faces' own normals are much further off: the smoothing is real
    corner_true = true[faces.reshape(-1)]
    face_n = np.repeat(_face_normals(soup, np.arange(len(soup)).reshape(-1, 3)), 3, axis=0)
    flat_error = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", face_n, corner_true), -1, 1)))
    assert flat_error.max() > 2 * error.max()


def test_crease_splits_at_flipped_and_non_manifold_edges():
    from surfcli.mesh import crease_normals
    # two coplanar triangles sharing an edge: smooth when consistently wound ...
    v = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)], float)
    source, faces, normals = crease_normals(v, np.array([[0, 1, 2], [1, 3, 2]]), 60.0)
    assert len(source) == 4 and np.allclose(normals, (0, 0, 1))
    # ... but one flipped: the shared edge is traversed the same way, so it is sharp
    source, faces, normals = crease_normals(v, np.array([[0, 1, 2], [1, 2, 3]]), 180.0)
    assert len(source) == 6
    np.testing.assert_allclose(normals[faces[0]], np.tile((0, 0, 1), (3, 1)), atol=1e-6)
    np.testing.assert_allclose(normals[faces[1]], np.tile((0, 0, -1), (3, 1)), atol=1e-6)
    # an edge of three faces (a fin on a plane) is sharp too
    v = np.array([(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, -1, 0), (0.5, 0, 1)], float)
    source, faces, _ = crease_normals(v, np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]]), 180.0)
    assert len(source) == 9


def test_crease_welds_signed_zeros_and_keeps_far_and_tiny_meshes_finite():
    from surfcli.mesh import crease_normals
    v = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (-0.0, 0, 0), (0, 1, 0), (-1, 0, 0)], float)
    source, faces, normals = crease_normals(v, np.array([[0, 1, 2], [3, 4, 5]]), 60.0)
    assert len(source) == 4 and np.allclose(normals, (0, 0, 1))
    for scale in (2.0 ** -1000, 2.0 ** 1000):
        s, f, n = crease_normals(v * scale, np.array([[0, 1, 2], [3, 4, 5]]), 60.0)
        assert len(s) == 4 and np.allclose(n, (0, 0, 1))


def test_weld_positions_merges_float_noise_relative_to_the_mesh_size():
    from surfcli.mesh import weld_positions
    rng = np.random.default_rng(5)
    base = rng.uniform(-1, 1, (200, 3))
    for scale, offset in ((1.0, 0.0), (2.0 ** -600, 0.0), (2.0 ** 600, 0.0), (1e-3, 5.0)):
        v = base * scale + offset
        noisy = v * (1 + rng.choice([-1, 1], v.shape) * rng.uniform(0, 4, v.shape) * 2.0 ** -52)
        zero = np.where(v == 0, -0.0, v)
        position = weld_positions(np.concatenate([v, noisy, zero]))
        np.testing.assert_array_equal(position, np.tile(np.arange(200), 3))
        # distinct points a millionth of the mesh's size apart stay apart
        apart = v + scale * 1e-6
        assert (weld_positions(np.concatenate([v, apart])) == np.arange(400)).all()
    # y = 0.0 against -2.4e-16 (sin(2 pi)), and -0.0: one position; NaN rows weld to nothing
    v = np.array([(1, 0.0, 0), (1, -2.4e-16, 0), (1, -0.0, 0), (0, 1, 0), (np.nan, 0, 0), (np.nan, 0, 0)])
    assert weld_positions(v).tolist() == [0, 0, 0, 3, 4, 5]


@pytest.mark.parametrize("crease", [60.0, 180.0])
def test_exported_sphere_welds_its_seam_and_poles(tmp_path, crease):
    """A sampled sphere written as STL: its seam copies differ by float noise (y = 0.0 against
    -2.4e-16) and its south pole is 20 points 1e-16 apart; read back, they weld, so the picture
    has no hard seam and matches the parametric render's."""
    import surfcli
    kw = dict(u=(0, 2 * np.pi), v=(0, np.pi), grid=(20, 20), size=(240, 180), aa=1)
    xyz = ("cos(u)*sin(v)", "sin(u)*sin(v)", "cos(v)")
    frame = surfcli.param(*xyz, **kw)
    path = tmp_path / "sph.stl"
    surfcli.save(frame, mesh=path)
    mesh = load_mesh(path, crease=crease)
    assert mesh.n_vertices == 18 * 19 + 2, "one vertex per point of the sphere"
    back = surfcli.render_file(path, crease=crease, size=(240, 180), aa=1)
    for azimuth, elevation in ((-60, 30), (0, -70), (180, 10)):
        a = surfcli.param(*xyz, **kw, azimuth=azimuth, elevation=elevation).color.astype(int)
        b = surfcli.render_file(path, crease=crease, size=(240, 180), aa=1, azimuth=azimuth,
                                elevation=elevation).color.astype(int)
        assert np.abs(a - b).max() <= 2, (azimuth, elevation)
    assert back.stats["drawn"] > 0


def test_stl_torus_loads_smooth_and_renders_like_the_welded_mesh():
    """The sample STL torus: welded to shared vertices, and its picture matches averaging them by hand."""
    import surfcli
    from surfcli.mesh import Mesh, averaged_vertex_normals
    raw = load_mesh(sample("torus.STL"), crease=None)
    mesh = load_mesh(sample("torus.STL"))
    assert raw.n_vertices == 3 * raw.n_faces and mesh.n_vertices < raw.n_vertices / 5
    np.testing.assert_array_equal(mesh.vertices[mesh.faces], raw.vertices[raw.faces])
    # by hand: weld identical positions, then the plain area-weighted average (no edge of the torus is sharp)
    uniq, inverse = np.unique(raw.vertices, axis=0, return_inverse=True)
    welded = Mesh(uniq, inverse.reshape(-1)[raw.faces])
    welded.normals = averaged_vertex_normals(welded.vertices, welded.faces)
    a = surfcli.render_mesh(mesh, size=(96, 72), aa=1).color.astype(int)
    b = surfcli.render_mesh(welded, size=(96, 72), aa=1).color.astype(int)
    faceted = surfcli.render_mesh(raw, size=(96, 72), aa=1).color.astype(int)
    assert np.abs(a - b).max() <= 1
    assert np.abs(a - faceted).max() > 8, "the faceted look is gone"


def test_crease_keeps_colours_and_uv_with_their_vertices(tmp_path):
    """A coloured soup (PLY with per-vertex colours): not welded across different colours, colours kept."""
    v, f = _cube_soup()
    rgb = (np.arange(len(v))[:, None] * [7, 13, 29] % 256).astype(int)
    path = tmp_path / "coloured.ply"
    head = ("ply\nformat ascii 1.0\n"
            f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\n"
            f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
    rows = [f"{x} {y} {z} {r} {g} {b}" for (x, y, z), (r, g, b) in zip(v, rgb)]
    rows += [f"3 {a} {b} {c}" for a, b, c in f]
    path.write_text(head + "\n".join(rows) + "\n")
    mesh = load_mesh(path, up="z")
    assert mesh.n_vertices == len(v)
    np.testing.assert_array_equal(mesh.vertices[mesh.faces], v[f])
    np.testing.assert_array_equal(mesh.colors[mesh.faces][..., :3], rgb[f])
    np.testing.assert_allclose(mesh.normals[mesh.faces], np.repeat(_face_normals(v, f)[:, None], 3, axis=1),
                               atol=1e-6)


def test_crease_angle_is_validated():
    with pytest.raises(MeshLoadError, match="crease"):
        load_mesh(sample("torus.STL"), crease=181.0)


def test_obj_vn_normals_kept():
    path = sample("fandisk.obj")
    mesh = load_mesh(path)
    assert mesh.normals is not None
    vn = np.array([line.split()[1:4] for line in path.read_text().splitlines()
                   if line.startswith("vn ")], dtype=np.float64)
    # the file's normals, Y-up turned to Z-up, appear among ours
    expected = y_to_z(vn / np.linalg.norm(vn, axis=1, keepdims=True))
    assert len(vn) == mesh.n_vertices
    np.testing.assert_allclose(np.sort(mesh.normals, axis=0), np.sort(expected, axis=0), atol=1e-5)


def test_cycloidal_vertex_colours():
    path = sample("cycloidal.ply")
    header, start = ply_header(path)
    assert "format binary_little_endian 1.0" in header
    n = int(next(line.split()[2] for line in header if line.startswith("element vertex")))
    rec = np.frombuffer(path.read_bytes(), offset=start, count=n, dtype=np.dtype(
        [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", "u1"), ("g", "u1"), ("b", "u1"), ("a", "u1")]))
    colors = np.column_stack([rec["r"], rec["g"], rec["b"], rec["a"]])
    points = np.column_stack([rec["x"], rec["y"], rec["z"]])
    mesh = load_mesh(path, up="z", crease=None)         # the file's vertices as they are
    assert mesh.colors is not None and mesh.colors.dtype == np.uint8
    assert mesh.n_vertices == n
    np.testing.assert_array_equal(mesh.colors, colors)
    np.testing.assert_allclose(mesh.vertices, points, rtol=1e-6)
    # with the default crease the gear's sharp edges split vertices: colours travel with them
    split = load_mesh(path, up="z")
    assert split.n_vertices > n and split.normals is not None
    np.testing.assert_array_equal(split.colors[split.faces], colors[mesh.faces])
    np.testing.assert_allclose(split.vertices[split.faces], points[mesh.faces], rtol=1e-6)


def rgba(image) -> np.ndarray:
    """(h, w, 4) uint8 of an imageio picture (RGB gets an opaque alpha)."""
    a = np.asarray(image)
    if a.shape[2] == 3:
        a = np.concatenate([a, np.full(a.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return a


def corner_keys(vertices, faces, uv, digits=6) -> set:
    """Each face as a frozenset of its corners' (position, uv), rounded: compares meshes whose
    vertices were split, welded or renumbered."""
    p = np.round(np.asarray(vertices, dtype=np.float64)[faces], digits)
    t = np.round(np.asarray(uv, dtype=np.float64)[faces], digits)
    return {frozenset((tuple(p[f, k]), tuple(t[f, k])) for k in range(3)) for f in range(len(faces))}


def z_to_y(v) -> np.ndarray:
    """The inverse of y_to_z: (x, y, z) -> (x, z, -y)."""
    v = np.asarray(v, dtype=np.float64)
    return np.column_stack([v[:, 0], v[:, 2], -v[:, 1]])


def test_capsule_uv_and_texture():
    import imageio.v3 as iio
    import trimesh

    path = sample("capsule.obj")
    mesh = load_mesh(path)
    assert mesh.uv is not None and mesh.uv.shape == (mesh.n_vertices, 2)
    assert mesh.uv.dtype == np.float32
    assert (mesh.uv >= -1e-6).all() and (mesh.uv <= 1 + 1e-6).all()
    assert len(mesh.materials) == 1
    material = mesh.materials[0]
    assert material.name == "material0"
    assert material.color.tolist() == [1.0, 1.0, 1.0, 1.0]
    assert material.texture.image.shape == (1024, 2048, 4)
    np.testing.assert_array_equal(material.texture.image, rgba(iio.imread(path.parent / "capsule0.jpg")))
    assert material.texture.source == str(path.parent / "capsule0.jpg")
    assert mesh.face_material.dtype == np.int32 and mesh.face_material.shape == (mesh.n_faces,)
    assert (mesh.face_material == 0).all()
    assert "texture_warnings" not in mesh.extras
    # the crease normals split vertices, and slivers at the poles are dropped: every face that is
    # left still has, corner by corner, the position and texture coordinates the file gives it
    geom = trimesh.load(str(path), process=False)
    theirs = corner_keys(geom.vertices, geom.faces, geom.visual.uv)
    ours = corner_keys(z_to_y(mesh.vertices), mesh.faces, mesh.uv)
    assert mesh.n_faces > 0.95 * len(geom.faces)
    assert ours <= theirs


def test_fuze_texture_with_space_in_name():
    import imageio.v3 as iio

    path = sample("fuze.obj")
    mesh = load_mesh(path)
    assert mesh.uv is not None
    (material,) = mesh.materials
    assert material.name == "a-super-duper-material"
    np.testing.assert_array_equal(material.texture.image, rgba(iio.imread(path.parent / "fuze uv.jpg")))
    assert material.texture.image.shape == (1024, 1024, 4)


def test_duck_uv_and_texture():
    import trimesh

    path = sample("Duck.glb")
    scene = trimesh.load(str(path), process=False)
    geom = next(iter(scene.geometry.values()))
    mesh = load_mesh(path)
    np.testing.assert_allclose(mesh.uv, geom.visual.uv, atol=1e-6)
    (material,) = mesh.materials
    pil = geom.visual.material.baseColorTexture
    assert material.texture.image.shape == (pil.size[1], pil.size[0], 4) == (512, 512, 4)
    np.testing.assert_array_equal(material.texture.image, np.asarray(pil.convert("RGBA")))
    assert material.texture.source == "embedded"
    assert material.color.tolist() == [1.0, 1.0, 1.0, 1.0]          # no baseColorFactor: glTF's default
    assert material.name == "blinn3-fx"
    assert (mesh.face_material == 0).all()


# ---------------------------------------------------------------------------
# materials and textures of generated files

QUADS = """v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
v 2 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.5
"""


def png(path, rgb, size):
    from PIL import Image

    Image.new("RGB", size, rgb).save(path)
    return path


def two_material_obj(folder, mtl_extra_a="", map_a="red.png", map_b="blue.png", uv=True) -> Path:
    """Quad A over x in 0..1, quad B over x in 1..2 (after A in the file), each with its own texture."""
    png(folder / "red.png", (255, 0, 0), (8, 4))
    png(folder / "blue.png", (0, 0, 255), (2, 6))
    (folder / "two.mtl").write_text(
        "newmtl A\nKd 1 0.5 0.25\nd 0.5\n" + mtl_extra_a + (f"map_Kd {map_a}\n" if map_a else "")
        + "newmtl B\nKd 0 1 0\n" + (f"map_Kd {map_b}\n" if map_b else ""))
    faces = ("usemtl A\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\nusemtl B\nf 2/1 5/2 6/3\nf 2/5 6/3 3/4\n" if uv else
             "usemtl A\nf 1 2 3\nf 1 3 4\nusemtl B\nf 2 5 6\nf 2 6 3\n")
    path = folder / "two.obj"
    path.write_text("mtllib two.mtl\n" + QUADS + faces)
    return path


def material_of_faces(mesh) -> list:
    """The material name of each face, from where the face lies (A: x < 1, B: x > 1)."""
    cx = mesh.vertices[mesh.faces][:, :, 0].mean(axis=1)
    return ["A" if x < 1 else "B" for x in cx]


def test_an_obj_with_two_materials_keeps_both_textures(tmp_path):
    path = two_material_obj(tmp_path)
    mesh = load_mesh(path, up="z")            # the file's own axes
    assert mesh.n_faces == 4
    assert sorted(m.name for m in mesh.materials) == ["A", "B"]
    by_name = {m.name: m for m in mesh.materials}
    assert [mesh.materials[k].name for k in mesh.face_material] == material_of_faces(mesh)
    a, b = by_name["A"], by_name["B"]
    assert a.texture.image.shape == (4, 8, 4) and (a.texture.image == [255, 0, 0, 255]).all()
    assert b.texture.image.shape == (6, 2, 4) and (b.texture.image == [0, 0, 255, 255]).all()
    assert a.color.tolist() == [1.0, 0.5, 0.25, 0.5]          # Kd, and d as alpha
    assert b.color.tolist() == [0.0, 1.0, 0.0, 1.0]
    assert a.texture.source == str(tmp_path / "red.png")
    # texture coordinates per corner as the file gives them (the last face's corner 2/5 has its own)
    expected = {
        frozenset({((0, 0, 0), (0, 0)), ((1, 0, 0), (1, 0)), ((1, 1, 0), (1, 1))}),
        frozenset({((0, 0, 0), (0, 0)), ((1, 1, 0), (1, 1)), ((0, 1, 0), (0, 1))}),
        frozenset({((1, 0, 0), (0, 0)), ((2, 0, 0), (1, 0)), ((2, 1, 0), (1, 1))}),
        frozenset({((1, 0, 0), (0.5, 0.5)), ((2, 1, 0), (1, 1)), ((1, 1, 0), (0, 1))}),
    }
    assert corner_keys(mesh.vertices, mesh.faces, mesh.uv) == expected
    assert "texture_warnings" not in mesh.extras


def test_texture_options_in_map_kd_are_skipped(tmp_path):
    path = two_material_obj(tmp_path, map_a="-s 1 1 1 -clamp on -o 0 0 red.png")
    mesh = load_mesh(path)
    a = next(m for m in mesh.materials if m.name == "A")
    assert a.texture is not None and a.texture.image.shape == (4, 8, 4)


def test_a_missing_texture_is_a_warning_and_the_material_colour(tmp_path):
    path = two_material_obj(tmp_path, map_a="nothere.png")
    mesh = load_mesh(path)
    assert mesh.extras["texture_warnings"] == [
        f"{path}: texture nothere.png is missing; drawing the material's colour"]
    a = next(m for m in mesh.materials if m.name == "A")
    b = next(m for m in mesh.materials if m.name == "B")
    assert a.texture is None and a.color.tolist() == [1.0, 0.5, 0.25, 0.5]
    assert b.texture is not None                                # the other part keeps its own
    assert mesh.uv is not None and mesh.n_faces == 4


def test_an_unreadable_texture_is_a_warning(tmp_path):
    path = two_material_obj(tmp_path)
    (tmp_path / "red.png").write_bytes(b"this is not a PNG")
    mesh = load_mesh(path)
    (warning,) = mesh.extras["texture_warnings"]
    assert warning.startswith(f"{path}: texture red.png cannot be read as an image (")
    assert warning.endswith("; drawing the material's colour") and "\n" not in warning
    assert next(m for m in mesh.materials if m.name == "A").texture is None


def test_a_texture_over_the_budget_is_refused_with_a_warning(tmp_path):
    path = two_material_obj(tmp_path)
    png(tmp_path / "blue.png", (0, 0, 255), (600, 400))
    mesh = load_mesh(path, max_texture_bytes=1 << 20)
    (warning,) = mesh.extras["texture_warnings"]
    assert warning.startswith(f"{path}: texture blue.png is 600x400 pixels, which needs about ")
    assert "over the memory budget of 1.0 MiB" in warning and "--max-memory" in warning
    assert next(m for m in mesh.materials if m.name == "B").texture is None
    assert next(m for m in mesh.materials if m.name == "A").texture is not None
    assert load_mesh(path, max_texture_bytes=16 << 20).materials[0].texture is not None


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_texture_that_is_a_fifo_is_not_opened(tmp_path):
    path = two_material_obj(tmp_path, map_a="pipe.png")
    os.mkfifo(tmp_path / "pipe.png")
    mesh = load_mesh(path)
    assert mesh.extras["texture_warnings"] == [
        f"{path}: texture pipe.png is not a regular file; drawing the material's colour"]


def test_textures_off_reads_no_image(tmp_path):
    path = two_material_obj(tmp_path, map_b="nothere.png")
    mesh = load_mesh(path, textures=False)
    assert all(m.texture is None for m in mesh.materials) and len(mesh.materials) == 2
    assert "texture_warnings" not in mesh.extras


def test_material_colours_without_textures(tmp_path):
    path = two_material_obj(tmp_path, map_a=None, map_b=None, uv=False)
    mesh = load_mesh(path)
    assert mesh.uv is None
    colours = {m.name: m.color.tolist() for m in mesh.materials}
    assert colours == {"A": [1.0, 0.5, 0.25, 0.5], "B": [0.0, 1.0, 0.0, 1.0]}
    assert [mesh.materials[k].name for k in mesh.face_material] == material_of_faces(mesh)


def test_a_texture_without_texture_coordinates_is_not_read(tmp_path):
    path = two_material_obj(tmp_path, uv=False)
    mesh = load_mesh(path)
    assert mesh.uv is None and all(m.texture is None for m in mesh.materials)
    assert sorted(mesh.extras["texture_warnings"]) == sorted(
        f"{path}: texture {name} is not used: the faces of its material have no texture coordinates"
        for name in ("red.png", "blue.png"))


def test_files_without_materials_keep_no_materials(tmp_path):
    (tmp_path / "plain.obj").write_text(QUADS + "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    (tmp_path / "plain.mtl").write_text("newmtl A\nKa 0.2 0.2 0.2\nNs 10\n")      # no colour, no texture
    (tmp_path / "dull.obj").write_text("mtllib plain.mtl\n" + QUADS + "usemtl A\nf 1 2 3\nf 1 3 4\n")
    for name in ("plain.obj", "dull.obj"):
        mesh = load_mesh(tmp_path / name)
        assert mesh.materials == () and mesh.face_material is None
        assert "texture_warnings" not in mesh.extras
    for name in ("bunny.ply", "torus.STL", "fandisk.obj", "cycloidal.ply"):
        mesh = load_mesh(sample(name))
        assert mesh.materials == () and mesh.face_material is None


def test_a_missing_material_library_is_a_warning(tmp_path):
    path = tmp_path / "lost.obj"
    path.write_text("mtllib lost.mtl\n" + QUADS + "usemtl A\nf 1/1 2/2 3/3\n")
    mesh = load_mesh(path)
    assert mesh.extras["texture_warnings"] == [
        f"{path}: material library lost.mtl is missing; drawing it without its materials"]
    assert mesh.materials == ()


def gltf_with_textures(folder, images: list, factors: list) -> Path:
    """A .gltf of len(images) triangles side by side, each a primitive with its own material whose
    baseColorTexture is the file images[k] (None: no texture) and baseColorFactor factors[k]."""
    import base64
    import json

    k = len(images)
    positions = np.array([[2 * i, 0, 0, 2 * i + 1, 0, 0, 2 * i, 1, 0] for i in range(k)], dtype=np.float32)
    uvs = np.array([[0, 1, 1, 1, 0, 0]] * k, dtype=np.float32)           # glTF's v runs downwards
    indices = np.array([0, 1, 2], dtype=np.uint16).tobytes() + b"\0\0"
    blob = indices + positions.tobytes() + uvs.tobytes()
    views = [{"buffer": 0, "byteOffset": 0, "byteLength": 6}]
    accessors = [{"bufferView": 0, "componentType": 5123, "count": 3, "type": "SCALAR"}]
    for i in range(k):
        views.append({"buffer": 0, "byteOffset": 8 + 36 * i, "byteLength": 36})
        accessors.append({"bufferView": len(views) - 1, "componentType": 5126, "count": 3, "type": "VEC3",
                          "min": positions[i].reshape(3, 3).min(0).tolist(),
                          "max": positions[i].reshape(3, 3).max(0).tolist()})
    for i in range(k):
        views.append({"buffer": 0, "byteOffset": 8 + 36 * k + 24 * i, "byteLength": 24})
        accessors.append({"bufferView": len(views) - 1, "componentType": 5126, "count": 3, "type": "VEC2"})
    materials, textures, gl_images, primitives = [], [], [], []
    for i, (image, factor) in enumerate(zip(images, factors)):
        pbr = {"baseColorFactor": factor}
        if image is not None:
            gl_images.append({"uri": image})
            textures.append({"source": len(gl_images) - 1})
            pbr["baseColorTexture"] = {"index": len(textures) - 1}
        materials.append({"name": f"m{i}", "pbrMetallicRoughness": pbr})
        primitives.append({"attributes": {"POSITION": 1 + i, "TEXCOORD_0": 1 + k + i}, "indices": 0,
                           "material": i})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": primitives}], "materials": materials, "accessors": accessors,
           "bufferViews": views, "buffers": [{"byteLength": len(blob),
                                              "uri": "data:application/octet-stream;base64,"
                                                     + base64.b64encode(blob).decode()}]}
    if textures:
        doc["textures"], doc["images"] = textures, gl_images
    path = folder / "scene.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_a_gltf_with_two_textured_materials(tmp_path):
    png(tmp_path / "red.png", (255, 0, 0), (8, 4))
    png(tmp_path / "blue.png", (0, 0, 255), (2, 6))
    path = gltf_with_textures(tmp_path, ["red.png", "blue.png"], [[1, 1, 1, 1], [0.2, 0.4, 0.6, 0.8]])
    mesh = load_mesh(path, up="z")
    assert mesh.n_faces == 2 and len(mesh.materials) == 2
    cx = mesh.vertices[mesh.faces][:, :, 0].mean(axis=1)
    names = [mesh.materials[k].name for k in mesh.face_material]
    assert names == ["m0" if x < 1.5 else "m1" for x in cx]
    by_name = {m.name: m for m in mesh.materials}
    assert by_name["m0"].texture.image.shape == (4, 8, 4)
    assert by_name["m1"].texture.image.shape == (6, 2, 4) and (by_name["m1"].texture.image[..., 2] == 255).all()
    assert by_name["m1"].texture.source == str(tmp_path / "blue.png")
    np.testing.assert_allclose(by_name["m1"].color, [0.2, 0.4, 0.6, 0.8], atol=0.5 / 255)
    # trimesh turns glTF's downward v into OBJ's upward t: the corner at glTF uv (0, 0) reads (0, 1)
    top = mesh.faces[0][np.argmax(mesh.vertices[mesh.faces[0], 1])]
    assert mesh.uv[top].tolist() == [0.0, 1.0]
    assert "texture_warnings" not in mesh.extras


def test_a_gltf_with_a_missing_texture_warns(tmp_path):
    png(tmp_path / "red.png", (255, 0, 0), (8, 4))
    path = gltf_with_textures(tmp_path, ["red.png", "gone.png"], [[1, 1, 1, 1], [0.2, 0.4, 0.6, 1.0]])
    mesh = load_mesh(path)
    assert mesh.extras["texture_warnings"] == [
        f"{path}: texture gone.png is missing; drawing the material's colour"]
    by_name = {m.name: m for m in mesh.materials}
    assert by_name["m0"].texture is not None and by_name["m1"].texture is None
    np.testing.assert_allclose(by_name["m1"].color, [0.2, 0.4, 0.6, 1.0], atol=0.5 / 255)


def test_busted_stl_renders_what_is_valid():
    path = sample("busted.STL")
    mesh = load_mesh(path)
    count = struct.unpack("<I", path.read_bytes()[80:84])[0]
    assert mesh.n_faces == count
    assert np.isfinite(mesh.face_normals()).all()
    assert (np.linalg.norm(mesh.face_normals(), axis=1) > 0.99).all()


# ---------------------------------------------------------------------------
# up axis and winding

def test_default_up():
    assert default_up("a.glb") == "y" and default_up("a.GLTF") == "y" and default_up("x/a.obj") == "y"
    assert default_up("a.ply") == "y" and default_up("a.PLY") == "y"
    for name in ("a.stl", "a.STL", "a.off", "a.tri"):
        assert default_up(name) == "z"


def test_up_rotation_keeps_winding():
    path = sample("torus.STL")
    as_z = load_mesh(path, up="z")
    as_y = load_mesh(path, up="y")
    np.testing.assert_array_equal(as_y.faces, as_z.faces)
    np.testing.assert_allclose(as_y.vertices, y_to_z(as_z.vertices), atol=1e-12)
    # face normals rotate exactly as the vertices do (no mirror)
    np.testing.assert_allclose(as_y.face_normals(), y_to_z(as_z.face_normals()), atol=1e-9)
    # the closed torus keeps its outer side: positive signed volume both ways
    assert signed_volume(as_z.vertices, as_z.faces) > 0
    assert signed_volume(as_y.vertices, as_y.faces) == pytest.approx(
        signed_volume(as_z.vertices, as_z.faces), rel=1e-9)


def test_up_rotation_applies_to_file_normals():
    path = sample("suzanne.ply")
    as_z = load_mesh(path, up="z")
    as_y = load_mesh(path, up="y")
    np.testing.assert_allclose(as_y.normals, y_to_z(as_z.normals), atol=1e-6)


def test_bad_up_value(tmp_path):
    with pytest.raises(MeshLoadError, match="up axis"):
        load_mesh(sample("torus.STL"), up="x")


def test_mirrored_scene_node_keeps_outer_side(tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    _ = box.vertex_normals          # so the exported file carries normals
    assert box.volume > 0
    mirror = np.diag([-2.0, 1.0, 1.0, 1.0])
    mirror[:3, 3] = (5.0, 0.0, 0.0)
    scene = trimesh.Scene()
    scene.add_geometry(box, node_name="mirrored", transform=mirror)
    scene.add_geometry(box.copy(), node_name="plain", transform=np.eye(4))
    path = tmp_path / "boxes.glb"
    path.write_bytes(scene.export(file_type="glb"))

    mesh = load_mesh(path, up="z")
    assert mesh.n_faces == 24
    assert mesh.normals is not None
    centres = {"mirrored": np.array([5.0, 0, 0]), "plain": np.zeros(3)}
    fn = mesh.face_normals()
    tri = mesh.vertices[mesh.faces]
    for centre in centres.values():
        near = np.linalg.norm(tri.mean(axis=1) - centre, axis=1) < 2.5
        assert near.sum() == 12
        outward = np.einsum("ij,ij->i", fn[near], tri[near].mean(axis=1) - centre)
        assert (outward > 0).all()
        used = np.unique(mesh.faces[near])
        nrm_out = np.einsum("ij,ij->i", mesh.normals[used], mesh.vertices[used] - centre)
        assert (nrm_out > 0).all()
    # the mirrored copy was scaled by 2 along x
    xs = tri[..., 0]
    assert xs.max() == pytest.approx(6.0) and xs.min() == pytest.approx(-0.5)


def test_sheared_scene_node_normals_stay_perpendicular(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    box.unmerge_vertices()            # each vertex in one face: its normal is the face's
    flat = np.repeat(box.face_normals, 3, axis=0)[np.argsort(box.faces.ravel())]
    box.vertex_normals = flat
    shear = np.eye(4)
    shear[:3, :3] = [[1.0, 0.7, 0.0], [0.0, 1.0, 0.0], [0.3, 0.0, 2.0]]
    scene = trimesh.Scene()
    scene.add_geometry(box, node_name="sheared", transform=shear)
    path = tmp_path / "sheared.glb"
    path.write_bytes(scene.export(file_type="glb"))

    mesh = load_mesh(path, up="z")
    assert mesh.normals is not None and mesh.n_faces == 12
    fn = mesh.face_normals()
    for corner in range(3):
        np.testing.assert_allclose(mesh.normals[mesh.faces[:, corner]], fn, atol=1e-5)


def test_gltf_with_separate_buffer(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    files = trimesh.Scene(box).export(file_type="gltf")
    for fname, data in files.items():
        (tmp_path / fname).write_bytes(data)
    mesh = load_mesh(tmp_path / "model.gltf")
    assert mesh.n_faces == 12
    np.testing.assert_allclose(mesh.bounds(), [[-0.5] * 3, [0.5] * 3])


def test_ascii_stl_and_off(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    (tmp_path / "box.stl").write_bytes(trimesh.exchange.stl.export_stl_ascii(box).encode())
    mesh = load_mesh(tmp_path / "box.stl")
    assert mesh.n_faces == 12
    assert signed_volume(mesh.vertices, mesh.faces) == pytest.approx(1.0)

    (tmp_path / "quad.off").write_text("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    quad = load_mesh(tmp_path / "quad.off")
    assert quad.n_faces == 2
    assert (quad.face_normals()[:, 2] > 0.99).all()      # counter-clockwise seen from +z


def test_face_colours_become_vertex_colours(tmp_path):
    path = tmp_path / "fc.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2 255 0 0\n3 1 3 2 0 0 255\n")
    mesh = load_mesh(path)
    assert mesh.colors is not None
    np.testing.assert_array_equal(mesh.colors[0], [255, 0, 0, 255])     # only in the red face
    np.testing.assert_array_equal(mesh.colors[3], [0, 0, 255, 255])     # only in the blue face
    np.testing.assert_array_equal(mesh.colors[1], [128, 0, 128, 255])   # shared: the mean


# ---------------------------------------------------------------------------
# cleaning

PLY_HEAD = ("ply\nformat ascii 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n"
            "property float z\nelement face {nf}\nproperty list uchar int vertex_indices\nend_header\n")


def test_bad_faces_dropped_ply(tmp_path):
    verts = ["0 0 0", "1 0 0", "0 1 0", "nan 0 0", "2 0 0", "1 1 0"]
    faces = ["3 0 1 2",      # good
             "3 0 1 9",      # out of range
             "3 0 -1 2",     # negative
             "3 0 1 3",      # NaN vertex
             "3 0 0 2",      # repeated corner
             "3 0 1 4",      # collinear
             "3 1 5 2"]      # good
    path = tmp_path / "bad.ply"
    path.write_text(PLY_HEAD.format(nv=len(verts), nf=len(faces)) + "\n".join(verts + faces) + "\n")
    mesh = load_mesh(path, up="z")
    assert mesh.n_faces == 2
    assert mesh.extras["dropped_faces"] == 5
    assert np.isfinite(mesh.vertices).all()
    got = mesh.vertices[mesh.faces]
    np.testing.assert_allclose(got[0], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(got[1], [[1, 0, 0], [1, 1, 0], [0, 1, 0]])


def test_bad_faces_dropped_obj(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 0\n"
                    "f 1 2 3\nf 1 2 9\nf 1 2 4\n")
    mesh = load_mesh(path, up="z")
    assert mesh.n_faces == 1
    np.testing.assert_allclose(mesh.vertices[mesh.faces[0]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_zero_file_normals_are_filled(tmp_path):
    path = tmp_path / "n.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\nelement face 2\n"
        "property list uchar int vertex_indices\nend_header\n"
        "0 0 0 0 0 2\n1 0 0 0 0 0\n0 1 0 0 1 1\n1 1 0 0 0 1\n3 0 1 2\n3 1 3 2\n")
    mesh = load_mesh(path, up="z")
    expected = np.array([[0, 0, 1], [0, 0, 1], [0, 2 ** -0.5, 2 ** -0.5], [0, 0, 1]])
    np.testing.assert_allclose(mesh.normals, expected, atol=1e-6)   # renormalised; zero row filled


def test_all_faces_bad_is_an_error(tmp_path):
    path = tmp_path / "allbad.ply"
    path.write_text(PLY_HEAD.format(nv=3, nf=2) + "0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n3 0 1 5\n")
    with pytest.raises(MeshLoadError, match="no triangles"):
        load_mesh(path)


# ---------------------------------------------------------------------------
# .tri

TRI_1 = """# a square, 1-based
4
1 0 0 0
2 1 0 0

3 1 1 0   # trailing comment
4 0 1 0
2
1 1 2 3
2 1 3 4
"""

TRI_0 = """4
0 0 0 0
1 1 0 0
2 1 1 0
3 0 1 0
2
0 0 1 2
1 0 2 3
"""


def test_tri_one_and_zero_based(tmp_path):
    (tmp_path / "one.tri").write_text(TRI_1)
    (tmp_path / "zero.tri").write_text(TRI_0)
    one = load_mesh(tmp_path / "one.tri")
    zero = load_mesh(tmp_path / "zero.tri")
    expected_v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    for mesh in (one, zero):
        np.testing.assert_array_equal(mesh.vertices, expected_v)
        np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3]])
        assert mesh.extras["up"] == "z"
        assert (mesh.face_normals()[:, 2] > 0.99).all()


def test_tri_out_of_range_face_dropped(tmp_path):
    path = tmp_path / "oob.tri"
    path.write_text("3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4\n1 1 2 3\n2 1 2 4\n3 0 1 2\n"
                    "4 1 2 99999999999999999999999\n")
    mesh = load_mesh(path)
    assert mesh.n_faces == 1 and mesh.extras["dropped_faces"] == 3


def test_tri_slow_path_matches_bulk(tmp_path, monkeypatch):
    (tmp_path / "one.tri").write_text(TRI_1)
    fast = load_mesh(tmp_path / "one.tri")
    monkeypatch.setattr(meshfile, "_bulk_numbers", lambda *args: None)   # force row-by-row parsing
    slow = load_mesh(tmp_path / "one.tri")
    np.testing.assert_array_equal(fast.vertices, slow.vertices)
    np.testing.assert_array_equal(fast.faces, slow.faces)


@pytest.mark.parametrize("text,line", [
    ("x\n", 1),                                              # no vertex count
    ("3\n1 0 0 0\n2 1 0\n3 0 1 0\n1\n1 1 2 3\n", 3),          # 3 columns
    ("3\n1 0 0 0\n2 1 zero 0\n3 0 1 0\n1\n1 1 2 3\n", 3),     # not a number
    ("3\n1 0 0 0\n3 1 0 0\n4 0 1 0\n1\n1 1 2 3\n", 3),        # numbering skips
    ("3\n2 0 0 0\n3 1 0 0\n4 0 1 0\n1\n1 1 2 3\n", 2),        # numbering starts at 2
    ("3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n1\n1 1 2.5 3\n", 6),      # fractional index
    ("3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n2\n1 1 2 3\n", 6),        # file ends early
    ("3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n1\n1 1 2 3\n7\n", 7),     # trailing content
    ("# only\n# comments\n", 2),                             # no count at all
])
def test_tri_bad_content_names_line(tmp_path, text, line):
    path = tmp_path / "bad.tri"
    path.write_text(text)
    with pytest.raises(MeshLoadError) as err:
        load_mesh(path)
    msg = str(err.value)
    assert str(path) in msg and f"line {line}:" in msg and "\n" not in msg


# ---------------------------------------------------------------------------
# broken files

def _broken_files(tmp_path: Path):
    """(path, text expected in the message) for every broken-file category."""
    rnd = np.random.default_rng(7).bytes(4096)
    cases = []

    def make(name, data):
        p = tmp_path / name
        p.write_bytes(data)
        return p

    for ext in SUPPORTED:
        cases.append((make(f"empty{ext}", b""), "empty"))
        cases.append((make(f"random{ext}", rnd), ""))
        cases.append((make(f"text{ext}", b"hello\nthis is not a mesh\n" * 5), ""))
    cases.append((tmp_path / "missing.obj", "no such file"))
    (tmp_path / "folder.ply").mkdir()
    cases.append((tmp_path / "folder.ply", "directory"))
    cases.append((make("mesh.xyz", b"0 0 0\n"), ".obj"))                 # lists supported
    cases.append((make("noext", b"0 0 0\n"), "supported"))
    cases.append((make("billion.ply", (
        "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n").encode()), "1000000000"))
    cases.append((make("billion_bin.ply", (
        "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
        "property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
        "end_header\n").encode() + bytes(64)), "1000000000"))
    cases.append((make("points.ply", (PLY_HEAD.replace("element face {nf}\nproperty list uchar int vertex_indices\n", "")
                                      .format(nv=3) + "0 0 0\n1 0 0\n0 1 0\n").encode()), "no triangles"))
    for name in ("bunny.ply", "cycloidal.ply", "torus.STL", "Duck.glb", "suzanne.ply"):
        src = MESHES / name
        if src.exists():
            data = src.read_bytes()
            cases.append((make(f"half_{name}", data[: len(data) // 2]), ""))
            cases.append((make(f"head_{name}", data[:200]), ""))
    return cases


def test_every_broken_file_gives_mesh_load_error(tmp_path):
    cases = _broken_files(tmp_path)
    before = sorted(os.listdir(tmp_path))
    for path, needle in cases:
        t0 = time.perf_counter()
        with pytest.raises(MeshLoadError) as err:
            load_mesh(path)
        msg = str(err.value)
        assert msg.startswith(str(path) + ":"), msg
        assert "\n" not in msg and len(msg) < 400, msg
        assert needle in msg, msg
        assert time.perf_counter() - t0 < 5, f"{path} took too long"
    assert sorted(os.listdir(tmp_path)) == before        # nothing created or removed


def test_billion_vertex_header_fails_fast(tmp_path):
    path = tmp_path / "big.ply"
    path.write_text("ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n"
                    "property double x\nproperty double y\nproperty double z\n"
                    "element face 2000000000\nproperty list uchar int vertex_indices\nend_header\n")
    t0 = time.perf_counter()
    with pytest.raises(MeshLoadError, match="truncated"):
        load_mesh(path)
    assert time.perf_counter() - t0 < 0.5


def test_unreadable_file(tmp_path, monkeypatch):
    path = tmp_path / "secret.stl"
    path.write_bytes(sample("torus.STL").read_bytes())
    if os.geteuid() != 0:
        path.chmod(0)
    else:   # root reads anything: simulate the permission error
        def deny(*args, **kwargs):
            raise PermissionError(13, "Permission denied")
        monkeypatch.setattr(meshfile, "open", deny, raising=False)
    try:
        with pytest.raises(MeshLoadError, match="permission denied") as err:
            load_mesh(path)
        assert str(err.value).startswith(str(path))
    finally:
        path.chmod(0o644)


def test_unsupported_extension_with_unknown_contents(tmp_path):
    """An extension surfcli does not read is refused once the contents show no format it knows
    (a 3MF file is a zip archive); a missing file says so."""
    path = tmp_path / "model.3mf"
    path.write_bytes(b"PK\x03\x04" + bytes(200))
    with pytest.raises(MeshLoadError, match=r"\.3mf.*contents.*supported: .*\.obj"):
        load_mesh(path)
    with pytest.raises(MeshLoadError, match="no such file"):
        load_mesh(tmp_path / "missing.3mf")


SNIFFED = [("bunny.ply", "bunny.stl", "PLY", "STL"), ("torus.STL", "torus.obj", "STL", "OBJ"),
           ("fandisk.obj", "fandisk.stl", "OBJ", "STL"), ("Duck.glb", "duck.ply", "GLB", "PLY"),
           ("suzanne.ply", "suzanne.off", "PLY", "OFF"), ("bunny.ply", "bunny.dat", "PLY", None)]


@pytest.mark.parametrize("source,name,actual,claimed", SNIFFED)
def test_mesh_files_are_recognised_by_their_contents(tmp_path, source, name, actual, claimed):
    """A PLY named .stl used to fail with 'header announces 1886351984 triangles': the contents
    decide, with a warning saying what the file looks like; the mesh is the one its real name gives."""
    from surfcli.notices import SurfcliWarning
    path = tmp_path / name
    path.write_bytes(sample(source).read_bytes())
    with pytest.warns(SurfcliWarning) as record:
        mesh = load_mesh(path)
    message = str(record[0].message)
    assert f"looks like {actual}" in message and (claimed is None or f"not {claimed}" in message)
    reference = load_mesh(sample(source))
    assert mesh.n_faces == reference.n_faces
    np.testing.assert_allclose(mesh.vertices, reference.vertices)


def test_sniffing_stays_quiet_for_right_names_and_unknown_bytes(tmp_path):
    import warnings
    from surfcli.sources.meshfile import sniff_format
    for source, ext in (("bunny.ply", ".ply"), ("torus.STL", ".stl"), ("fandisk.obj", ".obj"),
                        ("Duck.glb", ".glb"), ("busted.STL", ".stl")):
        data = sample(source).read_bytes()
        assert sniff_format(data[:1 << 16], len(data)) == ext
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                load_mesh(sample(source))
            except MeshLoadError:
                assert source == "busted.STL"
    assert sniff_format(bytes(range(256)) * 4, 1024) is None
    assert sniff_format(b"4\n1 0 0 0\n2 1 0 0\n", 20) == ".tri"
    assert sniff_format(b"OFF\n3 1 0\n", 11) == ".off"
    assert sniff_format(b"solid x\n facet normal 0 0 1\n", 29) == ".stl"
    assert sniff_format(b'{"asset": {"version": "2.0"}}', 29) == ".gltf"


def test_trimesh_not_imported_by_module_import():
    code = ("import sys, surfcli.sources.meshfile, surfcli.output; "
            "assert 'trimesh' not in sys.modules; assert 'imageio' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[1])


def test_crease_is_deterministic_and_handles_a_huge_fan():
    """A disc of 100,000 triangles around one centre (a valence no real mesh has): one centre vertex,
    one normal; and the result never depends on the weld hash's random salt."""
    from surfcli.mesh import crease_normals
    k = 100_000
    angle = np.linspace(0, 2 * np.pi, k, endpoint=False)
    rim = np.c_[np.cos(angle), np.sin(angle), np.zeros(k)]
    soup = np.concatenate([np.zeros((k, 3)), rim, np.roll(rim, -1, axis=0)], axis=1).reshape(-1, 3)
    faces = np.arange(3 * k).reshape(-1, 3)
    runs = [crease_normals(soup, faces, 60.0) for _ in range(2)]
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    source, new_faces, normals = runs[0]
    assert len(source) == k + 1
    assert (np.unique(new_faces[:, 0]) == [0]).all(), "the centre is welded into the first output vertex"
    np.testing.assert_allclose(normals, np.tile((0, 0, 1), (k + 1, 1)), atol=1e-6)


def test_files_outside_the_mesh_folder_are_not_read(tmp_path):
    inside = tmp_path / "model"
    inside.mkdir()
    png(tmp_path / "secret.png", (9, 9, 9), (4, 4))
    (tmp_path / "secret.mtl").write_text("newmtl A\nKd 1 0 0\n")
    path = two_material_obj(inside, map_a="../secret.png")
    mesh = load_mesh(path)
    assert mesh.extras["texture_warnings"] == [
        f"{path}: texture ../secret.png is outside the mesh file's folder; drawing the material's colour"]
    assert next(m for m in mesh.materials if m.name == "A").texture is None
    os.symlink(tmp_path / "secret.png", inside / "link.png")
    mesh = load_mesh(two_material_obj(inside, map_a="link.png"))
    assert "outside the mesh file's folder" in mesh.extras["texture_warnings"][0]
    lost = inside / "lost.obj"
    lost.write_text("mtllib ../secret.mtl\n" + QUADS + "usemtl A\nf 1/1 2/2 3/3\n")
    mesh = load_mesh(lost)
    assert mesh.materials == ()
    assert mesh.extras["texture_warnings"] == [
        f"{lost}: material library ../secret.mtl is outside the mesh file's folder; drawing it without its "
        "materials"]
    # a copy of the library inside, next to the file, is what a path from another machine finds
    (inside / "secret.mtl").write_text("newmtl A\nKd 0 0 1\n")
    abs_path = inside / "abs.obj"
    abs_path.write_text("mtllib C:\\Users\\someone\\secret.mtl\n" + QUADS + "usemtl A\nf 1/1 2/2 3/3\n")
    mesh = load_mesh(abs_path)
    assert [m.color.tolist() for m in mesh.materials] == [[0.0, 0.0, 1.0, 1.0]]


def test_a_ply_texture_file_comment(tmp_path, capfd):
    rows = ["0 0 0 0 0", "1 0 0 1 0", "1 1 0 1 1", "0 1 0 0 1"]
    header = ["ply", "format ascii 1.0", "comment TextureFile my tex.png", "element vertex 4",
              "property float x", "property float y", "property float z", "property float s", "property float t",
              "element face 2", "property list uchar int vertex_indices", "end_header"]
    path = tmp_path / "textured.ply"
    path.write_text("\n".join(header + rows + ["3 0 1 2", "3 0 2 3"]) + "\n")
    mesh = load_mesh(path)
    assert mesh.extras["texture_warnings"] == [
        f"{path}: texture my tex.png is missing; drawing the material's colour"]
    assert [m.texture for m in mesh.materials] == [None]
    png(tmp_path / "my tex.png", (0, 255, 0), (3, 5))
    capfd.readouterr()
    mesh = load_mesh(path)
    (material,) = mesh.materials
    assert material.texture.image.shape == (5, 3, 4) and (material.texture.image[..., 1] == 255).all()
    assert (mesh.face_material == 0).all() and "texture_warnings" not in mesh.extras
    np.testing.assert_array_equal(mesh.uv[mesh.faces[0]], [[0, 0], [1, 0], [1, 1]])
    assert capfd.readouterr().err == ""


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_named_files_that_are_fifos_are_never_opened(tmp_path):
    # opening a FIFO for reading would wait for a writer forever
    os.mkfifo(tmp_path / "pipe.mtl")
    path = tmp_path / "piped.obj"
    path.write_text("mtllib pipe.mtl\n" + QUADS + "usemtl A\nf 1/1 2/2 3/3\n")
    mesh = load_mesh(path)
    assert mesh.extras["texture_warnings"] == [
        f"{path}: material library pipe.mtl is not a regular file; drawing it without its materials"]
    os.mkfifo(tmp_path / "pipe.bin")
    gltf = gltf_with_textures(tmp_path, [None], [[1, 1, 1, 1]])
    import json
    doc = json.loads(gltf.read_text())
    doc["buffers"][0]["uri"] = "pipe.bin"
    gltf.write_text(json.dumps(doc))
    with pytest.raises(MeshLoadError, match="scene.gltf"):
        load_mesh(gltf)
