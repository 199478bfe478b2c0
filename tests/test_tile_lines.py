"""Depth-tested lines in the tile-by-tile path, per-segment colours and widths, a per-pixel background.

* the line kernel (set up once, drawn by rectangles) against a plain-Python
  copy of the one-pass kernel it replaced, bit for bit, on random segments;
* the tile-by-tile path (:func:`surfcli.raster.rasterize_resolved` with
  ``lines=``) against the whole-frame path (:func:`surfcli.raster.rasterize`,
  :func:`surfcli.raster.rasterize_lines`, then the shade stage), bit for bit:
  random segments over a surface, aa 1..3, several widths, codes and cue
  values, one and two threads, segments at the borders and partly behind
  the eye, tiles with lines and no triangles;
* a background image equal to the uniform background everywhere gives the
  pictures of none, in both paths and under transparency; a real one shows
  where nothing is drawn and is what depth-cued lines fade toward.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from surfcli import raster
from surfcli.camera import Camera, look_at, perspective
from surfcli.kernels import program as K
from surfcli.kernels import registry
from surfcli.pipeline import Program, constant_program
from surfcli.raster import LineSet
from surfcli.workers import Workers


# ------------------------------------------------------------------ the old kernel, as a reference

def old_raster_lines(pos, m, seg, cue, W, H, hw, depth, lbuf, depth_test, code=None):
    """The one-pass line kernel as it was (one half width for all), in plain Python, plus the colour
    code's encoding (2k + q, q clamped to [0, 1] for k > 0)."""
    written = 0
    f32 = np.float32
    for s in range(len(seg)):
        h = float(hw[s]) if np.ndim(hw) else float(hw)
        k2 = 0.0 if code is None else 2.0 * int(code[s])
        hw2 = h * h
        a, b = int(seg[s, 0]), int(seg[s, 1])
        # (the kernel's sums, left to right: m0 x + m1 y + m2 z + m3)
        ca_ = [((float(m[r, 0]) * pos[a, 0] + float(m[r, 1]) * pos[a, 1]) + float(m[r, 2]) * pos[a, 2]) + m[r, 3]
               for r in range(4)]
        cb_ = [((float(m[r, 0]) * pos[b, 0] + float(m[r, 1]) * pos[b, 1]) + float(m[r, 2]) * pos[b, 2]) + m[r, 3]
               for r in range(4)]
        xa, ya, za, wa = (float(v) for v in ca_)
        xb, yb, zb, wb = (float(v) for v in cb_)
        ca, cb = float(cue[a]), float(cue[b])
        if not all(math.isfinite(v) for v in (xa, ya, za, wa, xb, yb, zb, wb)):
            continue
        t0, t1, ok = 0.0, 1.0, True
        for plane in range(2):
            da, db = (za + wa, zb + wb) if plane == 0 else (wa - za, wb - zb)
            if da < 0.0 and db < 0.0:
                ok = False
                break
            if da < 0.0:
                t = da / (da - db)
                t0 = max(t0, t)
            elif db < 0.0:
                t = da / (da - db)
                t1 = min(t1, t)
        if not ok or t0 > t1:
            continue
        cxa, cya, cza, cwa, cca = (xa + t0 * (xb - xa), ya + t0 * (yb - ya), za + t0 * (zb - za),
                                   wa + t0 * (wb - wa), ca + t0 * (cb - ca))
        cxb, cyb, czb, cwb, ccb = (xa + t1 * (xb - xa), ya + t1 * (yb - ya), za + t1 * (zb - za),
                                   wa + t1 * (wb - wa), ca + t1 * (cb - ca))
        if not (cwa > 1e-300 and cwb > 1e-300):
            continue
        iwa, iwb = 1.0 / cwa, 1.0 / cwb
        sxa = (cxa * iwa * 0.5 + 0.5) * W
        sya = (0.5 - cya * iwa * 0.5) * H
        sza = cza * iwa
        sxb = (cxb * iwb * 0.5 + 0.5) * W
        syb = (0.5 - cyb * iwb * 0.5) * H
        szb = czb * iwb
        qa, qb = cca * iwa, ccb * iwb
        if not all(math.isfinite(v) for v in (sxa, sya, sxb, syb)):
            continue
        dx, dy = sxb - sxa, syb - sya
        l2 = dx * dx + dy * dy
        inv_l2 = 1.0 / l2 if l2 > 0.0 else 0.0
        ymin, ymax = min(sya, syb) - h, max(sya, syb) + h
        if ymax < 0.0 or ymin > H or max(sxa, sxb) + h < 0.0 or min(sxa, sxb) - h > W:
            continue
        j0 = max(int(math.ceil(max(ymin, -1.0) - 0.5)), 0)
        j1 = min(int(math.floor(min(ymax, H + 1.0) - 0.5)), H - 1)
        for j in range(j0, j1 + 1):
            py = j + 0.5
            if dy != 0.0:
                ta, tb = (py - h - sya) / dy, (py + h - sya) / dy
                if ta > tb:
                    ta, tb = tb, ta
                ta, tb = max(ta, 0.0), min(tb, 1.0)
                if ta > tb:
                    continue
            else:
                if abs(py - sya) > h:
                    continue
                ta, tb = 0.0, 1.0
            xl = min(sxa + ta * dx, sxa + tb * dx) - h
            xr = max(sxa + ta * dx, sxa + tb * dx) + h
            i0 = max(int(math.ceil(max(xl, -1.0) - 0.5)), 0)
            i1 = min(int(math.floor(min(xr, W + 1.0) - 0.5)), W - 1)
            for i in range(i0, i1 + 1):
                px = i + 0.5
                t = min(max(((px - sxa) * dx + (py - sya) * dy) * inv_l2, 0.0), 1.0)
                ex, ey = px - (sxa + t * dx), py - (sya + t * dy)
                if ex * ex + ey * ey > hw2:
                    continue
                zf = f32(sza + t * (szb - sza))
                if depth_test and not (zf < depth[j, i]):
                    continue
                depth[j, i] = zf
                q = (qa + t * (qb - qa)) / (iwa + t * (iwb - iwa))
                if k2 > 0.0:
                    q = k2 + min(max(q, 0.0), 1.0)
                lbuf[j, i] = f32(q)
                written += 1
    return written


