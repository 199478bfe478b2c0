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


@kernel
def _wrap(i, n, wrap):
    """Texel index i of a level n texels wide: GL_REPEAT or GL_CLAMP_TO_EDGE."""
    if 0 <= i < n:                                     # the common case: no division
        return i
    if wrap == WRAP_REPEAT:
        i = i % n
        return i + n if i < 0 else i
    return min(max(i, 0), n - 1)


@kernel
def _bilerp(tex, base, w, h, s, t, wrap, weight):
    """weight x the bilinear sample (GL_LINEAR) at (s, t) of the level of w x h texels starting at
    texel base of tex (u4 texels, r in the low byte): (r, g, b) in texel units x weight.  The
    common case, all four texels inside the level, skips the wrapping."""
    u = s * w - 0.5
    v = t * h - 0.5
    u0 = math.floor(u)
    v0 = math.floor(v)
    a = u - u0
    bb = v - v0
    iu = np.int64(u0)
    iv = h - 1 - np.int64(v0)                  # image row of GL row v0
    if 0 <= iu and iu + 1 < w and 1 <= iv and iv < h:
        k00 = base + iv * w + iu
        k10 = k00 + 1
        k01 = k00 - w
        k11 = k01 + 1
    else:
        i0 = _wrap(iu, w, wrap)
        i1 = _wrap(iu + 1, w, wrap)
        j0 = _wrap(iv, h, wrap) * w + base
        j1 = _wrap(iv - 1, h, wrap) * w + base
        k00 = j0 + i0
        k10 = j0 + i1
        k01 = j1 + i0
        k11 = j1 + i1
    w00 = weight * (1.0 - a) * (1.0 - bb)
    w10 = weight * a * (1.0 - bb)
    w01 = weight * (1.0 - a) * bb
    w11 = weight * a * bb
    t00 = tex[k00]
    t10 = tex[k10]
    t01 = tex[k01]
    t11 = tex[k11]
    r = w00 * (t00 & 255) + w10 * (t10 & 255) + w01 * (t01 & 255) + w11 * (t11 & 255)
    g = (w00 * ((t00 >> 8) & 255) + w10 * ((t10 >> 8) & 255) + w01 * ((t01 >> 8) & 255)
         + w11 * ((t11 >> 8) & 255))
    b = (w00 * ((t00 >> 16) & 255) + w10 * ((t10 >> 16) & 255) + w01 * ((t01 >> 16) & 255)
         + w11 * ((t11 >> 16) & 255))
    return r, g, b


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
    bottom: GL row r is image row h - 1 - r.  The loop does all the sampling itself: a
    helper called per sample with the texture's arrays would take and drop their
    reference counts every time (:func:`_bilerp` takes one array, the texels).  Rows are
    taken once per row, a texel is read as one little-endian u4 (r in the low byte), and
    the material's colour and level 0 are looked up only when the material changes: this
    loop runs once per visible textured sample.
    """
    per_face = face_mat.shape[0] > 1
    inv = 1.0 / 255.0
    tex = texels.reshape(-1).view(np.uint32)
    trilinear = filt == FILTER_TRILINEAR
    mcur = -1
    count = 0
    first = 0
    w0 = 0
    h0 = 0
    b0 = 0
    m0 = np.float32(0.0)
    m1 = np.float32(0.0)
    m2 = np.float32(0.0)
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
            f = 0.0
            lo = 0
            if trilinear and count > 1:
                dsdx = np.float64(sxrow[si]) * w0
                dsdy = np.float64(syrow[si]) * w0
                dtdx = np.float64(txrow[si]) * h0
                dtdy = np.float64(tyrow[si]) * h0
                rho2 = max(dsdx * dsdx + dtdx * dtdx, dsdy * dsdy + dtdy * dtdy)
                if rho2 > 1.0 and math.isfinite(rho2):
                    d = min(0.5 * math.log2(rho2), count - 1.0)
                    lo = int(math.floor(d))
                    f = d - lo
            if filt == FILTER_NEAREST:
                k = b0 + _wrap(h0 - 1 - np.int64(math.floor(t * h0)), h0, wrap) * w0 \
                    + _wrap(np.int64(math.floor(s * w0)), w0, wrap)
                x = tex[k]
                r = inv * (x & 255)
                g = inv * ((x >> 8) & 255)
                b = inv * ((x >> 16) & 255)
            elif lo == 0:
                r, g, b = _bilerp(tex, b0, w0, h0, s, t, wrap, (1.0 - f) * inv)
            else:
                lv = first + lo
                r, g, b = _bilerp(tex, levels[lv, 0], levels[lv, 1], levels[lv, 2], s, t, wrap, (1.0 - f) * inv)
            if f > 0.0:
                lv = first + min(lo + 1, count - 1)
                r2, g2, b2 = _bilerp(tex, levels[lv, 0], levels[lv, 1], levels[lv, 2], s, t, wrap, f * inv)
                r += r2
                g += g2
                b += b2
            cr[i] = np.float32(m0 * r)
            cg[i] = np.float32(m1 * g)
            cb[i] = np.float32(m2 * b)
