"""Tests for surfcli.sources.function: graph and parametric tessellation, winding, normals, holes."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from surfcli.mesh import MeshError
from surfcli.sources.function import graph, parametric

TORUS = ("(2+cos(v))*cos(u)", "(2+cos(v))*sin(u)", "sin(v)")
SPHERE = ("cos(u)*cos(v)", "sin(u)*cos(v)", "sin(v)")
TAU = 2 * math.pi


def cross(vertices, faces):
    """Own (P2 - P1) x (P3 - P1) per face."""
    p = np.asarray(vertices, float)[np.asarray(faces)]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def centroids(vertices, faces):
    return np.asarray(vertices, float)[np.asarray(faces)].mean(axis=1)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ---------------------------------------------------------------------------
# graphs

def test_graph_vertices():
    nx, ny = 5, 4
    m = graph("x*y + 2*x - y^2", x=(-1.0, 2.0), y=(0.0, 1.5), grid=(nx, ny))
    assert m.vertices.shape == (nx * ny, 3)
    xs = [-1.0, -0.25, 0.5, 1.25, 2.0]
    ys = [0.0, 0.5, 1.0, 1.5]
    for r, y in enumerate(ys):
        for c, x in enumerate(xs):
            np.testing.assert_allclose(m.vertices[r * nx + c], [x, y, x * y + 2 * x - y * y],
                                       rtol=1e-12, atol=1e-12)
    assert m.grid == (ny, nx)


@pytest.mark.parametrize("nx,ny", [(2, 2), (3, 7), (10, 4)])
def test_graph_counts_and_tiling(nx, ny):
    a, b, c, d = -1.0, 3.0, 0.5, 2.0
    m = graph("sin(x)*cos(y)", x=(a, b), y=(c, d), grid=(nx, ny))
    assert m.n_vertices == nx * ny
    assert m.n_faces == 2 * (nx - 1) * (ny - 1)
    assert m.faces.min() >= 0 and m.faces.max() < nx * ny
    # seen from above every triangle is counter-clockwise (outer side +z) ...
    cz = cross(m.vertices, m.faces)[:, 2]
    assert np.all(cz > 0)
    # ... and together they tile the domain exactly once
    assert cz.sum() / 2 == pytest.approx((b - a) * (d - c), rel=1e-12)
    # consistent winding: every directed edge once, interior edges shared by two faces
    directed = Counter()
    for f in m.faces.tolist():
        for k in range(3):
            directed[(f[k], f[(k + 1) % 3])] += 1
    assert max(directed.values()) == 1
    undirected = Counter(tuple(sorted(e)) for e in directed)
    for (i, j), count in undirected.items():
        if count == 1:
            # a boundary edge: both ends on the grid border
            for v in (i, j):
                r, col = divmod(v, nx)
                assert r in (0, ny - 1) or col in (0, nx - 1)
        else:
            assert (j, i) in directed and (i, j) in directed


def test_graph_face_normals_point_up_even_when_steep():
    m = graph("5*x^3 - 7*y^2 + x*y", x=(-2.0, 2.0), y=(-2.0, 2.0), grid=(9, 9))
    assert np.all(m.face_normals()[:, 2] > 0)
    np.testing.assert_allclose(m.face_normals(), unit(cross(m.vertices, m.faces)), atol=1e-12)


def test_graph_normals_of_a_plane():
    m = graph("2*x - 3*y + 1", x=(-1.0, 1.0), y=(-1.0, 1.0), grid=(6, 5))
    expected = unit([-2.0, 3.0, 1.0])
    np.testing.assert_allclose(m.vertex_normals(), np.tile(expected, (30, 1)), atol=1e-6)


def test_graph_normals_of_a_paraboloid():
    m = graph("x^2 + y^2", x=(-1.0, 1.0), y=(-1.0, 1.0), grid=(41, 41))
    x, y = m.vertices[:, 0], m.vertices[:, 1]
    analytic = unit(np.stack([-2 * x, -2 * y, np.ones_like(x)], axis=1))
    inner = (np.abs(x) < 0.99) & (np.abs(y) < 0.99)
    dots = np.einsum("ij,ij->i", m.vertex_normals()[inner].astype(float), analytic[inner])
    assert dots.min() > 0.999
    lengths = np.linalg.norm(m.vertex_normals().astype(float), axis=1)
    np.testing.assert_allclose(lengths, 1.0, atol=1e-6)


def test_graph_constant_expression():
    m = graph("0", x=(-1.0, 1.0), y=(-1.0, 1.0), grid=(3, 3))
    assert m.n_vertices == 9 and m.n_faces == 8
    np.testing.assert_array_equal(m.vertices[:, 2], 0.0)


# ---------------------------------------------------------------------------
# holes

def test_graph_nan_points_drop_their_triangles():
    # x = -1, -0.6, -0.2, 0.2, 0.6, 1: sqrt is undefined on the first three columns
    m = graph("sqrt(x)", x=(-1.0, 1.0), y=(0.0, 1.0), grid=(6, 3))
    assert m.n_vertices == 18
    assert np.all(np.isnan(m.vertices[m.vertices[:, 0] < 0, 2]))
    assert m.n_faces == 2 * 2 * 2                      # columns 3..5: 2 cells a row, 2 rows
    used = m.vertices[np.unique(m.faces)]
    assert np.all(np.isfinite(used)) and np.all(used[:, 0] > 0)
    assert np.all(cross(m.vertices, m.faces)[:, 2] > 0)


def test_graph_pole_drops_triangles():
    # the middle column x = 0 is a pole of 1/x (inf): its triangles go, both sides stay
    m = graph("1/x", x=(-1.0, 1.0), y=(0.0, 1.0), grid=(5, 2))
    used = m.vertices[np.unique(m.faces)]
    assert np.all(np.isfinite(used))
    assert not np.any(used[:, 0] == 0.0)
    assert m.n_faces == 2 * 2       # the cells x in [-1, -0.5] and [0.5, 1]


def test_graph_nothing_left():
    with pytest.raises(MeshError, match="nothing to draw"):
        graph("sqrt(-1 - x^2)", x=(-1.0, 1.0), y=(-1.0, 1.0), grid=(4, 4))
    with pytest.raises(MeshError, match="nothing to draw"):
        graph("log(x)", x=(-2.0, -1.0), y=(-1.0, 1.0), grid=(4, 4))


def test_parametric_nan_points():
    m = parametric("u", "v", "sqrt(u)*v", u=(-1.0, 1.0), v=(0.0, 1.0), grid=(6, 4))
    used = m.vertices[np.unique(m.faces)]
    assert np.all(np.isfinite(used)) and np.all(used[:, 0] > 0)
    assert m.n_faces == 2 * 2 * 3
    with pytest.raises(MeshError, match="nothing to draw"):
        parametric("u", "v", "log(-1-u*u)", u=(0.0, 1.0), v=(0.0, 1.0), grid=(3, 3))


# ---------------------------------------------------------------------------
# parametric surfaces

def test_parametric_vertices_and_counts():
    nu, nv = 4, 3
    m = parametric("u + v", "u*v", "u - 2*v", u=(0.0, 3.0), v=(-1.0, 1.0), grid=(nu, nv))
    assert m.n_vertices == nu * nv and m.n_faces == 2 * (nu - 1) * (nv - 1)
    us = [0.0, 1.0, 2.0, 3.0]
    vs = [-1.0, 0.0, 1.0]
    for r, v in enumerate(vs):
        for c, u in enumerate(us):
            np.testing.assert_allclose(m.vertices[r * nu + c], [u + v, u * v, u - 2 * v], atol=1e-12)


def test_parametric_plane_outer_side_is_xu_cross_xv():
    # x_u = (1, 0, 0), x_v = (0, 0, 1): x_u x x_v = (0, -1, 0)
    m = parametric("u", "0", "v", u=(0.0, 1.0), v=(0.0, 1.0), grid=(3, 3))
    np.testing.assert_allclose(unit(cross(m.vertices, m.faces)), np.tile([0, -1, 0], (m.n_faces, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(m.vertex_normals(), np.tile([0, -1, 0], (9, 1)), atol=1e-6)
    # swapping the roles of u and v turns the outer side around
    m2 = parametric("v", "0", "u", u=(0.0, 1.0), v=(0.0, 1.0), grid=(3, 3))
    np.testing.assert_allclose(unit(cross(m2.vertices, m2.faces)), np.tile([0, 1, 0], (m2.n_faces, 1)),
                               atol=1e-12)


def test_sphere_outer_side_outward():
    # x_u x x_v = cos(v) * x: outward
    m = parametric(*SPHERE, u=(0.0, TAU), v=(-math.pi / 2, math.pi / 2), grid=(24, 13))
    c = cross(m.vertices, m.faces)
    ok = np.linalg.norm(c, axis=1) > 1e-12          # pole triangles are degenerate
    assert ok.sum() > 0.8 * m.n_faces
    dots = np.einsum("ij,ij->i", unit(c[ok]), unit(centroids(m.vertices, m.faces)[ok]))
    assert dots.min() > 0.9
    # vertex normals are the outward radial direction, poles included
    n = m.vertex_normals().astype(float)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    radial = unit(m.vertices)
    assert np.einsum("ij,ij->i", n, radial).min() > 0.99
    top = m.vertices[:, 2] > 1 - 1e-12
    bottom = m.vertices[:, 2] < -1 + 1e-12
    assert top.sum() == 24 and bottom.sum() == 24
    np.testing.assert_allclose(n[top], np.tile([0, 0, 1], (24, 1)), atol=1e-6)
    np.testing.assert_allclose(n[bottom], np.tile([0, 0, -1], (24, 1)), atol=1e-6)


def test_sphere_reversed_parametrisation_points_inward():
    # swapping u and v in the parametrisation flips x_u x x_v
    m = parametric("cos(v)*cos(u)", "sin(v)*cos(u)", "sin(u)", u=(-math.pi / 2, math.pi / 2),
                   v=(0.0, TAU), grid=(13, 24))
    c = cross(m.vertices, m.faces)
    ok = np.linalg.norm(c, axis=1) > 1e-12
    dots = np.einsum("ij,ij->i", unit(c[ok]), unit(centroids(m.vertices, m.faces)[ok]))
    assert dots.max() < -0.9
    assert np.einsum("ij,ij->i", m.vertex_normals().astype(float), unit(m.vertices)).max() < -0.99


def torus_outward(points):
    """Outward unit normal of the torus (R=2, r=1) at points on it: away from the core circle."""
    p = np.asarray(points, float)
    ring = unit(np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], axis=1)) * 2.0
    return unit(p - ring)


def test_torus_outer_side_and_normals():
    nu, nv = 36, 24
    m = parametric(*TORUS, u=(0.0, TAU), v=(0.0, TAU), grid=(nu, nv))
    assert m.n_vertices == nu * nv and m.n_faces == 2 * (nu - 1) * (nv - 1)
    c = unit(cross(m.vertices, m.faces))
    dots = np.einsum("ij,ij->i", c, torus_outward(centroids(m.vertices, m.faces)))
    assert dots.min() > 0.95
    n = m.vertex_normals().astype(float)
    assert np.einsum("ij,ij->i", n, torus_outward(m.vertices)).min() > 0.995


def test_torus_seams_are_welded():
    nu, nv = 20, 12
    m = parametric(*TORUS, u=(0.0, TAU), v=(0.0, TAU), grid=(nu, nv))
    n = m.vertex_normals().astype(float).reshape(nv, nu, 3)
    # u = 0 and u = 2 pi are the same points: the same normal
    np.testing.assert_allclose(n[:, 0], n[:, -1], atol=1e-6)
    # so are v = 0 and v = 2 pi
    np.testing.assert_allclose(n[0], n[-1], atol=1e-6)
    # and the welded normal is the analytic one (not a one-sided average)
    v = m.vertices.reshape(nv, nu, 3)
    seam = torus_outward(v[:, 0])
    assert np.einsum("ij,ij->i", n[:, 0], seam).min() > 0.995


def test_open_surface_seam_not_welded_across_distinct_points():
    # a half-cylinder: its two edges are different points, their normals differ
    m = parametric("cos(u)", "sin(u)", "v", u=(0.0, math.pi), v=(0.0, 1.0), grid=(9, 3))
    n = m.vertex_normals().astype(float).reshape(3, 9, 3)
    assert np.min(n[:, 0] @ [1.0, 0.0, 0.0]) > 0.95
    assert np.min(n[:, -1] @ [-1.0, 0.0, 0.0]) > 0.95


MOBIUS = ("(1+v/2*cos(u/2))*cos(u)", "(1+v/2*cos(u/2))*sin(u)", "v/2*sin(u/2)")


def own_side_agreement(m):
    """For every vertex, the least dot product of its normal with the unit normals of its faces."""
    c = unit(cross(m.vertices, m.faces))
    n = m.vertex_normals().astype(float)
    worst = np.full(m.n_vertices, np.inf)
    for k in range(3):
        np.minimum.at(worst, m.faces[:, k], np.einsum("ij,ij->i", n[m.faces[:, k]], c))
    return worst


@pytest.mark.parametrize("grid", [(20, 20), (150, 150), (41, 7)])
def test_mobius_seam_keeps_each_sheets_normal(grid):
    """The strip meets itself at u = 0 / 2 pi turned over: the two copies of a seam point have
    opposite normals, so sharing one (their near-zero sum) drew a dark band along the seam."""
    m = parametric(*MOBIUS, u=(0.0, TAU), v=(-1.0, 1.0), grid=grid)
    nu, nv = grid
    n = m.vertex_normals().astype(float).reshape(nv, nu, 3)
    np.testing.assert_allclose(np.linalg.norm(n, axis=2), 1.0, atol=1e-5)
    # the two copies of each seam point: still opposite (one-sided averages), each its own sheet's
    assert np.einsum("ij,ij->i", n[:, 0], n[:, -1]).max() < -0.7
    assert own_side_agreement(m).min() > 0.8


def test_klein_bottle_seam_keeps_each_sheets_normal():
    """A Klein bottle (the figure-8 immersion): non-orientable too, its seam keeps both normals."""
    r = "(2+cos(u/2)*sin(v)-sin(u/2)*sin(2*v))"
    m = parametric(f"{r}*cos(u)", f"{r}*sin(u)", "sin(u/2)*sin(v)+cos(u/2)*sin(2*v)",
                   u=(0.0, TAU), v=(0.0, TAU), grid=(60, 40))
    assert own_side_agreement(m).min() > 0.5


@pytest.mark.parametrize("grid", [(20, 20), (150, 150)])
def test_sphere_poles_and_seam_still_share_one_normal(grid):
    m = parametric("cos(u)*sin(v)", "sin(u)*sin(v)", "cos(v)", u=(0.0, TAU), v=(0.0, math.pi), grid=grid)
    nu, nv = grid
    n = m.vertex_normals().astype(float).reshape(nv, nu, 3)
    # x_u x x_v of this parametrisation points inward: its outer side is the inside
    np.testing.assert_allclose(n[0], np.tile((0, 0, -1), (nu, 1)), atol=1e-6)    # the north pole's copies
    np.testing.assert_allclose(n[-1], np.tile((0, 0, 1), (nu, 1)), atol=1e-6)    # the south pole's (float noise)
    np.testing.assert_allclose(n[:, 0], n[:, -1], atol=1e-6)                     # the seam
    v = m.vertices.reshape(nv, nu, 3)
    assert np.einsum("ij,ij->i", n.reshape(-1, 3), -unit(v.reshape(-1, 3))).min() > 0.99


def test_sharp_cone_apex_keeps_the_generators_normals():
    """The apex of a narrow cone: the copies' normals point all around, they agree with nobody; each
    keeps its own, which is the cone's exact normal along its generator line."""
    m = parametric("v*cos(u)/4", "v*sin(u)/4", "v", u=(0.0, TAU), v=(0.0, 1.0), grid=(24, 6))
    n = m.vertex_normals().astype(float).reshape(6, 24, 3)
    assert (n[0] @ n[0, 12]).min() < 0, "merged into one normal"
    # (the apex's last copy touches only a zero-area triangle, which is dropped)
    assert np.einsum("ij,ij->i", n[0, :-1], n[1, :-1]).min() > 0.95
    assert own_side_agreement(m).min() > 0.95


