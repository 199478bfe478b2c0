"""Per-pixel shading, specular highlights and colour maps, checked against the formulas.

The lighting model (surfcli/kernels/lighting.py) is restated here in numpy
where a test needs its value; pictures are rendered through the public API
and read at pixels whose world position is known from the frame's camera.
"""

from __future__ import annotations

import numpy as np
import pytest

import surfcli
from surfcli import colormaps
from surfcli.mesh import Mesh
from surfcli.shading import Light

# the bare surface (no axes, the data's true proportions): these tests look at the surface itself
BARE = dict(axes="none", aspect="equal")


def pixel_of(camera, point) -> tuple[float, float]:
    """(column, row) of a world point's projection, in pixel units (pixel centres at k + 0.5)."""
    c = camera.view_projection() @ np.append(point, 1.0)
    ndc = c[:3] / c[3]
    return (ndc[0] + 1) / 2 * camera.width, (1 - ndc[1]) / 2 * camera.height


def ray(camera, col: float, row: float) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) in world space of the ray through pixel position (col, row)."""
    inv = np.linalg.inv(camera.view_projection())
    x = 2 * col / camera.width - 1
    y = 1 - 2 * row / camera.height
    a = inv @ np.array([x, y, -1.0, 1.0])
    b = inv @ np.array([x, y, 1.0, 1.0])
    a, b = a[:3] / a[3], b[:3] / b[3]
    return a, (b - a) / np.linalg.norm(b - a)


def plane(n: int = 2, size: float = 1.0) -> Mesh:
    """The square [-size, size]^2 at z = 0, normal +z, as an n x n grid."""
    t = np.linspace(-size, size, n)
    x, y = np.meshgrid(t, t)
    v = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    from surfcli.mesh import grid_faces
    return Mesh(v, grid_faces(n, n), normals=np.tile([0.0, 0.0, 1.0], (n * n, 1)))


SUN = Light("directional", 1.0, direction=(0.3, -0.4, 1.0), space="world")
TOP = dict(azimuth=-90.0, elevation=90.0, aa=1, size=(160, 160), ambient=0)


# ------------------------------------------------------------------ shade modes agree on a plane

@pytest.mark.parametrize("ks", [0.0, 0.4])
def test_gouraud_flat_and_phong_agree_on_a_plane(ks):
    """Constant normal, directional light, parallel view: the model is one value everywhere."""
    shots = {shade: surfcli.render_mesh(plane(5), shade=shade, lights=[SUN], specular=ks, ortho=True,
                                        color=(0.8, 0.5, 0.2), **TOP).color
             for shade in ("gouraud", "flat", "phong")}
    inside = shots["flat"][40:120, 40:120].reshape(-1, 3)
    assert (inside == inside[0]).all()
    e = np.array(SUN.direction) / np.linalg.norm(SUN.direction)
    h = (e + [0, 0, 1]) / np.linalg.norm(e + [0, 0, 1])
    expected = np.clip(e[2] * np.array([0.8, 0.5, 0.2]) + ks * h[2] ** 40.0, 0, 1)
    np.testing.assert_allclose(inside[0] / 255.0, expected, atol=0.6 / 255)
    for shade in ("gouraud", "phong"):
        d = np.abs(shots[shade].astype(int) - shots["flat"].astype(int))
        assert d.max() <= 1, shade


def test_specular_only_adds_light_and_is_ignored_unlit():
    kw = dict(grid=(30, 30), size=(90, 60))
    a = surfcli.plot("sin(x)*cos(y)", **BARE, **kw).color
    c = surfcli.plot("sin(x)*cos(y)", **BARE, specular=0.5, **kw).color
    assert (c.astype(int) >= a.astype(int)).all() and (c != a).any()     # highlights only add light
    unlit = surfcli.plot("sin(x)*cos(y)", **BARE, shade="none", **kw).color
    np.testing.assert_array_equal(surfcli.plot("sin(x)*cos(y)", **BARE, shade="none", specular=0.9, **kw).color, unlit)


# ------------------------------------------------------------------ the highlight's peak

def test_phong_highlight_peak_on_a_sphere():
    """Black base colour: the picture is S alone.  Its brightest pixel is where n = h, worth KS."""
    from surfcli.sources.function import parametric
    sphere = parametric("cos(u)*cos(v)", "sin(u)*cos(v)", "sin(v)", (0, 2 * np.pi), (-np.pi / 2, np.pi / 2),
                        (241, 241))
    ks, p = 0.8, 60.0
    sun = Light("directional", 1.0, direction=(0.5, 0.3, 1.0), space="camera")
    f = surfcli.render_mesh(sphere, shade="phong", lights=[sun], specular=ks, shininess=p, color="black", background="black",
                            ortho=True, ambient=0, aa=1, size=(301, 301))
    img = f.color[:, :, 0].astype(float)
    j, i = np.unravel_index(np.argmax(img), img.shape)
    # n = h: h in eye space, then in world space (the rotation's inverse is its transpose)
    e = np.array(sun.direction) / np.linalg.norm(sun.direction)
    h_eye = (e + [0, 0, 1]) / np.linalg.norm(e + [0, 0, 1])
    h = f.camera.view[:3, :3].T @ h_eye
    col, row = pixel_of(f.camera, h)                # the unit sphere's point with normal h
    assert abs(i + 0.5 - col) <= 1.0 and abs(j + 0.5 - row) <= 1.0, ((i, j), (col, row))
    # the formula's value at that pixel centre: KS (n . h)^P with the sphere's true normal there
    o, d = ray(f.camera, i + 0.5, j + 0.5)
    b = o @ d
    t = -b - np.sqrt(b * b - (o @ o - 1))
    n = o + t * d
    expected = 255 * ks * (n @ h) ** p
    assert abs(img[j, i] - expected) <= 1.0, (img[j, i], expected)
    assert expected > 0.99 * 255 * ks


def test_highlight_on_a_plane_under_perspective():
    """A plane, a directional light, a perspective eye: the peak is where the mirror direction
    of the light meets the eye, and it is worth KS."""
    ks, p = 0.5, 200.0
    sun = Light("directional", 1.0, direction=(-0.3, 0.6, 0.6), space="world")
    f = surfcli.render_mesh(plane(3, 4.0), shade="phong", lights=[sun], specular=ks, shininess=p, color="black",
                            background="black", ambient=0, aa=1, size=(400, 300), azimuth=-60, elevation=35)
    img = f.color[:, :, 0].astype(float)
    j, i = np.unravel_index(np.argmax(img), img.shape)
    e = np.array(sun.direction) / np.linalg.norm(sun.direction)
    mirror = 2 * e[2] * np.array([0, 0, 1.0]) - e            # v at the peak: n = h means v = reflect(e)
    eye = -f.camera.view[:3, :3].T @ f.camera.view[:3, 3]
    x = eye - (eye[2] / mirror[2]) * mirror                  # on z = 0, seen along -mirror
    col, row = pixel_of(f.camera, x)
    # the 8-bit peak is a plateau several pixels long: its centre is the maximum
    top = np.argwhere(img >= img.max() - 0.5)
    cj, ci = top.mean(axis=0) + 0.5
    assert abs(ci - col) <= 1.0 and abs(cj - row) <= 1.0, ((ci, cj), (col, row))
    o, d = ray(f.camera, i + 0.5, j + 0.5)
    q = o - (o[2] / d[2]) * d
    v = (eye - q) / np.linalg.norm(eye - q)
    hh = (e + v) / np.linalg.norm(e + v)
    assert abs(img[j, i] - 255 * ks * hh[2] ** p) <= 1.0


def test_specular_takes_the_light_colour_not_the_surface_colour():
    red_light = Light("directional", 1.0, color=(1.0, 0.2, 0.2), direction=(0, 0, 1.0), space="camera")
    f = surfcli.render_mesh(plane(3), shade="phong", lights=[red_light], specular=1.0, shininess=1.0,
                            color=(0, 0, 1.0), ortho=True, **TOP)
    px = f.color[80, 80].astype(float) / 255
    # D = (1, .2, .2) * cos, c0 = blue; S = light colour * KS * (n.h)^P, with n = h = e = v here
    np.testing.assert_allclose(px, np.clip([0 + 1.0, 0 + 0.2, 0.2 + 0.2], 0, 1), atol=1 / 255)


def test_back_side_is_lit_with_the_reversed_normal():
    """Seen from below, a plane shows its inner side, lit by a light below it."""
    below = Light("directional", 1.0, direction=(0, 0, 1.0), space="camera")
    kw = dict(lights=[below], ortho=True, aa=1, size=(64, 64), ambient=0, azimuth=-90, elevation=-90,
              color="red", back_color=(0, 1.0, 0), specular=0)
    for shade in ("phong", "gouraud", "flat"):
        px = surfcli.render_mesh(plane(3), shade=shade, **kw).color[32, 32]
        assert tuple(px) == (0, 255, 0), shade


# ------------------------------------------------------------------ colour maps

def value_at(camera, col, row):
    """World x of the plane z = 0 at a pixel position (parallel view from above)."""
    o, d = ray(camera, col, row)
    return (o - (o[2] / d[2]) * d)[0]


@pytest.mark.parametrize("name", ["viridis", "gnuplot", "coolwarm", "turbo"])
def test_colormap_plot_reproduces_the_map_entries(name):
    f = surfcli.plot("0*x", **BARE, x=(0, 1), y=(0, 0.1), grid=(9, 3), colormap=name, color_by="x", clim=(0, 1),
                     shade="none", ortho=True, azimuth=-90, elevation=90, aa=1, size=(512, 64))
    table = colormaps.table(name)
    entries = np.clip(np.floor(table.astype(np.float64) * 255 + 0.5), 0, 255).astype(np.uint8)
    checked = 0
    for i in range(f.camera.width):
        t = value_at(f.camera, i + 0.5, 32.5)
        if not 0 < t < 1 or abs(t * 256 - round(t * 256)) < 1e-3:
            continue                                        # outside, or on an entry's edge
        k = min(int(np.floor(t * 256)), 255)
        np.testing.assert_array_equal(f.color[32, i], entries[k], err_msg=f"column {i}, t {t}")
        checked += 1
    assert checked > 300


def test_colormap_bands_are_sharp_under_gouraud():
    """The value is looked up per sample: with aa 1 and no light, every pixel is a map entry."""
    f = surfcli.plot("sin(x)*cos(y)", **BARE, grid=(20, 20), colormap="jet", shade="none", aa=1, size=(120, 90))
    entries = {tuple(c) for c in np.clip(np.floor(colormaps.table("jet").astype(np.float64) * 255 + 0.5),
                                         0, 255).astype(int)}
    drawn = f.color[np.isfinite(f.depth)]
    assert {tuple(c) for c in drawn.astype(int)} <= entries


def test_clim_clamps_to_the_end_colours():
    f = surfcli.plot("0*x", **BARE, x=(0, 1), y=(0, 0.2), grid=(5, 5), colormap="viridis", color_by="x", clim=(0.4, 0.6),
                     shade="none", ortho=True, azimuth=-90, elevation=90, aa=1, size=(200, 40))
    ends = np.clip(np.floor(colormaps.table("viridis")[[0, -1]].astype(np.float64) * 255 + 0.5), 0, 255)
    row = f.color[20]
    inside = np.isfinite(f.depth[20])
    cols = np.flatnonzero(inside)
    np.testing.assert_array_equal(row[cols[2]], ends[0])
    np.testing.assert_array_equal(row[cols[-3]], ends[1])


def test_undefined_values_draw_the_nan_colour():
    f = surfcli.plot("0*x", **BARE, x=(-1, 1), y=(0, 0.2), grid=(21, 5), colormap="viridis", color_by="x < 0 ? 1/0 : x",
                     shade="none", ortho=True, azimuth=-90, elevation=90, aa=1, size=(200, 40),
                     nan_color="magenta")
    left = pixel_of(f.camera, [-0.5, 0.1, 0])
    right = pixel_of(f.camera, [0.5, 0.1, 0])
    assert tuple(f.color[int(left[1]), int(left[0])]) == (255, 0, 255)
    assert tuple(f.color[int(right[1]), int(right[0])]) != (255, 0, 255)
    assert np.isfinite(f.depth[int(right[1]), int(right[0])])


def test_lit_colormap_is_the_map_colour_times_the_light():
    f = surfcli.plot("0*x", **BARE, x=(0, 1), y=(0, 0.125), grid=(5, 5), colormap="viridis", color_by="x", clim=(0, 1),
                     shade="gouraud", lights=[SUN], ambient=0, ortho=True, azimuth=-90, elevation=90, aa=1,
                     size=(256, 32))
    e = np.array(SUN.direction) / np.linalg.norm(SUN.direction)
    for col in (40, 100, 200):
        t = value_at(f.camera, col + 0.5, 16.5)
        k = int(np.floor(t * 256))
        expected = np.floor(np.clip(e[2] * colormaps.table("viridis")[k].astype(np.float64), 0, 1) * 255 + 0.5)
        assert np.abs(f.color[16, col].astype(float) - expected).max() <= 1, col


def test_param_colors_by_its_parameters():
    f = surfcli.param("u", "v", "0", u=(0, 1), v=(0, 1), grid=(5, 5), colormap="gray", color_by="v",
                      shade="none", ortho=True, azimuth=-90, elevation=90, aa=1, size=(64, 64))
    column = f.color[:, 32, 0].astype(int)
    drawn = column[np.isfinite(f.depth[:, 32])]
    assert drawn[0] > 200 and drawn[-1] < 50              # v = 1 at the top (white), 0 at the bottom
    assert (np.diff(drawn) <= 0).all()


# ------------------------------------------------------------------ pipeline: fragment operations, derivatives

def _quad(z=0.0):
    clip = np.array([[-1, -1, z, 1], [1, -1, z, 1], [1, 1, z, 1], [-1, 1, z, 1]], dtype=float)
    return clip, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)


def test_fragment_operations():
    from surfcli.kernels.program import OP_DEPTH, OP_TEST
    from surfcli.raster import new_target, rasterize
    clip, faces = _quad(0.0)
    var = np.ones((4, 1), dtype=np.float32)
    t = rasterize(clip, faces, 8, 8, var, op=OP_DEPTH)
    assert np.isfinite(t.depth).all() and (t.prim == -1).all() and (t.planes == 0).all()
    # test without write: a nearer quad passes but leaves the depth; a farther one fails
    near, _ = _quad(-0.5)
    t2 = rasterize(near, faces, 8, 8, var * 2, op=OP_TEST, target=t)
    assert (t2.depth == 0).all() and (t2.prim >= 0).all() and (t2.planes == 2).all()
    far, _ = _quad(0.5)
    t3 = rasterize(far, faces, 8, 8, var * 3, op=OP_TEST, target=new_target(8, 8, 1))
    assert (t3.prim >= 0).all()                           # against a cleared buffer: passes
    t4 = rasterize(far, faces, 8, 8, var * 3, op=OP_TEST, target=t2)
    assert (t4.planes == 2).all()                         # behind the kept depth: fails


def test_derivative_planes_match_finite_differences():
    """A perspective quad with varyings (u, v) of one projective map: the fill's d/dx, d/dy
    planes (ds/dx, ds/dy, dt/dx, dt/dy per sample step) equal the differences of the values."""
    from surfcli.raster import rasterize
    w = np.array([1.0, 3.0, 3.0, 1.0])
    clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1]], dtype=float) * w[:, None]
    faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    # u / w and v / w planar over the square (one map for both triangles)
    var = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0 / 3.0]], dtype=np.float32)
    t = rasterize(clip, faces, 64, 48, var, derivatives=2)
    assert t.planes.shape[0] == 6
    for k in range(2):
        a = t.planes[k].astype(float)
        ddx = (a[1:-1, 2:] - a[1:-1, :-2]) / 2
        ddy = (a[2:, 1:-1] - a[:-2, 1:-1]) / 2
        np.testing.assert_allclose(t.planes[2 + 2 * k][1:-1, 1:-1], ddx, rtol=2e-3, atol=2e-5)
        np.testing.assert_allclose(t.planes[3 + 2 * k][1:-1, 1:-1], ddy, rtol=2e-3, atol=2e-5)
    np.testing.assert_allclose(t.planes[3], 0, atol=1e-7)                 # u depends on x alone
    assert np.abs(t.planes[4]).max() > 1e-3 and np.abs(t.planes[5]).max() > 1e-3   # v on both


# ------------------------------------------------------------------ the budget from the pass plan

def test_budget_follows_the_pass_plan():
    from surfcli.api import preflight
    from surfcli.render import BudgetError, RenderSettings, make_plan, max_planes
    big = RenderSettings(size=(6000, 4000), aa=3)
    preflight(big)                                        # tiles resolve as drawn: no full-size samples
    need = make_plan(big, 0, 0, max_planes(big)).bytes()
    # the peak is Frame.depth's pass at one sample per pixel (15 bytes a pixel with the image):
    # nowhere near the 9 samples x 12 bytes a pixel of whole-frame sample buffers
    assert 6000 * 4000 * 15 <= need < 6000 * 4000 * 16
    lines = RenderSettings(size=(6000, 4000), aa=3, style="surface+lines")
    assert make_plan(lines, 0, 0, 3).bytes() > 18000 * 12000 * 8        # whole-frame samples
    with pytest.raises(BudgetError, match="budget"):
        preflight(lines)


def test_manifest_is_what_registry_aot_and_warmup_use(monkeypatch):
    from surfcli.kernels import aot, manifest, registry
    assert set(registry._names()) == set(manifest.KERNELS)
    assert aot.EXPORTS is manifest.KERNELS
    for name, (module, ret, params) in manifest.KERNELS.items():
        assert name in registry.KERNELS[module]
        assert manifest.signature(name) == f"{ret}({', '.join(t for _, t in params)})"
    # the warm-up asks each JIT dispatcher for exactly its manifest signature (recorded by
    # stand-ins, so that no kernel is really compiled here)
    from types import SimpleNamespace

    from numba.core import sigutils

    from surfcli.kernels import warm
    asked = {}

    def stand_in(name):
        return SimpleNamespace(signatures=[], stats=SimpleNamespace(cache_misses={}),
                               compile=lambda args, name=name: asked.setdefault(name, args))
    fake = SimpleNamespace(kind="jit", **{name: stand_in(name) for name in manifest.KERNELS})
    monkeypatch.setattr(registry, "get", lambda kind=None: fake)
    warm.ensure_compiled()
    assert set(asked) == set(manifest.KERNELS)
    for name, args in asked.items():
        assert args == tuple(sigutils.normalize_signature(manifest.signature(name))[0]), name

def test_phong_vertex_colours_and_a_back_colour():
    """Per-vertex colours outside, --back-color inside: each side shows its own under Phong."""
    m = plane(3)
    m = m.with_(colors=np.tile(np.array([255, 0, 0, 255], dtype=np.uint8), (m.n_vertices, 1)))
    light = Light("directional", 1.0, direction=(0, 0, 1.0), space="camera")
    kw = dict(lights=[light], ortho=True, aa=1, size=(64, 64), ambient=0, shade="phong", specular=0)
    above = surfcli.render_mesh(m, azimuth=-90, elevation=90, back_color=(0, 1.0, 0), **kw).color[32, 32]
    below = surfcli.render_mesh(m, azimuth=-90, elevation=-90, back_color=(0, 1.0, 0), **kw).color[32, 32]
    assert tuple(above) == (255, 0, 0) and tuple(below) == (0, 255, 0)


def test_a_value_undefined_everywhere_warns():
    from surfcli.notices import SurfcliWarning
    with pytest.warns(SurfcliWarning, match="undefined"):
        f = surfcli.plot("x*y", **BARE, grid=(5, 5), size=(32, 24), aa=1, shade="none", color_by="1/0", nan_color="red")
    drawn = f.color[np.isfinite(f.depth)]
    assert len(drawn) and (drawn == [255, 0, 0]).all()
