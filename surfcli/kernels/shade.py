"""The shade stage: each sample's colour from a program, box-filtered into pixels.

The fill leaves, per sample, the primitive id (2 * face + back, -1 for
none), the interpolated varyings and, for lines, a line buffer (2k + q per
line sample: colour code k into a line colour table, depth cue q; -1 for
none, see :mod:`surfcli.kernels.lines`).  :func:`_shade_resolve` colours
each sample by the program (see :mod:`surfcli.kernels.program`) -- a line
sample in its line colour faded toward the background by q, an empty sample
in the background (uniform, or an image's pixel) -- and averages each
aa x aa block of samples into an 8-bit pixel.  Only visible samples are
shaded, once each: shading is deferred until the tile is drawn.

A general program is evaluated in two passes over a band of samples:
:func:`_base_pass`, the base colour c0 (the side's colour, a vertex colour or a
colour-map entry; for a textured program :func:`surfcli.kernels.texture._texture_pass`,
a texel times the material's colour), then
:func:`_light_pass`, lit as the program's shade mode says (none, Gouraud's
interpolated D and S, flat's per-face D and S, or the whole model per sample
from the interpolated normal, as :mod:`surfcli.kernels.lighting` states it).
The programs whose colour is finished before the fill (today's unlit, Gouraud
and flat colours) are read straight from the buffers.  (Each pass loops over
the samples itself: a helper called per sample with the program's dozen
arrays costs more than the shading, since every array passed is a reference
count taken and dropped.)
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .lighting import _light_sum
from .program import (BASE_LIT, BASE_MAP, BASE_TEXTURE, BASE_VERTEX, P_BASE, P_COLOR, P_DUV, P_FILTER, P_FLOOR,
                      P_LIGHT, P_NORMAL, P_ORTHO, P_POS, P_SHADE, P_SHADOW_TERMS, P_SHADOW_RATIO,
                      P_SHADOWS, P_UV, P_VALUE, P_WRAP, S_LIGHT, SHADE_FACE, SHADE_NONE, SHADE_PIXEL,
                      SHADE_VERTEX, U_BACK, U_BG, U_CLIM, U_FLOOR, U_FRONT, U_KS, U_NAN, U_SHININESS)
from .shadow import _shadow_pass
from .texture import _texture_pass

FAST_GENERAL = 0
FAST_VARYINGS = 1      # the finished colour is varying planes P_COLOR.. (Gouraud, unlit vertex colours)
FAST_FACE = 2          # the finished colour is the face table's row (flat)
FAST_CONST = 3         # the finished colour is the side's constant colour (unlit)


@kernel
def _base_pass(prim, vbuf, prog, uni, cmap, r0, c0, hs, ws, cbuf):
    """cbuf[:, j, i] (3, hs, ws) f4 = the base colour c0 of each drawn sample (r0 + j, c0 + i):
    the side's colour, the interpolated vertex colour or the colour map's entry for the value.
    (A textured program's base colour, material x texel, is
    :func:`surfcli.kernels.texture._texture_pass`'s.)"""
    base = prog[P_BASE]
    kc = prog[P_COLOR]
    kv = prog[P_VALUE]
    lo = uni[U_CLIM]
    hi = uni[U_CLIM + 1]
    scale = 1.0 / (hi - lo) if hi > lo else 0.0
    n_floor = prog[P_FLOOR]
    for j in range(hs):
        sj = r0 + j
        for i in range(ws):
            si = c0 + i
            p = prim[sj, si]
            if p < 0:
                continue
            if (p >> 1) < n_floor and base == BASE_MAP:
                r = np.float32(uni[U_FLOOR])
                g = np.float32(uni[U_FLOOR + 1])
                b = np.float32(uni[U_FLOOR + 2])
            elif base == BASE_VERTEX:
                r = vbuf[kc, sj, si]
                g = vbuf[kc + 1, sj, si]
                b = vbuf[kc + 2, sj, si]
            elif base == BASE_MAP:
                value = np.float64(vbuf[kv, sj, si])
                if math.isfinite(value):
                    # matplotlib's lookup: 256 entries, t = 1 giving the last
                    t = (value - lo) * scale
                    idx = 255
                    if t < 1.0:
                        idx = max(int(math.floor(t * 256.0)), 0)
                    r = cmap[idx, 0]
                    g = cmap[idx, 1]
                    b = cmap[idx, 2]
                else:
                    r = np.float32(uni[U_NAN])
                    g = np.float32(uni[U_NAN + 1])
                    b = np.float32(uni[U_NAN + 2])
            else:
                at = U_BACK if (p & 1) == 1 else U_FRONT
                r = np.float32(uni[at])
                g = np.float32(uni[at + 1])
                b = np.float32(uni[at + 2])
            cbuf[0, j, i] = r
            cbuf[1, j, i] = g
            cbuf[2, j, i] = b


@kernel
def _light_pass(prim, vbuf, prog, uni, lights, face_f, face_b, shadow_maps, shadow_index, shadow_info,
                r0, c0, hs, ws, cbuf, acc):
    """cbuf = clamp(D * cbuf + S) for each drawn sample: D and S interpolated (Gouraud; D alone
    when KS = 0, S being 0), per face (flat), or the model evaluated from the interpolated
    normal (Phong).  acc (12,) f8.

    With shadows (prog[P_SHADOWS] lights, see :mod:`surfcli.kernels.shadow`), each shadowed
    light's share of D and S is dropped where it does not reach the sample: Phong weighs the
    light's terms by its visibility v inside the sum; Gouraud and flat subtract (1 - v) times
    the light's own terms (its lit colour C_l for a finished colour, which is then read here
    from the planes P_COLOR or the face tables, or its D_l and S_l), carried from the
    vertices or faces (at P_SHADOW_TERMS).  Where every v is 1 nothing changes, bit for bit.
    """
    shade = prog[P_SHADE]
    if shade == SHADE_NONE:
        return
    ns = prog[P_SHADOWS]
    if ns > 0:
        sbuf = np.empty((ns, hs, ws), dtype=np.float32)
        _shadow_pass(prim, vbuf, prog, face_f, face_b, shadow_maps, shadow_index, shadow_info, r0, c0, hs, ws,
                     sbuf)
        _shadowed_light(prim, vbuf, prog, uni, lights, face_f, face_b, shadow_info, r0, c0, hs, ws, cbuf, acc,
                        sbuf)
        return
    vis = np.ones(lights.shape[0])
    kl = prog[P_LIGHT]
    kn = prog[P_NORMAL]
    kx = prog[P_POS]
    ortho = prog[P_ORTHO] == 1
    ks = uni[U_KS]
    shininess = uni[U_SHININESS]
    if shade == SHADE_VERTEX:
        # Gouraud's D and S read straight from the planes, row by row (without specular
        # the program carries D alone)
        spec = ks != 0.0
        for j in range(hs):
            sj = r0 + j
            prow = prim[sj]
            cr = cbuf[0, j]
            cg = cbuf[1, j]
            cb = cbuf[2, j]
            for i in range(ws):
                si = c0 + i
                if prow[si] < 0:
                    continue
                s0 = np.float64(vbuf[kl + 3, sj, si]) if spec else 0.0
                s1 = np.float64(vbuf[kl + 4, sj, si]) if spec else 0.0
                s2 = np.float64(vbuf[kl + 5, sj, si]) if spec else 0.0
                cr[i] = min(max(np.float64(vbuf[kl, sj, si]) * cr[i] + s0, 0.0), 1.0)
                cg[i] = min(max(np.float64(vbuf[kl + 1, sj, si]) * cg[i] + s1, 0.0), 1.0)
                cb[i] = min(max(np.float64(vbuf[kl + 2, sj, si]) * cb[i] + s2, 0.0), 1.0)
        return
    for j in range(hs):
        sj = r0 + j
        for i in range(ws):
            si = c0 + i
            p = prim[sj, si]
            if p < 0:
                continue
            if shade == SHADE_FACE:
                f = p >> 1
                if (p & 1) == 1:
                    for c in range(6):
                        acc[c] = face_b[f, c]
                else:
                    for c in range(6):
                        acc[c] = face_f[f, c]
            else:
                nx = np.float64(vbuf[kn, sj, si])
                ny = np.float64(vbuf[kn + 1, sj, si])
                nz = np.float64(vbuf[kn + 2, sj, si])
                nn = math.sqrt(nx * nx + ny * ny + nz * nz)
                if nn > 0.0:
                    nn = 1.0 / nn
                if (p & 1) == 1:
                    nn = -nn                           # the inner side's normal
                x = np.float64(vbuf[kx, sj, si])
                y = np.float64(vbuf[kx + 1, sj, si])
                z = np.float64(vbuf[kx + 2, sj, si])
                if ortho:
                    vx = 0.0
                    vy = 0.0
                    vz = 1.0
                else:
                    rr = math.sqrt(x * x + y * y + z * z)
                    rr = 1.0 / rr if rr > 0.0 else 0.0
                    vx = -x * rr
                    vy = -y * rr
                    vz = -z * rr
                for c in range(6):
                    acc[c] = 0.0
                _light_sum(x, y, z, nx * nn, ny * nn, nz * nn, lights, vis, vx, vy, vz, ks, shininess, acc, False)
            cbuf[0, j, i] = min(max(acc[0] * cbuf[0, j, i] + acc[3], 0.0), 1.0)
            cbuf[1, j, i] = min(max(acc[1] * cbuf[1, j, i] + acc[4], 0.0), 1.0)
            cbuf[2, j, i] = min(max(acc[2] * cbuf[2, j, i] + acc[5], 0.0), 1.0)


@kernel
def _shadowed_light(prim, vbuf, prog, uni, lights, face_f, face_b, shadow_info, r0, c0, hs, ws, cbuf, acc, sbuf):
    """:func:`_light_pass` with shadows: sbuf (ns, hs, ws) f4 holds each shadowed light's visibility."""
    shade = prog[P_SHADE]
    ns = prog[P_SHADOWS]
    lit = prog[P_BASE] == BASE_LIT
    kl = prog[P_LIGHT]
    kc = prog[P_COLOR]
    kn = prog[P_NORMAL]
    kx = prog[P_POS]
    kt = prog[P_SHADOW_TERMS]
    ortho = prog[P_ORTHO] == 1
    ks = uni[U_KS]
    spec = ks != 0.0
    shininess = uni[U_SHININESS]
    vis = np.ones(lights.shape[0])
    # a light's own terms: 3 (its lit colour, or D_l alone without specular) or 6 (D_l, S_l)
    step = 3 if (lit or not spec) else 6
    if lit and shade == SHADE_VERTEX and prog[P_SHADOW_RATIO] == 1:
        # Gouraud's finished colour under grey lights (the default look): C (1 - sum (1 - v) D_l / D)
        for j in range(hs):
            sj = r0 + j
            prow = prim[sj]
            cr = cbuf[0, j]
            cg = cbuf[1, j]
            cb = cbuf[2, j]
            for i in range(ws):
                si = c0 + i
                if prow[si] < 0:
                    continue
                f = 1.0
                for k in range(ns):
                    w = 1.0 - np.float64(sbuf[k, j, i])
                    if w != 0.0:
                        f -= w * np.float64(vbuf[kt + k, sj, si])
                r = np.float64(vbuf[kc, sj, si])
                g = np.float64(vbuf[kc + 1, sj, si])
                b = np.float64(vbuf[kc + 2, sj, si])
                if f != 1.0:
                    f = max(f, 0.0)
                    r *= f
                    g *= f
                    b *= f
                cr[i] = r
                cg[i] = g
                cb[i] = b
        return
    if lit and shade == SHADE_VERTEX:
        # Gouraud's finished colour (the default look): one tight loop
        for j in range(hs):
            sj = r0 + j
            prow = prim[sj]
            cr = cbuf[0, j]
            cg = cbuf[1, j]
            cb = cbuf[2, j]
            for i in range(ws):
                si = c0 + i
                if prow[si] < 0:
                    continue
                r = np.float64(vbuf[kc, sj, si])
                g = np.float64(vbuf[kc + 1, sj, si])
                b = np.float64(vbuf[kc + 2, sj, si])
                for k in range(ns):
                    w = 1.0 - np.float64(sbuf[k, j, i])
                    if w != 0.0:
                        q = kt + 3 * k
                        r -= w * np.float64(vbuf[q, sj, si])
                        g -= w * np.float64(vbuf[q + 1, sj, si])
                        b -= w * np.float64(vbuf[q + 2, sj, si])
                cr[i] = max(r, 0.0)
                cg[i] = max(g, 0.0)
                cb[i] = max(b, 0.0)
        return
    for j in range(hs):
        sj = r0 + j
        for i in range(ws):
            si = c0 + i
            p = prim[sj, si]
            if p < 0:
                continue
            if shade == SHADE_PIXEL:
                for k in range(ns):
                    vis[int(shadow_info[k, S_LIGHT])] = np.float64(sbuf[k, j, i])
                nx = np.float64(vbuf[kn, sj, si])
                ny = np.float64(vbuf[kn + 1, sj, si])
                nz = np.float64(vbuf[kn + 2, sj, si])
                nn = math.sqrt(nx * nx + ny * ny + nz * nz)
                if nn > 0.0:
                    nn = 1.0 / nn
                if (p & 1) == 1:
                    nn = -nn
                x = np.float64(vbuf[kx, sj, si])
                y = np.float64(vbuf[kx + 1, sj, si])
                z = np.float64(vbuf[kx + 2, sj, si])
                if ortho:
                    vx = 0.0
                    vy = 0.0
                    vz = 1.0
                else:
                    rr = math.sqrt(x * x + y * y + z * z)
                    rr = 1.0 / rr if rr > 0.0 else 0.0
                    vx = -x * rr
                    vy = -y * rr
                    vz = -z * rr
                for c in range(6):
                    acc[c] = 0.0
                _light_sum(x, y, z, nx * nn, ny * nn, nz * nn, lights, vis, vx, vy, vz, ks, shininess, acc, False)
            else:
                # the totals, then minus (1 - v) times each shadowed light's own terms
                n_own = 3 if lit else 6
                if shade == SHADE_VERTEX:
                    at = kc if lit else kl
                    for c in range(3):
                        acc[c] = np.float64(vbuf[at + c, sj, si])
                    for c in range(3, n_own):
                        acc[c] = np.float64(vbuf[kl + c, sj, si]) if spec else 0.0
                    for k in range(ns):
                        w = 1.0 - np.float64(sbuf[k, j, i])
                        if w != 0.0:
                            for c in range(step):
                                acc[c] -= w * np.float64(vbuf[kt + k * step + c, sj, si])
                else:
                    f = p >> 1
                    back = (p & 1) == 1
                    for c in range(n_own):
                        acc[c] = np.float64(face_b[f, c]) if back else np.float64(face_f[f, c])
                    for k in range(ns):
                        w = 1.0 - np.float64(sbuf[k, j, i])
                        if w != 0.0:
                            for c in range(step):
                                col = kt + k * step + c
                                acc[c] -= w * (np.float64(face_b[f, col]) if back else np.float64(face_f[f, col]))
                for c in range(n_own):
                    acc[c] = max(acc[c], 0.0)
                if lit:
                    cbuf[0, j, i] = acc[0]
                    cbuf[1, j, i] = acc[1]
                    cbuf[2, j, i] = acc[2]
                    continue
            cbuf[0, j, i] = min(max(acc[0] * cbuf[0, j, i] + acc[3], 0.0), 1.0)
            cbuf[1, j, i] = min(max(acc[1] * cbuf[1, j, i] + acc[4], 0.0), 1.0)
            cbuf[2, j, i] = min(max(acc[2] * cbuf[2, j, i] + acc[5], 0.0), 1.0)


@kernel(inline=True)
def _fast_mode(prog):
    """Which finished colour the program's samples hold (FAST_*), or FAST_GENERAL."""
    if prog[P_SHADOWS] > 0 and prog[P_SHADE] != SHADE_NONE:
        return FAST_GENERAL
    if prog[P_BASE] != BASE_LIT:
        return FAST_GENERAL
    if prog[P_SHADE] == SHADE_VERTEX:
        return FAST_VARYINGS
    if prog[P_SHADE] == SHADE_FACE:
        return FAST_FACE
    return FAST_CONST


@kernel
def _resolve_one(prim, vbuf, face_f, face_b, uni, fast, cv, cbuf, r0, c0, ny, nx, out, oy, ox):
    """_shade_resolve's resolve for one sample per pixel and no lines: sample (r0 + j, c0 + i)
    is pixel (oy + j, ox + i), one loop per kind of program (the same values as the general
    resolve: a single sample's mean is itself)."""
    bg0 = _to_byte(np.float64(np.float32(uni[U_BG])))
    bg1 = _to_byte(np.float64(np.float32(uni[U_BG + 1])))
    bg2 = _to_byte(np.float64(np.float32(uni[U_BG + 2])))
    f0 = _to_byte(np.float64(np.float32(uni[U_FRONT])))
    f1 = _to_byte(np.float64(np.float32(uni[U_FRONT + 1])))
    f2 = _to_byte(np.float64(np.float32(uni[U_FRONT + 2])))
    k0 = _to_byte(np.float64(np.float32(uni[U_BACK])))
    k1 = _to_byte(np.float64(np.float32(uni[U_BACK + 1])))
    k2 = _to_byte(np.float64(np.float32(uni[U_BACK + 2])))
    for j in range(ny):
        sj = r0 + j
        prow = prim[sj]
        orow = out[oy + j]
        for i in range(nx):
            si = c0 + i
            p = prow[si]
            o = ox + i
            if p < 0:
                orow[o, 0] = bg0
                orow[o, 1] = bg1
                orow[o, 2] = bg2
            elif fast == FAST_CONST:
                back = (p & 1) == 1
                orow[o, 0] = k0 if back else f0
                orow[o, 1] = k1 if back else f1
                orow[o, 2] = k2 if back else f2
            elif fast == FAST_VARYINGS:
                orow[o, 0] = _to_byte(np.float64(vbuf[cv, sj, si]))
                orow[o, 1] = _to_byte(np.float64(vbuf[cv + 1, sj, si]))
                orow[o, 2] = _to_byte(np.float64(vbuf[cv + 2, sj, si]))
            elif fast == FAST_FACE:
                f = p >> 1
                if (p & 1) == 1:
                    orow[o, 0] = _to_byte(np.float64(face_b[f, 0]))
                    orow[o, 1] = _to_byte(np.float64(face_b[f, 1]))
                    orow[o, 2] = _to_byte(np.float64(face_b[f, 2]))
                else:
                    orow[o, 0] = _to_byte(np.float64(face_f[f, 0]))
                    orow[o, 1] = _to_byte(np.float64(face_f[f, 1]))
                    orow[o, 2] = _to_byte(np.float64(face_f[f, 2]))
            else:
                orow[o, 0] = _to_byte(np.float64(cbuf[0, j, i]))
                orow[o, 1] = _to_byte(np.float64(cbuf[1, j, i]))
                orow[o, 2] = _to_byte(np.float64(cbuf[2, j, i]))


@kernel
def _shade_general(prim, vbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                   shadow_maps, shadow_index, shadow_info, r0, c0, hs, ws, cbuf, acc):
    """cbuf[:3] = a general program's colour of the drawn samples (r0 + j, c0 + i): base or texture
    pass, then the light pass (for :func:`_shade_resolve` and the
    fragment lists of :mod:`surfcli.kernels.blend`)."""
    if prog[P_BASE] == BASE_LIT:
        pass                                           # a finished colour (under shadows): the light pass reads it
    elif prog[P_BASE] == BASE_TEXTURE:
        _texture_pass(prim, vbuf, prog[P_UV], prog[P_DUV], prog[P_FILTER], prog[P_WRAP], texels, levels, mat,
                      mat_lv, face_mat, r0, c0, hs, ws, cbuf)
    else:
        _base_pass(prim, vbuf, prog, uni, cmap, r0, c0, hs, ws, cbuf)
    _light_pass(prim, vbuf, prog, uni, lights, face_f, face_b, shadow_maps, shadow_index, shadow_info, r0, c0, hs, ws,
                cbuf, acc)


BAND = 16          # output rows shaded at a time (the general program's colour buffer holds one band)


@kernel
def _shade_resolve(prim, vbuf, lbuf, lcol, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                   face_mat, shadow_maps, shadow_index, shadow_info, bgimg, lines, aa, out, oy, ox, ny, nx, sy0, sx0):
    """Write out[oy:oy+ny, ox:ox+nx] ((H, W, 3) u1): each pixel the mean of its aa x aa samples' colours.

    Output pixel (oy + j, ox + i) averages samples (sy0 + j aa + dj, sx0 + i aa + di),
    0 <= dj, di < aa, of prim (Hs, Ws) i4, vbuf (K, Hs, Ws) f4 and, when
    lines, lbuf (Hs, Ws) f4: a line sample's 2k + q (see
    :mod:`surfcli.kernels.lines`), -1 for none, drawn in colour lcol[k]
    ((c, 3) f4) blended toward the background by the depth cue q; without
    lines lbuf is not read.  The background: bgimg (H, W, 3) f4, an RGB
    colour per output pixel (indexed by the output's own pixel), or of shape
    (0, 0, 3) for the uniform uni[U_BG:U_BG+3]; with one, the one-sample
    fast resolve is not used.  The program: prog (PROG_SIZE,) i8, uni
    (UNI_SIZE,) f8, lights (L, 12) f8 (eye space), face_f / face_b (F, 3 or 6) f4 per-face tables of each side,
    cmap (256, 3) f4, texels (N, 4) u1, levels (V, 3) i8, mat (k, 6) f4
    material colours, mat_lv (k, 2) i8 each material's (first level, count),
    face_mat (m,) i4 each face's material; shadow_maps (f4), shadow_index (i8) and
    shadow_info (ns, S_COLS) f8 the shadow maps (see :mod:`surfcli.kernels.shadow`).

    A general program is evaluated in passes over a band of samples (base
    colour, then light) into a colour buffer, which the resolve then reads.
    """
    fast = _fast_mode(prog)
    cv = prog[P_COLOR]
    has_bg = bgimg.shape[0] > 0
    nl = lcol.shape[0]
    # colours held as float32, as the buffers hold them
    ubg0 = np.float32(uni[U_BG])
    ubg1 = np.float32(uni[U_BG + 1])
    ubg2 = np.float32(uni[U_BG + 2])
    inv = 1.0 / (aa * aa)
    band = min(ny, BAND)
    cbuf = np.zeros((3, band * aa if fast == FAST_GENERAL else 1, nx * aa if fast == FAST_GENERAL else 1),
                    dtype=np.float32)
    acc = np.zeros(12)
    for b0 in range(0, ny, band):
        nb = min(band, ny - b0)
        r0 = sy0 + b0 * aa                             # the band's first sample row
        if fast == FAST_GENERAL:
            _shade_general(prim, vbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                           face_mat, shadow_maps, shadow_index, shadow_info, r0, sx0, nb * aa, nx * aa, cbuf, acc)
        if aa == 1 and not lines and not has_bg:
            _resolve_one(prim, vbuf, face_f, face_b, uni, fast, cv, cbuf, r0, sx0, nb, nx, out, oy + b0, ox)
            continue
        for jo in range(b0, b0 + nb):
            j = oy + jo
            for io in range(nx):
                i = ox + io
                r = 0.0
                g = 0.0
                b = 0.0
                if has_bg:
                    bg0 = bgimg[j, i, 0]
                    bg1 = bgimg[j, i, 1]
                    bg2 = bgimg[j, i, 2]
                else:
                    bg0 = ubg0
                    bg1 = ubg1
                    bg2 = ubg2
                for sj in range(sy0 + jo * aa, sy0 + jo * aa + aa):
                    for si in range(sx0 + io * aa, sx0 + io * aa + aa):
                        p = prim[sj, si]
                        v = lbuf[sj, si] if lines else np.float32(-1.0)
                        if v >= 0.0:
                            # 2k + q: colour code k, depth cue q
                            k = int(v * 0.5)
                            q = v - np.float32(2 * k)
                            if k >= nl:
                                k = nl - 1
                            ln0 = lcol[k, 0]
                            ln1 = lcol[k, 1]
                            ln2 = lcol[k, 2]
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
                            f = p >> 1
                            if (p & 1) == 1:
                                c0 = face_b[f, 0]
                                c1 = face_b[f, 1]
                                c2 = face_b[f, 2]
                            else:
                                c0 = face_f[f, 0]
                                c1 = face_f[f, 1]
                                c2 = face_f[f, 2]
                        elif fast == FAST_CONST:
                            at = U_BACK if (p & 1) == 1 else U_FRONT
                            c0 = np.float32(uni[at])
                            c1 = np.float32(uni[at + 1])
                            c2 = np.float32(uni[at + 2])
                        else:
                            jl = sj - r0
                            il = si - sx0
                            c0 = cbuf[0, jl, il]
                            c1 = cbuf[1, jl, il]
                            c2 = cbuf[2, jl, il]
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
