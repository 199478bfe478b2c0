"""The shade stage: each sample's colour from a program, box-filtered into pixels.

The fill leaves, per sample, the primitive id (2 * face + back, -1 for
none), the interpolated varyings and, for lines, a line buffer.
:func:`_shade_resolve` colours each sample by the program (see
:mod:`surfcli.kernels.program`) and averages each aa x aa block of samples
into an 8-bit pixel.  Only visible samples are shaded, once each: shading is
deferred until the tile is drawn.

One helper, :func:`_shade_sample`, evaluates the general program: the base
colour c0 (the side's colour, a vertex colour, a colour-map entry or a texel
times the material's colour) lit as the program's shade mode says (none,
Gouraud's interpolated D and S, flat's per-face D and S, or the whole model
per sample from the interpolated normal, as :mod:`surfcli.kernels.lighting`
states it).  The programs whose colour is finished before the fill (today's
unlit, Gouraud and flat colours) are read straight from the buffers.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .lighting import _light_sum
from .program import (BASE_CONST, BASE_LIT, BASE_MAP, BASE_TEXTURE, BASE_VERTEX, P_BASE, P_COLOR, P_DUV,
                      P_FILTER, P_LIGHT, P_LINES, P_NORMAL, P_ORTHO, P_POS, P_SHADE, P_UV, P_VALUE, P_WRAP,
                      SHADE_FACE, SHADE_NONE, SHADE_PIXEL, SHADE_VERTEX, U_BACK, U_BG, U_CLIM, U_FRONT, U_KS,
                      U_LINE, U_NAN, U_SHININESS)
from .texture import _sample

FAST_GENERAL = 0
FAST_VARYINGS = 1      # the finished colour is varying planes P_COLOR.. (Gouraud, unlit vertex colours)
FAST_FACE = 2          # the finished colour is the face table's row (flat)
FAST_CONST = 3         # the finished colour is the side's constant colour (unlit)


@kernel
def _shade_sample(p, sj, si, vbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                  face_mat, scratch, rgb):
    """rgb[0:3] = the colour of sample (sj, si) of primitive p by the general program.

    scratch (16,) f8 is work space."""
    back = (p & 1) == 1
    f = p >> 1
    base = prog[P_BASE]
    # ---- c0, the visible side's base colour
    if base == BASE_VERTEX:
        k = prog[P_COLOR]
        c0r = np.float64(vbuf[k, sj, si])
        c0g = np.float64(vbuf[k + 1, sj, si])
        c0b = np.float64(vbuf[k + 2, sj, si])
    elif base == BASE_MAP:
        value = np.float64(vbuf[prog[P_VALUE], sj, si])
        if math.isfinite(value):
            lo = uni[U_CLIM]
            hi = uni[U_CLIM + 1]
            t = (value - lo) / (hi - lo) if hi > lo else 0.0
            idx = int(math.floor(t * 256.0)) if t < 1.0 else 255
            if idx < 0:
                idx = 0
            elif idx > 255:
                idx = 255
            c0r = np.float64(cmap[idx, 0])
            c0g = np.float64(cmap[idx, 1])
            c0b = np.float64(cmap[idx, 2])
        else:
            c0r = uni[U_NAN]
            c0g = uni[U_NAN + 1]
            c0b = uni[U_NAN + 2]
    elif base == BASE_TEXTURE:
        m = face_mat[f] if face_mat.shape[0] > 1 else 0
        c0r = np.float64(mat[m, 0])
        c0g = np.float64(mat[m, 1])
        c0b = np.float64(mat[m, 2])
        count = mat_lv[m, 1]
        if count > 0:
            u = prog[P_UV]
            d = prog[P_DUV]
            # the fill's derivative planes: ds/dx, ds/dy, dt/dx, dt/dy
            _sample(texels, levels, mat_lv[m, 0], count, np.float64(vbuf[u, sj, si]),
                    np.float64(vbuf[u + 1, sj, si]), np.float64(vbuf[d, sj, si]), np.float64(vbuf[d + 2, sj, si]),
                    np.float64(vbuf[d + 1, sj, si]), np.float64(vbuf[d + 3, sj, si]), prog[P_FILTER],
                    prog[P_WRAP], scratch)
            c0r *= scratch[0]
            c0g *= scratch[1]
            c0b *= scratch[2]
    else:
        at = U_BACK if back else U_FRONT
        c0r = uni[at]
        c0g = uni[at + 1]
        c0b = uni[at + 2]
    # ---- light: D and S
    shade = prog[P_SHADE]
    if shade == SHADE_NONE:
        rgb[0] = c0r
        rgb[1] = c0g
        rgb[2] = c0b
        return
    if shade == SHADE_VERTEX:
        k = prog[P_LIGHT]
        for c in range(6):
            scratch[c] = np.float64(vbuf[k + c, sj, si])
    elif shade == SHADE_FACE:
        src = face_b if back else face_f
        for c in range(6):
            scratch[c] = np.float64(src[f, c])
    else:
        kn = prog[P_NORMAL]
        kx = prog[P_POS]
        nx = np.float64(vbuf[kn, sj, si])
        ny = np.float64(vbuf[kn + 1, sj, si])
        nz = np.float64(vbuf[kn + 2, sj, si])
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if nn > 0.0:
            nn = 1.0 / nn
        if back:
            nn = -nn
        x = np.float64(vbuf[kx, sj, si])
        y = np.float64(vbuf[kx + 1, sj, si])
        z = np.float64(vbuf[kx + 2, sj, si])
        if prog[P_ORTHO] == 1:
            vx = 0.0
            vy = 0.0
            vz = 1.0
        else:
            r = math.sqrt(x * x + y * y + z * z)
            r = 1.0 / r if r > 0.0 else 0.0
            vx = -x * r
            vy = -y * r
            vz = -z * r
        for c in range(6):
            scratch[c] = 0.0
        _light_sum(x, y, z, nx * nn, ny * nn, nz * nn, lights, vx, vy, vz, uni[U_KS], uni[U_SHININESS],
                   scratch, 0)
    rgb[0] = min(max(scratch[0] * c0r + scratch[3], 0.0), 1.0)
    rgb[1] = min(max(scratch[1] * c0g + scratch[4], 0.0), 1.0)
    rgb[2] = min(max(scratch[2] * c0b + scratch[5], 0.0), 1.0)


@kernel
def _fast_mode(prog):
    """Which finished colour the program's samples hold (FAST_*), or FAST_GENERAL."""
    if prog[P_BASE] != BASE_LIT:
        return FAST_GENERAL
    if prog[P_SHADE] == SHADE_VERTEX:
        return FAST_VARYINGS
    if prog[P_SHADE] == SHADE_FACE:
        return FAST_FACE
    return FAST_CONST


