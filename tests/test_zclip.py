"""surfcli.zclip: exact clipping of meshes and lines at z planes; the default z framing (bulk_range)."""

import numpy as np
import pytest

from surfcli.mesh import Mesh
from surfcli.texture import Material
from surfcli.zclip import bulk_range, clip_segments_z, clip_z

R = 2.0


def graph_mesh(f, n=30, r=(-R, R), flip=False, **extra):
    """The graph z = f(x, y) on an n x n grid as a Mesh, cells split a-b-c / a-c-d (counter-clockwise from +z)."""
    xs = np.linspace(*r, n)
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel(), f(X, Y).ravel()], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    if flip:
        F = F[:, ::-1]
    return Mesh(V, F, grid=(n, n), **extra)


def area(mesh):
    return 0.5 * np.linalg.norm(mesh.face_cross(), axis=1).sum()


def wavy(x, y):
    return np.sin(2 * x) * np.cos(1.5 * y) + 0.3 * x


def test_no_used_vertex_beyond_the_planes():
    m = graph_mesh(wavy)
    for lo, hi in ((-0.4, 0.6), (None, 0.2), (-0.1, None)):
        c = clip_z(m, lo, hi)
        z = c.vertices[np.unique(c.faces), 2]
        if lo is not None:
            assert z.min() == lo
        if hi is not None:
            assert z.max() == hi
        assert 0 < c.n_faces


def test_watertight_cut_boundary_is_grid_border_or_on_a_plane():
    lo, hi = -0.4, 0.6
    c = clip_z(graph_mesh(wavy), lo, hi)
    F = c.faces.astype(np.int64)
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)                 # consistently wound, manifold
    undirected = np.sort(directed, axis=1)
    edges, count = np.unique(undirected, axis=0, return_counts=True)
    assert count.max() == 2
    border = edges[count == 1]
    p, q = c.vertices[border[:, 0]], c.vertices[border[:, 1]]
    on_grid_border = ((np.abs(p[:, :2]) == R) & (np.abs(q[:, :2]) == R) & (p[:, :2] == q[:, :2])).any(axis=1)
    on_plane = ((p[:, 2] == lo) & (q[:, 2] == lo)) | ((p[:, 2] == hi) & (q[:, 2] == hi))
    assert np.all(on_grid_border | on_plane)
    assert on_plane.sum() > 20
    # each cut vertex once: no two used vertices at one position
    used = c.vertices[np.unique(c.faces)]
    assert len(np.unique(used, axis=0)) == len(used)


def test_area_of_a_tilted_plane_clipped_at_0_and_1_is_analytic():
    # z = x + y / 2 on [-2, 2]^2: 0 <= z <= 1 is a strip of xy area 4, the slope factor is sqrt(1 + 1 + 1/4)
    m = graph_mesh(lambda x, y: x + 0.5 * y, n=23)
    c = clip_z(m, 0.0, 1.0)
    assert area(c) == pytest.approx(4 * 1.5, rel=1e-12)
    assert area(clip_z(m, None, 1.0)) + area(clip_z(m, 1.0, None)) == pytest.approx(area(m), rel=1e-12)


def test_area_matches_a_fine_sampling_of_the_piecewise_linear_surface():
    m = graph_mesh(lambda x, y: x * x + y * y, n=12)
    lo, hi = 0.7, 3.1
    c = clip_z(m, lo, hi)
    # reference: each triangle's area times the fraction of a fine barycentric lattice inside the slab
    k = 120
    i, j = np.meshgrid(np.arange(k), np.arange(k))
    keep = i + j < k
    b1, b2 = (i[keep] + 1 / 3) / k, (j[keep] + 1 / 3) / k                    # centres of the lattice's small triangles
    flipped = (i[keep] + j[keep]) < k - 1
    b1 = np.concatenate([b1, ((i[keep] + 2 / 3) / k)[flipped]])
    b2 = np.concatenate([b2, ((j[keep] + 2 / 3) / k)[flipped]])
    zc = m.vertices[m.faces, 2]
    zs = zc[:, :1] * (1 - b1 - b2) + zc[:, 1:2] * b1 + zc[:, 2:3] * b2
    frac = ((zs >= lo) & (zs <= hi)).mean(axis=1)
    ref = (0.5 * np.linalg.norm(m.face_cross(), axis=1) * frac).sum()
    assert area(c) == pytest.approx(ref, rel=2e-3)
    assert area(c) < 0.9 * area(m)