def camera(w, h, eye=(0.3, -2.6, 1.6)):
    return Camera(w, h, look_at(eye, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)), perspective(50.0, w / h, 0.1, 20.0))


def random_segments(rng, n, behind=True):
    """Points around the surface, some far off screen, some behind the eye (of camera())."""
    pts = rng.uniform(-1.3, 1.3, (2 * n, 3))
    pts[:, 2] = rng.uniform(-0.6, 0.8, 2 * n)
    kind = rng.integers(0, 6, 2 * n)
    pts[kind == 1] *= 3.0                                     # off the picture
    if behind:
        pts[kind == 2] = np.array([0.3, -2.6, 1.6]) + rng.uniform(-1, 1, (int((kind == 2).sum()), 3)) \
            + np.array([0.0, -1.0, 0.5])                    # behind the eye
    seg = rng.permutation(2 * n).reshape(n, 2).astype(np.int32)
    return pts, seg


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("per_segment", [False, True])
def test_line_kernel_matches_the_old_one(seed, per_segment):
    rng = np.random.default_rng(seed)
    W, H = 53, 41
    mvp = camera(W, H).view_projection()
    pts, seg = random_segments(rng, 40)
    cue = rng.uniform(0, 1, len(pts))
    depth0 = rng.uniform(-0.2, 1.0, (H, W)).astype(np.float32)
    depth0[rng.uniform(size=(H, W)) < 0.5] = np.inf
    hw = rng.uniform(0.0, 3.5, len(seg)) if per_segment else 1.25
    code = rng.integers(0, 4, len(seg)).astype(np.int32) if per_segment else None
    for depth_test in (True, False):
        d_old, l_old = depth0.copy(), np.full((H, W), -1.0, np.float32)
        d_new, l_new = depth0.copy(), np.full((H, W), -1.0, np.float32)
        n_old = old_raster_lines(pts, mvp, seg, cue, W, H, hw, d_old, l_old, depth_test, code)
        n_new = raster.rasterize_lines(pts, seg, d_new, l_new, mvp, hw, cue=cue, depth_test=depth_test, code=code)
        assert n_new == n_old > 0
        assert d_new.tobytes() == d_old.tobytes()
        assert l_new.tobytes() == l_old.tobytes()


