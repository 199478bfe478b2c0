"""Textured surfaces: the sampling kernel against OpenGL's rules, exact texels at 1:1, mip
selection when minified, meshes with several textured parts, and bad textures."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import surfcli
from surfcli.camera import Camera, look_at, orthographic
from surfcli.cli import cli
from surfcli.kernels.program import FILTERS, WRAPS
from surfcli.mesh import Mesh
from surfcli.texture import Texture, pyramid, sample_reference

# the bare surface (no axes, the data's true proportions): these tests look at the surface itself
BARE = dict(axes="none", aspect="equal")


def square(w: float, h: float) -> Mesh:
    """The rectangle [0, w] x [0, h] at z = 0 with s = x / w, t = y / h."""
    v = np.array([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0]], dtype=float)
    uv = v[:, :2] / [w, h]
    return Mesh(v, np.array([[0, 1, 2], [0, 2, 3]]), uv=uv)


def screen_camera(w: int, h: int, scale: float = 1.0) -> Camera:
    """A parallel camera that maps world [0, w / scale] x [0, h / scale] onto a w x h image."""
    cx, cy = 0.5 * w / scale, 0.5 * h / scale
    view = look_at(np.array([cx, cy, 10.0]), np.array([cx, cy, 0.0]), np.array([0.0, 1.0, 0.0]))
    return Camera(w, h, view, orthographic(cx, cy, 1.0, 20.0))


def rgba(rng, h, w):
    img = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
    img[..., 3] = 255
    return img


# ------------------------------------------------------------------ the kernel against the reference

def kernel_samples(pyr, s, t, filt, wrap, d=None, materials=1):
    """RGB of the texture kernel (the shade stage's texture pass) at samples (s, t) with
    derivatives d (k, 4) = ds/dx, dt/dx, ds/dy, dt/dy, as one row of samples.  With one
    material the pass takes its fast path; with more (all alike, the faces on the first) its
    general loop."""
    from surfcli.kernels.texture import _texture_pass
    k = len(s)
    d = np.zeros((k, 4)) if d is None else np.asarray(d, dtype=float)
    vbuf = np.zeros((6, 1, k), dtype=np.float32)
    vbuf[0, 0], vbuf[1, 0] = s, t
    vbuf[2, 0], vbuf[3, 0], vbuf[4, 0], vbuf[5, 0] = d[:, 0], d[:, 2], d[:, 1], d[:, 3]    # the fill's order
    prim = np.zeros((1, k), dtype=np.int32)
    cbuf = np.zeros((3, 1, k), dtype=np.float32)
    _texture_pass(prim, vbuf, 0, 2, FILTERS[filt], WRAPS[wrap], pyr.texels, pyr.levels,
                  np.ones((materials, 4), np.float32), np.array([[0, len(pyr.levels)]] * materials, dtype=np.int64),
                  np.zeros(1, dtype=np.int32), 0, 0, 1, k, cbuf)
    return cbuf[:, 0, :].T.astype(np.float64)


def reference_rgb(pyr, s, t, filt, wrap, d):
    """The numpy reference at the float32 coordinates the buffers hold."""
    f32 = lambda a: np.asarray(a, dtype=np.float32).astype(np.float64)   # noqa: E731
    return sample_reference(pyr, f32(s), f32(t), filt, wrap, f32(d[:, 0]), f32(d[:, 1]), f32(d[:, 2]),
                            f32(d[:, 3]))[:, :3]


@pytest.mark.parametrize("filt", list(FILTERS))
@pytest.mark.parametrize("wrap", list(WRAPS))
@pytest.mark.parametrize("materials", [1, 2])
def test_kernel_sampling_is_the_reference(filt, wrap, materials):
    rng = np.random.default_rng(7)
    pyr = pyramid(Texture(rgba(rng, 13, 20)))
    s = rng.uniform(-1.5, 2.5, 300)
    t = rng.uniform(-1.5, 2.5, 300)
    d = rng.uniform(-0.4, 0.4, (300, 4)) * rng.choice([0.001, 0.05, 1.0], (300, 1))
    d[::7, 0] = np.nan                   # no derivatives (a triangle magnified everywhere): level 0
    got = kernel_samples(pyr, s, t, filt, wrap, d, materials)
    ref_d = d.copy()
    ref_d[::7] = 0.0
    np.testing.assert_allclose(got, reference_rgb(pyr, s, t, filt, wrap, ref_d), atol=2e-6)


@pytest.mark.parametrize("filt", list(FILTERS))
def test_one_material_fast_path_is_the_general_loop_bit_for_bit(filt):
    """The texture pass has a fast path for a program of one material; the same samples through
    its general loop (two materials alike) must give the same bits, minified or not, at
    non-finite coordinates and across the level's edges."""
    rng = np.random.default_rng(11)
    pyr = pyramid(Texture(rgba(rng, 64, 48)))
    k = 2000
    s = rng.uniform(-1.5, 2.5, k)
    t = rng.uniform(-1.5, 2.5, k)
    d = rng.uniform(-0.2, 0.2, (k, 4)) * rng.choice([0.0005, 0.01, 0.1, 1.0], (k, 1))
    d[::5, 0] = np.nan
    s[::97] = np.nan
    t[::89] = np.inf
    for wrap in WRAPS:
        one = kernel_samples(pyr, s, t, filt, wrap, d, 1)
        two = kernel_samples(pyr, s, t, filt, wrap, d, 2)
        assert np.array_equal(one.view(np.uint64), two.view(np.uint64))
        assert (one[::97] == 0).all() and len(np.unique(one, axis=0)) > k // 10      # really sampled


def test_trilinear_blends_two_levels():
    rng = np.random.default_rng(3)
    pyr = pyramid(Texture(rgba(rng, 32, 32)))
    s, t = np.array([0.3] * 3), np.array([0.6] * 3)
    # rho = 32 * 0.09 = 2.88: levels 1 and 2, weights 0.47 / 0.53 - neither level alone
    d = np.array([[0.09, 0.0, 0.0, 0.01], [1 / 16, 0.0, 0.0, 0.0], [1 / 8, 0.0, 0.0, 0.0]])
    got, one, two = kernel_samples(pyr, s, t, "trilinear", "repeat", d)        # rho 2.88, 2 (level 1), 4 (level 2)
    f = np.log2(np.float64(np.float32(0.09)) * 32.0) - 1
    np.testing.assert_allclose(got, (1 - f) * one + f * two, atol=2e-6)
    assert np.abs(got - one).max() > 1e-3 and np.abs(got - two).max() > 1e-3


# ------------------------------------------------------------------ rendered: 1:1, minified

@pytest.mark.parametrize("filt", ["nearest", "bilinear"])
def test_texture_mapped_one_to_one_reproduces_its_texels(filt):
    rng = np.random.default_rng(11)
    img = rgba(rng, 24, 32)
    f = surfcli.render_mesh(square(32, 24), texture=Texture(img), texture_filter=filt, camera=screen_camera(32, 24),
                            shade="none", aa=1)
    np.testing.assert_array_equal(f.color, img[..., :3])


def test_texture_orientation_follows_obj_convention():
    """t = 0 is the image's bottom row: the picture is the image, not its mirror."""
    img = np.zeros((4, 4, 4), dtype=np.uint8)
    img[..., 3] = 255
    img[0, :, 0] = 255                    # top row red
    img[:, 0, 2] = 255                    # left column blue
    f = surfcli.render_mesh(square(4, 4), texture=Texture(img), texture_filter="nearest",
                            camera=screen_camera(4, 4), shade="none", aa=1)
    assert tuple(f.color[0, 3]) == (255, 0, 0) and tuple(f.color[3, 0]) == (0, 0, 255)


def checker(n: int) -> np.ndarray:
    c = ((np.arange(n)[:, None] + np.arange(n)[None, :]) % 2 * 255).astype(np.uint8)
    return np.dstack([c, c, c, np.full_like(c, 255)])


def test_minified_texture_takes_its_mip_level():
    """A one-texel checker drawn 3.2x smaller: trilinear reads levels 1 and 2 (all grey), bilinear aliases."""
    mesh = square(64, 64)
    cam = screen_camera(20, 20, scale=20 / 64)          # 3.2 texels a pixel: samples fall between texels
    tri = surfcli.render_mesh(mesh, texture=Texture(checker(64)), camera=cam, shade="none", aa=1).color
    bil = surfcli.render_mesh(mesh, texture=Texture(checker(64)), texture_filter="bilinear", camera=cam,
                              shade="none", aa=1).color
    assert np.abs(tri.astype(int) - 128).max() <= 1
    assert np.abs(bil.astype(int) - 128).max() > 60


def test_minification_under_perspective_grows_the_level_with_distance():
    """A checker floor seen at a grazing angle: far away trilinear is grey, nearby it is the checker."""
    mesh = square(64, 64)
    f = surfcli.render_mesh(mesh, texture=Texture(checker(8)), shade="none", aa=1, size=(200, 150),
                            azimuth=-90, elevation=12, texture_wrap="repeat")
    drawn = np.isfinite(f.depth)
    rows = np.flatnonzero(drawn.any(axis=1))
    far = f.color[rows[0]:rows[0] + 5][drawn[rows[0]:rows[0] + 5]].astype(int)
    near = f.color[rows[-6]:rows[-1]][drawn[rows[-6]:rows[-1]]].astype(int)
    assert far.std() < near.std()


def test_magnified_trilinear_is_bilinear_on_level_0():
    """Magnified everywhere (here 4 pixels a texel, under perspective), GL_LINEAR_MIPMAP_LINEAR is
    GL_LINEAR on level 0: the fill skips such triangles' derivatives, and the picture must not
    change for it.  (A stale or misread derivative plane would pick a coarser level.)"""
    rng = np.random.default_rng(5)
    tex = Texture(rgba(rng, 32, 32))
    mesh = square(4, 4)
    for kwargs in (dict(azimuth=20, elevation=70), dict(azimuth=-35, elevation=50)):
        pics = [surfcli.render_mesh(mesh, texture=tex, texture_filter=filt, shade="none", aa=1, size=(400, 300),
                                    **kwargs).color for filt in ("trilinear", "bilinear")]
        assert np.array_equal(pics[0], pics[1])
        assert len(np.unique(pics[0].reshape(-1, 3), axis=0)) > 100        # the texture is really drawn


def test_lod_bound_holds_inside_the_triangle():
    """_lod_needed says a triangle needs no level of detail only when rho^2 < 1 at every point of it,
    checked against the exact derivatives of perspective-correct interpolation at random points."""
    from surfcli.kernels.fill import _lod_needed
    rng = np.random.default_rng(9)
    said_magnified = said_needed = 0
    for _ in range(400):
        X = rng.uniform(0, 64, 3)
        Y = rng.uniform(0, 64, 3)
        iw = rng.uniform(0.05, 1.0, 3)                     # 1/w at the corners
        s = rng.uniform(-1, 2, 3) * rng.choice([0.01, 0.1, 1.0])
        t = rng.uniform(-1, 2, 3) * rng.choice([0.01, 0.1, 1.0])
        sw, sh = rng.choice([16.0, 256.0, 2048.0], 2)
        # plane slopes per pixel of A = a / w and Wq = 1 / w
        M = np.column_stack([X, Y, np.ones(3)])
        if abs(np.linalg.det(M)) < 1.0:
            continue
        w_di, w_dj, w0 = np.linalg.solve(M, iw)
        s_di, s_dj, s0 = np.linalg.solve(M, s * iw)
        t_di, t_dj, t0 = np.linalg.solve(M, t * iw)
        needed = _lod_needed(iw[0], iw[1], iw[2], s[0], s[1], s[2], t[0], t[1], t[2], s_di, s_dj, t_di, t_dj,
                             w_di, w_dj, sw, sh)
        lam = rng.dirichlet(np.ones(3), 500)
        lam = np.vstack([lam, np.eye(3)])
        px, py = lam @ X, lam @ Y
        Wq = w_di * px + w_dj * py + w0
        a_s = (s_di * px + s_dj * py + s0) / Wq
        a_t = (t_di * px + t_dj * py + t0) / Wq
        dsdx, dsdy = (s_di - a_s * w_di) / Wq, (s_dj - a_s * w_dj) / Wq
        dtdx, dtdy = (t_di - a_t * w_di) / Wq, (t_dj - a_t * w_dj) / Wq
        rho2 = np.maximum((sw * dsdx) ** 2 + (sh * dtdx) ** 2, (sw * dsdy) ** 2 + (sh * dtdy) ** 2)
        if not needed:
            said_magnified += 1
            assert rho2.max() < 1.0
        else:
            said_needed += 1
    assert said_magnified > 20 and said_needed > 20          # both answers were exercised
    assert _lod_needed(0.0, 1.0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1.0, 1.0)      # no 1/w > 0: needed
    assert _lod_needed(1.0, 1.0, 1.0, 0, 0, 0, 0, 0, 0, np.nan, 0, 0, 0, 0, 0, 1.0, 1.0)  # NaN: needed


# ------------------------------------------------------------------ mesh files

def _png(path, rgb):
    import imageio.v3 as iio
    iio.imwrite(path, np.full((8, 8, 3), rgb, dtype=np.uint8))


def two_material_obj(folder, missing: bool = False):
    """Two quads side by side, each with its own material and texture (red, blue)."""
    _png(folder / "red.png", (255, 0, 0))
    if not missing:
        _png(folder / "blue.png", (0, 0, 255))
    (folder / "two.mtl").write_text("newmtl a\nKd 1 1 1\nmap_Kd red.png\n\nnewmtl b\nKd 0.5 1 1\nmap_Kd blue.png\n")
    (folder / "two.obj").write_text(
        "mtllib two.mtl\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "usemtl a\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"
        "usemtl b\nf 2/1 5/2 6/3\nf 2/1 6/3 3/4\n")
    return folder / "two.obj"


def test_mesh_with_two_textured_parts_shows_both(tmp_path):
    path = two_material_obj(tmp_path)
    f = surfcli.render_file(path, up="z", shade="none", aa=1, size=(120, 60), azimuth=-90, elevation=90, ortho=True)
    left = f.color[30, 20]
    right = f.color[30, 100]
    assert tuple(left) == (255, 0, 0) and tuple(right) == (0, 0, 255)


def test_missing_texture_warns_and_draws_the_material_colour(tmp_path):
    path = two_material_obj(tmp_path, missing=True)
    res = CliRunner().invoke(cli, ["render", str(path), "--up", "z", "--shade", "none", "--aa", "1", "--size",
                                   "120x60", "--azimuth", "-90", "--elevation", "90", "--ortho", "-o",
                                   str(tmp_path / "out.png")])
    assert res.exit_code == 0, res.output
    assert "warning:" in res.stderr and "blue.png" in res.stderr and "missing" in res.stderr
    import imageio.v3 as iio
    img = iio.imread(tmp_path / "out.png")
    assert tuple(img[30, 20]) == (255, 0, 0) and tuple(img[30, 100]) == (128, 255, 255)   # b's Kd


def test_texture_none_and_replacement(tmp_path):
    path = two_material_obj(tmp_path)
    kw = dict(up="z", shade="none", aa=1, size=(120, 60), azimuth=-90, elevation=90, ortho=True)
    off = surfcli.render_file(path, texture="none", **kw).color
    assert tuple(off[30, 20]) == (255, 255, 255) and tuple(off[30, 100]) == (128, 255, 255)   # the Kds
    _png(tmp_path / "gold.png", (250, 200, 0))
    swapped = surfcli.render_file(path, texture=tmp_path / "gold.png", **kw).color
    assert tuple(swapped[30, 20]) == (250, 200, 0) and tuple(swapped[30, 100]) == (250, 200, 0)


def test_bad_texture_option_is_a_usage_error(tmp_path):
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    res = CliRunner().invoke(cli, ["plot", "x*y", "--texture", str(tmp_path / "junk.png"), "-o",
                                   str(tmp_path / "out.png")])
    assert res.exit_code == 2 and "junk.png" in res.stderr and "Traceback" not in res.output
    assert not (tmp_path / "out.png").exists()


def test_plot_texture_lies_over_the_ranges(tmp_path):
    """The image's left edge at x = a, its bottom at y = c."""
    img = np.zeros((2, 2, 4), dtype=np.uint8)
    img[..., 3] = 255
    img[1, 0, :3] = (255, 0, 0)             # bottom-left texel red
    img[0, 1, :3] = (0, 0, 255)             # top-right texel blue
    f = surfcli.plot("0*x", **BARE, x=(2, 4), y=(10, 11), grid=(5, 5), texture=Texture(img), texture_filter="nearest",
                     shade="none", aa=1, size=(200, 100), azimuth=-90, elevation=90, ortho=True)
    cam = f.camera

    def at(x, y):
        c = cam.view_projection() @ np.array([x, y, 0.0, 1.0])
        col, row = (c[0] / c[3] + 1) / 2 * cam.width, (1 - c[1] / c[3]) / 2 * cam.height
        return tuple(f.color[int(row), int(col)])
    assert at(2.4, 10.2) == (255, 0, 0) and at(3.6, 10.8) == (0, 0, 255)


def test_texture_on_a_mesh_without_texture_coordinates_warns(tmp_path):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    _png(tmp_path / "gold.png", (250, 200, 0))
    res = CliRunner().invoke(cli, ["render", str(tmp_path / "tri.obj"), "--texture", str(tmp_path / "gold.png"),
                                   "-o", str(tmp_path / "out.png")])
    assert res.exit_code == 0 and "no texture coordinates" in res.stderr
