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
    if wrap == WRAP_REPEAT:
        i = i % n
        return i + n if i < 0 else i
    return min(max(i, 0), n - 1)


@kernel
def _texel_add(texels, levels, lv, x, y, wrap, weight, acc):
    """acc[0:4] += weight * texel (x, y) of level row lv (0..1 per channel)."""
    base = levels[lv, 0]
    w = levels[lv, 1]
    h = levels[lv, 2]
    k = base + _wrap(y, h, wrap) * w + _wrap(x, w, wrap)
    f = weight * (1.0 / 255.0)
    acc[0] += f * texels[k, 0]
    acc[1] += f * texels[k, 1]
    acc[2] += f * texels[k, 2]
    acc[3] += f * texels[k, 3]


@kernel
def _bilinear_add(texels, levels, lv, s, t, wrap, weight, acc):
    """acc += weight * GL_LINEAR sample of level row lv at (s, t).

    GL's arithmetic on GL's rows (counted from the bottom: row r_gl is image
    row height - 1 - r_gl)."""
    w = levels[lv, 1]
    h = levels[lv, 2]
    u = s * w - 0.5
    v = t * h - 0.5
    u0 = math.floor(u)
    v0 = math.floor(v)
    a = u - u0
    b = v - v0
    i = np.int64(u0)
    j = h - 1 - np.int64(v0)                  # image row of GL row v0; GL row v0 + 1 is j - 1
    _texel_add(texels, levels, lv, i, j, wrap, weight * (1.0 - a) * (1.0 - b), acc)
    _texel_add(texels, levels, lv, i + 1, j, wrap, weight * a * (1.0 - b), acc)
    _texel_add(texels, levels, lv, i, j - 1, wrap, weight * (1.0 - a) * b, acc)
    _texel_add(texels, levels, lv, i + 1, j - 1, wrap, weight * a * b, acc)


@kernel
def _sample(texels, levels, first, count, s, t, dsdx, dtdx, dsdy, dtdy, filt, wrap, acc):
    """acc[0:4] = the RGBA (0..1) of the texture whose levels are rows [first, first + count)
    at (s, t); the derivatives (texture units per sample step) choose the mip level for
    trilinear filtering (GL_LINEAR_MIPMAP_LINEAR)."""
    for k in range(4):
        acc[k] = 0.0
    if not (math.isfinite(s) and math.isfinite(t)):
        return
    if filt == FILTER_NEAREST:
        w = levels[first, 1]
        h = levels[first, 2]
        _texel_add(texels, levels, first, np.int64(math.floor(s * w)), h - 1 - np.int64(math.floor(t * h)),
                   wrap, 1.0, acc)
        return
    lam = 0.0
    if filt == FILTER_TRILINEAR and count > 1:
        w = levels[first, 1]
        h = levels[first, 2]
        rx = math.sqrt((dsdx * w) ** 2 + (dtdx * h) ** 2)
        ry = math.sqrt((dsdy * w) ** 2 + (dtdy * h) ** 2)
        rho = max(rx, ry)
        if rho > 1.0 and math.isfinite(rho):
            lam = math.log2(rho)
    if lam <= 0.0:
        _bilinear_add(texels, levels, first, s, t, wrap, 1.0, acc)
        return
    d = min(lam, count - 1.0)
    lo = int(math.floor(d))
    f = d - lo
    hi = min(lo + 1, count - 1)
    _bilinear_add(texels, levels, first + lo, s, t, wrap, 1.0 - f, acc)
    if f > 0.0:
        _bilinear_add(texels, levels, first + hi, s, t, wrap, f, acc)