def test_seam_points_equal_up_to_float_noise_are_welded():
    """sin(2 pi) is -2.4e-16, not 0: the seam of a cylinder x = cos(u), y = sin(u) still welds."""
    m = parametric("cos(u)", "sin(u)", "v", u=(0.0, TAU), v=(0.0, 1.0), grid=(16, 3))
    v = m.vertices.reshape(3, 16, 3)
    assert (v[:, 0] != v[:, -1]).any(), "test bug: the seam's copies should differ by float noise"
    n = m.vertex_normals().astype(float).reshape(3, 16, 3)
    np.testing.assert_allclose(n[:, 0], n[:, -1], atol=1e-7)
    assert n[:, 0, 0].min() > 0.99


# ---------------------------------------------------------------------------
# the outer side does not depend on the direction a range is given in

@pytest.mark.parametrize("x,y", [((2.0, -2.0), (-1.0, 1.0)), ((-2.0, 2.0), (1.0, -1.0)), ((2.0, -2.0), (1.0, -1.0))])
def test_graph_outer_side_faces_up_for_reversed_ranges(x, y):
    # "The outer side of a function graph faces +z", whatever order the bounds are written in
    m = graph("0.3*x*y", x=x, y=y, grid=(5, 4))
    assert np.all(cross(m.vertices, m.faces)[:, 2] > 0)
    assert np.all(m.vertex_normals()[:, 2] > 0)


