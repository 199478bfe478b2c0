"""Line styles: wireframe, parameter lines, hidden-line removal, depth cueing, the line rasterizer.

Pictures are compared with each other and with positions derived by hand
(a plane seen straight from above with an orthographic camera, where pixel
(i, j) shows world (x, y) = (HW (2 (i + 0.5) / W - 1), HH (1 - 2 (j + 0.5) / H))).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import surfcli
from surfcli import raster
from surfcli.camera import Camera, look_at, orthographic, perspective
from surfcli.mesh import Mesh

# the bare surface (no axes, the data's true proportions): these tests look at the surface itself
BARE = dict(axes="none", aspect="equal")

W, H = 64, 48
HW, HH = 1.0, 0.75
SPHERE = ("cos(u)*cos(v)", "sin(u)*cos(v)", "sin(v)")
SPHERE_RANGES = dict(u=(0, 2 * math.pi), v=(-math.pi / 2, math.pi / 2))


def top_camera() -> Camera:
    return Camera(W, H, look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
                  orthographic(HW, HH, 0.1, 100.0))


def dark(frame, level=128):
    """(H, W) bool: pixels drawn in a dark line colour on a white background."""
    return frame.color.max(axis=2) < level


def runs(mask_1d) -> int:
    """How many separate runs of True a row or column has."""
    m = np.asarray(mask_1d, dtype=int)
    return int(((m[1:] == 1) & (m[:-1] == 0)).sum() + m[0])


def grow(mask):
    """mask grown by one pixel in all eight directions."""
    out = mask.copy()
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            out |= np.roll(np.roll(mask, dj, axis=0), di, axis=1)
    return out


def row_of(y):
    return int(round((1 - y / HH) * H / 2 - 0.5))


def col_of(x):
    return int(round((x / HW + 1) * W / 2 - 0.5))


# ---------------------------------------------------------------------------
# the number of parameter lines follows --lines, not --grid

@pytest.mark.parametrize("grid", [(8, 8), (40, 30), (160, 160)])
@pytest.mark.parametrize("lines", [(5, 3), (7, 2)])
@pytest.mark.parametrize("kind", ["plot", "param"])
def test_line_count_follows_lines_not_grid(kind, grid, lines):
    opts = dict(grid=grid, camera=top_camera(), aa=1, style="lines", lines=lines, shade="none")
    if kind == "plot":
        f = surfcli.plot("0*x", **BARE, x=(-0.8, 0.8), y=(-0.6, 0.6), **opts)
    else:
        f = surfcli.param("u", "v", "0", u=(-0.8, 0.8), v=(-0.6, 0.6), **opts)
    m, n = lines
    d = dark(f)
    # between the lines of constant y (at y_j = linspace(-0.6, 0.6, n)) count the lines of constant x
    ys = np.linspace(-0.6, 0.6, n)
    y_between = 0.5 * (ys[0] + ys[1])
    assert runs(d[row_of(y_between)]) == m
    xs = np.linspace(-0.8, 0.8, m)
    x_between = 0.5 * (xs[0] + xs[1])
    assert runs(d[:, col_of(x_between)]) == n
    # and the lines are where the parameters say
    for x in xs:
        assert d[row_of(y_between), col_of(x) - 1: col_of(x) + 2].any()
    assert f.stats["lines"] == m * (surfcli.sources.function.line_samples(grid[1]) - 1) + \
        n * (surfcli.sources.function.line_samples(grid[0]) - 1)


def test_lines_sampled_at_least_as_finely_as_the_grid():
    from surfcli.sources.function import graph_lines
    for g in (10, 150, 400):
        points, segments = graph_lines("x*y", (-1, 1), (-1, 1), (3, 4), (g, g))
        assert len(segments) >= 3 * (g - 1) + 4 * (g - 1)
        # every point is on the surface
        np.testing.assert_allclose(points[:, 2], points[:, 0] * points[:, 1], atol=1e-12)


def test_undefined_points_break_the_lines():
    from surfcli.sources.function import graph_lines
    points, segments = graph_lines("log(x)", (-1, 1), (-1, 1), (4, 4), (20, 20))
    assert np.isfinite(points[segments]).all()
    assert (~np.isfinite(points).all(axis=1)).any()


# ---------------------------------------------------------------------------
# wireframe

def quad() -> Mesh:
    v = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], dtype=float)
    return Mesh(v, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32))


def test_wireframe_draws_every_edge_once():
    f = surfcli.render_mesh(quad(), camera=top_camera(), aa=1, style="wireframe", shade="none")
    assert f.stats["lines"] == 5                     # 4 sides and the diagonal
    d = dark(f)
    for t in np.linspace(-0.4, 0.4, 9):               # the diagonal (-0.5, -0.5) - (0.5, 0.5)
        assert d[row_of(t), col_of(t) - 1: col_of(t) + 2].any()
    assert not d[row_of(0.25), col_of(-0.25)]         # inside a triangle
    assert runs(d[row_of(0.25)]) == 3                # left side, diagonal, right side
    # the seed's wire-frame of a mesh file is its edges; "lines" of a mesh file too
    g = surfcli.render_mesh(quad(), camera=top_camera(), aa=1, style="lines", shade="none")
    np.testing.assert_array_equal(f.color, g.color)


def test_fill_colour_and_no_hiding():
    f = surfcli.render_mesh(quad(), camera=top_camera(), aa=1, style="wireframe", fill="red")
    assert tuple(f.color[row_of(0.25), col_of(-0.25)]) == (255, 0, 0)
    assert tuple(f.color[0, 0]) == (255, 255, 255)             # the background outside
    g = surfcli.render_mesh(quad(), camera=top_camera(), aa=1, style="wireframe", fill="red", hide_lines=False)
    assert tuple(g.color[row_of(0.25), col_of(-0.25)]) == (255, 255, 255)    # no fill without hiding
    np.testing.assert_array_equal(dark(f), dark(g))


# ---------------------------------------------------------------------------
# hidden lines

def sphere(**options):
    return surfcli.param(*SPHERE, **SPHERE_RANGES, grid=(33, 17), size=(W, H), **options)


@pytest.mark.parametrize("style", ["lines", "wireframe"])
@pytest.mark.parametrize("hidden", ["zbuffer", "painter"])
def test_hidden_line_removal_removes_the_lines_behind(style, hidden):
    surface = sphere(aa=1)
    hide = sphere(aa=1, style=style, lines=(12, 7), hidden=hidden)
    show = sphere(aa=1, style=style, lines=(12, 7), hidden=hidden, hide_lines=False)
    dh, ds = dark(hide), dark(show)
    radius = 1.0
    assert (dh & ~ds).sum() == 0 and ds.sum() > 1.15 * dh.sum() > 0
    # every line pixel left is on the near surface (drawn a little toward the eye) ...
    assert np.all(hide.depth[dh] <= surface.depth[dh] + 1e-4)
    # ... while without hiding there are line pixels from the far side, well behind it
    behind = ds & np.isfinite(surface.depth) & (show.depth > surface.depth + 0.5 * radius)
    assert behind.sum() > 20
    assert not (dh & behind).any()


def test_surface_lines_are_the_visible_lines():
    opts = dict(aa=1, lines=(12, 7))
    on = sphere(style="surface+lines", line_color="red", **opts)
    alone = sphere(style="lines", **opts)
    red = (on.color[..., 0] == 255) & (on.color[..., 1] == 0)
    np.testing.assert_array_equal(red, dark(alone))
    # the lines lie on the true sphere, which bulges past the triangles' outline by a pixel at most
    drawn = np.isfinite(sphere(aa=1).depth)
    assert red.sum() > 50 and np.all(grow(drawn)[red])


def test_lines_on_the_surface_are_not_lost_to_z_fighting():
    # a gently curved graph seen from above hides nothing of itself: every line is seen
    opts = dict(grid=(25, 25), size=(160, 120), aa=1, elevation=45, lines=(9, 9))
    on = surfcli.plot("0.5*sin(x)*cos(y)", **BARE, style="surface+lines", line_color="red", **opts)
    bare = surfcli.plot("0.5*sin(x)*cos(y)", **BARE, style="lines", hide_lines=False, **opts)
    red = (on.color[..., 0] == 255) & (on.color[..., 1] == 0)
    assert red.sum() >= 0.99 * dark(bare).sum()


@pytest.mark.parametrize("shade", ["gouraud", "flat", "none"])
@pytest.mark.parametrize("aa", [1, 2, 3])
@pytest.mark.parametrize("style", ["surface+lines", "surface+wireframe"])
def test_surface_styles_with_every_shade_and_aa(shade, aa, style):
    plain = sphere(shade=shade, aa=aa)
    f = sphere(shade=shade, aa=aa, style=style, line_color="red")
    red = (f.color[..., 0] > 200) & (f.color[..., 2] < 60)
    assert red.sum() > 50
    # the depth is the surface's, and the lines' where they reach past the outline
    assert np.all(np.isfinite(f.depth)[np.isfinite(plain.depth)])
    extra = np.isfinite(f.depth) & ~np.isfinite(plain.depth)
    assert np.all(grow(np.isfinite(plain.depth))[extra]) and np.all((f.color[extra] != 255).any(axis=1))
    # away from the lines the surface is unchanged
    far = ~(f.color != plain.color).any(axis=2)
    assert far.sum() > 0.5 * np.isfinite(plain.depth).sum()


def test_lines_are_antialiased_with_aa():
    one = sphere(aa=1, style="lines")
    three = sphere(aa=3, style="lines")
    grey = lambda f: ((f.color.min(axis=2) > 20) & (f.color.max(axis=2) < 235)).sum()
    assert grey(three) > 3 * max(grey(one), 1)


def test_depth_out_holds_line_depth():
    f = sphere(aa=1, style="lines", hide_lines=False)
    np.testing.assert_array_equal(np.isfinite(f.depth), dark(f))
    g = sphere(aa=2, style="lines", hide_lines=False, line_width=3)      # the even-aa depth pass
    inked = (g.color != 255).any(axis=2)
    assert np.isfinite(g.depth).sum() > 50 and np.all(inked[np.isfinite(g.depth)])


def test_line_width():
    thin = sphere(aa=1, style="lines", hide_lines=False)
    wide = sphere(aa=1, style="lines", hide_lines=False, line_width=3)
    assert wide.stats["line_samples"] > 2 * thin.stats["line_samples"]
    assert (dark(thin) & ~dark(wide)).sum() == 0


# ---------------------------------------------------------------------------
# depth cueing

def test_depth_cue_fades_with_depth():
    opts = dict(aa=1, style="lines", hide_lines=False, lines=(16, 9), azimuth=20)
    plain = sphere(**opts)
    cued = sphere(depth_cue=0.8, **opts)
    lines = dark(plain)
    np.testing.assert_array_equal(plain.color[lines], 0)                  # S = 0: no cueing
    contrast = 255 - cued.color.astype(int).max(axis=2)                      # against the white background
    depth = plain.depth
    d = depth[lines]
    c = contrast[lines]
    near, far = d < np.quantile(d, 0.25), d > np.quantile(d, 0.75)
    assert c[near].mean() > c[far].mean() + 40
    assert np.corrcoef(d, c)[0, 1] < -0.8
    assert c.min() >= 255 * 0.2 - 2                                          # never more than S toward the background


# ---------------------------------------------------------------------------
# the line kernel: clipping at the near plane

def test_segments_are_clipped_at_the_near_plane():
    cam = Camera(W, H, look_at((0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
                 perspective(60.0, W / H, 0.1, 100.0))
    mvp = cam.view_projection()
    # from behind the eye (below) to a point in front of it (above the centre)
    pts = np.array([[0.0, -0.5, 1.0], [0.0, 0.5, -5.0], [0.0, 1.0, 2.0], [0.3, 1.0, 3.0]])
    depth = np.full((H, W), np.inf, dtype=np.float32)
    lbuf = np.full((H, W), -1.0, dtype=np.float32)
    n = raster.rasterize_lines(pts, np.array([[0, 1]]), depth, lbuf, mvp, 0.5)
    drawn = lbuf >= 0
    assert n == drawn.sum() > 0
    f = 1 / math.tan(math.radians(30))
    top = int(math.floor((1 - f * 0.5 / 5) * H / 2))           # the front point's row
    rows = np.nonzero(drawn.any(axis=1))[0]
    assert rows.min() >= top - 1 and rows.max() == H - 1      # from it down off the bottom of the picture
    assert np.all(np.nonzero(drawn.any(axis=0))[0] == W // 2 - 1) or drawn[:, W // 2 - 1: W // 2 + 1].sum() == n
    # wholly behind the eye: nothing
    assert raster.rasterize_lines(pts, np.array([[2, 3]]), depth, lbuf, mvp, 0.5) == 0


def test_line_depth_test_against_the_buffer():
    cam = top_camera()
    mvp = cam.view_projection()
    pts = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    depth = np.full((H, W), -1.0, dtype=np.float32)          # everything nearer than the line
    lbuf = np.full((H, W), -1.0, dtype=np.float32)
    assert raster.rasterize_lines(pts, np.array([[0, 1]]), depth, lbuf, mvp, 0.5) == 0
    assert raster.rasterize_lines(pts, np.array([[0, 1]]), depth, lbuf, mvp, 0.5, depth_test=False) > 0


def test_line_settings_are_validated():
    for bad in (dict(style="dots"), dict(lines=(0, 0)), dict(lines=(-1, 3)), dict(line_width=0),
                dict(depth_cue=1.5), dict(depth_cue=-0.1)):
        with pytest.raises(ValueError):
            sphere(aa=1, **bad)


def test_lines_identical_for_every_thread_count():
    a = sphere(aa=3, style="surface+wireframe", threads=1)
    b = sphere(aa=3, style="surface+wireframe", threads=2)
    np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(a.depth, b.depth)
