"""Texture sampling as OpenGL does it: nearest, bilinear and trilinear over a mip pyramid.

A pyramid (built by :func:`surfcli.texture.pyramid`) is ``texels`` (N, 4) u1,
every level row-major with row 0 at the top of the image, and ``levels``
(L, 3) i8 rows (offset, width, height).  A material names its levels by
(first row, count).  Texture coordinates follow OBJ/OpenGL: s grows to the
right and t upward, texel centres lie at (i + 0.5) / width, and GL's row r (from the
bottom) is image row height - 1 - r.  tests/test_texture.py checks this
against the plain-numpy statement :func:`surfcli.texture.sample_reference`.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .program import FILTER_NEAREST, FILTER_TRILINEAR, WRAP_REPEAT


@kernel(inline=True)
def _wrap(i, n, wrap):
    """Texel index i of a level n texels wide: GL_REPEAT or GL_CLAMP_TO_EDGE."""
    if 0 <= i < n:                                     # the common case: no division
        return i
    if wrap == WRAP_REPEAT:
        i = i % n
        return i + n if i < 0 else i
    return min(max(i, 0), n - 1)


@kernel(inline=True)
def _taps(base, w, h, s, t, wrap):
    """The texel indices of the bilinear footprint at (s, t) of the level of w x h texels starting
    at texel base, each index wrapped (the rare case: a footprint that crosses the level's edge),
    in the order (u0, v0), (u0 + 1, v0), (u0, v0 + 1), (u0 + 1, v0 + 1) of GL's rows (v counted
    from the bottom)."""
    iu = np.int64(math.floor(s * w - 0.5))
    iv = h - 1 - np.int64(math.floor(t * h - 0.5))        # image row of GL row v0
    i0 = _wrap(iu, w, wrap)
    i1 = _wrap(iu + 1, w, wrap)
    j0 = _wrap(iv, h, wrap) * w + base
    j1 = _wrap(iv - 1, h, wrap) * w + base
    return j0 + i0, j0 + i1, j1 + i0, j1 + i1


@kernel(inline=True)
def _level(dsdx, dsdy, dtdx, dtdy, w0, h0, count):
    """(lo, f) of GL_LINEAR_MIPMAP_LINEAR for the derivatives of (s, t) per sample step, with
    level 0 of w0 x h0 texels and count levels: levels lo and min(lo + 1, count - 1) blended by
    f, or (0, 0.0) where the texture is magnified (rho <= 1)."""
    ux = np.float64(dsdx) * w0                 # in level-0 texels
    uy = np.float64(dsdy) * w0
    vx = np.float64(dtdx) * h0
    vy = np.float64(dtdy) * h0
    rho2 = max(ux * ux + vx * vx, uy * uy + vy * vy)
    lo = 0
    f = 0.0
    if rho2 > 1.0 and math.isfinite(rho2):
        d = min(0.5 * math.log2(rho2), count - 1.0)
        lo = int(math.floor(d))
        f = d - lo
    return lo, f


@kernel(inline=True)
def _queue_lookups(ne, s, t, lo, f, first, count, levels, inv, es, et, ewt, eb, ew, eh):
    """Queue at entry ne the bilinear lookups of a sample at (s, t) whose levels are lo and, when
    f > 0, min(lo + 1, count - 1) of a material's count levels from level row first, weighted
    (1 - f) / 255 and f / 255.  Returns the next free entry."""
    for k in range(2 if f > 0.0 else 1):
        lv = first + (lo if k == 0 else min(lo + 1, count - 1))
        es[ne] = s
        et[ne] = t
        ewt[ne] = ((1.0 - f) if k == 0 else f) * inv
        eb[ne] = levels[lv, 0]
        ew[ne] = levels[lv, 1]
        eh[ne] = levels[lv, 2]
        ne += 1
    return ne


@kernel(inline=True)
def _bilinear_batch(n, es, et, ew, eh, eb, ewt, ek, taps, out, tex, wrap, one, w1, h1, b1, wt1):
    """For entries e < n, each one bilinear lookup (GL_LINEAR) at (es[e], et[e]) (f8) of the level
    of ew[e] x eh[e] texels starting at texel eb[e] (i8), times the weight ewt[e] -- or, when one,
    of the level of w1 x h1 texels from texel b1, times wt1, for every entry (ew, eh, eb and ewt
    unread) --: out[3 e + c] = the weighted channel c (r, g, b) in texel units.  Scratch: ek (n,)
    i8, taps (4 n,) u4.

    In phases, so that the compiler vectorises the arithmetic: the footprints' first texels
    (or -1 where a footprint crosses the level's edge), then the texels read (the reads are
    scalar: no gathers are emitted), then the filter.  Each phase reads few arrays and writes
    one, so the compiler's run-time aliasing checks stay within its limit.  The arithmetic
    is the scalar filter's, operation for operation.
    """
    # (one pass of an outer loop: three loops in a row at the top of a function, whose bounds
    # the compiler merges, keep Numba from pruning the arrays' reference counts)
    for _ in range(1):
        for e in range(n):
            w = w1 if one else ew[e]
            h = h1 if one else eh[e]
            iu = np.int64(math.floor(es[e] * w - 0.5))
            iv = h - 1 - np.int64(math.floor(et[e] * h - 0.5))
            inside = (0 <= iu) & (iu + 1 < w) & (1 <= iv) & (iv < h)
            ek[e] = (b1 if one else eb[e]) + iv * w + iu if inside else -1
        for e in range(n):
            k = ek[e]
            w = w1 if one else ew[e]
            if k >= 0:
                taps[4 * e] = tex[k]
                taps[4 * e + 1] = tex[k + 1]
                taps[4 * e + 2] = tex[k - w]
                taps[4 * e + 3] = tex[k - w + 1]
            else:
                k00, k10, k01, k11 = _taps(b1 if one else eb[e], w, h1 if one else eh[e], es[e], et[e], wrap)
                taps[4 * e] = tex[k00]
                taps[4 * e + 1] = tex[k10]
                taps[4 * e + 2] = tex[k01]
                taps[4 * e + 3] = tex[k11]
        m8 = np.uint32(255)
        for e in range(n):
            u = es[e] * (w1 if one else ew[e]) - 0.5
            v = et[e] * (h1 if one else eh[e]) - 0.5
            a = u - math.floor(u)
            bb = v - math.floor(v)
            wt = wt1 if one else ewt[e]
            w00 = wt * (1.0 - a) * (1.0 - bb)
            w10 = wt * a * (1.0 - bb)
            w01 = wt * (1.0 - a) * bb
            w11 = wt * a * bb
            t00 = taps[4 * e]
            t10 = taps[4 * e + 1]
            t01 = taps[4 * e + 2]
            t11 = taps[4 * e + 3]
            out[3 * e] = w00 * (t00 & m8) + w10 * (t10 & m8) + w01 * (t01 & m8) + w11 * (t11 & m8)
            out[3 * e + 1] = (w00 * ((t00 >> 8) & m8) + w10 * ((t10 >> 8) & m8) + w01 * ((t01 >> 8) & m8)
                              + w11 * ((t11 >> 8) & m8))
            out[3 * e + 2] = (w00 * ((t00 >> 16) & m8) + w10 * ((t10 >> 16) & m8) + w01 * ((t01 >> 16) & m8)
                              + w11 * ((t11 >> 16) & m8))


@kernel
def _texture_pass(prim, vbuf, ku, kd, filt, wrap, texels, levels, mat, mat_lv, face_mat, r0, c0, hs, ws, cbuf):
    """cbuf[:, j, i] = the base colour of each drawn sample (r0 + j, c0 + i) of a textured program:
    its face's material colour mat[m, :3] times the texel colour, or the material colour alone
    where the material has no texture (mat_lv[m] = its first level row and level count;
    face_mat (m,) or (1,) i4).  (The base and texture passes in one: the material colour
    is read where it is used.)

    (s, t) are the varying planes ku, ku + 1; their derivatives per sample step the planes
    kd .. kd + 3 (ds/dx, ds/dy, dt/dx, dt/dy), which choose the mip level for trilinear
    filtering (GL_LINEAR_MIPMAP_LINEAR, rho = max(|(ds/dx, dt/dx)|, |(ds/dy, dt/dy)|) in
    level-0 texels, lambda = log2 rho).  GL's arithmetic on GL's rows, counted from the
    bottom: GL row r is image row h - 1 - r.

    Row by row: a scalar loop chooses each sample's level(s) and queues one bilinear lookup
    per level (weights 1 - f and f), :func:`_bilinear_batch` filters the row's queue, and a
    last loop sums each sample's lookups times its material colour.  GL_NEAREST and the
    untextured materials are written by the first loop.  The material's colour and level 0
    are looked up only when the material changes.

    A program of one textured material, filtered (the common one: a mesh with one texture,
    a plot with --texture) takes a fast path: its magnified samples (level 0 alone, weight
    1, most of them) are queued with their column and (s, t) only and filtered with the
    level's numbers in registers, and the minified ones go through the general queue.  The
    arithmetic is the general loop's, so the bits are the same (tests/test_texturing.py
    checks this); the path takes a quarter off the pass.
    """
    per_face = face_mat.shape[0] > 1
    inv = 1.0 / 255.0
    tex = texels.reshape(-1).view(np.uint32)
    trilinear = filt == FILTER_TRILINEAR
    nearest = filt == FILTER_NEAREST
    # the row's queue: lookups (two per sample at most) and the samples they belong to
    es = np.empty(2 * ws)
    et = np.empty(2 * ws)
    ew = np.empty(2 * ws, dtype=np.int64)
    eh = np.empty(2 * ws, dtype=np.int64)
    eb = np.empty(2 * ws, dtype=np.int64)
    ewt = np.empty(2 * ws)
    ek = np.empty(2 * ws, dtype=np.int64)
    taps = np.empty(8 * ws, dtype=np.uint32)
    out = np.empty(6 * ws)
    qi = np.empty(ws, dtype=np.int64)
    qm = np.empty(ws, dtype=np.int64)
    q2 = np.empty(ws, dtype=np.bool_)
    mcur = -1
    count = 0
    first = 0
    w0 = 0
    h0 = 0
    b0 = 0
    m0 = np.float32(0.0)
    m1 = np.float32(0.0)
    m2 = np.float32(0.0)
    # a program of one textured material, filtered: the fast path below, with the
    # material's numbers looked up once
    fast = mat_lv.shape[0] == 1 and mat_lv[0, 1] > 0 and not nearest
    lod = trilinear and mat_lv[0, 1] > 1
    if fast:
        mcur = 0
        count = mat_lv[0, 1]
        first = mat_lv[0, 0]
        m0 = mat[0, 0]
        m1 = mat[0, 1]
        m2 = mat[0, 2]
        b0 = levels[first, 0]
        w0 = levels[first, 1]
        h0 = levels[first, 2]
    s0 = np.empty(ws)
    t0 = np.empty(ws)
    xi = np.empty(2 * ws, dtype=np.int64)
    x2 = np.empty(2 * ws, dtype=np.bool_)
    for j in range(hs):
        sj = r0 + j
        prow = prim[sj]
        srow = vbuf[ku, sj]
        trow = vbuf[ku + 1, sj]
        sxrow = vbuf[kd, sj]
        syrow = vbuf[kd + 1, sj]
        txrow = vbuf[kd + 2, sj]
        tyrow = vbuf[kd + 3, sj]
        cr = cbuf[0, j]
        cg = cbuf[1, j]
        cb = cbuf[2, j]
        if fast:
            # one textured material, filtered (the common program): the magnified samples
            # (level 0 alone, weight 1) queued with their column and (s, t) only, and filtered
            # with the level's numbers in registers; the minified ones as the general loop
            # below does it.  The same arithmetic, bit for bit
            n0 = 0
            ne = 0
            for i in range(ws):
                si = c0 + i
                if prow[si] < 0:
                    continue
                s = np.float64(srow[si])
                t = np.float64(trow[si])
                if not (math.isfinite(s) and math.isfinite(t)):
                    cr[i] = 0.0
                    cg[i] = 0.0
                    cb[i] = 0.0
                    continue
                f = 0.0
                lo = 0
                if lod and not math.isnan(sxrow[si]):
                    lo, f = _level(sxrow[si], syrow[si], txrow[si], tyrow[si], w0, h0, count)
                if lo == 0 and f == 0.0:
                    qi[n0] = i
                    s0[n0] = s
                    t0[n0] = t
                    n0 += 1
                    continue
                xi[ne] = i
                x2[ne] = f > 0.0
                ne = _queue_lookups(ne, s, t, lo, f, first, count, levels, inv, es, et, ewt, eb, ew, eh)
            if n0 > 0:
                _bilinear_batch(n0, s0, t0, ew, eh, eb, ewt, ek, taps, out, tex, wrap, True, w0, h0, b0, inv)
                for q in range(n0):
                    i = qi[q]
                    cr[i] = np.float32(m0 * out[3 * q])
                    cg[i] = np.float32(m1 * out[3 * q + 1])
                    cb[i] = np.float32(m2 * out[3 * q + 2])
            if ne > 0:
                _bilinear_batch(ne, es, et, ew, eh, eb, ewt, ek, taps, out, tex, wrap, False, 0, 0, 0, 0.0)
                e = 0
                while e < ne:
                    i = xi[e]
                    r = out[3 * e]
                    g = out[3 * e + 1]
                    b = out[3 * e + 2]
                    if x2[e]:
                        r += out[3 * e + 3]
                        g += out[3 * e + 4]
                        b += out[3 * e + 5]
                        e += 1
                    e += 1
                    cr[i] = np.float32(m0 * r)
                    cg[i] = np.float32(m1 * g)
                    cb[i] = np.float32(m2 * b)
            continue
        ne = 0
        nq = 0
        for i in range(ws):
            si = c0 + i
            p = prow[si]
            if p < 0:
                continue
            m = face_mat[p >> 1] if per_face else 0
            if m != mcur:
                mcur = m
                count = mat_lv[m, 1]
                first = mat_lv[m, 0]
                m0 = mat[m, 0]
                m1 = mat[m, 1]
                m2 = mat[m, 2]
                if count > 0:
                    b0 = levels[first, 0]
                    w0 = levels[first, 1]
                    h0 = levels[first, 2]
            if count == 0:
                cr[i] = m0
                cg[i] = m1
                cb[i] = m2
                continue
            s = np.float64(srow[si])
            t = np.float64(trow[si])
            if not (math.isfinite(s) and math.isfinite(t)):
                cr[i] = 0.0
                cg[i] = 0.0
                cb[i] = 0.0
                continue
            if nearest:
                k = b0 + _wrap(h0 - 1 - np.int64(math.floor(t * h0)), h0, wrap) * w0 \
                    + _wrap(np.int64(math.floor(s * w0)), w0, wrap)
                x = tex[k]
                cr[i] = np.float32(m0 * (inv * (x & 255)))
                cg[i] = np.float32(m1 * (inv * ((x >> 8) & 255)))
                cb[i] = np.float32(m2 * (inv * ((x >> 16) & 255)))
                continue
            f = 0.0
            lo = 0
            if trilinear and count > 1 and not math.isnan(sxrow[si]):
                # (ds/dx is NaN where the fill found the triangle magnified everywhere and
                # wrote no derivatives: the level is 0)
                lo, f = _level(sxrow[si], syrow[si], txrow[si], tyrow[si], w0, h0, count)
            qi[nq] = i
            qm[nq] = m
            q2[nq] = f > 0.0
            nq += 1
            ne = _queue_lookups(ne, s, t, lo, f, first, count, levels, inv, es, et, ewt, eb, ew, eh)
        if nq == 0:
            continue
        _bilinear_batch(ne, es, et, ew, eh, eb, ewt, ek, taps, out, tex, wrap, False, 0, 0, 0, 0.0)
        e = 0
        for q in range(nq):
            i = qi[q]
            m = qm[q]
            r = out[3 * e]
            g = out[3 * e + 1]
            b = out[3 * e + 2]
            e += 1
            if q2[q]:
                r += out[3 * e]
                g += out[3 * e + 1]
                b += out[3 * e + 2]
                e += 1
            cr[i] = np.float32(mat[m, 0] * r)
            cg[i] = np.float32(mat[m, 1] * g)
            cb[i] = np.float32(mat[m, 2] * b)


@kernel(inline=True)
def _texel_alpha(s, t, dsdx, dsdy, dtdx, dtdy, filt, wrap, texels, levels, first, count):
    """The texture's alpha (0..1) at (s, t), filtered as the colour is (GL_NEAREST, GL_LINEAR or
    GL_LINEAR_MIPMAP_LINEAR from the derivatives per sample step; NaN in dsdx: magnified): the
    alpha of a blended or cut-out glTF material's texture, per fragment (the colour's
    arithmetic, for one channel)."""
    if not (math.isfinite(s) and math.isfinite(t)):
        return 0.0
    b0 = levels[first, 0]
    w0 = levels[first, 1]
    h0 = levels[first, 2]
    if filt == FILTER_NEAREST:
        k = b0 + _wrap(h0 - 1 - np.int64(math.floor(t * h0)), h0, wrap) * w0 + _wrap(np.int64(math.floor(s * w0)),
                                                                                     w0, wrap)
        return texels[k, 3] / 255.0
    lo = 0
    f = 0.0
    if filt == FILTER_TRILINEAR and count > 1 and not math.isnan(dsdx):
        lo, f = _level(dsdx, dsdy, dtdx, dtdy, w0, h0, count)
    total = 0.0
    for k in range(2 if f > 0.0 else 1):
        lv = first + (lo if k == 0 else min(lo + 1, count - 1))
        base = levels[lv, 0]
        w = levels[lv, 1]
        h = levels[lv, 2]
        k00, k10, k01, k11 = _taps(base, w, h, s, t, wrap)
        u = s * w - 0.5
        v = t * h - 0.5
        a = u - math.floor(u)
        bb = v - math.floor(v)
        wt = (1.0 - f) if k == 0 else f
        total += wt * ((1.0 - a) * (1.0 - bb) * texels[k00, 3] + a * (1.0 - bb) * texels[k10, 3]
                       + (1.0 - a) * bb * texels[k01, 3] + a * bb * texels[k11, 3])
    return total / 255.0
