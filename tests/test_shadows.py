"""Shadows and the floor (issue 10, section 3): analytic shadow outlines, no acne, no gap, transparent casters.

The scenes are seen from straight above through an orthographic camera, so
each pixel centre is a known point of the ground plane z = 0; its analytic
class (in the shadow of a sphere of radius R at C, or not) is whether the ray
from it toward the light meets the sphere.
"""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from surfcli.cli import cli
from surfcli.mesh import Mesh
from surfcli.render import BudgetError, RenderSettings, make_plan, max_planes, render
from surfcli.shading import parse_light

N = 160
C = np.array([0.3, -0.2, 2.5])
R = 1.0


def plane(half=3.0, z=0.0, cells=8):
    s = np.linspace(-half, half, cells + 1)
    gx, gy = np.meshgrid(s, s, indexing="xy")
    v = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], 1)
    idx = np.arange(v.shape[0]).reshape(cells + 1, cells + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def uv_sphere(center, radius, n_lat=96, n_lon=192):
    th = np.linspace(0, np.pi, n_lat + 1)
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3) * radius + center
    idx = np.arange(v.shape[0]).reshape(n_lat + 1, n_lon)
    j = np.roll(idx, -1, axis=1)
    a, b, c, d = idx[:-1].ravel(), j[:-1].ravel(), j[1:].ravel(), idx[1:].ravel()
    return v, np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])