def test_parametric_outer_side_for_a_reversed_range():
    # x_u x x_v is a property of the parametrisation: sampling u from 2 pi down to 0 does not
    # change it, so the sphere's outer side stays outward
    m = parametric(*SPHERE, u=(TAU, 0.0), v=(-math.pi / 2, math.pi / 2), grid=(24, 13))
    c = cross(m.vertices, m.faces)
    ok = np.linalg.norm(c, axis=1) > 1e-12
    dots = np.einsum("ij,ij->i", unit(c[ok]), unit(centroids(m.vertices, m.faces)[ok]))
    assert dots.min() > 0.9
    assert np.einsum("ij,ij->i", m.vertex_normals().astype(float), unit(m.vertices)).min() > 0.99


# ---------------------------------------------------------------------------
# texture coordinates

@pytest.mark.parametrize("x,y", [((-1.0, 2.0), (0.0, 1.5)), ((2.0, -1.0), (0.0, 1.5)), ((-1.0, 2.0), (1.5, 0.0))])
def test_graph_texture_coordinates(x, y):
    # s = (x - a) / (b - a), t = (y - c) / (d - c): the image's left edge at x = a, bottom at y = c
    a, b = x
    c, d = y
    m = graph("x*y", x=x, y=y, grid=(5, 4))
    assert m.uv.dtype == np.float32 and m.uv.shape == (20, 2)
    px, py = m.vertices[:, 0], m.vertices[:, 1]
    np.testing.assert_allclose(m.uv[:, 0], (px - a) / (b - a), atol=1e-7)
    np.testing.assert_allclose(m.uv[:, 1], (py - c) / (d - c), atol=1e-7)
    corners = {(float(px[i]), float(py[i])): tuple(m.uv[i].tolist()) for i in range(20)}
    assert corners[(a, c)] == (0.0, 0.0)
    assert corners[(b, c)] == (1.0, 0.0)
    assert corners[(a, d)] == (0.0, 1.0)
    assert corners[(b, d)] == (1.0, 1.0)


