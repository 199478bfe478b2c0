"""End-to-end rendering through the Python API, checked against hand-derived expectations.

Most tests use an exact camera looking straight down at the plane z = 0 with an
orthographic projection, so the world point seen at every pixel centre is known:
pixel (i, j) shows (x, y) = (HW (2 (i + 0.5) / W - 1), HH (1 - 2 (j + 0.5) / H)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import surfcli
from surfcli.camera import Camera, look_at, orthographic, perspective
from surfcli.mesh import Mesh, MeshError

# the bare surface (no axes, the data's true proportions): these tests look at the surface itself
BARE = dict(axes="none", aspect="equal")

W, H = 64, 48
HW, HH = 1.0, 0.75              # orthographic half window: square pixels of 1/32


def px_x(i):
    return HW * (2 * (np.asarray(i) + 0.5) / W - 1)


def px_y(j):
    return HH * (1 - 2 * (np.asarray(j) + 0.5) / H)


def top_camera(dist=10.0, near=0.1, far=100.0) -> Camera:
    """Orthographic, eye on +z looking down; world x -> right, world y -> up."""
    return Camera(W, H, look_at((0.0, 0.0, dist), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
                  orthographic(HW, HH, near, far))


def bottom_camera(dist=10.0) -> Camera:
    """Orthographic, eye on -z looking up; world x -> LEFT, world y -> up."""
    return Camera(W, H, look_at((0.0, 0.0, -dist), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
                  orthographic(HW, HH, 0.1, 100.0))


def to8(rgb):
    """Expected 8-bit value of [0, 1] colours (clamped)."""
    return np.rint(np.clip(np.asarray(rgb, float), 0, 1) * 255).astype(int)


def assert_color(got, expected, tol=1):
    got = np.asarray(got).astype(int)
    diff = np.abs(got - to8(expected))
    assert diff.max() <= tol, f"got {got.reshape(-1, 3)[:5]} expected {to8(expected).reshape(-1, 3)[:5]}"


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# A plane z = 0 whose grid vertices sit exactly on the pixel centres of columns 3..59 and
# rows 3..43: every pixel in that block is a vertex, so Gouraud shows the lighting formula
# evaluated at the pixel's own world position.
I0_, I1_, J0_, J1_ = 3, 59, 3, 43


def only_these_lights(options: dict) -> dict:
    """Lights given with no ambient one keep an ambient term (--ambient); the lighting-model tests
    here check exactly the lights they give, so they turn that term off."""
    lights = options.get("lights")
    if lights is not None and not any(("ambient" in x or "diffuse" in x) if isinstance(x, str)
                                      else x.kind == "ambient" for x in lights):
        options.setdefault("ambient", 0)
    return options


def vertex_plane(**options):
    only_these_lights(options)
    return surfcli.plot("0", **BARE, x=(float(px_x(I0_)), float(px_x(I1_))),
                        y=(float(px_y(J1_)), float(px_y(J0_))),
                        grid=(I1_ - I0_ + 1, J1_ - J0_ + 1), camera=top_camera(), aa=1, **options)


INNER = (slice(J0_ + 1, J1_), slice(I0_ + 1, I1_))     # pixels strictly inside the plane


def inner_world():
    """(rows, cols, 3) world positions of the INNER pixels (on z = 0)."""
    jj, ii = np.mgrid[J0_ + 1:J1_, I0_ + 1:I1_]
    return np.stack([px_x(ii), px_y(jj), np.zeros(ii.shape)], axis=-1)


def background_mask():
    m = np.ones((H, W), bool)
    m[J0_:J1_ + 1, I0_:I1_ + 1] = False
    return m


def plane(x=(-0.9, 0.9), y=(-0.6, 0.6), grid=(4, 4), expr="0", **options):
    only_these_lights(options)
    options.setdefault("camera", top_camera())
    options.setdefault("aa", 1)
    return surfcli.plot(expr, **BARE, x=x, y=y, grid=grid, **options)


CENTER = (slice(8, 40), slice(10, 54))        # well inside plane() with the top camera

RGB = (1.0, 0.6, 0.3)


# ---------------------------------------------------------------------------
# the Frame

def test_frame_fields():
    f = plane(lights=["ambient 0.5"], color=RGB, background=(0.0, 0.0, 1.0))
    assert f.color.shape == (H, W, 3) and f.color.dtype == np.uint8
    assert f.depth.shape == (H, W) and f.depth.dtype == np.float32
    assert f.camera.width == W and f.camera.height == H
    np.testing.assert_array_equal(f.camera.view, top_camera().view)
    assert f.mesh.n_faces == 18 and f.mesh.n_vertices == 16
    assert f.vertex_colors.shape == (16, 3)
    assert "raster" in f.timings and "shade" in f.timings
    assert f.stats["triangles"] == 18
    assert_color(f.color[0, 0], (0, 0, 1))          # background colour in the corner


# ---------------------------------------------------------------------------
# each light kind on a plane

@pytest.mark.parametrize("shade", ["flat", "gouraud"])
@pytest.mark.parametrize("ambient", [0.3, 0.75])
def test_ambient_only(shade, ambient):
    f = plane(shade=shade, lights=[f"ambient {ambient}"], color=RGB)
    assert_color(f.color[CENTER], np.multiply(ambient, RGB))


def test_shade_none_is_true_color_whatever_the_lights():
    for lights in (["ambient 0.1"], ["directional dir=0,0,1 intensity=3 space=world"], None):
        f = plane(shade="none", lights=lights, color=RGB)
        assert_color(f.color[CENTER], RGB)


@pytest.mark.parametrize("shade", ["flat", "gouraud"])
@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0, 85.0])
def test_directional_world(shade, angle):
    a = math.radians(angle)
    e = (math.sin(a), 0.3 * math.sin(a), math.cos(a))     # angle to +z is not `angle` exactly
    cos_a = e[2] / np.linalg.norm(e)
    f = plane(shade=shade, color=RGB,
              lights=["ambient 0.2", f"directional dir={e[0]},{e[1]},{e[2]} intensity=0.7 space=world"])
    assert_color(f.color[CENTER], np.multiply(0.2 + 0.7 * cos_a, RGB))


@pytest.mark.parametrize("shade", ["flat", "gouraud"])
def test_light_from_below_lights_the_inner_side(shade):
    lights = ["ambient 0.2", "directional dir=0.2,0,-1 intensity=0.6 space=world"]
    cos_a = 1 / math.hypot(0.2, 1)
    # from above the outer side is visible and only the ambient reaches it
    f = plane(shade=shade, color=RGB, lights=lights)
    assert_color(f.color[CENTER], np.multiply(0.2, RGB))
    # from below the inner side is visible, lit by the lamp, in the back colour
    back = (0.2, 0.9, 0.5)
    g = plane(shade=shade, color=RGB, back_color=back, lights=lights, camera=bottom_camera())
    assert_color(g.color[CENTER], np.multiply(0.2 + 0.6 * cos_a, back))
    if shade == "gouraud":
        # Frame.vertex_colors are the OUTER side's colours, whichever side is seen
        np.testing.assert_allclose(g.vertex_colors, np.tile(np.multiply(0.2, RGB), (16, 1)), atol=1e-6)


def test_camera_space_light_follows_the_camera():
    # dir=0,0,1 in camera space points at the eye: it lights whichever side is seen
    light = ["directional dir=0,0,1 intensity=0.8"]
    f = plane(shade="gouraud", color=RGB, lights=light)
    assert_color(f.color[CENTER], np.multiply(0.8, RGB))
    back = (0.5, 0.5, 1.0)
    g = plane(shade="gouraud", color=RGB, back_color=back, lights=light, camera=bottom_camera())
    assert_color(g.color[CENTER], np.multiply(0.8, back))
    # the same light pinned to the world (+z) leaves the inner side dark from below
    h = plane(shade="gouraud", color=RGB, back_color=back, camera=bottom_camera(),
              lights=["directional dir=0,0,1 intensity=0.8 space=world"])
    assert_color(h.color[CENTER], (0, 0, 0))


def test_camera_space_directional_with_a_turned_camera():
    # the plane x = 0 with outer side +x (x_u x x_v = (0,1,0) x (0,0,1)), seen from +x, z up:
    # camera x = world +y, camera z = world +x
    cam = Camera(W, H, look_at((10.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
                 orthographic(HW, HH, 0.1, 100.0))
    kw = dict(u=(-0.9, 0.9), v=(-0.6, 0.6), grid=(3, 3), camera=cam, aa=1, color=(1, 1, 1), ambient=0)
    f = surfcli.param("0", "u", "v", lights=["directional dir=0.6,0,0.8 intensity=1"], **kw)
    assert_color(f.color[CENTER], (0.8, 0.8, 0.8))       # e_world = (0.8, 0.6, 0)
    g = surfcli.param("0", "u", "v", lights=["directional dir=0.6,0,0.8 intensity=1 space=world"], **kw)
    assert_color(g.color[CENTER], (0.6, 0.6, 0.6))       # (0.6, 0, 0.8) . (1, 0, 0)
    h = surfcli.param("0", "u", "v", lights=["directional dir=0.8,0,0.6 intensity=1 space=world"], **kw)
    assert_color(h.color[CENTER], (0.8, 0.8, 0.8))


def point_formula(x, c, i0):
    """Outer-side intensity of the plane z = 0 (n = +z) at points x from a lamp at c."""
    d = np.asarray(c, float) - x
    dist = np.linalg.norm(d, axis=-1)
    cos = np.maximum(d[..., 2] / dist, 0.0)
    return i0 / dist ** 2 * cos


def test_point_light_on_plane():
    c, i0 = (0.3, -0.2, 0.8), 0.5
    f = vertex_plane(shade="gouraud", color=RGB, lights=[f"point pos={c[0]},{c[1]},{c[2]} intensity={i0} space=world"])
    intensity = point_formula(inner_world(), c, i0)
    assert intensity.max() > 2.5 * intensity.min()         # it really varies
    assert_color(f.color[INNER], intensity[..., None] * np.array(RGB))
    # the per-vertex colours are the formula at the vertices
    vi = point_formula(f.mesh.vertices, c, i0)
    np.testing.assert_allclose(f.vertex_colors, np.clip(vi[:, None] * RGB, 0, 1), atol=2e-6)
    assert np.all(f.color[background_mask()] == 255)


def test_point_light_in_camera_space_sits_at_the_eye():
    # camera-space pos 0,0,0 is the eye, world (0, 0, 10)
    f = vertex_plane(shade="gouraud", color=(1, 1, 1), lights=["point pos=0,0,0 intensity=60"])
    intensity = point_formula(inner_world(), (0.0, 0.0, 10.0), 60.0)
    assert_color(f.color[INNER], np.repeat(intensity[..., None], 3, axis=-1))
    # camera-space pos 0,0,-8 is 8 units in front of the eye: world (0, 0, 2)
    g = vertex_plane(shade="gouraud", color=(1, 1, 1), lights=["point pos=0.5,0,-8 intensity=2"])
    intensity = point_formula(inner_world(), (0.5, 0.0, 2.0), 2.0)
    assert_color(g.color[INNER], np.repeat(intensity[..., None], 3, axis=-1))


def test_point_light_below_lights_the_inner_side_only():
    c = (0.1, 0.2, -0.7)
    light = [f"point pos={c[0]},{c[1]},{c[2]} intensity=0.4 space=world", "ambient 0.1"]
    f = vertex_plane(shade="gouraud", color=RGB, lights=light)
    assert_color(f.color[INNER], np.multiply(0.1, RGB))


def test_parallel_point_light():
    a = math.radians(40)
    e = np.array([math.sin(a), 0.0, math.cos(a)])
    i0 = 1.2
    f = vertex_plane(shade="gouraud", color=(1, 1, 1),
                     lights=[f"parallel-point dir={e[0]},{e[1]},{e[2]} at=0,0,2 intensity={i0} space=world"])
    x = inner_world()
    d = (np.array([0, 0, 2.0]) - x) @ e                    # distance from the lighting plane
    intensity = i0 / d ** 2 * math.cos(a)
    assert intensity.max() > 2 * intensity.min()
    assert_color(f.color[INNER], np.repeat(intensity[..., None], 3, axis=-1))


def test_light_color_multiplies_per_channel():
    f = plane(color=(0.5, 1.0, 0.8),
              lights=["directional dir=0,0,1 intensity=0.8 color=1,0.5,0.25 space=world",
                      "ambient 0.2 color=0,1,0"])
    expected = 0.8 * np.array([1, 0.5, 0.25]) * [0.5, 1.0, 0.8] + 0.2 * np.array([0, 1, 0]) * [0.5, 1.0, 0.8]
    assert_color(f.color[CENTER], expected)
    g = plane(color="white", lights=["ambient 1 color=#ff8000"])
    assert_color(g.color[CENTER], (1.0, 128 / 255, 0.0))


@pytest.mark.parametrize("shade", ["flat", "gouraud"])
def test_clamping_at_one(shade):
    f = plane(shade=shade, color=(0.5, 0.2, 0.1), lights=["ambient 3"])
    assert_color(f.color[CENTER], (1.0, 0.6, 0.3))
    g = plane(shade=shade, color=(0.5, 0.2, 0.1),
              lights=["ambient 1", "directional dir=0,0,1 intensity=1 space=world"])
    assert_color(g.color[CENTER], (1.0, 0.4, 0.2))


def test_several_lights_add():
    lights = ["ambient 0.1", "directional dir=0,0,1 intensity=0.2 space=world",
              "directional dir=1,0,1 intensity=0.3 space=world",
              "directional dir=0,0,-1 intensity=0.9 space=world"]      # the inner side only
    f = plane(color=(1, 1, 1), lights=lights)
    v = 0.1 + 0.2 + 0.3 / math.sqrt(2)
    assert_color(f.color[CENTER], (v, v, v))


# ---------------------------------------------------------------------------
# each light kind on a sphere (seen from above, orthographic)

def sphere(**options):
    only_these_lights(options)
    options.setdefault("camera", top_camera())
    options.setdefault("aa", 1)
    return surfcli.param("0.7*cos(u)*cos(v)", "0.7*sin(u)*cos(v)", "0.7*sin(v)",
                         u=(0, 2 * math.pi), v=(-math.pi / 2, math.pi / 2), grid=(97, 49), **options)


def sphere_pixels(r=0.7, inset=0.9):
    """(mask (H, W), outward normals (H, W, 3), points (H, W, 3)) of the upper hemisphere seen from above."""
    jj, ii = np.mgrid[0:H, 0:W]
    x, y = px_x(ii), px_y(jj)
    rho2 = (x * x + y * y) / (r * r)
    mask = rho2 < inset ** 2
    nz = np.sqrt(np.clip(1 - rho2, 0, 1))
    n = np.stack([x / r, y / r, nz], axis=-1)
    return mask, n, n * r


def test_sphere_directional():
    e = unit([0.4, -0.3, 1.0])
    f = sphere(shade="gouraud", color=(1, 1, 1),
               lights=["ambient 0.1", f"directional dir={e[0]},{e[1]},{e[2]} intensity=0.85 space=world"])
    mask, n, _ = sphere_pixels()
    intensity = 0.1 + 0.85 * np.maximum(n @ e, 0)
    # Gouraud over a finite tessellation: within a few levels of the exact per-pixel value
    diff = np.abs(f.color[mask].astype(int) - to8(np.repeat(intensity[mask][:, None], 3, axis=1)))
    assert diff.max() <= 3
    # vertex colours are the lighting of the vertex normals, which are ~ the radial direction
    vn = f.mesh.vertex_normals().astype(float)
    vi = np.clip(0.1 + 0.85 * np.maximum(vn @ e, 0), 0, 1)
    np.testing.assert_allclose(f.vertex_colors[:, 0], vi, atol=1e-5)
    radial = unit(f.mesh.vertices)
    vi = np.clip(0.1 + 0.85 * np.maximum(radial @ e, 0), 0, 1)
    np.testing.assert_allclose(f.vertex_colors[:, 0], vi, atol=6e-3)
    # outside the disc: background
    jj, ii = np.mgrid[0:H, 0:W]
    outside = px_x(ii) ** 2 + px_y(jj) ** 2 > (0.7 * 1.05) ** 2
    assert np.all(f.color[outside] == 255)


def test_sphere_point_light_lights_both_sides():
    # lamp above the north pole: <c - x, n> = 3 z - r^2 / ... < 0 below z = r^2 / c_z, where the
    # INNER side is lit instead, so the outer colours there hold only the ambient
    c = np.array([0.0, 0.0, 1.4])
    f = sphere(shade="gouraud", color=(1, 1, 1),
               lights=["point pos=0,0,1.4 intensity=0.3 space=world", "ambient 0.05"])
    p = f.mesh.vertices
    n = unit(p)
    to_c = c - p
    dist = np.linalg.norm(to_c, axis=1)
    dot = np.einsum("ij,ij->i", to_c / dist[:, None], n)
    outer = 0.05 + 0.3 / dist ** 2 * np.maximum(dot, 0)
    assert outer.max() < 1                           # no clamping: a smooth picture
    np.testing.assert_allclose(f.vertex_colors[:, 0], outer, atol=3e-3)
    low = p[:, 2] < 0.7 ** 2 / 1.4 - 0.05
    np.testing.assert_allclose(f.vertex_colors[low], 0.05, atol=1e-6)
    # the picture (upper part seen from above) follows the same formula per pixel
    mask, nrm, pts = sphere_pixels()
    to_c = c - pts
    dist = np.linalg.norm(to_c, axis=-1)
    intensity = 0.05 + 0.3 / dist ** 2 * np.maximum(np.einsum("...k,...k", to_c, nrm) / dist, 0)
    diff = np.abs(f.color[mask][:, 0].astype(int) - to8(intensity[mask]))
    assert diff.max() <= 4


def test_sphere_flat_face_colours():
    e = unit([0.0, 0.5, 1.0])
    f = sphere(shade="flat", color=(1, 1, 1), lights=[f"directional dir={e[0]},{e[1]},{e[2]} intensity=1 space=world"])
    mask, n, _ = sphere_pixels(inset=0.8)
    # faceted: each pixel is within the spread of face normals around its true normal
    got = f.color[mask][:, 0].astype(int)
    exact = to8(np.maximum(n[mask] @ e, 0))
    assert np.abs(got - exact).max() <= 8
    # and there are far fewer distinct colours than pixels in a Gouraud picture
    g = sphere(shade="gouraud", color=(1, 1, 1), lights=[f"directional dir={e[0]},{e[1]},{e[2]} intensity=1 space=world"])
    assert not np.array_equal(f.color, g.color)


# ---------------------------------------------------------------------------
# flat and Gouraud on a mesh of a few big triangles

APEX = (0.1, 0.05, 0.5)
PYRAMID_V = np.array([(-0.8, -0.6, 0.0), (0.8, -0.6, 0.0), (0.8, 0.6, 0.0), (-0.8, 0.6, 0.0), APEX])
PYRAMID_F = np.array([(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)])
PYR_E = unit([0.3, 0.5, 1.0])
PYR_LIGHTS = ["ambient 0.1", f"directional dir={PYR_E[0]},{PYR_E[1]},{PYR_E[2]} intensity=0.8 space=world"]
PYR_RGB = np.array([0.9, 0.7, 0.5])


def pyramid_frame(**options):
    return surfcli.render_mesh(Mesh(PYRAMID_V, PYRAMID_F), camera=top_camera(), aa=1,
                               lights=PYR_LIGHTS, color=tuple(PYR_RGB), **options)


def barycentric_xy(tri, pts):
    """Barycentric coordinates of 2D points pts (k, 2) in triangle tri (3, 2)."""
    a, b, c = tri
    m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
    st = np.linalg.solve(m, (pts - a).T).T
    return np.column_stack([1 - st.sum(axis=1), st[:, 0], st[:, 1]])


def pixels_inside(tri2d, margin=0.06):
    jj, ii = np.mgrid[0:H, 0:W]
    pts = np.column_stack([px_x(ii).ravel(), px_y(jj).ravel()])
    bc = barycentric_xy(tri2d, pts)
    ok = (bc > margin).all(axis=1)
    return jj.ravel()[ok], ii.ravel()[ok], bc[ok]


def own_face_normals(v, f):
    p = v[f]
    return unit(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))


def lit(normals):
    return np.clip((0.1 + 0.8 * np.maximum(normals @ PYR_E, 0))[:, None] * PYR_RGB, 0, 1)


def test_flat_one_colour_per_triangle_from_the_face_normal():
    f = pyramid_frame(shade="flat")
    fn = own_face_normals(PYRAMID_V, PYRAMID_F)
    expected = lit(fn)
    assert len({tuple(to8(c)) for c in expected}) == 4          # four different colours
    for k, face in enumerate(PYRAMID_F):
        jj, ii, _ = pixels_inside(PYRAMID_V[face][:, :2])
        assert len(jj) > 20
        assert_color(f.color[jj, ii], np.tile(expected[k], (len(jj), 1)))
    assert f.vertex_colors is None


def test_gouraud_vertex_colours_and_interpolation():
    f = pyramid_frame(shade="gouraud")
    # vertex normals: area-weighted average of the seed's face normals (sum of cross products)
    p = PYRAMID_V[PYRAMID_F]
    crosses = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    acc = np.zeros((5, 3))
    for face, c in zip(PYRAMID_F, crosses):
        acc[face] += c
    vn = unit(acc)
    vc = lit(vn)
    np.testing.assert_allclose(f.vertex_colors, vc, atol=2e-6)
    # each pixel is the (here linear, orthographic) interpolation of its triangle's vertex colours
    checked = 0
    for face in PYRAMID_F:
        jj, ii, bc = pixels_inside(PYRAMID_V[face][:, :2])
        expected = bc @ vc[face]
        assert_color(f.color[jj, ii], expected)
        checked += len(jj)
    assert checked > 400
    # Gouraud is not flat here
    assert not np.array_equal(f.color, pyramid_frame(shade="flat").color)


def test_shade_none_on_mesh_is_true_colour():
    f = pyramid_frame(shade="none")
    for face in PYRAMID_F:
        jj, ii, _ = pixels_inside(PYRAMID_V[face][:, :2])
        assert_color(f.color[jj, ii], np.tile(PYR_RGB, (len(jj), 1)))


def test_mesh_vertex_colours_are_the_true_colour():
    cols = np.array([(200, 100, 50, 255)] * 5, dtype=np.uint8)
    mesh = Mesh(PYRAMID_V, PYRAMID_F, colors=cols)
    for shade in ("gouraud", "flat", "none"):
        f = surfcli.render_mesh(mesh, camera=top_camera(), aa=1, shade=shade, lights=["ambient 0.5"])
        expected = np.array([200, 100, 50]) / 255 * (1.0 if shade == "none" else 0.5)
        for face in PYRAMID_F:
            jj, ii, _ = pixels_inside(PYRAMID_V[face][:, :2])
            assert_color(f.color[jj, ii], np.tile(expected, (len(jj), 1)))
    # --color overrides the file's colours
    g = surfcli.render_mesh(mesh, camera=top_camera(), aa=1, shade="none", color=(0, 0, 1))
    jj, ii, _ = pixels_inside(PYRAMID_V[PYRAMID_F[0]][:, :2])
    assert_color(g.color[jj, ii], np.tile([0, 0, 1], (len(jj), 1)))


def test_gouraud_clamps_each_vertex_before_interpolating():
    # one square, two triangles; the lamp gives 2.0 at vertex 0 and 0.5 at the others
    v = np.array([(-0.8, -0.6, 0.0), (0.8, -0.6, 0.0), (0.8, 0.6, 0.0), (-0.8, 0.6, 0.0)])
    faces = np.array([(0, 1, 2), (0, 2, 3)])
    tilt = math.sqrt(1 - 0.25 ** 2)
    normals = np.array([(0, 0, 1), (tilt, 0, 0.25), (0, tilt, 0.25), (-tilt, 0, 0.25)])
    f = surfcli.render_mesh(Mesh(v, faces, normals=normals), camera=top_camera(), aa=1, shade="gouraud",
                            color=(1, 1, 1), lights=["directional dir=0,0,1 intensity=2 space=world"], ambient=0)
    vc = np.array([1.0, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(f.vertex_colors[:, 0], vc, atol=1e-6)
    for face in faces:
        jj, ii, bc = pixels_inside(v[face][:, :2])
        assert_color(f.color[jj, ii][:, 0], bc @ vc[face])


def test_file_normals_are_used(tmp_path):
    # the file's normals differ from the geometric ones (+z everywhere)
    normals = unit([(0.3, 0.0, 1.0), (0.0, -0.4, 1.0), (-0.5, 0.5, 1.0), (0.0, 0.0, 1.0)])
    v = np.array([(-0.8, -0.6, 0.0), (0.8, -0.6, 0.0), (0.8, 0.6, 0.0), (-0.8, 0.6, 0.0)])
    lights = ["directional dir=1,0,1 intensity=1 space=world"]
    e = unit([1, 0, 1])
    f = surfcli.render_mesh(Mesh(v, [(0, 1, 2), (0, 2, 3)], normals=normals), camera=top_camera(),
                            aa=1, color=(1, 1, 1), lights=lights, ambient=0)
    np.testing.assert_allclose(f.vertex_colors[:, 0], np.maximum(normals @ e, 0), atol=1e-6)
    # the same through an OBJ file with vn lines (Z-up, so no axis change)
    path = tmp_path / "quad.obj"
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"vn {x} {y} {z}" for x, y, z in normals]
    lines += ["f 1//1 2//2 3//3", "f 1//1 3//3 4//4"]
    path.write_text("\n".join(lines) + "\n")
    g = surfcli.render_file(path, up="z", camera=top_camera(), aa=1, color=(1, 1, 1), lights=lights, ambient=0)
    for pos, col in zip(g.mesh.vertices, g.vertex_colors):
        k = int(np.argmin(np.linalg.norm(v - pos, axis=1)))
        assert np.linalg.norm(v[k] - pos) < 1e-9
        assert col[0] == pytest.approx(max(normals[k] @ e, 0), abs=1e-5)


def test_file_without_normals_uses_averaged_face_normals(tmp_path):
    path = tmp_path / "pyr.obj"
    lines = [f"v {x} {y} {z}" for x, y, z in PYRAMID_V] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in PYRAMID_F]
    path.write_text("\n".join(lines) + "\n")
    g = surfcli.render_file(path, up="z", camera=top_camera(), aa=1, lights=PYR_LIGHTS, color=tuple(PYR_RGB))
    p = PYRAMID_V[PYRAMID_F]
    crosses = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    acc = np.zeros((5, 3))
    for face, c in zip(PYRAMID_F, crosses):
        acc[face] += c
    vc = lit(unit(acc))
    for pos, col in zip(g.mesh.vertices, g.vertex_colors):
        k = int(np.argmin(np.linalg.norm(PYRAMID_V - pos, axis=1)))
        np.testing.assert_allclose(col, vc[k], atol=1e-5)


# ---------------------------------------------------------------------------
# back colour: the inner side seen from below

def test_back_color_from_below():
    f = plane(shade="none", color=(1, 0, 0), back_color=(0, 1, 0), camera=bottom_camera())
    assert_color(f.color[CENTER], (0, 1, 0))
    g = plane(shade="none", color=(1, 0, 0), back_color=(0, 1, 0))
    assert_color(g.color[CENTER], (1, 0, 0))
    # no back colour: the inner side takes the outer colour
    h = plane(shade="none", color=(0.2, 0.4, 0.6), camera=bottom_camera())
    assert_color(h.color[CENTER], (0.2, 0.4, 0.6))
    k = plane(shade="flat", color=(1, 0, 0), back_color=(0, 0, 1), camera=bottom_camera(),
              lights=["ambient 0.5"])
    assert_color(k.color[CENTER], (0, 0, 0.5))


def test_perspective_correct_interpolation():
    # a triangle steeply inclined in depth, per-vertex colours unlit (shade none): the colour at a
    # pixel is the barycentric mix at the 3D point the pixel's ray hits
    v = np.array([(-1.0, -0.8, 0.0), (1.0, -0.8, 0.0), (0.0, 0.9, -6.0)])
    cols = np.array([(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255)], dtype=np.uint8)
    eye = np.array([0.0, 0.0, 2.0])
    fov = 60.0
    cam = Camera(W, H, look_at(eye, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)), perspective(fov, W / H, 0.5, 20.0))
    f = surfcli.render_mesh(Mesh(v, [(0, 1, 2)], colors=cols), camera=cam, aa=1, shade="none")
    t = math.tan(math.radians(fov) / 2)
    nrm = np.cross(v[1] - v[0], v[2] - v[0])
    checked = 0
    for j in range(H):
        for i in range(W):
            d = np.array([(2 * (i + 0.5) / W - 1) * t * W / H, (1 - 2 * (j + 0.5) / H) * t, -1.0])
            s = ((v[0] - eye) @ nrm) / (d @ nrm)
            hit = eye + s * d
            a = np.linalg.lstsq(np.column_stack([v[1] - v[0], v[2] - v[0]]), hit - v[0], rcond=None)[0]
            bc = np.array([1 - a.sum(), a[0], a[1]])
            if (bc > 0.05).all():
                expected = bc @ (cols[:, :3] / 255.0)
                assert_color(f.color[j, i], expected)
                checked += 1
    assert checked > 100


# ---------------------------------------------------------------------------
# depth

@pytest.mark.parametrize("aa", [1, 2, 3])
def test_depth_orthographic(aa):
    f = plane(x=(-0.5, 0.5), y=(-0.4, 0.4), aa=aa, lights=["ambient 1"])
    d = f.depth
    assert d.dtype == np.float32 and d.shape == (H, W)
    jj, ii = np.mgrid[0:H, 0:W]
    x, y = px_x(ii), px_y(jj)
    inside = (np.abs(x) < 0.47) & (np.abs(y) < 0.37)
    outside = (np.abs(x) > 0.53) | (np.abs(y) > 0.43)
    np.testing.assert_allclose(d[inside], 10.0, rtol=1e-5)
    assert np.all(np.isposinf(d[outside]))


@pytest.mark.parametrize("aa", [1, 2, 3])
def test_depth_perspective_tilted_plane(aa):
    dist, fov = 4.0, 50.0
    cam = Camera(W, H, look_at((0.0, 0.0, dist), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
                 perspective(fov, W / H, 0.5, 20.0))
    f = surfcli.plot("0.2*x + 0.1*y", **BARE, x=(-1.5, 1.5), y=(-1.2, 1.2), grid=(7, 7), camera=cam, aa=aa)
    t = math.tan(math.radians(fov) / 2)
    jj, ii = np.mgrid[0:H, 0:W]
    a = (2 * (ii + 0.5) / W - 1) * t * W / H
    b = (1 - 2 * (jj + 0.5) / H) * t
    # the ray eye + s (a, b, -1) meets z = 0.2 x + 0.1 y at s = dist / (1 + 0.2 a + 0.1 b) = eye depth
    s = dist / (1 + 0.2 * a + 0.1 * b)
    hx, hy = s * a, s * b
    inside = (np.abs(hx) < 1.45) & (np.abs(hy) < 1.15)
    outside = (np.abs(hx) > 1.55) | (np.abs(hy) > 1.25)
    assert inside.sum() > 300 and outside.sum() > 100
    np.testing.assert_allclose(f.depth[inside], s[inside], rtol=1e-4)
    assert np.all(np.isposinf(f.depth[outside]))


def test_depth_is_nearest_surface():
    # two parallel planes z = 0 and z = 1 (the nearer one smaller): depth 9 where it covers
    v = np.array([(-0.9, -0.6, 0), (0.9, -0.6, 0), (0.9, 0.6, 0), (-0.9, 0.6, 0),
                  (-0.4, -0.3, 1), (0.4, -0.3, 1), (0.4, 0.3, 1), (-0.4, 0.3, 1)], float)
    faces = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7)]
    for order in (faces, faces[::-1]):
        f = surfcli.render_mesh(Mesh(v, order), camera=top_camera(), aa=1, shade="none")
        assert f.depth[24, 32] == pytest.approx(9.0, rel=1e-5)
        assert f.depth[24, 5] == pytest.approx(10.0, rel=1e-5)


# ---------------------------------------------------------------------------
# anti-aliasing

EDGE_COL = 10
EDGE_X = float(HW * (2 * (EDGE_COL + 0.4) / W - 1))    # crosses pixel column 10 at 0.4 of its width


def edge_frame(aa):
    return plane(x=(EDGE_X, 0.8), y=(-0.6, 0.6), aa=aa, shade="none", color=(0, 0, 0), background=(1, 1, 1))


def test_aa1_hard_edges():
    f = edge_frame(1)
    assert set(np.unique(f.color)) == {0, 255}
    # the pixel centre of column 10 is right of the edge (inside); column 9 is outside
    assert np.all(f.color[10:38, EDGE_COL] == 0)
    assert np.all(f.color[10:38, EDGE_COL - 1] == 255)
    # a slanted triangle: still only the two colours
    g = surfcli.render_mesh(Mesh([(-0.83, -0.61, 0), (0.71, -0.3, 0), (-0.2, 0.66, 0)], [(0, 1, 2)]),
                            camera=top_camera(), aa=1, shade="none", color=(0, 0, 0))
    assert set(np.unique(g.color)) == {0, 255}


@pytest.mark.parametrize("aa,coverage", [(2, 0.5), (3, 2 / 3), (5, 3 / 5)])
def test_aa_coverage_on_an_edge(aa, coverage):
    # column 10 is covered by the samples to the right of 0.4 of its width
    f = edge_frame(aa)
    expected = 255 * (1 - coverage)
    np.testing.assert_allclose(f.color[10:38, EDGE_COL].astype(float), expected, atol=1.0)


def test_aa3_has_intermediate_colours_along_slanted_edges():
    g = surfcli.render_mesh(Mesh([(-0.83, -0.61, 0), (0.71, -0.3, 0), (-0.2, 0.66, 0)], [(0, 1, 2)]),
                            camera=top_camera(), aa=3, shade="none", color=(0, 0, 0))
    mid = (g.color[..., 0] > 0) & (g.color[..., 0] < 255)
    assert mid.sum() > 30
    levels = set(np.unique(g.color[..., 0][mid]).tolist())
    assert len(levels) >= 4


def test_interior_pixels_identical_for_every_aa():
    lights = ["ambient 0.15", "directional dir=0.2,0.3,1 intensity=0.7 space=world"]
    ref = plane(aa=1, shade="flat", lights=lights, color=RGB).color[CENTER]
    for aa in (2, 3, 4):
        f = plane(aa=aa, shade="flat", lights=lights, color=RGB)
        np.testing.assert_array_equal(f.color[CENTER], ref)


def test_default_aa_is_antialiased():
    g = surfcli.render_mesh(Mesh([(-0.83, -0.61, 0), (0.71, -0.3, 0), (-0.2, 0.66, 0)], [(0, 1, 2)]),
                            camera=top_camera(), shade="none", color=(0, 0, 0))
    mid = (g.color[..., 0] > 0) & (g.color[..., 0] < 255)
    assert mid.sum() > 30


# ---------------------------------------------------------------------------
# holes

def test_log_leaves_a_hole():
    # x = -1 + 2k/19: x < 0 for k <= 9 (log undefined); 10 positive columns remain
    f = surfcli.plot("log(x)", **BARE, x=(-1.0, 1.0), y=(-0.6, 0.6), grid=(20, 5), camera=top_camera(), aa=1)
    assert f.mesh.n_faces == 9 * 2 * 4
    used = f.mesh.vertices[np.unique(f.mesh.faces)]
    assert np.all(np.isfinite(used))
    assert used[:, 0].min() == pytest.approx(1 / 19)
    jj, ii = np.mgrid[0:H, 0:W]
    x, y = px_x(ii), px_y(jj)
    assert np.all(np.isposinf(f.depth[x < 1 / 19 - 0.02]))
    assert np.all(f.color[x < 1 / 19 - 0.02] == 255)
    drawn = (x > 1 / 19 + 0.02) & (x < 0.98) & (np.abs(y) < 0.58)
    assert np.all(np.isfinite(f.depth[drawn]))


def test_nothing_to_draw():
    with pytest.raises(MeshError, match="nothing to draw"):
        surfcli.plot("sqrt(-1 - x^2 - y^2)", **BARE, grid=(5, 5), size=(32, 24), aa=1)
    with pytest.raises(MeshError, match="nothing to draw"):
        surfcli.render_mesh(Mesh(np.full((3, 3), np.nan), [(0, 1, 2)]), size=(32, 24), aa=1)
    with pytest.raises(MeshError, match="nothing to draw"):
        surfcli.render_mesh(Mesh([(0, 0, 0), (1, 1, 1), (2, 2, 2)], [(0, 1, 2)]), size=(32, 24), aa=1)


# ---------------------------------------------------------------------------
# threads

def test_threads_identical_plot():
    kw = dict(grid=(40, 40), size=(W, H), aa=3)
    a = surfcli.plot("sin(x)*cos(y)", **BARE, threads=1, **kw)
    b = surfcli.plot("sin(x)*cos(y)", **BARE, threads=2, **kw)
    np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(a.depth, b.depth)
    c = surfcli.plot("sin(x)*cos(y)", **BARE, threads=2, shade="flat", **kw)
    d = surfcli.plot("sin(x)*cos(y)", **BARE, threads=1, shade="flat", **kw)
    np.testing.assert_array_equal(c.color, d.color)


def test_threads_identical_mesh():
    import trimesh
    m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=40, minor_sections=20)
    mesh = Mesh(m.vertices, m.faces)
    for aa in (1, 2):
        a = surfcli.render_mesh(mesh, size=(W, H), aa=aa, threads=1, azimuth=20, elevation=50)
        b = surfcli.render_mesh(mesh, size=(W, H), aa=aa, threads=2, azimuth=20, elevation=50)
        np.testing.assert_array_equal(a.color, b.color)
        np.testing.assert_array_equal(a.depth, b.depth)
        assert np.isfinite(a.depth).sum() > 300


# ---------------------------------------------------------------------------
# culling

SPHERE = ("cos(u)*cos(v)", "sin(u)*cos(v)", "sin(v)")


def closed_sphere(**options):
    return surfcli.param(*SPHERE, u=(0, 2 * math.pi), v=(-math.pi / 2, math.pi / 2), grid=(33, 17),
                         size=(W, H), **options)


@pytest.mark.parametrize("aa", [1, 3])
def test_back_face_culling_same_picture(aa):
    a = closed_sphere(aa=aa)
    b = closed_sphere(aa=aa, cull="back")
    np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(a.depth, b.depth)
    assert b.stats["culled"] > 0.3 * b.stats["triangles"]
    assert a.stats["culled"] == 0
    assert a.mesh.n_faces == b.mesh.n_faces          # the frame's mesh is before culling


def test_front_face_culling_shows_the_inside():
    a = closed_sphere(aa=1, shade="none", color=(1, 0, 0), back_color=(0, 0, 1))
    b = closed_sphere(aa=1, shade="none", color=(1, 0, 0), back_color=(0, 0, 1), cull="front")
    drawn = np.isfinite(a.depth)
    assert np.all(a.color[drawn] == (255, 0, 0))
    assert np.array_equal(drawn, np.isfinite(b.depth))
    assert np.all(b.color[drawn] == (0, 0, 255))
    assert np.all(b.depth[drawn] >= a.depth[drawn])       # the far side is seen


# ---------------------------------------------------------------------------
# hidden surfaces: --hidden zbuffer | painter | none

def differing(a, b, tol=0):
    """(H, W) bool: pixels whose colours differ by more than tol levels in some channel.

    Drawing with and without the depth test runs the same span arithmetic, so
    a sample drawn by the same triangle has the same bits either way.
    """
    return (np.abs(a.color.astype(int) - b.color.astype(int)) > tol).any(axis=2)


def near_outline(depth):
    """(H, W) bool: pixels within one pixel of one where nothing is drawn at the centre."""
    empty = ~np.isfinite(depth)
    grown = empty.copy()
    grown[1:] |= empty[:-1]
    grown[:-1] |= empty[1:]
    grown[:, 1:] |= empty[:, :-1]
    grown[:, :-1] |= empty[:, 1:]
    grown[1:, 1:] |= empty[:-1, :-1]
    grown[:-1, :-1] |= empty[1:, 1:]
    grown[1:, :-1] |= empty[:-1, 1:]
    grown[:-1, 1:] |= empty[1:, :-1]
    return grown


@pytest.mark.parametrize("shade", ["gouraud", "flat", "none"])
@pytest.mark.parametrize("aa", [1, 2, 3])
@pytest.mark.parametrize("azimuth", [-60, 100])
def test_painter_sphere_same_picture_as_zbuffer(shade, aa, azimuth):
    # the inner side in another colour, so that a back face drawn on top would show
    opts = dict(shade=shade, aa=aa, azimuth=azimuth, back_color="orange")
    z = closed_sphere(**opts)
    p = closed_sphere(hidden="painter", **opts)
    bad = differing(z, p)
    if aa == 1:
        assert not bad.any()
    else:
        # at a sub-sample just inside the outline a back face next to the
        # silhouette can overlap a front face and have the nearer centroid:
        # the centroid sort's inherent error, only on the outline's pixels
        assert bad.sum() <= 8 and not (bad & ~near_outline(z.depth)).any()
    np.testing.assert_array_equal(np.isfinite(z.depth), np.isfinite(p.depth))
    inside = ~bad & np.isfinite(z.depth)
    np.testing.assert_allclose(p.depth[inside], z.depth[inside], rtol=1e-5)


@pytest.mark.parametrize("grid", [(20, 20), (150, 150)])
@pytest.mark.parametrize("aa", [1, 3])
@pytest.mark.parametrize("hidden", ["painter", "none"])
def test_painter_and_culled_sphere_are_the_zbuffers_picture_bit_for_bit(grid, aa, hidden):
    """With --cull back every sample of a closed convex surface is covered by one front face, so the
    painter's order (and no order at all) must give exactly the z-buffer's pixels: Gouraud colours
    interpolated without the depth test once rounded a level apart in hundreds of pixels."""
    opts = dict(u=(0, 2 * math.pi), v=(0, math.pi), grid=grid, size=(400, 300), aa=aa, cull="back")
    xyz = ("cos(u)*sin(v)", "sin(u)*sin(v)", "cos(v)")
    z = surfcli.param(*xyz, **opts)
    p = surfcli.param(*xyz, hidden=hidden, **opts)
    np.testing.assert_array_equal(p.color, z.color)
    np.testing.assert_array_equal(p.depth, z.depth)


def test_painter_sorts_for_every_view():
    # one order for every view would draw the far side last from one of two opposite views
    from surfcli.hidden import centroid_order
    mesh = surfcli.param(*SPHERE, u=(0, 2 * math.pi), v=(-math.pi / 2, math.pi / 2), grid=(9, 5),
                         size=(8, 6), aa=1).mesh
    a = closed_sphere(azimuth=0, aa=1).camera
    b = closed_sphere(azimuth=180, aa=1).camera
    oa = centroid_order(mesh.vertices, mesh.faces, a)
    ob = centroid_order(mesh.vertices, mesh.faces, b)
    assert sorted(oa.tolist()) == list(range(mesh.n_faces))
    assert oa.tolist() != ob.tolist()
    # back to front: eye-space depth of the centroids never increases along the order
    c = mesh.vertices[mesh.faces].mean(axis=1)
    depth = -(c @ a.view[2, :3] + a.view[2, 3])
    assert np.all(np.diff(depth[oa]) <= 1e-12)


GRAPH_EXPR = "exp(-(x^2+y^2)/8)*cos(x)*sin(y)*3"


def graph_frame(**options):
    return surfcli.plot(GRAPH_EXPR, **BARE, x=(-6, 6), y=(-6, 6), grid=(30, 24), size=(W, H),
                        back_color="orange", **options)


@pytest.mark.parametrize("ortho", [False, True])
@pytest.mark.parametrize("elevation", [30, -25])
def test_painter_graph_loop_order_matches_zbuffer(ortho, elevation):
    seen_overdraw = 0
    for azimuth in (-60, 0, 30, 90, 135, 180, -135, -90):
        opts = dict(aa=3, azimuth=azimuth, elevation=elevation, ortho=ortho)
        z = graph_frame(**opts)
        p = graph_frame(hidden="painter", **opts)
        assert not differing(z, p).any(), azimuth
        seen_overdraw += int(differing(z, graph_frame(hidden="none", **opts)).sum())
    assert seen_overdraw > 100          # the views do hide parts of the graph: input order fails


@pytest.mark.parametrize("azimuth", [-60, 45, 150, -120])
def test_graph_loop_order_is_exact_at_every_sample(azimuth):
    """The fixed loop order, drawn without a depth test, wins the same triangle as the z-buffer at every sample."""
    from surfcli import raster
    from surfcli.hidden import graph_order
    from surfcli.sources.function import graph
    mesh = graph(GRAPH_EXPR, x=(-6, 6), y=(-6, 6), grid=(30, 24))
    camera = graph_frame(aa=1, azimuth=azimuth, elevation=20).camera
    mvp = camera.view_projection()
    order = graph_order(mesh.vertices, mesh.faces, mesh.grid, camera)
    assert sorted(order.tolist()) == list(range(mesh.n_faces))
    z = raster.rasterize(mesh.vertices, mesh.faces, 4 * W, 4 * H, matrix=mvp)
    p = raster.rasterize(mesh.vertices, mesh.faces[order], 4 * W, 4 * H, matrix=mvp, depth_test=False)
    drawn = p.prim >= 0
    face = np.where(drawn, order[np.maximum(p.prim, 0) // 2], -1)
    np.testing.assert_array_equal(face, np.where(z.prim >= 0, z.prim // 2, -1))
    # and the fixed order is not the centroid sort (it needs none)
    from surfcli.hidden import centroid_order
    assert order.tolist() != centroid_order(mesh.vertices, mesh.faces, camera).tolist()


def test_painter_graph_with_holes():
    # log leaves a hole: the loop order skips the missing cells
    opts = dict(x=(-3, 3), y=(-3, 3), grid=(25, 25), size=(W, H), aa=3, back_color="orange")
    z = surfcli.plot("log(x^2+y^2)", **BARE, **opts)
    p = surfcli.plot("log(x^2+y^2)", **BARE, hidden="painter", **opts)
    assert not differing(z, p).any()


TORUS = ("(2+cos(v))*cos(u)", "(2+cos(v))*sin(u)", "sin(v)")


def torus_frame(**options):
    return surfcli.param(*TORUS, u=(0, 2 * math.pi), v=(0, 2 * math.pi), grid=(48, 24), size=(W, H),
                         **options)


@pytest.mark.parametrize("shade", ["gouraud", "flat"])
def test_hidden_none_on_a_torus_shows_overdraw(shade):
    z = torus_frame(shade=shade, aa=3)
    n = torus_frame(shade=shade, aa=3, hidden="none")
    drawn = np.isfinite(z.depth)
    np.testing.assert_array_equal(drawn, np.isfinite(n.depth))     # the same outline
    # the far side shows through: the depth seen is farther than the nearest surface
    farther = drawn & (n.depth > z.depth * (1 + 1e-4))
    assert farther.sum() > 0.2 * drawn.sum()
    assert differing(z, n).sum() > 0.2 * drawn.sum()
    assert not (drawn & (n.depth < z.depth * (1 - 1e-4))).any()     # never nearer than the z-buffer


@pytest.mark.parametrize("shade", ["gouraud", "flat", "none"])
@pytest.mark.parametrize("aa", [1, 2, 3])
def test_hidden_none_with_back_face_culling_on_a_sphere(shade, aa):
    """On a closed convex surface culling alone hides everything that the z-buffer hides."""
    opts = dict(shade=shade, aa=aa, back_color="orange")
    z = closed_sphere(**opts)
    c = closed_sphere(hidden="none", cull="back", **opts)
    n = closed_sphere(hidden="none", **opts)
    assert not differing(z, c).any()
    np.testing.assert_allclose(c.depth, z.depth, rtol=1e-5)
    assert c.stats["culled"] > 0.3 * c.stats["triangles"] and n.stats["culled"] == 0
    if shade != "none":
        assert differing(z, n).any()      # without culling the inner side shows somewhere


def test_hidden_is_validated():
    with pytest.raises(ValueError, match="hidden"):
        closed_sphere(hidden="sorted")


# ---------------------------------------------------------------------------
# default camera framing

def framing_objects():
    import trimesh
    box = trimesh.creation.box(extents=(3.0, 1.0, 0.5))
    return {
        "plot": lambda **kw: surfcli.plot("sin(x)*cos(y)", **BARE, grid=(30, 30), **kw),
        "torus": lambda **kw: surfcli.param("(2+cos(v))*cos(u)", "(2+cos(v))*sin(u)", "sin(v)",
                                            u=(0, 2 * math.pi), v=(0, 2 * math.pi), grid=(32, 16), **kw),
        "box": lambda **kw: surfcli.render_mesh(Mesh(box.vertices + [5.0, -2.0, 1.0], box.faces), **kw),
    }


VIEWS = [(-60, 30), (0, 0), (45, 60), (120, -20), (30, 90), (30, -90), (200, 89), (-170, -45)]


def bbox(mask):
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return rows[0], rows[-1], cols[0], cols[-1]


@pytest.mark.parametrize("ortho", [False, True])
@pytest.mark.parametrize("name", ["plot", "torus", "box"])
def test_default_camera_frames_the_object(name, ortho):
    make = framing_objects()[name]
    for az, el in VIEWS:
        f = make(size=(W, H), aa=1, azimuth=az, elevation=el, ortho=ortho)
        mask = np.isfinite(f.depth)
        assert mask.any(), (az, el)
        r0, r1, c0, c1 = bbox(mask)
        assert r0 >= 1 and c0 >= 1 and r1 <= H - 2 and c1 <= W - 2, (name, az, el, (r0, r1, c0, c1))
        assert (c1 - c0 + 1) >= 0.75 * W or (r1 - r0 + 1) >= 0.75 * H, (name, az, el, (r0, r1, c0, c1))
        # the whole object is in front of the camera and inside the depth range
        ndc = f.camera.world_to_clip(f.mesh.vertices)
        ndc = ndc[:, :3] / ndc[:, 3:]
        assert np.all(np.abs(ndc) <= 1.0 + 1e-9), (name, az, el)


def test_default_view_matches_spec_angles():
    # azimuth/elevation: the eye sits in direction (cos el cos az, cos el sin az, sin el) from the centre
    f = surfcli.plot("0", **BARE, x=(-1, 1), y=(-1, 1), grid=(3, 3), size=(W, H), aa=1, azimuth=30, elevation=40)
    eye = f.camera.eye_position()
    d = unit(eye)
    el, az = math.radians(40), math.radians(30)
    np.testing.assert_allclose(d, [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)],
                               atol=1e-9)
    # world z is up on the screen: the view's up row has a positive z component
    assert f.camera.view[1, 2] > 0


def test_zoom_enlarges():
    kw = dict(grid=(30, 30), size=(W, H), aa=1)
    a = surfcli.plot("sin(x)*cos(y)", **BARE, **kw)
    b = surfcli.plot("sin(x)*cos(y)", **BARE, zoom=2.0, **kw)
    c = surfcli.plot("sin(x)*cos(y)", **BARE, zoom=0.5, **kw)
    na, nb, nc = (np.isfinite(f.depth).sum() for f in (a, b, c))
    assert nb > 1.3 * na and nc < 0.4 * na
    np.testing.assert_array_equal(a.camera.view, b.camera.view)
    pa = a.camera.world_to_clip(a.mesh.vertices)
    pb = b.camera.world_to_clip(b.mesh.vertices)
    np.testing.assert_allclose(pb[:, :2] / pb[:, 3:], 2 * pa[:, :2] / pa[:, 3:], rtol=1e-9, atol=1e-12)
    r0, r1, c0, c1 = bbox(np.isfinite(c.depth))
    assert (c1 - c0 + 1) < 0.6 * W and (r1 - r0 + 1) < 0.6 * H


def test_ortho_projection_is_affine():
    f = surfcli.plot("sin(x)*cos(y)", **BARE, grid=(20, 20), size=(W, H), aa=1, ortho=True)
    p = f.camera.projection
    np.testing.assert_allclose(p[3], [0, 0, 0, 1])
    g = surfcli.plot("sin(x)*cos(y)", **BARE, grid=(20, 20), size=(W, H), aa=1)
    np.testing.assert_allclose(g.camera.projection[3], [0, 0, -1, 0])
    assert not np.array_equal(f.color, g.color)


def test_camera_with_size_follows_the_cli_rules():
    """As --camera with --size: the same view at another size of the same aspect ratio; another
    ratio, or a view option beside a camera, is a ValueError naming it (it was silently ignored)."""
    cam = Camera(40, 30, top_camera().view, orthographic(1.0, 0.75, 0.1, 100.0))
    kw = dict(x=(-0.5, 0.5), y=(-0.5, 0.5), grid=(3, 3), aa=1)
    small = surfcli.plot("0", **BARE, camera=cam, **kw)
    f = surfcli.plot("0", **BARE, camera=cam, size=(W, H), **kw)
    assert small.color.shape == (30, 40, 3) and f.color.shape == (H, W, 3) and f.depth.shape == (H, W)
    assert (f.camera.width, f.camera.height) == (W, H)
    np.testing.assert_array_equal(f.camera.projection, cam.projection)
    np.testing.assert_array_equal(f.camera.view, cam.view)
    same = surfcli.plot("0", **BARE, camera=Camera(W, H, cam.view, cam.projection), **kw)
    np.testing.assert_array_equal(f.color, same.color)
    with pytest.raises(ValueError, match="aspect ratio"):
        surfcli.plot("0", **BARE, camera=cam, size=(W, W), **kw)
    for option in ("azimuth", "elevation", "fov", "zoom"):
        with pytest.raises(ValueError, match=option):
            surfcli.plot("0", **BARE, camera=cam, **{option: 30}, **kw)
    with pytest.raises(ValueError, match="ortho"):
        surfcli.render_mesh(small.mesh, camera=cam, ortho=True)


def test_render_file_roundtrip_default_camera(tmp_path):
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=2, radius=2.0)
    path = tmp_path / "ball.stl"
    m.export(path)
    f = surfcli.render_file(path, size=(W, H), aa=1)
    assert f.mesh.n_faces == len(m.faces)
    mask = np.isfinite(f.depth)
    r0, r1, c0, c1 = bbox(mask)
    assert r0 >= 1 and r1 <= H - 2 and (r1 - r0 + 1) >= 0.75 * H


def test_reversed_range_still_shows_the_outer_side_from_above():
    # the graph's outer side faces +z whichever way the x range is written
    f = plane(x=(0.9, -0.9), shade="none", color=(1, 0, 0), back_color=(0, 1, 0))
    assert_color(f.color[CENTER], (1, 0, 0))


# ---------------------------------------------------------------------------
# near-plane clipping through the whole pipeline

def test_nothing_behind_the_camera():
    # eye at the origin looking down -z; a red square in front, a big blue one behind the eye
    v = np.array([(-1, -1, -5), (1, -1, -5), (1, 1, -5), (-1, 1, -5),
                  (-50, -50, 3), (50, -50, 3), (50, 50, 3), (-50, 50, 3)], float)
    cols = np.array([(255, 0, 0, 255)] * 4 + [(0, 0, 255, 255)] * 4, dtype=np.uint8)
    faces = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7), (4, 6, 5), (4, 7, 6)]
    cam = Camera(W, H, look_at((0, 0, 0), (0, 0, -1), (0, 1, 0)), perspective(60.0, W / H, 0.1, 100.0))
    f = surfcli.render_mesh(Mesh(v, faces, colors=cols), camera=cam, aa=1, shade="none")
    drawn = np.isfinite(f.depth)
    assert drawn.sum() > 50
    assert np.all(f.color[drawn] == (255, 0, 0))
    np.testing.assert_allclose(f.depth[drawn], 5.0, rtol=1e-4)


def test_camera_inside_a_torus_clips_and_threads_agree():
    torus = ("(2+cos(v))*cos(u)", "(2+cos(v))*sin(u)", "sin(v)")
    cam = Camera(W, H, look_at((2.0, 0.0, 0.2), (2.0, 1.0, 0.2), (0.0, 0.0, 1.0)),
                 perspective(90.0, W / H, 0.05, 50.0))
    kw = dict(u=(0, 2 * math.pi), v=(0, 2 * math.pi), grid=(48, 24), camera=cam)
    a = surfcli.param(*torus, threads=1, aa=2, **kw)
    b = surfcli.param(*torus, threads=2, aa=2, **kw)
    assert a.stats["clipped"] > 0
    np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(a.depth, b.depth)
    # inside the tube every pixel sees the tube's wall, within the tube's reach
    assert np.all(np.isfinite(a.depth))
    assert a.depth.min() > 0.05 and a.depth.max() < 6.5


@pytest.mark.parametrize("aa", [1, 2, 3])
@pytest.mark.parametrize("threads", [1, 2])
def test_tiles_without_triangles_are_background(aa, threads):
    """A small triangle in a big image: most screen tiles hold no triangle and are cleared by
    the render threads, not beforehand; every pixel outside the triangle's box is the
    background, and its depth +inf."""
    tri = Mesh(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), np.array([[0, 1, 2]]))
    cam = Camera(1500, 400, look_at(np.array([0.2, 0.2, 10.0]), np.array([0.2, 0.2, 0.0]),
                                    np.array([0.0, 1.0, 0.0])), orthographic(8.0, 2.0, 1.0, 20.0))
    bg = (0.2, 0.4, 0.6)
    for _ in range(3):                                   # new images each time, whatever memory they reuse
        f = surfcli.render_mesh(tri, camera=cam, background=bg, color=(1, 0, 0), shade="none", aa=aa,
                                threads=threads)
        drawn = (f.color != np.round(np.array(bg) * 255).astype(np.uint8)).any(axis=2)
        rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
        assert 90 < len(rows) <= 101 and 90 < len(cols) <= 101        # only the triangle (100 px a side) differs
        assert tuple(f.color[rows[0] + 3, cols[0] + 1]) == (255, 0, 0)
        if f.depth is not None:
            assert np.isinf(f.depth[~drawn]).all() and np.isfinite(f.depth[rows[0] + 3, cols[0] + 1])