def cube(lo, hi):
    """A box with four corners of its own per side (so that its vertex normals are its faces')."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])
    sides = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    v = np.concatenate([corners[q] for q in sides])
    f = np.concatenate([[[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]] for k in range(6)])
    return v, f


def join(*parts):
    vs, fs, n = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(np.asarray(f) + n)
        n += len(v)
    return Mesh(np.concatenate(vs), np.concatenate(fs).astype(np.int32))


def settings(light, shadows=True, shade="phong", **kw):
    kw.setdefault("size", (N, N))
    kw.setdefault("color", (1, 1, 1))
    return RenderSettings(shade=shade, aa=1, ortho=True, elevation=90, azimuth=-90,
                          lights=[parse_light(light), parse_light("ambient 0.25")], specular=0.0,
                          shadows=shadows, **kw)


def with_face_alpha(mesh, face_alpha, rgb=(255, 255, 255)):
    """The mesh in white RGBA vertex colours whose alpha is face_alpha (each face's vertices its own),
    the faces less than opaque in rgb."""
    n = mesh.n_vertices
    colors = np.full((n, 4), 255, np.uint8)
    for f, a in zip(mesh.faces, face_alpha):
        colors[f, 3] = np.uint8(round(255 * float(a)))
        if a < 1:
            colors[f, :3] = rgb
    return mesh.with_(colors=colors)


def ground_points(frame):
    """(H, W, 3) world points of the plane z = 0 at the pixel centres (an orthographic camera)."""
    cam = frame.camera
    inv = np.linalg.inv(cam.projection @ cam.view)
    H, W = cam.height, cam.width
    x = 2 * (np.arange(W) + 0.5) / W - 1
    y = 1 - 2 * (np.arange(H) + 0.5) / H
    X, Y = np.meshgrid(x, y)
    ends = []
    for z in (-1.0, 1.0):
        h = np.stack([X, Y, np.full_like(X, z), np.ones_like(X)], -1) @ inv.T
        ends.append(h[..., :3] / h[..., 3:])
    a, b = ends
    t = a[..., 2] / (a[..., 2] - b[..., 2])
    return a + t[..., None] * (b - a)


def in_shadow(points, light_kind, vec):
    """Whether the ray from each point toward the light meets the sphere (C, R)."""
    if light_kind == "point":
        d = vec - points
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    else:
        d = np.broadcast_to(vec / np.linalg.norm(vec), points.shape)
    w = C - points
    t = np.einsum("...i,...i->...", w, d)
    dist = np.linalg.norm(w - t[..., None] * d, axis=-1)
    return (dist < R) & (t > 0)


def boundary_near(points, light_kind, vec, pixel):
    """Whether the analytic class changes within one pixel of each point (16 directions)."""
    here = in_shadow(points, light_kind, vec)
    near = np.zeros(here.shape, bool)
    for a in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        moved = points + pixel * np.array([math.cos(a), math.sin(a), 0.0])
        near |= in_shadow(moved, light_kind, vec) != here
    return near


@pytest.mark.parametrize("shade", ["phong", "gouraud"])
@pytest.mark.parametrize("light_kind, vec", [("directional", np.array([0.4, 0.2, 1.0])),
                                              ("point", np.array([1.2, 0.9, 7.0])),
                                              ("parallel-point", np.array([-0.3, 0.5, 1.0]))])
def test_sphere_shadow_is_the_analytic_outline_within_a_pixel(light_kind, vec, shade):
    mesh = join(plane(), uv_sphere(C, R))
    if light_kind == "point":
        light = f"point {0.7 * float(vec @ vec)} pos={vec[0]},{vec[1]},{vec[2]} space=world"
    elif light_kind == "parallel-point":
        e = vec / np.linalg.norm(vec)                       # the lighting plane 8 units up the light
        light = f"parallel-point {0.7 * 64} dir={vec[0]},{vec[1]},{vec[2]} at={8 * e[0]},{8 * e[1]},{8 * e[2]} " \
                "space=world"
    else:
        light = f"directional 0.7 dir={vec[0]},{vec[1]},{vec[2]} space=world"
    on = render(mesh, settings(light, shade=shade))
    off = render(mesh, settings(light, shadows=False, shade=shade))
    pts = ground_points(on)
    pixel = 2.0 / (on.camera.projection[0, 0] * N)
    ground = np.hypot(pts[..., 0] - C[0], pts[..., 1] - C[1]) > R + 2 * pixel    # not under the sphere
    truth = in_shadow(pts, light_kind, vec)
    lit = on.color[..., 0].astype(float)
    dark = lit < 0.5 * (lit[ground & ~truth].mean() + lit[ground & truth].mean())
    assert (ground & truth).sum() > 500                         # a real shadow in view
    wrong = ground & (dark != truth)
    assert not (wrong & ~boundary_near(pts, light_kind, vec, pixel)).any()
    # beyond the filter's reach (2 pixels): shadowed, only the ambient light; lit, bit-identical
    # to the render without shadows
    far = ~boundary_near(pts, light_kind, vec, 2 * pixel)
    assert np.all(on.color[ground & truth & far] == 64)
    same = ground & ~truth & far
    assert np.array_equal(on.color[same], off.color[same])


@pytest.mark.parametrize("shade", ["gouraud", "flat", "phong"])
def test_nothing_between_the_surface_and_the_light_renders_bit_identically(shade):
    # a cube and a tilted plane, each alone: every lit point sees the light (no acne allowed)
    light = "directional 0.7 dir=0.5,0.35,0.8 space=world"
    for mesh in (join(cube((-1, -1, -1), (1, 1, 1))), join(plane(half=2.0, cells=4))):
        if len(mesh.faces) > 12:
            mesh = mesh.with_(vertices=mesh.vertices + np.c_[np.zeros((len(mesh.vertices), 2)),
                                                              0.4 * mesh.vertices[:, 0]])
        for elevation in (90, 35):
            a = settings(light, shade=shade)
            b = settings(light, shadows=False, shade=shade)
            a.elevation = b.elevation = elevation
            on, off = render(mesh, a), render(mesh, b)
            assert np.array_equal(on.color, off.color), (shade, elevation)


@pytest.mark.parametrize("shade, height", [("gouraud", 1.0), ("phong", 1.0), ("phong", 0.05), ("flat", 0.05)])
def test_a_cube_on_the_floor_casts_a_shadow_that_touches_its_base(shade, height):
    # a thin slab's top is barely above the floor near its base: a bias that lifted the shadow
    # off the base (peter-panning) by a pixel shows there
    mesh = join(cube((-0.5, -0.5, 0.0), (0.5, 0.5, height)))
    light = "directional 0.7 dir=1,0.2,1.2 space=world"                 # the shadow falls toward -x
    on = render(mesh, settings(light, shade=shade, floor=True, floor_color=(1, 1, 1), zoom=0.5))
    pts = ground_points(on)
    lit = on.color[..., 0].astype(int)
    pixel = 2.0 / (on.camera.projection[0, 0] * N)
    x, y = pts[..., 0], pts[..., 1]
    across = np.abs(y) < 0.4                                             # along the middle of the base's edge
    next_to_base = across & (x < -0.5) & (x > -0.5 - 1.5 * pixel)      # the floor's pixels touching it
    assert next_to_base.sum() > 10
    assert lit[next_to_base].max() <= 65, lit[next_to_base]             # in shadow: no gap
    assert lit[across & (x > 1.0)].min() > 100                          # the lit side of the cube


def test_a_transparent_caster_dims_its_shadow_by_one_minus_alpha():
    light = "directional 0.7 dir=0.6,0,1 space=world"
    base = plane(half=3.0, cells=4)
    plate_v, plate_f = plane(half=0.8, z=1.5, cells=1)
    mesh = join(base, (plate_v + [0.8, 0, 0], plate_f))
    n_base = len(base[1])
    values = {}
    for alpha in (1.0, 0.5, 0.25):                   # (vertex alphas 255, 128, 64: the caster's opacity)
        face_alpha = np.ones(len(mesh.faces), np.float32)
        face_alpha[n_base:] = alpha
        m = with_face_alpha(mesh, face_alpha)
        values[alpha] = render(m, settings(light, shade="phong", color=None)).color[..., 0].astype(float)
    lit = render(with_face_alpha(mesh, np.ones(len(mesh.faces))), settings(light, shadows=False, color=None)
                 ).color[..., 0].astype(float)
    dark = values[1.0] < lit - 50                                        # the opaque plate's shadow
    inner = dark.copy()
    for axis in (0, 1):
        for s in (-2, -1, 1, 2):
            inner &= np.roll(dark, s, axis=axis)
    assert inner.sum() > 200
    for alpha in (0.5, 0.25):
        a = round(255 * alpha) / 255                  # the opacity the vertex alpha holds
        expect = values[1.0] + (1 - a) * (lit - values[1.0])
        assert np.abs(values[alpha][inner] - expect[inner]).max() <= 1.0, alpha
    # two plates crossed: (1 - alpha)^2
    big_v, big_f = plane(half=1.2, z=1.8, cells=1)
    plate2 = (big_v + [0.8, 0, 0], big_f)
    two = join(base, (plate_v + [0.8, 0, 0], plate_f), plate2)
    face_alpha = np.ones(len(two.faces), np.float32)
    face_alpha[n_base:] = 0.5
    both = render(with_face_alpha(two, face_alpha), settings(light, color=None)).color[..., 0].astype(float)
    expect = values[1.0] + (1 - 128 / 255) ** 2 * (lit - values[1.0])
    # where the floor is seen bare (the plates are transparent, so seen through them elsewhere)
    bare = render(join(base), settings(light, shadows=False)).color[..., 0]
    seen = render(with_face_alpha(two, face_alpha, rgb=(0, 0, 0)), settings(light, shadows=False, color=None)
                  ).color[..., 0]
    core = inner & (both < lit - 10) & (seen == bare)
    assert core.sum() > 100
    assert np.abs(both[core] - expect[core]).max() <= 1.0


def test_the_floor_lies_under_the_object_and_the_framing_ignores_it():
    mesh = join(uv_sphere(C, R, 12, 24))
    a = render(mesh, RenderSettings(size=(120, 90), aa=1))
    b = render(mesh, RenderSettings(size=(120, 90), aa=1, floor=True, floor_color=(1, 0, 0)))
    assert np.array_equal(a.camera.view, b.camera.view)
    assert np.array_equal(a.camera.projection[:2], b.camera.projection[:2])
    floor = b.mesh.vertices[len(mesh.vertices):]
    assert np.allclose(floor[:, 2], mesh.vertices[:, 2].min())
    assert np.ptp(floor[:, 0]) >= 4 * R
    red = (b.color[..., 0] > 150) & (b.color[..., 1] < 60)
    assert red.sum() > 500 and not ((a.color[..., 0] > 150) & (a.color[..., 1] < 60)).any()


def test_the_budget_counts_the_shadow_maps():
    s = RenderSettings(size=(400, 300), shadows=True)
    plan = make_plan(s, 100, 100, 3)
    plain = plan.bytes()
    plan.shadow_maps = ((1000 * 1000, 0),)
    assert plan.bytes() >= plain + 4_000_000
    mesh = join(uv_sphere(C, R, 12, 24))
    big = (2000, 1500)
    plain = RenderSettings(size=big, aa=1, shade="phong")
    budget = make_plan(plain, mesh.n_vertices, mesh.n_faces, max_planes(plain)).bytes() + (1 << 20)
    lamp = [parse_light("point pos=0,0,9 space=world")]          # a cube map: 6 faces of 2048 x 2048
    render(mesh, RenderSettings(size=big, aa=1, max_memory=budget, shade="phong", lights=lamp))
    with pytest.raises(BudgetError):
        render(mesh, RenderSettings(size=big, aa=1, max_memory=budget, shade="phong", lights=lamp, shadows=True))


@pytest.mark.parametrize("bad", ["-1", "90", "nan", "soft"])
def test_cli_refuses_a_bad_shadow_softness(bad, tmp_path):
    res = CliRunner().invoke(cli, ["plot", "x*y", "--shadows", "--shadow-softness", bad,
                                   "-o", str(tmp_path / "a.png")])
    assert res.exit_code == 2, res.output
    assert "softness" in res.output and "Traceback" not in res.output
    assert len([line for line in res.output.splitlines() if line.strip()]) == 1
    assert not (tmp_path / "a.png").exists()


def test_cli_shadows_floor_and_softness(tmp_path):
    out = tmp_path / "a.png"
    res = CliRunner().invoke(cli, ["plot", "exp(-x*x-y*y)", "--size", "96x72", "--aa", "1", "--floor",
                                   "--floor-color", "red", "--shadows", "--shadow-softness", "2", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.exists()
    res = CliRunner().invoke(cli, ["plot", "x", "--floor-color", "nope", "-o", str(tmp_path / "b.png")])
    assert res.exit_code == 2 and "Traceback" not in res.output


@pytest.mark.parametrize("shade", ["gouraud", "flat", "phong"])
@pytest.mark.parametrize("base", ["map", "texture", "vertex"])
def test_per_sample_base_colours_keep_their_bits_where_unshadowed(shade, base):
    # the split paths (D and S interpolated, a colour map, a texture): a plate over a plane; the
    # plane away from the plate's shadow is as without shadows, the shadow is darker
    from surfcli.texture import Texture
    light = "directional 0.7 dir=0.5,0.2,1 space=world"
    mesh = join(plane(half=3.0, cells=6), plane(half=0.7, z=1.0, cells=2))
    extra = {}
    if base == "map":
        extra["colormap"] = "viridis"
    elif base == "texture":
        rng = np.random.default_rng(1)
        extra["texture"] = Texture(rng.integers(0, 255, (16, 16, 4), dtype=np.uint8))
        mesh = mesh.with_(uv=(mesh.vertices[:, :2] / 6 + 0.5).astype(np.float32))
    else:
        rng = np.random.default_rng(2)
        colors = rng.integers(0, 255, (len(mesh.vertices), 4), dtype=np.uint8)
        colors[:, 3] = 255                               # opaque (an alpha below 255 is an opacity)
        mesh = mesh.with_(colors=colors)
    a, b = settings(light, shade=shade, **extra), settings(light, shadows=False, shade=shade, **extra)
    a.color = b.color = None
    on, off = render(mesh, a), render(mesh, b)
    pts = ground_points(on)
    # the plate's shadow on z = 0: the plate moved by -1 along the light's direction (0.5, 0.2)
    sx, sy = pts[..., 0] + 0.5, pts[..., 1] + 0.2
    shadow = (np.abs(sx) < 0.7) & (np.abs(sy) < 0.7)
    plate = (np.abs(pts[..., 0]) < 0.7 + 0.1) & (np.abs(pts[..., 1]) < 0.7 + 0.1)
    pixel = 2.0 / (on.camera.projection[0, 0] * N)
    near = (np.abs(sx) < 0.7 + 2 * pixel) & (np.abs(sy) < 0.7 + 2 * pixel)
    away = ~near & ~plate
    assert np.array_equal(on.color[away], off.color[away])
    inside = shadow & ~plate & (np.abs(sx) < 0.7 - 2 * pixel) & (np.abs(sy) < 0.7 - 2 * pixel)
    assert inside.sum() > 50
    assert (on.color[inside].astype(int).sum(-1) < off.color[inside].astype(int).sum(-1)).mean() > 0.95


@pytest.mark.parametrize("base", ["map", "texture", "const"])
@pytest.mark.parametrize("shade", ["gouraud", "phong"])
def test_the_floor_keeps_its_colour_under_colour_maps_and_textures(base, shade):
    from surfcli.texture import Texture
    mesh = join(plane(half=1.0, z=0.5, cells=4))
    mesh = mesh.with_(uv=(mesh.vertices[:, :2] / 2 + 0.5).astype(np.float32))
    extra = {"colormap": "viridis"} if base == "map" else {}
    if base == "texture":
        extra["texture"] = Texture(np.full((4, 4, 4), 255, np.uint8))
    frame = render(mesh, RenderSettings(size=(120, 90), aa=1, shade=shade, floor=True, floor_color=(1, 0, 0),
                                        zoom=0.5, lights=[parse_light("ambient 1")], **extra))
    red = (frame.color[..., 0] > 200) & (frame.color[..., 1] < 30) & (frame.color[..., 2] < 30)
    assert red.sum() > 1000, red.sum()


def test_softness_widens_the_penumbra_with_the_distance_to_the_caster():
    vec = np.array([0.4, 0.2, 1.0])
    light = f"directional 0.7 dir={vec[0]},{vec[1]},{vec[2]} space=world"
    mesh = join(plane(), uv_sphere(C, R))
    hard = render(mesh, settings(light)).color[..., 0].astype(int)
    soft = render(mesh, settings(light, shadow_softness=3.0)).color[..., 0].astype(int)
    off = render(mesh, settings(light, shadows=False))
    pts = ground_points(off)
    pixel = 2.0 / (off.camera.projection[0, 0] * N)
    ground = np.hypot(pts[..., 0] - C[0], pts[..., 1] - C[1]) > R + 2 * pixel
    lit = off.color[..., 0].astype(int)
    between = lambda im: ground & (im > 64 + 2) & (im < lit - 2)
    assert between(soft).sum() > 3 * between(hard).sum()
    # the penumbra a 3-degree light casts from 2.5 units up is about 2 x 2.5 tan(3) = 0.26 units wide:
    # far outside it the ground is lit exactly as without shadows, far inside it gets the ambient only
    near = boundary_near(pts, "directional", vec, 0.3) | boundary_near(pts, "directional", vec, 0.15)
    truth = in_shadow(pts, "directional", vec)
    assert np.array_equal(soft[ground & ~truth & ~near], lit[ground & ~truth & ~near])
    assert np.all(soft[ground & truth & ~near] == 64)