def test_attributes_are_interpolated_linearly_and_normals_are_unit():
    n = 21                                                           # x steps of 0.2: the red values are exact
    xs = np.linspace(-R, R, n)
    X, Y = np.meshgrid(xs, xs)
    nv = n * n
    uv = np.stack([(X.ravel() + R) / 4, (Y.ravel() + R) / 4], 1).astype(np.float32)
    colors = np.zeros((nv, 4), dtype=np.uint8)
    colors[:, 0] = np.round((X.ravel() + R) * 50)                    # 0..200, linear in x
    colors[:, 3] = 255
    normals = np.tile(np.float32([0.6, 0, 0.8]), (nv, 1))
    normals[X.ravel() > 0] = np.float32([0, 0.6, 0.8])
    m = graph_mesh(wavy, n=n, uv=uv, colors=colors, back_colors=colors.copy(), normals=normals)
    m.extras["color_values"] = 3 * X.ravel() - 2 * Y.ravel() + 1
    m.extras["note"] = "kept"
    c = clip_z(m, -0.3, 0.5)
    new = np.arange(m.n_vertices, c.n_vertices)
    assert len(new) > 10
    x, y = c.vertices[new, 0], c.vertices[new, 1]
    np.testing.assert_allclose(c.uv[new, 0], (x + R) / 4, atol=1e-6)
    np.testing.assert_allclose(c.uv[new, 1], (y + R) / 4, atol=1e-6)
    assert np.all(np.abs(c.colors[new, 0].astype(float) - (x + R) * 50) <= 0.5 + 1e-9)
    np.testing.assert_array_equal(c.back_colors[new], c.colors[new])
    np.testing.assert_allclose(c.extras["color_values"][new], 3 * x - 2 * y + 1, atol=1e-12)
    assert c.normals.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(c.normals[new], axis=1), 1, atol=1e-6)
    assert c.extras["note"] == "kept" and c.grid is None
    np.testing.assert_array_equal(c.vertices[:m.n_vertices], m.vertices)       # every input vertex kept in place


def test_winding_and_materials_follow_the_faces():
    mats = (Material(name="a"), Material(name="b"))
    for flip in (False, True):
        m = graph_mesh(wavy, flip=flip, materials=mats,
                       face_material=(np.arange(2 * 29 * 29) % 2).astype(np.int32))
        c = clip_z(m, -0.2, 0.4)
        cz = c.face_cross()[:, 2]
        big = np.abs(cz) > 1e-12
        assert big.sum() > 0.9 * c.n_faces
        assert np.all(cz[big] < 0) if flip else np.all(cz[big] > 0)
        # each clipped face lies inside its source face: its material is that face's
        centroid = c.vertices[c.faces].mean(axis=1)
        cell = np.floor((centroid[:, :2] + R) / (2 * R / 29)).astype(int)
        upper = (centroid[:, 1] + R) - cell[:, 1] * (2 * R / 29) > (centroid[:, 0] + R) - cell[:, 0] * (2 * R / 29)
        source = upper * 29 * 29 + cell[:, 1] * 29 + cell[:, 0]
        np.testing.assert_array_equal(c.face_material, m.face_material[source])


def test_nothing_cut_returns_the_same_object_and_only_dropped_faces_keep_the_grid():
    m = graph_mesh(wavy)
    assert clip_z(m, None, None) is m
    assert clip_z(m, -10, 10) is m
    step = graph_mesh(lambda x, y: np.where(x > 0, 5.0, 0.0), n=10)
    low = clip_z(step, None, 4.0)
    assert low.n_faces < step.n_faces and low.grid is None
    assert low.vertices[np.unique(low.faces), 2].max() == 4.0
    assert clip_z(graph_mesh(lambda x, y: x * 0 + 1), 2, 3).n_faces == 0   # nothing left: zero faces
    # corners only at 1 and exactly at the plane 2: faces are dropped, none is cut
    terrace = graph_mesh(lambda x, y: np.where(np.abs(x) < 1, 1.0, 2.0), n=9)
    high = clip_z(terrace, 2.0, None)
    assert high.grid == terrace.grid and high.n_vertices == terrace.n_vertices
    assert 0 < high.n_faces < terrace.n_faces
    assert np.all(high.vertices[np.unique(high.faces), 2] == 2.0)
    assert area(high) == pytest.approx(4 * 4 / 2, rel=1e-12)              # the columns of cells with |x| >= 1


def test_faces_with_non_finite_corners_are_left_unchanged():
    m = graph_mesh(wavy, n=8)
    m.vertices[10, 2] = np.nan
    c = clip_z(m, -0.3, 0.3)
    bad = (c.faces == 10).any(axis=1)
    assert bad.sum() == (m.faces == 10).any(axis=1).sum()
    np.testing.assert_array_equal(np.sort(c.faces[bad], axis=0), np.sort(m.faces[(m.faces == 10).any(axis=1)], axis=0))