def test_line_codes_decode():
    """lbuf = 2k + q: the colour code and the cue come back out."""
    W, H = 32, 8
    pts = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    mvp = np.eye(4)
    for k in (0, 1, 5, 300):
        for c in (0.0, 0.25, 1.0):
            depth = np.full((H, W), np.inf, np.float32)
            lbuf = np.full((H, W), -1.0, np.float32)
            n = raster.rasterize_lines(pts, [[0, 1]], depth, lbuf, mvp, 1.0, cue=np.array([c, c]), code=[k])
            v = lbuf[lbuf >= 0]
            assert n == len(v) > 0
            assert np.all((v * 0.5).astype(int) == k)
            np.testing.assert_allclose(v - 2 * k, c, atol=1e-4)


# ------------------------------------------------------------------ the tile path against the frame path

def surface(n=14):
    """A wavy graph over [-1, 1]^2: points (n*n, 3), faces, a colour per point, a value per point."""
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    z = 0.4 * np.sin(3 * x) * np.cos(2 * y)
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int32)
    rng = np.random.default_rng(1)
    colors = rng.uniform(0, 1, (len(pts), 3)).astype(np.float32)
    return pts, faces, colors, z.ravel().astype(np.float32)


def programs(bg=(0.9, 0.95, 1.0)):
    """(name, program, varyings): a constant one, finished vertex colours, a colour map (general)."""
    pts, faces, colors, values = surface()
    const = constant_program((0.8, 0.3, 0.2), (0.2, 0.4, 0.8), bg, (0.0, 0.0, 0.0))
    vert = Program()
    vert.set(K.P_SHADE, K.SHADE_VERTEX)
    vert.set(K.P_BASE, K.BASE_LIT)
    vert.set(K.P_COLOR, 0)
    vert.color(K.U_BG, bg)
    cmap = Program()
    cmap.set(K.P_SHADE, K.SHADE_NONE)
    cmap.set(K.P_BASE, K.BASE_MAP)
    cmap.set(K.P_VALUE, 0)
    cmap.uni[K.U_CLIM:K.U_CLIM + 2] = (-0.4, 0.4)
    cmap.cmap = np.random.default_rng(2).uniform(0, 1, (256, 3)).astype(np.float32)
    cmap.color(K.U_BG, bg)
    return [("const", const, None), ("vertex", vert, colors), ("map", cmap, values[:, None])]


def frame_path(pts, faces, w, h, aa, mvp, prog, var, lines, bgimg=None):
    """The whole-frame path: rasterize, rasterize_lines, _shade_resolve."""
    target = raster.rasterize(pts, faces, w * aa, h * aa, varyings=var, matrix=mvp, threads=1)
    lbuf = np.full((h * aa, w * aa), -1.0, dtype=np.float32)
    if lines is not None:
        raster.rasterize_lines(lines.points, lines.segments, target.depth, lbuf, mvp, lines.half_width * aa,
                               cue=lines.cue, code=lines.code)
        lcol = np.ascontiguousarray(lines.colors, dtype=np.float32)
    else:
        lcol = raster.line_table(prog)
    color = np.empty((h, w, 3), dtype=np.uint8)
    bg = raster.NO_BACKGROUND if bgimg is None else np.ascontiguousarray(bgimg, dtype=np.float32)
    registry.get()._shade_resolve(target.prim, target.planes, lbuf, lcol, *prog.args(), bg, True, aa, color,
                                  0, 0, h, w, 0, 0)
    return color


