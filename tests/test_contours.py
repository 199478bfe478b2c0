"""surfcli.contours: marching-triangle iso-lines, their polylines and the --contours argument."""

import time

import numpy as np
import pytest

from surfcli.contours import MAX_CONTOURS, Contours, contour_segments, parse_contours, polylines


def grid_mesh(f, n=25, xr=(-2.0, 2.0), yr=None):
    """(vertices (n*n, 3) f8, faces (2 (n-1)^2, 3) i8) of the graph z = f(x, y), cells split a-b-c / a-c-d."""
    yr = yr or xr
    xs, ys = np.linspace(*xr, n), np.linspace(*yr, n)
    X, Y = np.meshgrid(xs, ys)
    V = np.stack([X.ravel(), Y.ravel(), f(X, Y).ravel()], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return V, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def torus_mesh(nu=24, nv=16):
    """A closed torus whose grid wraps around (no border, every edge in two faces)."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, nu, endpoint=False), np.linspace(0, 2 * np.pi, nv, endpoint=False))
    V = np.stack([(2 + np.cos(v)) * np.cos(u), (2 + np.cos(v)) * np.sin(u), np.sin(v)], -1).reshape(-1, 3)
    idx = np.arange(nu * nv).reshape(nv, nu)
    a, b = idx, np.roll(idx, -1, axis=1)
    c, d = np.roll(b, -1, axis=0), np.roll(a, -1, axis=0)
    F = np.concatenate([np.stack([a.ravel(), b.ravel(), c.ravel()], 1), np.stack([a.ravel(), c.ravel(), d.ravel()], 1)])
    return V, F


def check_on_edges(V, F, values, levels, c: Contours):
    """Every segment lies in some face, each end on one of its edges where the linear value is the level."""
    assert c.points.dtype == np.float64 and c.segments.dtype == np.int32 and c.level.dtype == np.int32
    levels = np.asarray(levels, dtype=np.float64)
    np.testing.assert_array_equal(c.values[c.segments[:, 0]], levels[c.level])
    np.testing.assert_array_equal(c.values[c.segments[:, 1]], levels[c.level])
    scale = max(1.0, float(np.abs(values).max()))
    pa = V[F]                                      # (m, 3 corners, 3)
    pb = V[F[:, [1, 2, 0]]]
    va, vb = values[F], values[F[:, [1, 2, 0]]]
    d = pb - pa
    dd = np.einsum("mek,mek->me", d, d)
    on = []
    for end in range(2):
        p = c.points[c.segments[:, end]]           # (s, 3)
        L = levels[c.level]
        rel = p[:, None, None, :] - pa[None]       # (s, m, 3, 3)
        t = np.einsum("smek,mek->sme", rel, d) / np.where(dd > 0, dd, 1.0)
        t = np.clip(t, 0.0, 1.0)
        foot = pa[None] + t[..., None] * d[None]
        dist = np.linalg.norm(foot - p[:, None, None, :], axis=-1)
        interp = va[None] + t * (vb - va)[None]
        on.append(((dist <= 1e-9 * (1 + np.abs(p).max())) &
                   (np.abs(interp - L[:, None, None]) <= 1e-9 * scale)).any(axis=2))      # (s, m)
    both = (on[0] & on[1]).any(axis=1)
    assert both.all(), f"{(~both).sum()} segments are not on the edges of one face at their level"


def test_segments_lie_on_triangle_edges_at_their_level():
    V, F = grid_mesh(lambda x, y: x * x + y * y + 0.3 * np.sin(3 * x * y), n=21)
    levels = np.array([0.5, 1.0, 2.2, 3.7, 6.0])
    c = contour_segments(V, F, V[:, 2], levels)
    assert len(c.segments) > 100
    check_on_edges(V, F, V[:, 2], levels, c)


def test_random_values_on_a_random_looking_mesh():
    rng = np.random.default_rng(7)
    V, F = grid_mesh(lambda x, y: 0 * x, n=12)
    V[:, :2] += rng.uniform(-0.1, 0.1, (len(V), 2))
    values = rng.normal(size=len(V))
    levels = np.array([-0.5, 0.0, 0.7])
    c = contour_segments(V, F, values, levels)
    assert len(c.segments) > 20
    check_on_edges(V, F, values, levels, c)


def test_circle_level_on_paraboloid_is_one_closed_loop_in_order():
    V, F = grid_mesh(lambda x, y: x * x + y * y, n=40)
    c = contour_segments(V, F, V[:, 2], [1.0])
    chains = polylines(c)
    assert len(chains) == 1
    level, loop = chains[0]
    assert level == 0 and loop[0] == loop[-1] and len(loop) > 20
    assert len(loop) - 1 == len(c.segments) == len(c.points)          # every point once, every segment used
    pairs = {frozenset(map(int, s)) for s in c.segments}
    assert all(frozenset((int(a), int(b))) in pairs for a, b in zip(loop[:-1], loop[1:]))
    r = np.hypot(c.points[loop, 0], c.points[loop, 1])
    assert np.all(np.abs(r - 1) < 0.01)
    # higher values on the left: around a minimum the loop runs clockwise seen from +z
    x, y = c.points[loop, 0], c.points[loop, 1]
    assert 0.5 * np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]) == pytest.approx(-np.pi, rel=0.01)


def test_open_arcs_end_at_the_border():
    V, F = grid_mesh(lambda x, y: x * x + y * y, n=30)
    c = contour_segments(V, F, V[:, 2], [6.0])               # r = 2.45: four arcs cut by the square
    chains = polylines(c)
    assert len(chains) == 4
    for _, arc in chains:
        assert arc[0] != arc[-1]
        ends = c.points[[arc[0], arc[-1]]]
        assert np.all(np.isclose(np.abs(ends[:, :2]), 2.0).any(axis=1))
    assert sum(len(a) - 1 for _, a in chains) == len(c.segments)


def test_neighbouring_triangles_share_points_and_closed_meshes_have_no_gaps():
    rng = np.random.default_rng(3)
    V, F = torus_mesh()
    values = rng.uniform(-1, 1, len(V))
    c = contour_segments(V, F, values, [-0.3, 0.0, 0.45])
    key = np.column_stack([c.values, c.points])
    assert len(np.unique(key, axis=0)) == len(c.points)
    degree = np.bincount(c.segments.ravel(), minlength=len(c.points))
    assert np.all(degree == 2)
    for _, chain in polylines(c):
        assert chain[0] == chain[-1]


def test_unwelded_copies_of_vertices_chain_like_welded_ones():
    V, F = grid_mesh(lambda x, y: np.cos(x) * np.sin(2 * y), n=15)
    welded = contour_segments(V, F, V[:, 2], [0.1, 0.5])
    Vs, Fs = V[F.ravel()], np.arange(3 * len(F)).reshape(-1, 3)    # every triangle its own vertices
    split = contour_segments(Vs, Fs, Vs[:, 2], [0.1, 0.5])
    assert len(split.points) == len(welded.points) and len(split.segments) == len(welded.segments)
    assert len(polylines(split)) == len(polylines(welded))


def test_exact_level_values_give_no_zero_length_or_duplicated_segments_and_no_gaps():
    rng = np.random.default_rng(11)
    V, F = torus_mesh(30, 20)
    values = rng.integers(0, 4, len(V)).astype(np.float64)              # many vertices exactly at 1 and 2
    c = contour_segments(V, F, values, [1.0, 2.0])
    assert len(c.segments) > 50
    p0, p1 = c.points[c.segments[:, 0]], c.points[c.segments[:, 1]]
    assert np.all(np.linalg.norm(p1 - p0, axis=1) > 0)
    pairs = np.sort(c.segments, axis=1)
    assert len(np.unique(pairs, axis=0)) == len(pairs)
    key = np.column_stack([c.values, c.points])
    assert len(np.unique(key, axis=0)) == len(c.points)
    check_on_edges(V, F, values, [1.0, 2.0], c)
    # a crossing inside an edge of a closed mesh always continues in the next triangle
    at_vertex = (np.abs(c.points[:, None, :] - V[None]).sum(axis=2) == 0).any(axis=1)
    degree = np.bincount(c.segments.ravel(), minlength=len(c.points))
    assert np.all(degree[~at_vertex] == 2)
    assert at_vertex.any()


def test_flat_parts_and_a_peak_exactly_at_the_level_draw_nothing():
    V, F = grid_mesh(lambda x, y: 0 * x, n=6)
    flat = np.ones(len(V))
    assert len(contour_segments(V, F, flat, [1.0]).segments) == 0
    peak = np.zeros(len(V))
    peak[14] = 1.0                                                   # an inner vertex just touching the level
    c = contour_segments(V, F, peak, [1.0])
    assert len(c.segments) == 0 and len(c.points) == 0
    # a flat plateau at the level next to lower ground: its rim once, around it, no segment inside it
    plateau = np.zeros(len(V))
    plateau.reshape(6, 6)[1:5, 1:5] = 1.0
    c = contour_segments(V, F, plateau, [1.0])
    chains = polylines(c)
    assert len(chains) == 1 and chains[0][1][0] == chains[0][1][-1]
    assert len(c.segments) == 12                                     # the rim of a 4 x 4 block of vertices
    assert np.all(np.abs(c.points[:, :2]).max(axis=1) == pytest.approx(1.2))


def test_levels_outside_the_values_and_unsorted_levels():
    V, F = grid_mesh(lambda x, y: x + y, n=10)
    c = contour_segments(V, F, V[:, 2], [-10.0, 4.5, 100.0])
    assert len(c.segments) == 0 and c.points.shape == (0, 3)
    c = contour_segments(V, F, V[:, 2], [1.0, -1.0, 1.0])
    assert set(np.unique(c.level)) == {0, 1}                          # the second 1.0 is the first one
    np.testing.assert_allclose(c.points[:, 0] + c.points[:, 1], c.values, atol=1e-12)   # z = x + y
    with pytest.raises(ValueError):
        contour_segments(V, F, V[:, 2], [np.nan])


def test_non_finite_values_skip_their_triangles():
    V, F = grid_mesh(lambda x, y: x, n=9)
    values = V[:, 0].copy()
    hole = 40                                                        # the centre vertex
    values[hole] = np.nan
    c = contour_segments(V, F, values, [0.0, 0.25])
    around = F[(F == hole).any(axis=1)]
    ok = F[~(F == hole).any(axis=1)]
    check_on_edges(V, ok, np.nan_to_num(values), [0.0, 0.25], c)
    assert len(around) == 6 and len(c.segments) > 0


def test_speed_of_a_300_by_300_graph_with_20_levels():
    V, F = grid_mesh(lambda x, y: np.sin(3 * x) * np.cos(2 * y) + x * y, n=300)
    levels = np.linspace(-3, 3, 20)
    contour_segments(V, F, V[:, 2], levels)
    t = time.perf_counter()
    c = contour_segments(V, F, V[:, 2], levels)
    polylines(c)
    assert time.perf_counter() - t < 2.0                            # about 0.1 s here; generous for slow machines


@pytest.mark.parametrize("text, expected", [
    ("10", 10), (" 3 ", 3), ("+7", 7), (str(MAX_CONTOURS), MAX_CONTOURS),
    ("0,0.5,1", (0.0, 0.5, 1.0)), ("-1, 2.5e3", (-1.0, 2500.0)), ("1,0,1,-0", (0.0, 1.0)),
    ("2.5", (2.5,)), ("10,", (10.0,)), ("1e3", (1000.0,)), ("0", None), ("-4", None),
])
def test_parse_contours_accepts(text, expected):
    if expected is None:
        with pytest.raises(ValueError, match="at least 1 level"):
            parse_contours(text)
        return
    got = parse_contours(text)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize("text", ["", "   ", ",", "abc", "1,x", "nan", "1,inf", "-inf", "1,,2",
                                  str(MAX_CONTOURS + 1), "99999999999999999999",
                                  ",".join(str(i) for i in range(MAX_CONTOURS + 1))])
def test_parse_contours_refuses(text):
    with pytest.raises(ValueError) as err:
        parse_contours(text)
    message = str(err.value)
    assert "--contours" in message and "\n" not in message