def test_lines_are_cut_at_the_planes():
    t = np.linspace(0, 1, 11)
    pts = np.stack([t, 2 * t, 3 * t - 1], axis=1)                       # z from -1 to 2
    seg = np.stack([np.arange(10), np.arange(1, 11)], axis=1).astype(np.int32)
    p2, s2 = clip_segments_z(pts, seg, 0.0, 1.0)
    assert s2.dtype == np.int32 and p2.dtype == np.float64
    z = p2[s2.ravel(), 2]
    assert z.min() == 0.0 and z.max() == 1.0
    length = np.linalg.norm(p2[s2[:, 1]] - p2[s2[:, 0]], axis=1).sum()
    full = np.linalg.norm(pts[-1] - pts[0])
    assert length == pytest.approx(full / 3, rel=1e-12)
    cross = np.cross(p2[s2[:, 1]] - p2[s2[:, 0]], pts[-1] - pts[0])
    assert np.abs(cross).max() < 1e-12                                    # still on the line, same direction
    assert np.all(np.einsum("ij,j->i", p2[s2[:, 1]] - p2[s2[:, 0]], pts[-1] - pts[0]) > 0)
    # a chain stays a chain: the kept segments join end to start
    np.testing.assert_array_equal(s2[1:, 0], s2[:-1, 1])
    same_p, same_s = clip_segments_z(pts, seg, -5, 5)
    assert same_p is pts and same_s is seg
    none_p, none_s = clip_segments_z(pts, seg, 3, None)
    assert len(none_s) == 0
    # the mesh's parameter lines go along
    m = graph_mesh(wavy)
    m.extras["lines"] = (pts, seg)
    c = clip_z(m, 0.0, 1.0)
    lp, ls = c.extras["lines"]
    assert lp[ls.ravel(), 2].max() == 1.0 and len(ls) < len(seg)


def test_bad_ranges():
    m = graph_mesh(wavy, n=5)
    with pytest.raises(ValueError):
        clip_z(m, 1.0, 0.0)
    with pytest.raises(ValueError):
        clip_z(m, np.nan, None)


def grid_z(f, r=(-5.0, 5.0), n=150):
    xs = np.linspace(*r, n)
    X, Y = np.meshgrid(xs, xs)
    with np.errstate(all="ignore"):
        return np.broadcast_to(f(X, Y), X.shape).astype(np.float64)


ORDINARY = {
    "sin(x)*cos(y)": grid_z(lambda x, y: np.sin(x) * np.cos(y)),
    "x^2+y^2": grid_z(lambda x, y: x * x + y * y),
    "exp(-(x^2+y^2))": grid_z(lambda x, y: np.exp(-(x * x + y * y))),
    "1000*x*y": grid_z(lambda x, y: 1000 * x * y),
    "step": grid_z(lambda x, y: np.where(x > 0, 1.0, 0.0)),
    "tanh(10x)": grid_z(lambda x, y: np.tanh(10 * x)),
    "plane": grid_z(lambda x, y: 2 * x - y + 7),
    "constant": grid_z(lambda x, y: 0 * x + 3.5),
    "exp(x)": grid_z(lambda x, y: np.exp(x)),
    "x^10": grid_z(lambda x, y: x ** 10),
    "exp(-20 r^2) on [-2,2]": grid_z(lambda x, y: np.exp(-20 * (x * x + y * y)), (-2, 2)),
    "exp(-20 r^2) on [-5,5]": grid_z(lambda x, y: np.exp(-20 * (x * x + y * y))),
    "exp(-50 r^2) on [-2,2]": grid_z(lambda x, y: np.exp(-50 * (x * x + y * y)), (-2, 2)),
    "log|x| (no sample near 0)": grid_z(lambda x, y: np.log(np.abs(x))),
}


@pytest.mark.parametrize("name", list(ORDINARY))
def test_bulk_range_leaves_ordinary_functions_alone(name):
    assert bulk_range(ORDINARY[name]) is None
    assert bulk_range(ORDINARY[name].ravel()) is None


def test_bulk_range_cuts_the_pole_of_1_over_r2():
    z = grid_z(lambda x, y: 1 / (x * x + y * y), (-2, 2))
    assert z.max() > 2000
    lo, hi = bulk_range(z)
    assert lo == z.min()                               # no spike below: not cut
    assert 5 < hi < 50
    assert (z > hi).mean() < 0.02                      # nearly all of the surface is shown


@pytest.mark.parametrize("f, r", [(lambda x, y: 1 / x, (-5, 5)), (lambda x, y: np.tan(x), (-5, 5))])
def test_bulk_range_cuts_both_sides_of_odd_poles(f, r):
    z = grid_z(f, r)
    lo, hi = bulk_range(z)
    assert z.min() < lo < 0 < hi < z.max()
    assert ((z < lo) | (z > hi)).mean() < 0.05
    assert lo == pytest.approx(-hi, rel=1e-6)


def test_bulk_range_cuts_a_downward_spike_only_below():
    # log|x| on a grid with a sample within 1e-9 of the pole (as linspace hits 0 up to rounding)
    z = grid_z(lambda x, y: np.log(np.abs(x - 1e-9)), (-1, 1), 151)
    assert z.min() < -20
    lo, hi = bulk_range(z)
    assert hi == z.max()
    assert -15 < lo < -3
    assert (z < lo).mean() < 0.02


def test_bulk_range_ignores_non_finite_values_and_tiny_inputs():
    z = grid_z(lambda x, y: 1 / (x * x + y * y), (-2, 2), 151)           # inf at the centre
    assert not np.isfinite(z).all()
    assert bulk_range(z) is not None
    assert bulk_range(np.array([1.0, 2.0, 1e9])) is None
    assert bulk_range(np.full(100, np.nan)) is None