def tile_path(pts, faces, w, h, aa, mvp, prog, var, lines, bgimg=None, threads=1):
    with Workers(threads) as pool:
        color, stats = raster.rasterize_resolved(pts, faces, w, h, aa, mvp, prog, varyings=var, workers=pool,
                                                 lines=lines, background=bgimg)
    return color, stats


def random_lines(rng, n, widths, n_codes=4, cue=True):
    pts, seg = random_segments(rng, n)
    colors = rng.uniform(0, 1, (n_codes, 3)).astype(np.float32)
    return LineSet(points=pts, segments=seg, code=rng.integers(0, n_codes, n).astype(np.int32),
                   half_width=rng.choice(widths, n).astype(np.float64), colors=colors,
                   cue=rng.uniform(0, 1, len(pts)) if cue else None)


@pytest.mark.parametrize("aa", [1, 2, 3])
@pytest.mark.parametrize("threads", [1, 2])
def test_tile_lines_match_the_frame_path(aa, threads):
    pts, faces, _, _ = surface()
    w, h = 150, 70                                 # several tiles across and down at every aa
    mvp = camera(w, h).view_projection()
    rng = np.random.default_rng(10 * aa + threads)
    for name, prog, var in programs():
        lines = random_lines(rng, 120, [0.3, 0.5, 1.0, 2.5])
        want = frame_path(pts, faces, w, h, aa, mvp, prog, var, lines)
        got, stats = tile_path(pts, faces, w, h, aa, mvp, prog, var, lines, threads=threads)
        assert stats["lines"] == 120 and stats["line_tiles"] > 0
        np.testing.assert_array_equal(got, want, err_msg=name)
        # and the lines show: without them the picture differs
        plain, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, None, threads=threads)
        assert (plain != got).any(axis=2).sum() > 100