def test_graph_with_holes_keeps_texture_coordinates_aligned():
    m = graph("x^2 + y^2 < 1 ? 1/0 : x", x=(-3.0, 3.0), y=(-2.0, 2.0), grid=(13, 9))
    assert m.n_faces < 2 * 12 * 8 and m.uv.shape == (m.n_vertices, 2)
    used = np.unique(m.faces)
    np.testing.assert_allclose(m.uv[used, 0], (m.vertices[used, 0] + 3.0) / 6.0, atol=1e-7)
    np.testing.assert_allclose(m.uv[used, 1], (m.vertices[used, 1] + 2.0) / 4.0, atol=1e-7)


@pytest.mark.parametrize("u,v", [((0.0, TAU), (-1.0, 1.0)), ((TAU, 0.0), (-1.0, 1.0))])
def test_parametric_texture_coordinates(u, v):
    # s = (u - u0) / (u1 - u0), t = (v - v0) / (v1 - v0); u and v are read back from a plane x = u, y = v
    m = parametric("u", "v", "0*u", u=u, v=v, grid=(7, 5))
    np.testing.assert_allclose(m.uv[:, 0], (m.vertices[:, 0] - u[0]) / (u[1] - u[0]), atol=1e-7)
    np.testing.assert_allclose(m.uv[:, 1], (m.vertices[:, 1] - v[0]) / (v[1] - v[0]), atol=1e-7)
    first, last = m.uv[0].tolist(), m.uv[-1].tolist()
    assert first == [0.0, 0.0] and last == [1.0, 1.0]
    assert m.vertices[0, 0] == u[0] and m.vertices[-1, 1] == v[1]


def test_parametric_seam_vertices_keep_their_own_texture_coordinates():
    # the torus's seam welds normals, not vertices: u = 0 and u = 2 pi stay apart in s
    m = parametric(*TORUS, u=(0.0, TAU), v=(0.0, TAU), grid=(9, 7))
    assert m.n_vertices == 63
    row = m.uv.reshape(7, 9, 2)[3]
    assert row[0, 0] == 0.0 and row[-1, 0] == 1.0
    np.testing.assert_allclose(m.vertices.reshape(7, 9, 3)[3, 0], m.vertices.reshape(7, 9, 3)[3, -1], atol=1e-12)
