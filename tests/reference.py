"""Plain-numpy references for the rasterizer conformance tests.

Two independent models of what ``surfcli.raster.rasterize`` must produce:

* :func:`rasterize_ref` -- a deliberately naive rasterizer that follows the
  contract to the letter for triangles that need no clipping (every w > 0,
  every vertex inside the depth range): snap to 24.8 fixed point, evaluate the
  three integer edge functions at EVERY pixel centre, apply the top-left rule,
  interpolate depth linearly and varyings perspective-correctly, depth test in
  face order.  Slow on purpose, obviously correct.

* :func:`homogeneous_hit` -- an analytic model in homogeneous clip space with
  no snapping and no clipping step at all: the ray through a sample meets the
  triangle's plane at one homogeneous point; the sample is covered when that
  point is a non-negative combination of the three vertices and lies inside
  -w <= z <= w.  It handles vertices behind the eye (w <= 0), so it is the
  reference for near/far-plane clipping.  Because it does not snap, it is only
  compared on samples that are *definitely* inside or outside
  (:func:`definite_cover`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUBPIXEL = 256          # 8 fractional bits
HALF = SUBPIXEL // 2    # a pixel centre is at 256*i + 128


@dataclass
class RefResult:
    depth: np.ndarray      # (H, W) float32, +inf where empty
    prim: np.ndarray       # (H, W) int32, 2*face + back, -1 where empty
    varyings: np.ndarray   # (H, W, K) float32, 0 where empty
    count: np.ndarray      # (H, W) int32, fragments before the depth test


def ndc_to_pixel(x_ndc, y_ndc, width, height):
    """Screen position in pixels, y down, exactly as the contract writes it."""
    x_pix = (np.asarray(x_ndc, np.float64) + 1.0) / 2.0 * width
    y_pix = (1.0 - np.asarray(y_ndc, np.float64)) / 2.0 * height
    return x_pix, y_pix


def pixel_to_ndc(x_pix, y_pix, width, height):
    """Inverse of :func:`ndc_to_pixel` (used to build exact test geometry)."""
    x_ndc = 2.0 * np.asarray(x_pix, np.float64) / width - 1.0
    y_ndc = 1.0 - 2.0 * np.asarray(y_pix, np.float64) / height
    return x_ndc, y_ndc


def pixel_centres_ndc(width, height):
    """(H, W) arrays of the NDC sample position of every pixel."""
    i = np.arange(width, dtype=np.float64)
    j = np.arange(height, dtype=np.float64)
    sx = 2.0 * (i + 0.5) / width - 1.0
    sy = 1.0 - 2.0 * (j + 0.5) / height
    return np.broadcast_to(sx[None, :], (height, width)), np.broadcast_to(sy[:, None], (height, width))


def snap(clip, width, height):
    """Fixed-point screen coordinates (int64 X, Y) and NDC z of each vertex."""
    clip = np.asarray(clip, np.float64)
    w = clip[:, 3]
    x_ndc = clip[:, 0] / w
    y_ndc = clip[:, 1] / w
    z_ndc = clip[:, 2] / w
    x_pix, y_pix = ndc_to_pixel(x_ndc, y_ndc, width, height)
    X = np.floor(x_pix * SUBPIXEL + 0.5)
    Y = np.floor(y_pix * SUBPIXEL + 0.5)
    # keep every product of the edge functions far inside int64
    assert np.all(np.abs(X) < 2.0 ** 29) and np.all(np.abs(Y) < 2.0 ** 29), \
        "reference rasterizer: vertex too far outside the screen"
    return X.astype(np.int64), Y.astype(np.int64), z_ndc


def edge_function(Xa, Ya, Xb, Yb, PX, PY):
    """E(p) = (Xb-Xa)(Py-Ya) - (Yb-Ya)(Px-Xa), exact in int64."""
    return (Xb - Xa) * (PY - Ya) - (Yb - Ya) * (PX - Xa)


def edge_inside(Xa, Ya, Xb, Yb, E):
    """Inside test of one edge of a triangle oriented to positive area."""
    top = (Yb == Ya) and (Xb > Xa)
    left = Yb < Ya
    if top or left:
        return E >= 0
    return E > 0


def rasterize_ref(clip, faces, width, height, varyings=None, varyings_back=None,
                  cull="none", depth_test=True, perspective=True):
    """Naive reference of ``rasterize`` for triangles that need no clipping.

    ``perspective=False`` interpolates varyings linearly in screen space
    instead (only used to show that the tests can tell the two apart).
    """
    clip = np.asarray(clip, np.float64)
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    assert np.all(clip[:, 3] > 0), "reference rasterizer: needs w > 0"
    if len(faces):
        used = clip[np.unique(faces)]
        assert np.all(np.abs(used[:, 2]) <= used[:, 3]), "reference rasterizer: needs -w <= z <= w"
    if varyings is None:
        varyings = np.zeros((len(clip), 0), np.float64)
    varyings = np.asarray(varyings, np.float64)
    varyings_back = varyings if varyings_back is None else np.asarray(varyings_back, np.float64)
    K = varyings.shape[1]

    X, Y, Zn = snap(clip, width, height)
    inv_w = 1.0 / clip[:, 3]

    PX = (SUBPIXEL * np.arange(width, dtype=np.int64) + HALF)[None, :]
    PY = (SUBPIXEL * np.arange(height, dtype=np.int64) + HALF)[:, None]
    PX = np.broadcast_to(PX, (height, width))
    PY = np.broadcast_to(PY, (height, width))

    depth = np.full((height, width), np.inf, np.float64)
    prim = np.full((height, width), -1, np.int32)
    out_var = np.zeros((height, width, K), np.float64)
    count = np.zeros((height, width), np.int32)

    for f, (v0, v1, v2) in enumerate(faces):
        area = (X[v1] - X[v0]) * (Y[v2] - Y[v0]) - (Y[v1] - Y[v0]) * (X[v2] - X[v0])
        if area == 0:
            continue
        # Front = counter-clockwise in NDC (y up), OpenGL's default.  Flipping
        # y to screen coordinates flips the sign of the area, so area > 0 here
        # (clockwise on screen) is a BACK face.  (The brief's sentence "area > 0
        # means FRONT" has this sign backwards; its first definition wins.)
        back = area > 0
        if (cull == "back" and back) or (cull == "front" and not back):
            continue
        # orient to positive area by swapping the last two vertices
        vid = [v0, v1, v2] if area > 0 else [v0, v2, v1]
        area = abs(int(area))
        xs = [X[v] for v in vid]
        ys = [Y[v] for v in vid]
        inside = np.ones((height, width), bool)
        lam = [None, None, None]
        for k in range(3):
            a, b = (k + 1) % 3, (k + 2) % 3     # edge a->b is opposite vertex k
            E = edge_function(xs[a], ys[a], xs[b], ys[b], PX, PY)
            inside &= edge_inside(xs[a], ys[a], xs[b], ys[b], E)
            lam[k] = E.astype(np.float64) / area
        if not inside.any():
            continue
        count += inside
        z = sum(lam[k] * Zn[vid[k]] for k in range(3))
        if depth_test:
            write = inside & (z < depth)
        else:
            write = inside
        src = varyings_back if back else varyings
        if perspective:
            # (outside the triangle den may vanish; only inside values are used)
            den = sum(lam[k] * inv_w[vid[k]] for k in range(3))
            num = sum(lam[k][..., None] * (src[vid[k]] * inv_w[vid[k]]) for k in range(3))
            with np.errstate(divide="ignore", invalid="ignore"):
                att = num / den[..., None]
        else:
            att = sum(lam[k][..., None] * src[vid[k]] for k in range(3))
        depth[write] = z[write]
        prim[write] = 2 * f + int(back)
        out_var[write] = att[write]
    return RefResult(depth.astype(np.float32), prim, out_var.astype(np.float32), count)


# ---------------------------------------------------------------- analytic model

def homogeneous_hit(tri, sx, sy):
    """Analytic coverage of one clip-space triangle at NDC samples (sx, sy).

    ``tri`` is (3, 4) float64 clip coordinates, any signs of w.  Returns
    ``(covered, depth, bary, back)``: ``covered`` is True where the ray through
    the sample meets the triangle at a point in front of the eye inside the
    depth range -w <= z <= w; ``depth`` is z/w there; ``bary`` (..., 3) are the
    normalised homogeneous (= perspective-correct) barycentrics, so a varying
    is ``bary @ a``; ``back`` is the facing (a scalar bool).
    """
    tri = np.asarray(tri, np.float64)
    sx = np.asarray(sx, np.float64)[..., None]
    sy = np.asarray(sy, np.float64)[..., None]
    x, y, z, w = tri[:, 0], tri[:, 1], tri[:, 2], tri[:, 3]
    # points sum_i b_i V_i on the ray satisfy x = sx w and y = sy w
    r1 = x - sx * w
    r2 = y - sy * w
    b = np.cross(r1, r2)
    pos = np.all(b >= 0, axis=-1)
    neg = np.all(b <= 0, axis=-1)
    b = np.where(neg[..., None], -b, b)
    P = b @ tri
    Pz, Pw = P[..., 2], P[..., 3]
    covered = (pos | neg) & (Pw > 0) & (Pz >= -Pw) & (Pz <= Pw)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(covered, Pz / Pw, np.inf)
        s = b.sum(axis=-1, keepdims=True)
        bary = np.where(covered[..., None], b / s, 0.0)
    # facing: sign of det[x y w]; positive = counter-clockwise in NDC = front
    back = bool(np.linalg.det(tri[:, [0, 1, 3]]) < 0)
    return covered, depth, bary, back


def definite_cover(tri, width, height, delta=0.02):
    """Analytic coverage of every pixel centre, plus where it is unambiguous.

    A sample counts as definite when the analytic answer is the same at the
    centre and at 8 points ``delta`` pixels around it, i.e. no edge (or
    near/far-plane boundary) passes within ~delta of it.  Returns
    ``(covered, definite, depth, bary, back)`` as (H, W) arrays.
    """
    sx, sy = pixel_centres_ndc(width, height)
    covered, depth, bary, back = homogeneous_hit(tri, sx, sy)
    dx = 2.0 * delta / width
    dy = 2.0 * delta / height
    definite = np.ones_like(covered)
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            if ox == 0 and oy == 0:
                continue
            c, _, _, _ = homogeneous_hit(tri, sx + ox * dx, sy + oy * dy)
            definite &= c == covered
    return covered, definite, depth, bary, back