def test_tile_lines_at_the_borders_and_in_empty_tiles():
    """Lines along and across the image's edges, and over tiles with no triangle."""
    pts, faces, _, _ = surface()
    w, h = 120, 64
    mvp = camera(w, h).view_projection()
    inv = np.linalg.inv(mvp)

    def world(xn, yn, zn):
        p = inv @ np.array([xn, yn, zn, 1.0])
        return p[:3] / p[3]

    e = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    corners = [world(x, y, 0.5) for x, y in e]
    # the border itself, lines just inside and outside it, a diagonal through the empty corners
    lp = corners + [world(-0.999, -1.2, 0.3), world(-0.999, 1.2, 0.3), world(1.2, 0.99, 0.9),
                    world(-1.2, 0.99, 0.9), world(-1.0, 1.0, -0.2), world(1.0, -1.0, 0.99)]
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [6, 7], [8, 9]], dtype=np.int32)
    for aa in (1, 2, 3):
        for hw in (0.5, 1.0, 2.0):
            lines = LineSet(points=np.array(lp), segments=seg, code=np.arange(7, dtype=np.int32) % 3,
                            half_width=np.full(7, hw), colors=np.array([[0, 0, 0], [1, 0, 0], [0, 0.5, 1]],
                                                                       dtype=np.float32))
            prog = programs()[0][1]
            want = frame_path(pts, faces, w, h, aa, mvp, prog, None, lines)
            got, _ = tile_path(pts, faces, w, h, aa, mvp, prog, None, lines, threads=2)
            np.testing.assert_array_equal(got, want)
            assert (got[0] < 128).all(axis=1).any() or (got[0] < 200).any()       # the top edge is drawn
            # only lines, no triangles at all: still drawn
            none = np.zeros((0, 3), dtype=np.int32)
            want = frame_path(pts, none, w, h, aa, mvp, prog, None, lines)
            got, _ = tile_path(pts, none, w, h, aa, mvp, prog, None, lines, threads=2)
            np.testing.assert_array_equal(got, want)
            assert (got != got[h // 2, w // 2]).any()


def test_many_segments_bin_in_order():
    """Thousands of short segments (contour lines), overlapping: each tile draws its own in input
    order, as the frame does, with the setup and binning split into pieces."""
    pts, faces, _, _ = surface()
    w, h = 200, 150
    aa = 3
    mvp = camera(w, h).view_projection()
    rng = np.random.default_rng(7)
    n = 20000
    a = rng.uniform(-1, 1, (n, 3)) * [1, 1, 0.4]
    b = a + rng.normal(0, 0.03, (n, 3))
    lines = LineSet(points=np.concatenate([a, b]), segments=np.stack([np.arange(n), np.arange(n) + n], 1)
                    .astype(np.int32), code=rng.integers(0, 3, n).astype(np.int32),
                    half_width=rng.choice([0.5, 0.75, 1.5], n), colors=rng.uniform(0, 1, (3, 3)).astype(np.float32),
                    cue=rng.uniform(0, 0.5, 2 * n))
    prog = programs()[1][1]
    var = surface()[2]
    want = frame_path(pts, faces, w, h, aa, mvp, prog, var, lines)
    for threads in (1, 2):
        got, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, lines, threads=threads)
        np.testing.assert_array_equal(got, want)


def test_tile_without_lines_or_background_is_unchanged():
    """lines=None and an empty LineSet give the same picture (no lbuf is read without lines)."""
    pts, faces, _, _ = surface()
    w, h = 90, 40
    mvp = camera(w, h).view_projection()
    for aa in (1, 3):
        for name, prog, var in programs():
            plain, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, None)
            empty = LineSet(points=np.zeros((0, 3)), segments=np.zeros((0, 2), np.int32),
                            code=np.zeros(0, np.int32), half_width=np.zeros(0), colors=np.zeros((1, 3), np.float32))
            got, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, empty)
            np.testing.assert_array_equal(got, plain, err_msg=name)


# ------------------------------------------------------------------ the background image

@pytest.mark.parametrize("aa", [1, 2, 3])
def test_uniform_background_image_is_no_background_image(aa):
    pts, faces, _, _ = surface()
    w, h = 100, 50
    mvp = camera(w, h).view_projection()
    bg = (0.9, 0.95, 1.0)
    img = np.empty((h, w, 3), np.float32)
    img[:] = np.asarray(bg, np.float32)
    rng = np.random.default_rng(aa)
    for name, prog, var in programs(bg):
        lines = random_lines(rng, 60, [0.5, 1.5])
        for ls in (None, lines):
            a, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, ls)
            b, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, ls, bgimg=img)
            np.testing.assert_array_equal(a, b, err_msg=name)
            np.testing.assert_array_equal(frame_path(pts, faces, w, h, aa, mvp, prog, var, ls),
                                          frame_path(pts, faces, w, h, aa, mvp, prog, var, ls, bgimg=img))