@kernel
def _shade_resolve(prim, vbuf, lbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                   face_mat, aa, out, oy, ox, ny, nx, sy0, sx0):
    """Write out[oy:oy+ny, ox:ox+nx] ((H, W, 3) u1): each pixel the mean of its aa x aa samples' colours.

    Output pixel (oy + j, ox + i) averages samples (sy0 + j aa + dj, sx0 + i aa + di),
    0 <= dj, di < aa, of prim (Hs, Ws) i4, vbuf (K, Hs, Ws) f4 and, when
    prog[P_LINES], lbuf (Hs, Ws) f4 (a line sample's depth-cue value, -1 for
    none: the line colour blended toward the background by it).  The
    program: prog (PROG_SIZE,) i8, uni (UNI_SIZE,) f8, lights (L, 12) f8 (eye
    space), face_f / face_b (F, 3 or 6) f4 per-face tables of each side,
    cmap (256, 3) f4, texels (N, 4) u1, levels (V, 3) i8, mat (k, 4) f4
    material colours, mat_lv (k, 2) i8 each material's (first level, count),
    face_mat (m,) i4 each face's material.
    """
    inv = 1.0 / (aa * aa)
    fast = _fast_mode(prog)
    lines = prog[P_LINES] == 1
    cv = prog[P_COLOR]
    # colours held as float32, as the buffers hold them
    bg0 = np.float32(uni[U_BG])
    bg1 = np.float32(uni[U_BG + 1])
    bg2 = np.float32(uni[U_BG + 2])
    ln0 = np.float32(uni[U_LINE])
    ln1 = np.float32(uni[U_LINE + 1])
    ln2 = np.float32(uni[U_LINE + 2])
    scratch = np.zeros(16)
    rgb = np.zeros(3)
    for jo in range(ny):
        j = oy + jo
        for io in range(nx):
            i = ox + io
            r = 0.0
            g = 0.0
            b = 0.0
            for sj in range(sy0 + jo * aa, sy0 + jo * aa + aa):
                for si in range(sx0 + io * aa, sx0 + io * aa + aa):
                    p = prim[sj, si]
                    if lines and lbuf[sj, si] >= 0.0:
                        q = lbuf[sj, si]
                        c0 = ln0 + q * (bg0 - ln0)
                        c1 = ln1 + q * (bg1 - ln1)
                        c2 = ln2 + q * (bg2 - ln2)
                    elif p < 0:
                        c0 = bg0
                        c1 = bg1
                        c2 = bg2
                    elif fast == FAST_VARYINGS:
                        c0 = vbuf[cv, sj, si]
                        c1 = vbuf[cv + 1, sj, si]
                        c2 = vbuf[cv + 2, sj, si]
                    elif fast == FAST_FACE:
                        src = face_b if (p & 1) == 1 else face_f
                        f = p >> 1
                        c0 = src[f, 0]
                        c1 = src[f, 1]
                        c2 = src[f, 2]
                    elif fast == FAST_CONST:
                        at = U_BACK if (p & 1) == 1 else U_FRONT
                        c0 = np.float32(uni[at])
                        c1 = np.float32(uni[at + 1])
                        c2 = np.float32(uni[at + 2])
                    else:
                        _shade_sample(p, sj, si, vbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels,
                                      mat, mat_lv, face_mat, scratch, rgb)
                        c0 = np.float32(rgb[0])
                        c1 = np.float32(rgb[1])
                        c2 = np.float32(rgb[2])
                    r += c0
                    g += c1
                    b += c2
            out[j, i, 0] = _to_byte(r * inv)
            out[j, i, 1] = _to_byte(g * inv)
            out[j, i, 2] = _to_byte(b * inv)


@kernel
def _to_byte(v):
    """[0, 1] -> 0..255, rounded, clamped (branch-free)."""
    return np.uint8(min(max(v * 255.0 + 0.5, 0.0), 255.0))
