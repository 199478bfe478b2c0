"""The fill: covered samples of binned triangles into tile buffers, under a fragment operation.

The fill knows nothing of lights or colours.  For every triangle binned to a
screen tile (see :mod:`surfcli.kernels.raster`) it finds the covered samples
(the top-left rule on the snapped integer coordinates), computes their depth
(NDC z, linear in screen space) and any number of perspective-correct
varyings, and does what the fragment operation (``OP_*`` of
:mod:`surfcli.kernels.program`) says: test against the depth buffer (smaller
wins, cleared to +inf) or not, write the depth or not, write the primitive id
(2 * face + back) and the varyings or not.

The first ``nd`` varyings can also get their exact screen-space derivatives
per sample step (d/dx then d/dy, planes K + 2k and K + 2k + 1): texture
coordinates need them for the mip level.

:func:`_fill_tiles` fills whole-frame buffers (multi-pass renders: lines drawn
after the triangles); :func:`_draw_tiles` fills one tile's buffers at a time,
draws the tile's lines over them (segments set up and binned to the tiles
beforehand, see :mod:`surfcli.kernels.lines`) and hands each tile to the
shade stage (:func:`surfcli.kernels.shade._shade_resolve`) as soon as it is
drawn, so a frame needs no full-size sample buffers.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .atomic import _fetch_add
from .program import (BASE_TEXTURE, FILTER_TRILINEAR, OP_ALWAYS, OP_COUNT, OP_DEPTH, OP_LIST, OP_OVER, OP_TEST,
                      P_BASE, P_EXTRA, P_FILTER, U_BG)
from .raster import HALF, SUBPIXEL
from .lines import _draw_segment
from .shade import _shade_resolve, _to_byte

# The span kernels index their rows from 0 through slices: with indices known
# to be non-negative Numba emits no wrap-around code and the compiler
# vectorises the loops, even where they are not inlined.  They take the whole
# buffers and the row, and make the slices themselves.

@kernel
def _first_inside(e, s, inv, cap):
    """Smallest t >= 0 with e + t s >= 0, for e < 0 < s (inv ~ 1/s); at most cap."""
    q = -e * inv
    if q >= cap:
        return cap
    t = np.int64(math.ceil(q))
    while e + t * s < 0:
        t += 1
    while t > 0 and e + (t - 1) * s >= 0:
        t -= 1
    return t


@kernel
def _last_inside(e, s, inv, cap):
    """Largest t with e + t s >= 0, for s < 0 <= e (inv ~ 1/s); at most cap."""
    q = -e * inv
    if q >= cap:
        return cap
    t = np.int64(math.floor(q))
    while e + t * s < 0:
        t -= 1
    while e + (t + 1) * s >= 0:
        t += 1
    return t


@kernel
def _span3(i0, i1, pid, zc, dz, wc, dw, c0, d0, c1, d1, c2, d2, depth, prim, vbuf, jl, test):
    """Depth-test columns [i0, i1) of one row (every sample passes when test is
    False) and write depth, primitive id and three perspective-correct varyings
    a_k = (c_k + i d_k) / (wc + i dw).

    Branch-free, with every old value loaded unconditionally.  Depth is
    computed in float64; 1/w and the varyings in float32 (the precision they
    are stored in), which doubles the vector width.  With and without the
    test the arithmetic is the same, so a sample drawn by the same triangle
    gets the same bits either way (the painter's picture is the z-buffer's).
    """
    always = not test
    d = depth[jl, i0:i1]
    p = prim[jl, i0:i1]
    s0 = vbuf[0, jl, i0:i1]
    s1 = vbuf[1, jl, i0:i1]
    s2 = vbuf[2, jl, i0:i1]
    z0 = zc + i0 * dz
    # relative to i0, so the float32 terms stay small
    w0 = np.float32(wc + i0 * dw)
    dwf = np.float32(dw)
    b0 = np.float32(c0 + i0 * d0)
    b1 = np.float32(c1 + i0 * d1)
    b2 = np.float32(c2 + i0 * d2)
    e0 = np.float32(d0)
    e1 = np.float32(d1)
    e2 = np.float32(d2)
    one = np.float32(1.0)
    for k in range(i1 - i0):
        zf = np.float32(z0 + k * dz)
        old = d[k]
        po = p[k]
        o0 = s0[k]
        o1 = s1[k]
        o2 = s2[k]
        m = (zf < old) | always
        d[k] = zf if m else old
        p[k] = pid if m else po
        kf = np.float32(k)
        wv = one / (w0 + kf * dwf)
        v0 = (b0 + kf * e0) * wv
        v1 = (b1 + kf * e1) * wv
        v2 = (b2 + kf * e2) * wv
        s0[k] = v0 if m else o0
        s1[k] = v1 if m else o1
        s2[k] = v2 if m else o2


@kernel
def _span_uv(i0, i1, pid, zc, dz, wc, dw, wj, c0, d0, j0, c1, d1, j1, depth, prim, vbuf, jl, test, wdepth, deriv):
    """Depth-test columns [i0, i1) of one row and write depth, primitive id, two
    perspective-correct varyings a_k = (c_k + i d_k) / (wc + i dw) (texture
    coordinates) and their screen derivatives da/dx = (d_k - a dw) / Wq,
    da/dy = (j_k - a wj) / Wq, Wq = wc + i dw: the fill of a textured surface
    in one loop (the general path makes five passes over the row).  Every
    sample passes when test is False; the depth is kept when wdepth is False.
    Without deriv (a triangle magnified everywhere, see :func:`_fill_tile`) the
    derivatives are not computed and ds/dx is NaN, which says so to the texture pass.
    """
    always = not test
    # the rows are taken here, not by the caller: views made and dropped inside one
    # function cost no reference counts
    d = depth[jl, i0:i1]
    p = prim[jl, i0:i1]
    ss = vbuf[0, jl, i0:i1]
    ts = vbuf[1, jl, i0:i1]
    sxs = vbuf[2, jl, i0:i1]
    sys_ = vbuf[3, jl, i0:i1]
    txs = vbuf[4, jl, i0:i1]
    tys = vbuf[5, jl, i0:i1]
    z0 = zc + i0 * dz
    w0 = wc + i0 * dw
    b0 = c0 + i0 * d0
    b1 = c1 + i0 * d1
    nan = np.float32(np.nan)
    for k in range(i1 - i0):
        zf = np.float32(z0 + k * dz)
        m = (zf < d[k]) | always
        if m:
            # (stores under the test's mask, which the compiler vectorises as masked stores:
            # the old values need not be read)
            if wdepth:
                d[k] = zf
            p[k] = pid
            wv = 1.0 / (w0 + k * dw)
            a0 = (b0 + k * d0) * wv
            a1 = (b1 + k * d1) * wv
            ss[k] = np.float32(a0)
            ts[k] = np.float32(a1)
            sxs[k] = np.float32((d0 - a0 * dw) * wv) if deriv else nan
            if deriv:
                sys_[k] = np.float32((j0 - a0 * wj) * wv)
                txs[k] = np.float32((d1 - a1 * dw) * wv)
                tys[k] = np.float32((j1 - a1 * wj) * wv)


@kernel
def _span_mask(i0, i1, pid, zc, dz, depth, prim, jl, mrow, test, wdepth, wcolor):
    """Depth-test columns [i0, i1) of one row (every sample passes when test is
    False), write the depth (if wdepth) and primitive id (if wcolor) where it
    passes, and record the outcome (1 or 0) in mrow[i0:i1] (f4) for the varyings."""
    always = not test
    d = depth[jl, i0:i1]
    p = prim[jl, i0:i1]
    mk = mrow[i0:i1]
    z0 = zc + i0 * dz
    for k in range(i1 - i0):
        zf = np.float32(z0 + k * dz)
        old = d[k]
        po = p[k]
        m = (zf < old) | always
        d[k] = zf if (m & wdepth) else old
        p[k] = pid if (m & wcolor) else po
        mk[k] = np.float32(1.0) if m else np.float32(0.0)


@kernel
def _span_varying(i0, i1, c, dc, wrow, mrow, vbuf, k, jl):
    """Varying plane k: (c + i dc) * wrow[i] written in row jl where mrow[i] is set, i in [i0, i1)."""
    w = wrow[i0:i1]
    mk = mrow[i0:i1]
    v = vbuf[k, jl, i0:i1]
    b = c + i0 * dc
    for k in range(i1 - i0):
        x = np.float32((b + k * dc) * w[k])
        o = v[k]
        v[k] = x if mk[k] != 0.0 else o


@kernel
def _span_extra(i0, i1, c, dc, wrow, prim, pid, vbuf, k, jl):
    """Varying plane k: (c + i dc) * wrow[i] written in row jl where prim holds pid, i in [i0, i1)
    (the arithmetic of :func:`_span_varying`, masked by the primitive id: an extra plane)."""
    w = wrow[i0:i1]
    p = prim[jl, i0:i1]
    v = vbuf[k, jl, i0:i1]
    b = c + i0 * dc
    for q in range(i1 - i0):
        x = np.float32((b + q * dc) * w[q])
        o = v[q]
        v[q] = x if p[q] == pid else o


@kernel
def _span_deriv(i0, i1, a_di, w_di, a_dj, w_dj, wrow, mrow, vbuf, k, kx, jl):
    """The screen derivatives of a varying a = A / Wq (A, Wq linear in the sample position) at
    columns [i0, i1) where mrow is set: da/dx = (dA/dx - a dWq/dx) / Wq, the same for y;
    wrow holds 1 / Wq and plane k the values just written; the derivatives go to planes kx, kx + 1."""
    w = wrow[i0:i1]
    mk = mrow[i0:i1]
    v = vbuf[k, jl, i0:i1]
    x = vbuf[kx, jl, i0:i1]
    y = vbuf[kx + 1, jl, i0:i1]
    for k in range(i1 - i0):
        a = np.float64(v[k])
        dx = np.float32((a_di - a * w_di) * w[k])
        dy = np.float32((a_dj - a * w_dj) * w[k])
        ox = x[k]
        oy = y[k]
        x[k] = dx if mk[k] != 0.0 else ox
        y[k] = dy if mk[k] != 0.0 else oy


@kernel
def _span_uv3(i0, i1, pid, zc, dz, wc, w_di, w_dj, c0, d0, j0, c1, d1, j1, c2, d2, c3, d3, c4, d4,
              depth, prim, vbuf, jl, test, wdepth, deriv):
    """The general span's arithmetic (:func:`_span_mask`, :func:`_span_varying`,
    :func:`_span_deriv`) for five varyings of which the first two have derivatives (texture
    coordinates and an RGB colour: a textured surface with Gouraud's D), in one loop over the
    samples that stores only where the test passes (masked stores: 4% faster than loading every
    old value to blend with, for a textured Gouraud frame).  c_k, d_k: varying k's plane at the tile's column 0 and per column;
    j0, j1: the y slopes of the first two.  Without deriv, only NaN in ds/dx (as :func:`_span_uv`).
    Not merged with :func:`_span_uv`: that one takes the derivatives from the unrounded
    coordinate and 1/Wq stepped from i0, the general path from the stored float32 coordinate
    and 1/Wq from column 0, and each path keeps the pictures it has always drawn.
    """
    always = not test
    d = depth[jl, i0:i1]
    p = prim[jl, i0:i1]
    v0 = vbuf[0, jl, i0:i1]
    v1 = vbuf[1, jl, i0:i1]
    v2 = vbuf[2, jl, i0:i1]
    v3 = vbuf[3, jl, i0:i1]
    v4 = vbuf[4, jl, i0:i1]
    sx = vbuf[5, jl, i0:i1]
    sy = vbuf[6, jl, i0:i1]
    tx = vbuf[7, jl, i0:i1]
    ty = vbuf[8, jl, i0:i1]
    z0 = zc + i0 * dz
    b0 = c0 + i0 * d0
    b1 = c1 + i0 * d1
    b2 = c2 + i0 * d2
    b3 = c3 + i0 * d3
    b4 = c4 + i0 * d4
    nan = np.float32(np.nan)
    for k in range(i1 - i0):
        zf = np.float32(z0 + k * dz)
        m = (zf < d[k]) | always
        if m:
            # (stores under the test's mask, which the compiler vectorises as masked stores:
            # the old values need not be read)
            if wdepth:
                d[k] = zf
            p[k] = pid
            wv = 1.0 / (wc + (i0 + k) * w_di)
            a0 = np.float32((b0 + k * d0) * wv)
            a1 = np.float32((b1 + k * d1) * wv)
            v0[k] = a0
            v1[k] = a1
            v2[k] = np.float32((b2 + k * d2) * wv)
            v3[k] = np.float32((b3 + k * d3) * wv)
            v4[k] = np.float32((b4 + k * d4) * wv)
            e0 = np.float64(a0)
            e1 = np.float64(a1)
            sx[k] = np.float32((d0 - e0 * w_di) * wv) if deriv else nan
            if deriv:
                sy[k] = np.float32((j0 - e0 * w_dj) * wv)
                tx[k] = np.float32((d1 - e1 * w_di) * wv)
                ty[k] = np.float32((j1 - e1 * w_dj) * wv)


@kernel
def _span_list(i0, i1, pid, zc, dz, wc, w_di, w_dj, K, KA, a_row, a_di, a_dj, lbx0, nd, mark, depth, cnt, jl,
               count_only, lz, lp, lv):
    """The A-buffer's span (OP_COUNT, OP_LIST): for columns [i0, i1) of row jl, each sample whose
    depth passes the test against the opaque depth advances its slot cnt[jl, i]; unless
    count_only, the fragment -- depth, primitive id, K varyings and their derivatives as
    :func:`_span_short` computes them -- goes to that slot of the lists lz (n,), lp (1, n),
    lv (planes, 1, n), and the extra varyings K .. KA - 1 to planes k + 2 nd (see :func:`_fill_tile`).
    Every value is computed from the sample's column alone (not from i0), so that counting a
    whole tile and listing a strip of it agree sample for sample."""
    for k in range(KA):
        a_row[k] = a_row[k] - lbx0 * a_di[k]          # at column 0
    cap = lz.shape[0]
    for i in range(i0, i1):
        zf = np.float32(zc + i * dz)
        if not (zf < depth[jl, i]):
            continue
        tc = cnt[jl, i]
        cnt[jl, i] = tc + 1
        if count_only or tc >= cap:
            continue
        lz[tc] = zf
        lp[0, tc] = pid
        if KA == 0:
            continue
        wv = 1.0 / (wc + i * w_di)
        for k in range(K):
            lv[k, 0, tc] = np.float32((a_row[k] + i * a_di[k]) * wv)
        for k in range(0 if mark else nd):
            a = np.float64(lv[k, 0, tc])
            lv[K + 2 * k, 0, tc] = np.float32((a_di[k] - a * w_di) * wv)
            lv[K + 2 * k + 1, 0, tc] = np.float32((a_dj[k] - a * w_dj) * wv)
        if mark:
            lv[K, 0, tc] = np.nan
        for k in range(K, KA):
            lv[k + 2 * nd, 0, tc] = np.float32((a_row[k] + i * a_di[k]) * wv)


# ov, the constants of OP_OVER's triangle (see _span_over)
OV_SIZE = 12
OV_CV = 0            # the varying plane of the finished colour, or -1: the side's constant colour
OV_KA = 1            # the varying plane of the vertex opacity, or -1
OV_ALPHA = 2         # the sides' opacities (outer, inner)
OV_FRONT = 4         # the sides' constant colours (outer 3, inner 3)
OV_ROW = 10          # acc's sample (0, 0) is the buffers' (row, column)


@kernel
def _span_over(i0, i1, pid, zc, dz, wc, w_di, K, a_row, a_di, lbx0, depth, jl, acc, ov):
    """OP_OVER's span: for columns [i0, i1) of row jl, each sample in front of the opaque depth
    adds this triangle's fragment under the light still let through: acc (5, h, w) f8 holds,
    per sample, the premultiplied colour (3) and coverage gathered so far and the light still
    let through, (acc[4] = 1 to begin with), and the triangles of a tile come nearest first
    (see surfcli.kernels.blend._layered).  A fragment's colour and opacity are computed as the
    A-buffer computes them (:func:`_span_list`, then ``_fragment_rows``), and gathered as its
    composite does, so the bits are the same."""
    for k in range(K):
        a_row[k] = a_row[k] - lbx0 * a_di[k]          # at column 0
    cv = int(ov[OV_CV])
    ka = int(ov[OV_KA])
    back = (pid & 1) == 1
    alpha0 = ov[OV_ALPHA + 1] if back else ov[OV_ALPHA]
    at = OV_FRONT + 3 if back else OV_FRONT
    c0 = np.float32(ov[at])
    c1 = np.float32(ov[at + 1])
    c2 = np.float32(ov[at + 2])
    ar = jl - int(ov[OV_ROW])
    ac = int(ov[OV_ROW + 1])
    d = depth[jl, i0:i1]
    s0 = acc[0, ar, i0 - ac:i1 - ac]
    s1 = acc[1, ar, i0 - ac:i1 - ac]
    s2 = acc[2, ar, i0 - ac:i1 - ac]
    s3 = acc[3, ar, i0 - ac:i1 - ac]
    s4 = acc[4, ar, i0 - ac:i1 - ac]
    ia = np.float64(np.float32(alpha0))
    for k in range(i1 - i0):
        # branch-free, every value selected (so that the compiler vectorises the loop): a sample
        # behind the opaque depth, or with no light left, keeps its values
        i = i0 + k
        zf = np.float32(zc + i * dz)
        t = s4[k]
        m = (zf < d[k]) & (t > 0.0)
        wv = 1.0 / (wc + i * w_di)
        r = c0
        g = c1
        b = c2
        if cv >= 0:
            r = np.float32((a_row[cv] + i * a_di[cv]) * wv)
            g = np.float32((a_row[cv + 1] + i * a_di[cv + 1]) * wv)
            b = np.float32((a_row[cv + 2] + i * a_di[cv + 2]) * wv)
        alpha = ia
        if ka >= 0:
            alpha = np.float64(np.float32(alpha0 * min(max(np.float64(np.float32((a_row[ka] + i * a_di[ka]) * wv)),
                                                           0.0), 1.0)))
        wt = t * alpha
        left = t - wt
        s0[k] = s0[k] + wt * r if m else s0[k]
        s1[k] = s1[k] + wt * g if m else s1[k]
        s2[k] = s2[k] + wt * b if m else s2[k]
        s3[k] = s3[k] + wt if m else s3[k]
        s4[k] = (left if left > 0.0 else 0.0) if m else t


SHORT_SPAN = 24      # spans up to this many samples take the one-loop path (_span_short)


@kernel
def _span_short(i0, i1, pid, zc, dz, wc, w_di, w_dj, K, a_row, a_di, a_dj, lbx0, nd, mark, depth, prim, vbuf,
                jl, test, wdepth, wcolor):
    """The general span (:func:`_span_mask`, then every varying and derivative) in one loop
    over the samples, for short spans: there the passes' calls and loop set-up cost more than
    their vectorised bodies save.  The arithmetic is theirs, operation for operation, so
    either path gives a sample the same bits.  a_row[:K] holds the row's varyings at the
    tile's first column (it is overwritten).  mark: no derivatives, only NaN in plane K
    (see :func:`_fill_tile`).
    """
    always = not test
    z0 = zc + i0 * dz
    for k in range(K):
        a_row[k] = (a_row[k] - lbx0 * a_di[k]) + i0 * a_di[k]
    for i in range(i0, i1):
        zf = np.float32(z0 + (i - i0) * dz)
        m = (zf < depth[jl, i]) | always
        if not m:
            continue
        if wdepth:
            depth[jl, i] = zf
        if not wcolor:
            continue
        prim[jl, i] = pid
        if K == 0:
            continue
        wv = 1.0 / (wc + i * w_di)
        for k in range(K):
            vbuf[k, jl, i] = np.float32((a_row[k] + (i - i0) * a_di[k]) * wv)
        for k in range(0 if mark else nd):
            a = np.float64(vbuf[k, jl, i])
            vbuf[K + 2 * k, jl, i] = np.float32((a_di[k] - a * w_di) * wv)
            vbuf[K + 2 * k + 1, jl, i] = np.float32((a_dj[k] - a * w_dj) * wv)
        if mark:
            vbuf[K, jl, i] = np.nan


#: a triangle's derivative planes are skipped when its bound on rho^2 is below this (see
#: _lod_needed): under 1 (magnification) with a margin far above the rounding of the
#: per-sample arithmetic, so a skipped triangle's samples would all have had rho^2 <= 1
LOD_MARGIN = 0.99


@kernel
def _lod_needed(iw0, iw1, iw2, s0, s1, s2, t0, t1, t2, s_di, s_dj, t_di, t_dj, w_di, w_dj, sw, sh):
    """Whether a triangle's texture-coordinate derivatives can matter: False when every sample
    of it has rho^2 = max((sw ds/dx)^2 + (sh dt/dx)^2, (sw ds/dy)^2 + (sh dt/dy)^2) below
    LOD_MARGIN, sw x sh being its texture's level-0 size (a magnified triangle, whose
    level of detail is 0 everywhere).

    The bound: a = A / Wq with A and Wq linear over the triangle, so da/dx = N / Wq^2 with
    N = dA/dx Wq - A dWq/dx linear too: |N| is largest at a corner, where it is
    1/w_v (dA/dx - a_v dWq/dx), and Wq is smallest at a corner (Wq > 0 after clipping).
    iw_v: the corners' 1/w; s_v, t_v their texture coordinates; *_di, *_dj the plane
    slopes per sample step in x and y of A (s, t) and Wq (w).
    """
    q = min(iw0, min(iw1, iw2))
    if not (q > 0.0):
        return True
    sx = max(abs(iw0 * (s_di - s0 * w_di)), max(abs(iw1 * (s_di - s1 * w_di)), abs(iw2 * (s_di - s2 * w_di))))
    sy = max(abs(iw0 * (s_dj - s0 * w_dj)), max(abs(iw1 * (s_dj - s1 * w_dj)), abs(iw2 * (s_dj - s2 * w_dj))))
    tx = max(abs(iw0 * (t_di - t0 * w_di)), max(abs(iw1 * (t_di - t1 * w_di)), abs(iw2 * (t_di - t2 * w_di))))
    ty = max(abs(iw0 * (t_dj - t0 * w_dj)), max(abs(iw1 * (t_dj - t1 * w_dj)), abs(iw2 * (t_dj - t2 * w_dj))))
    q2 = q * q
    sx *= sw / q2
    sy *= sw / q2
    tx *= sh / q2
    ty *= sh / q2
    bound = max(sx * sx + tx * tx, sy * sy + ty * ty)
    return not (bound < LOD_MARGIN)                     # NaN or inf: needed


@kernel
def _fill_tile(lo, hi, row0, row1, col0, col1, ox, oy, bins, tri, sv, var_f, var_b, nd, kx, face_mat, mat_lod,
               depth, prim, vbuf, cnt, lz, lp, lv, acc, ov, op, do_count, scratch, mrow, wrow):
    """Fill triangles bins[lo:hi] into sample rows [row0, row1) and columns [col0, col1).

    The buffers hold sample (row, col) at (row - oy, col - ox): depth (h, w) f4,
    prim (h, w) i4, vbuf (K + 2 nd, h, w) f4 and cnt (h, w) i4 (fragments
    generated, when do_count).  var_f / var_b (n, K) f4 are the varyings of the
    outer / inner side.  Scratch: scratch (6, K) f8, mrow and wrow rows as wide
    as the buffers.  Returns the number of fragments generated.

    With nd = 2 (texture coordinates), mat_lod (k, 2) f8 holds each material's
    level-0 size (0, 0 where the level of detail is not used) and face_mat (m,)
    or (1,) i4 each face's material: a triangle that :func:`_lod_needed` finds
    magnified everywhere gets no derivatives, only NaN in the first derivative
    plane (which a texture's level of detail reads as magnified: the same
    sampling the derivatives would have chosen).  mat_lod = inf: always written.

    The last kx varyings are *extra* planes (the shadow lookup's): they go after the
    derivative planes (plane K0 + 2 nd + e for extra e, K0 = K - kx) and are interpolated
    by the general arithmetic, while the first K0 take exactly the path they would take
    without them (so adding extra planes changes no bit of the others).
    """
    K = var_f.shape[1] - kx
    KA = var_f.shape[1]
    XB = 2 * nd                           # extra varying k (K <= k < KA) is plane k + XB
    test = op != OP_ALWAYS
    wdepth = op != OP_TEST
    wcolor = op != OP_DEPTH
    listing = op == OP_COUNT or op == OP_LIST
    over = op == OP_OVER
    frags = 0
    a_base = scratch[0]
    a_di = scratch[1]
    a_dj = scratch[2]
    a_row = scratch[3]
    for q in range(lo, hi):
        t = bins[q]
        bx0 = tri[t, 4]
        by0 = tri[t, 5]
        bx1 = tri[t, 6]
        by1 = tri[t, 7]
        ry0 = max(by0, row0)
        ry1 = min(by1, row1 - 1)
        if ry0 > ry1:
            continue
        cx0 = max(bx0, col0)
        cx1 = min(bx1, col1 - 1)
        if cx0 > cx1:
            continue
        v0 = tri[t, 0]
        v1 = tri[t, 1]
        v2 = tri[t, 2]
        pid = tri[t, 3]
        X0 = np.int64(sv[v0, 0])
        Y0 = np.int64(sv[v0, 1])
        X1 = np.int64(sv[v1, 0])
        Y1 = np.int64(sv[v1, 1])
        X2 = np.int64(sv[v2, 0])
        Y2 = np.int64(sv[v2, 1])
        # edge v1->v2 (weight of v0), v2->v0 (v1), v0->v1 (v2)
        A0 = Y1 - Y2
        B0 = X2 - X1
        A1 = Y2 - Y0
        B1 = X0 - X2
        A2 = Y0 - Y1
        B2 = X1 - X0
        # edge a->b has dX = B and dY = -A: a top edge has A == 0 and B > 0,
        # a left edge A > 0; samples exactly on other edges are outside.
        # (branch-free: the orientation of mesh edges is unpredictable)
        bias0 = np.int64(A0 > 0) + np.int64(A0 == 0) * np.int64(B0 > 0) - 1
        bias1 = np.int64(A1 > 0) + np.int64(A1 == 0) * np.int64(B1 > 0) - 1
        bias2 = np.int64(A2 > 0) + np.int64(A2 == 0) * np.int64(B2 > 0) - 1
        px = np.int64(bx0) * SUBPIXEL + HALF
        py = np.int64(ry0) * SUBPIXEL + HALF
        E0 = B0 * (py - Y1) + A0 * (px - X1)
        E1 = B1 * (py - Y2) + A1 * (px - X2)
        E2 = B2 * (py - Y0) + A2 * (px - X0)
        area = E0 + E1 + E2
        s0 = A0 * SUBPIXEL
        s1 = A1 * SUBPIXEL
        s2 = A2 * SUBPIXEL
        tmin = cx0 - bx0
        tmax = cx1 - bx0
        e0r = E0 + bias0
        e1r = E1 + bias1
        e2r = E2 + bias2
        var = var_b if (pid & 1) == 1 else var_f
        inv_area = 1.0 / area
        # mark: no derivatives for this triangle, only NaN in plane K (see the docstring);
        # sw x sh: the level-0 size of its texture, for _lod_needed (nd = 2: texture coordinates)
        mark = False
        sw = 0.0
        sh = 0.0
        if nd == 2:
            mm = face_mat[pid >> 1] if face_mat.shape[0] > 1 else 0
            sw = mat_lod[mm, 0]
            sh = mat_lod[mm, 1]
        z0 = sv[v0, 2]
        z1 = sv[v1, 2]
        z2 = sv[v2, 2]
        iw0 = sv[v0, 3]
        iw1 = sv[v1, 3]
        iw2 = sv[v2, 3]
        if tmax - tmin < 6 and not (listing or over):
            # (The A-buffer passes never take this path: its choice depends on the columns the
            # triangle is clipped to, and the counting and listing passes must compute the
            # same depths, whatever part of a tile each covers.)
            # Most triangles of a fine mesh are this narrow and cover a
            # sample or two, or none: test each sample of the box and,
            # only for the covered ones, interpolate from the exact
            # barycentrics (no plane setup, no varying fetched in vain).
            if nd > 0:
                # plane slopes per sample step, for the derivatives
                fa0 = A0 * SUBPIXEL * inv_area
                fa1 = A1 * SUBPIXEL * inv_area
                fa2 = A2 * SUBPIXEL * inv_area
                fb0 = B0 * SUBPIXEL * inv_area
                fb1 = B1 * SUBPIXEL * inv_area
                fb2 = B2 * SUBPIXEL * inv_area
                w_di = iw0 * fa0 + iw1 * fa1 + iw2 * fa2
                w_dj = iw0 * fb0 + iw1 * fb1 + iw2 * fb2
                for k in range(nd):
                    a_di[k] = var[v0, k] * iw0 * fa0 + var[v1, k] * iw1 * fa1 + var[v2, k] * iw2 * fa2
                    a_dj[k] = var[v0, k] * iw0 * fb0 + var[v1, k] * iw1 * fb1 + var[v2, k] * iw2 * fb2
                mark = nd == 2 and not _lod_needed(iw0, iw1, iw2, var[v0, 0], var[v1, 0], var[v2, 0], var[v0, 1],
                                                   var[v1, 1], var[v2, 1], a_di[0], a_dj[0], a_di[1], a_dj[1],
                                                   w_di, w_dj, sw, sh)
            lbx0 = bx0 - ox
            r0_ = e0r
            r1_ = e1r
            r2_ = e2r
            for j in range(ry0, ry1 + 1):
                jl = j - oy
                for ti in range(tmin, tmax + 1):
                    f0 = r0_ + ti * s0
                    f1 = r1_ + ti * s1
                    f2 = r2_ + ti * s2
                    if (f0 | f1 | f2) < 0:
                        continue
                    i = lbx0 + ti
                    frags += 1
                    if do_count:
                        cnt[jl, i] += 1
                    l0 = (f0 - bias0) * inv_area
                    l1 = (f1 - bias1) * inv_area
                    l2 = (f2 - bias2) * inv_area
                    zf = np.float32(l0 * z0 + l1 * z1 + l2 * z2)
                    if test and not (zf < depth[jl, i]):
                        continue
                    if wdepth:
                        depth[jl, i] = zf
                    if not wcolor:
                        continue
                    prim[jl, i] = pid
                    if KA > 0:
                        q0 = l0 * iw0
                        q1 = l1 * iw1
                        q2 = l2 * iw2
                        rs = 1.0 / (q0 + q1 + q2)
                        for k in range(K):
                            vbuf[k, jl, i] = np.float32((q0 * var[v0, k] + q1 * var[v1, k]
                                                         + q2 * var[v2, k]) * rs)
                        for k in range(K, KA):
                            vbuf[k + XB, jl, i] = np.float32((q0 * var[v0, k] + q1 * var[v1, k]
                                                              + q2 * var[v2, k]) * rs)
                        for k in range(0 if mark else nd):
                            a = np.float64(vbuf[k, jl, i])
                            vbuf[K + 2 * k, jl, i] = np.float32((a_di[k] - a * w_di) * rs)
                            vbuf[K + 2 * k + 1, jl, i] = np.float32((a_dj[k] - a * w_dj) * rs)
                        if mark:
                            vbuf[K, jl, i] = np.nan
                r0_ += B0 * SUBPIXEL
                r1_ += B1 * SUBPIXEL
                r2_ += B2 * SUBPIXEL
            continue
        # plane equations relative to pixel (bx0, ry0)
        fa0 = A0 * SUBPIXEL * inv_area
        fa1 = A1 * SUBPIXEL * inv_area
        fa2 = A2 * SUBPIXEL * inv_area
        fb0 = B0 * SUBPIXEL * inv_area
        fb1 = B1 * SUBPIXEL * inv_area
        fb2 = B2 * SUBPIXEL * inv_area
        l0 = E0 * inv_area
        l1 = E1 * inv_area
        l2 = E2 * inv_area
        z_base = z0 * l0 + z1 * l1 + z2 * l2
        z_di = z0 * fa0 + z1 * fa1 + z2 * fa2
        z_dj = z0 * fb0 + z1 * fb1 + z2 * fb2
        w_base = 0.0
        w_di = 0.0
        w_dj = 0.0
        if KA > 0:
            w_base = iw0 * l0 + iw1 * l1 + iw2 * l2
            w_di = iw0 * fa0 + iw1 * fa1 + iw2 * fa2
            w_dj = iw0 * fb0 + iw1 * fb1 + iw2 * fb2
            for k in range(KA):
                q0 = var[v0, k] * iw0
                q1 = var[v1, k] * iw1
                q2 = var[v2, k] * iw2
                a_base[k] = q0 * l0 + q1 * l1 + q2 * l2
                a_di[k] = q0 * fa0 + q1 * fa1 + q2 * fa2
                a_dj[k] = q0 * fb0 + q1 * fb1 + q2 * fb2
        mark = nd == 2 and not _lod_needed(iw0, iw1, iw2, var[v0, 0], var[v1, 0], var[v2, 0], var[v0, 1],
                                           var[v1, 1], var[v2, 1], a_di[0], a_dj[0], a_di[1], a_dj[1], w_di, w_dj,
                                           sw, sh)
        lbx0 = bx0 - ox
        # reciprocal steps: the span ends are estimated by a multiply and
        # made exact with integer checks (no division per row)
        inv_s0 = 1.0 / s0 if s0 != 0 else 0.0
        inv_s1 = 1.0 / s1 if s1 != 0 else 0.0
        inv_s2 = 1.0 / s2 if s2 != 0 else 0.0
        for j in range(ry0, ry1 + 1):
            dj = j - ry0
            # span of columns t in [tlo, thi] where all e + t*s >= 0
            tlo = tmin
            thi = tmax
            for edge in range(3):
                if edge == 0:
                    e = e0r
                    s = s0
                    inv = inv_s0
                elif edge == 1:
                    e = e1r
                    s = s1
                    inv = inv_s1
                else:
                    e = e2r
                    s = s2
                    inv = inv_s2
                if s > 0:
                    if e < 0:
                        need = _first_inside(e, s, inv, tmax + 1)
                        if need > tlo:
                            tlo = need
                elif s < 0:
                    if e < 0:
                        thi = -1
                    else:
                        lim = _last_inside(e, s, inv, tmax)
                        if lim < thi:
                            thi = lim
                else:
                    if e < 0:
                        thi = -1
                if tlo > thi:
                    break
            if tlo <= thi:
                zr = z_base + dj * z_dj
                wr = w_base + dj * w_dj
                for k in range(KA):
                    a_row[k] = a_base[k] + dj * a_dj[k]
                jl = j - oy
                # a span [i0, i1) known to be covered: branch-free loops
                # that the compiler vectorises (the span kernels take their
                # rows themselves: a row view passed to a call costs a
                # reference count taken and dropped)
                i0 = lbx0 + tlo
                i1 = lbx0 + thi + 1
                frags += i1 - i0
                if do_count:
                    crow = cnt[jl]
                    for i in range(i0, i1):
                        crow[i] += 1
                zc = zr - lbx0 * z_di
                # the same span code whatever the operation, so the painter's
                # order draws the z-buffer's bits
                if listing:
                    _span_list(i0, i1, pid, zc, z_di, wr - lbx0 * w_di, w_di, w_dj, K, KA, a_row, a_di, a_dj, lbx0,
                               nd, mark, depth, cnt, jl, op == OP_COUNT, lz, lp, lv)
                elif over:
                    _span_over(i0, i1, pid, zc, z_di, wr - lbx0 * w_di, w_di, K, a_row, a_di, lbx0, depth, jl,
                               acc, ov)
                elif K == 2 and nd == 2 and wcolor:
                    # texture coordinates and their derivatives (a textured surface), in one loop
                    wc = wr - lbx0 * w_di
                    _span_uv(i0, i1, pid, zc, z_di, wc, w_di, w_dj, a_row[0] - lbx0 * a_di[0], a_di[0], a_dj[0],
                             a_row[1] - lbx0 * a_di[1], a_di[1], a_dj[1], depth, prim, vbuf, jl, test, wdepth,
                             not mark)
                elif K == 3 and nd == 0 and wdepth and wcolor:
                    # the common case (Gouraud colours), fused into one loop
                    wc = wr - lbx0 * w_di
                    _span3(i0, i1, pid, zc, z_di, wc, w_di,
                           a_row[0] - lbx0 * a_di[0], a_di[0], a_row[1] - lbx0 * a_di[1], a_di[1],
                           a_row[2] - lbx0 * a_di[2], a_di[2], depth, prim, vbuf, jl, test)
                elif K == 5 and nd == 2 and wcolor:
                    # texture coordinates, their derivatives and an RGB colour, in one loop
                    _span_uv3(i0, i1, pid, zc, z_di, wr - lbx0 * w_di, w_di, w_dj,
                              a_row[0] - lbx0 * a_di[0], a_di[0], a_dj[0], a_row[1] - lbx0 * a_di[1], a_di[1],
                              a_dj[1], a_row[2] - lbx0 * a_di[2], a_di[2], a_row[3] - lbx0 * a_di[3], a_di[3],
                              a_row[4] - lbx0 * a_di[4], a_di[4], depth, prim, vbuf, jl, test, wdepth, not mark)
                elif i1 - i0 <= SHORT_SPAN:
                    # any other case, a short span: all in one loop
                    _span_short(i0, i1, pid, zc, z_di, wr - lbx0 * w_di, w_di, w_dj, K, a_row, a_di, a_dj, lbx0, nd,
                                mark, depth, prim, vbuf, jl, test, wdepth, wcolor)
                else:
                    # any other case: depth and id first (the test's outcome
                    # kept in mrow), then one pass per varying
                    _span_mask(i0, i1, pid, zc, z_di, depth, prim, jl, mrow, test, wdepth, wcolor)
                    if K > 0 and wcolor:
                        wc = wr - lbx0 * w_di
                        for i in range(i0, i1):
                            wrow[i] = 1.0 / (wc + i * w_di)
                        for k in range(K):
                            _span_varying(i0, i1, a_row[k] - lbx0 * a_di[k], a_di[k], wrow, mrow, vbuf, k, jl)
                        for k in range(0 if mark else nd):
                            _span_deriv(i0, i1, a_di[k], w_di, a_dj[k], w_dj, wrow, mrow, vbuf, k, K + 2 * k, jl)
                        if mark:
                            for i in range(i0, i1):
                                if mrow[i] != 0.0:
                                    vbuf[K, jl, i] = np.nan
                if KA > K and wcolor and not (listing or over):
                    # the extra planes where this triangle was drawn (its id is there now:
                    # no other triangle, nor piece of this one, drew the sample in this row)
                    wc = wr - lbx0 * w_di
                    for i in range(i0, i1):
                        wrow[i] = 1.0 / (wc + i * w_di)
                    for k in range(K, KA):
                        _span_extra(i0, i1, a_row[k] - lbx0 * a_di[k], a_di[k], wrow, prim, pid, vbuf, k + XB, jl)
            e0r += B0 * SUBPIXEL
            e1r += B1 * SUBPIXEL
            e2r += B2 * SUBPIXEL
    return frags


@kernel
def _fill_tiles(tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, bins, tri, sv, var_f, var_b, nd, kx,
                depth, prim, vbuf, cnt, op, do_count, scratch, mrow, wrow):
    """Fill screen tiles of the queue tiles (k,) i4 into whole-frame buffers, taking the next
    tile with cursor[0] (i8, shared by every thread filling this queue) until none is left.

    Tile id = ty * n_tx + tx covers sample columns [tx tile_w, (tx+1) tile_w)
    and rows [ty tile_h, (ty+1) tile_h) of the W x H sample grid; its
    triangles are bins[tile_start[id]:tile_start[id+1]], in submission order.
    No two tiles share a sample, so tiles may be filled concurrently, and which
    thread fills a tile never changes the picture.  The buffers are as in
    :func:`_fill_tile` (the whole frame).  Returns the number of fragments generated.
    """
    frags = 0
    one_mat = np.zeros(1, dtype=np.int32)
    all_lod = np.full((1, 2), np.inf)          # every triangle's derivatives written
    no_z = np.zeros(1, dtype=np.float32)       # (no fragment lists)
    no_p = np.zeros((1, 1), dtype=np.int32)
    no_v = np.zeros((1, 1, 1), dtype=np.float32)
    no_acc = np.zeros((1, 1, 1))
    no_ov = np.zeros(OV_SIZE)
    while True:
        tt = _fetch_add(cursor, np.int64(1))
        if tt >= tiles.shape[0]:
            break
        tile = tiles[tt]
        row0 = (tile // n_tx) * tile_h
        col0 = (tile % n_tx) * tile_w
        frags += _fill_tile(tile_start[tile], tile_start[tile + 1], row0, min(H, row0 + tile_h), col0,
                            min(W, col0 + tile_w), 0, 0, bins, tri, sv, var_f, var_b, nd, kx, one_mat, all_lod,
                            depth, prim, vbuf, cnt, no_z, no_p, no_v, no_acc, no_ov, op, do_count, scratch, mrow,
                            wrow)
    return frags


@kernel
def _lod_sizes(prog, levels, mat_lv):
    """(k, 2) f8: each material's level-0 size where a trilinear texture's level of detail is
    used, else 0 (its derivatives never matter): the fill's mat_lod (see :func:`_fill_tile`)."""
    out = np.zeros((mat_lv.shape[0], 2))
    if prog[P_BASE] != BASE_TEXTURE or prog[P_FILTER] != FILTER_TRILINEAR:
        return out
    for m in range(mat_lv.shape[0]):
        if mat_lv[m, 1] > 1:
            out[m, 0] = levels[mat_lv[m, 0], 1]
            out[m, 1] = levels[mat_lv[m, 0], 2]
    return out


@kernel
def _draw_tiles(tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, bins, tri, sv, var_f, var_b, nd,
                depth, prim, vbuf, op, scratch, mrow, wrow, lines, line_start, line_bins, lbuf, lcol,
                prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                shadow_maps, shadow_index, shadow_info, bgimg, aa, out):
    """Fill and shade the tiles of the queue tiles (taken with cursor as in :func:`_fill_tiles`), one
    tile's buffers at a time.

    As :func:`_fill_tiles`, but depth, prim and vbuf are one tile's worth
    (tile_h, tile_w), cleared before each tile and, once its triangles are
    drawn, shaded and resolved at once into out (H/aa, W/aa, 3) u1 by
    :func:`surfcli.kernels.shade._shade_resolve` with the program (prog ...
    face_mat, as there).  The sample buffers then stay in cache and a frame
    needs no full-size ones (nor a depth map: :attr:`surfcli.render.Frame.depth`
    is a pass of its own); tile_w and tile_h must be multiples of aa.

    Lines: lines (s, LC) f8 are segments set up by
    :func:`surfcli.kernels.lines._setup_lines`, and a tile's are
    line_bins[line_start[id]:line_start[id+1]] (i4, in input order; line_start
    (n_tiles + 1,) i8).  A tile with lines clears lbuf (tile_h, tile_w) f4 to
    -1, draws its segments after its triangles, depth-tested against them
    (:func:`surfcli.kernels.lines._draw_segment`), and is resolved with them
    in the colours lcol (c, 3) f4: the same bits as the whole frame's buffers
    with the lines drawn in order.  A tile without lines never reads lbuf.

    The background: bgimg (H/aa, W/aa, 3) f4 per pixel, or (0, 0, 3) for
    uni[U_BG:U_BG+3].  A listed tile without triangles or lines is only
    cleared: out to the background (rounded by :func:`_to_byte`).  Returns
    the number of fragments generated.
    """
    frags = 0
    no_count = np.zeros((1, 1), dtype=np.int32)
    no_lz = np.zeros(1, dtype=np.float32)
    no_lv = np.zeros((1, 1, 1), dtype=np.float32)
    no_acc = np.zeros((1, 1, 1))
    no_ov = np.zeros(OV_SIZE)
    # (scalars, not an array: stores to out could alias an array's bytes, so each would be re-read)
    bg0 = _to_byte(uni[U_BG])
    bg1 = _to_byte(uni[U_BG + 1])
    bg2 = _to_byte(uni[U_BG + 2])
    mat_lod = _lod_sizes(prog, levels, mat_lv)
    kx = prog[P_EXTRA]
    has_bg = bgimg.shape[0] > 0
    while True:
        tt = _fetch_add(cursor, np.int64(1))
        if tt >= tiles.shape[0]:
            break
        tile = tiles[tt]
        row0 = (tile // n_tx) * tile_h
        row1 = min(H, row0 + tile_h)
        col0 = (tile % n_tx) * tile_w
        col1 = min(W, col0 + tile_w)
        l0 = line_start[tile]
        l1 = line_start[tile + 1]
        has_lines = l1 > l0
        if tile_start[tile] == tile_start[tile + 1] and not has_lines:
            # no triangles: the background, written here so that the image is
            # cleared by the threads (and its pages first touched by them)
            for jo in range(row0 // aa, row1 // aa):
                orow = out[jo, col0 // aa:col1 // aa]
                if has_bg:
                    brow = bgimg[jo, col0 // aa:col1 // aa]
                    for io in range(orow.shape[0]):
                        orow[io, 0] = _to_byte(np.float64(brow[io, 0]))
                        orow[io, 1] = _to_byte(np.float64(brow[io, 1]))
                        orow[io, 2] = _to_byte(np.float64(brow[io, 2]))
                    continue
                for io in range(orow.shape[0]):
                    orow[io, 0] = bg0
                    orow[io, 1] = bg1
                    orow[io, 2] = bg2
            continue
        # the varying planes need no clearing: the shade stage reads them
        # only where prim says a triangle was drawn
        for jl in range(row1 - row0):
            drow = depth[jl]
            prow = prim[jl]
            for il in range(col1 - col0):
                drow[il] = np.inf
                prow[il] = -1
        if tile_start[tile] < tile_start[tile + 1]:
            frags += _fill_tile(tile_start[tile], tile_start[tile + 1], row0, row1, col0, col1, col0, row0,
                                bins, tri, sv, var_f, var_b, nd, kx, face_mat, mat_lod, depth, prim, vbuf, no_count,
                                no_lz, no_count, no_lv, no_acc, no_ov, op, False, scratch, mrow, wrow)
        if has_lines:
            for jl in range(row1 - row0):
                lrow = lbuf[jl]
                for il in range(col1 - col0):
                    lrow[il] = np.float32(-1.0)
            for q in range(l0, l1):
                _draw_segment(lines, line_bins[q], row0, row1 - 1, col0, col1 - 1, row0, col0, depth, lbuf, True)
        ny = (row1 - row0) // aa
        nx = (col1 - col0) // aa
        _shade_resolve(prim, vbuf, lbuf, lcol, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat,
                       mat_lv, face_mat, shadow_maps, shadow_index, shadow_info, bgimg, has_lines, aa, out,
                       row0 // aa, col0 // aa, ny, nx, 0, 0)
    return frags