def test_background_image_shows_where_nothing_is_drawn():
    pts, faces, _, _ = surface()
    w, h = 100, 50
    mvp = camera(w, h).view_projection()
    rng = np.random.default_rng(3)
    img = rng.uniform(0, 1, (h, w, 3)).astype(np.float32)
    lines = random_lines(rng, 80, [0.5, 1.0, 2.0])
    for aa in (1, 2, 3):
        for name, prog, var in programs():
            got, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, lines, bgimg=img, threads=2)
            np.testing.assert_array_equal(got, frame_path(pts, faces, w, h, aa, mvp, prog, var, lines, bgimg=img))
            # where the picture is empty (no surface, no line), the image's pixel
            empty_pts = np.zeros((0, 3), dtype=np.int32)
            bare, _ = tile_path(pts, empty_pts, w, h, aa, mvp, prog, var, None, bgimg=img)
            np.testing.assert_array_equal(bare, np.clip(np.floor(img.astype(np.float64) * 255 + 0.5), 0, 255)
                                          .astype(np.uint8))
            # where the surface covers a pixel wholly (the same over black and white), the surface
            black, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, None, bgimg=np.zeros_like(img))
            white, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, None, bgimg=np.ones_like(img))
            surf, _ = tile_path(pts, faces, w, h, aa, mvp, prog, var, None, bgimg=img)
            covered = (black == white).all(axis=2)
            assert 0.05 < covered.mean() < 0.9
            np.testing.assert_array_equal(surf[covered], black[covered])
            empty = (black == 0).all(axis=2) & (white == 255).all(axis=2)
            assert empty.mean() > 0.1
            np.testing.assert_array_equal(surf[empty], bare[empty])


def test_depth_cued_lines_fade_toward_the_background_image():
    """A fully cued line (q = 1) takes the background's colour: invisible over any background."""
    w, h = 64, 32
    mvp = np.eye(4)
    rng = np.random.default_rng(4)
    img = rng.uniform(0, 1, (h, w, 3)).astype(np.float32)
    prog = constant_program((1, 1, 1), (1, 1, 1), (0.5, 0.5, 0.5))
    none = np.zeros((0, 3), dtype=np.int32)
    lines = LineSet(points=np.array([[-0.9, 0.0, 0.0], [0.9, 0.1, 0.0]]), segments=np.array([[0, 1]], np.int32),
                    code=np.array([1], np.int32), half_width=np.array([2.0]),
                    colors=np.array([[0, 0, 0], [1, 0, 0]], np.float32), cue=np.array([1.0, 1.0]))
    bare, _ = tile_path(np.zeros((0, 3)), none, w, h, 1, mvp, prog, None, None, bgimg=img)
    got, _ = tile_path(np.zeros((0, 3)), none, w, h, 1, mvp, prog, None, lines, bgimg=img)
    np.testing.assert_array_equal(got, bare)
    lines.cue = np.array([0.0, 0.0])
    got, _ = tile_path(np.zeros((0, 3)), none, w, h, 1, mvp, prog, None, lines, bgimg=img)
    red = (got[..., 0] == 255) & (got[..., 1] == 0) & (got[..., 2] == 0)
    assert red.sum() > 2 * 50


def test_background_image_under_transparency():
    """The blended opaque layer: a uniform image is the uniform colour; a real one shows through
    the transparent surface (its opacity the program's)."""
    pts, faces, colors, _ = surface()
    w, h = 80, 40
    mvp = camera(w, h).view_projection()
    prog = programs()[1][1]
    prog.uni[K.U_ALPHA_FRONT] = prog.uni[K.U_ALPHA_BACK] = 0.5
    img = np.empty((h, w, 3), np.float32)
    img[:] = prog.uni[K.U_BG:K.U_BG + 3].astype(np.float32)
    for aa in (1, 2):
        for alpha in (False, True):
            with Workers(2) as pool:
                a, _ = raster.rasterize_blended(pts, faces, 0, w, h, aa, mvp, prog, colors, workers=pool,
                                                alpha=alpha)
                b, _ = raster.rasterize_blended(pts, faces, 0, w, h, aa, mvp, prog, colors, workers=pool,
                                                alpha=alpha, background=img)
                c, _ = raster.rasterize_blended(pts, faces, 0, w, h, aa, mvp, prog, colors, workers=pool,
                                                alpha=alpha, background=np.zeros((h, w, 3), np.float32))
            np.testing.assert_array_equal(a, b)
            assert (c[..., :3].astype(int) < a[..., :3]).any()


def test_background_image_with_frame_lines_under_transparency():
    """The frame path of a blended render (lines in the whole-frame buffers): line colours by code,
    and a uniform background image equal to none."""
    pts, faces, colors, _ = surface()
    w, h, aa = 80, 40, 2
    mvp = camera(w, h).view_projection()
    prog = programs()[1][1]
    prog.uni[K.U_ALPHA_FRONT] = prog.uni[K.U_ALPHA_BACK] = 0.5
    prog.set(K.P_LINES, 1)
    rng = np.random.default_rng(5)
    lines = random_lines(rng, 40, [1.0])
    img = np.empty((h, w, 3), np.float32)
    img[:] = prog.uni[K.U_BG:K.U_BG + 3].astype(np.float32)
    out = []
    for bg in (None, img):
        target = raster.new_target(w * aa, h * aa, 3)
        lbuf = np.full((h * aa, w * aa), -1.0, np.float32)
        raster.rasterize_lines(lines.points, lines.segments, target.depth, lbuf, mvp, lines.half_width * aa,
                               cue=lines.cue, code=lines.code)
        with Workers(2) as pool:
            color, _ = raster.rasterize_blended(pts, faces, 0, w, h, aa, mvp, prog, colors, workers=pool,
                                                frame=(target, lbuf), background=bg, line_colors=lines.colors)
        out.append(color)
    np.testing.assert_array_equal(out[0], out[1])


def test_line_inputs_are_checked():
    pts, faces, _, _ = surface()
    prog = programs()[0][1]
    mvp = camera(20, 10).view_projection()
    good = dict(points=np.zeros((2, 3)), segments=np.array([[0, 1]], np.int32), code=np.array([0], np.int32),
                half_width=np.array([1.0]), colors=np.zeros((1, 3), np.float32))
    for bad in (dict(code=np.array([1], np.int32)), dict(code=np.array([-1], np.int32)),
                dict(half_width=np.array([-1.0])), dict(half_width=np.array([np.nan])),
                dict(segments=np.array([[0, 2]], np.int32)), dict(colors=np.zeros((0, 3), np.float32)),
                dict(half_width=np.array([1.0, 2.0]))):
        with pytest.raises(ValueError):
            raster.rasterize_resolved(pts, faces, 20, 10, 1, mvp, prog, lines=LineSet(**{**good, **bad}))
    with pytest.raises(ValueError):
        raster.rasterize_resolved(pts, faces, 20, 10, 1, mvp, prog, background=np.zeros((10, 21, 3), np.float32))


def test_far_segments_keep_their_codes_and_widths():
    """Segments clipped exactly (from very far) keep their colour code and width."""
    w, h = 40, 30
    mvp = camera(w, h).view_projection()
    far = np.array([[0.0, 0.0, 0.0], [1e30, 3e29, 1e29], [0.2, 0.1, 0.0], [-0.3, 0.2, 0.1]])
    seg = np.array([[2, 3], [0, 1], [3, 2]], np.int32)
    lines = LineSet(points=far, segments=seg, code=np.array([0, 2, 1], np.int32), half_width=np.array([0.5, 3.0, 1.0]),
                    colors=np.array([[0, 0, 0], [0, 1, 0], [1, 0, 0]], np.float32))
    prog = programs()[0][1]
    none = np.zeros((0, 3), dtype=np.int32)
    got, _ = tile_path(np.zeros((0, 3)), none, w, h, 1, mvp, prog, None, lines)
    want = frame_path(np.zeros((0, 3)), none, w, h, 1, mvp, prog, None, lines)
    np.testing.assert_array_equal(got, want)
    depth = np.full((h, w), np.inf, np.float32)
    lbuf = np.full((h, w), -1.0, np.float32)
    raster.rasterize_lines(far, seg, depth, lbuf, mvp, lines.half_width, code=lines.code)
    assert ((lbuf >= 4) & (lbuf < 6)).sum() > 0          # the far one (code 2) is drawn
