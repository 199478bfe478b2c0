"""Exact transparency: per-tile fragment lists (an A-buffer), sorted and composited per sample.

For each screen tile :func:`_blend_tiles`

1. draws the opaque triangles as the z-buffer does (the tile's bins before
   its first transparent triangle; or, for renders with lines, nothing: the
   whole-frame buffers hold the opaque triangles and the lines already);
2. counts, per sample, the transparent fragments in front of the opaque
   depth (the fill's ``OP_COUNT``), turns the counts into list offsets (a
   prefix sum) and appends every such fragment -- depth, primitive id and
   varyings -- to its sample's list (``OP_LIST``);
3. shades every listed fragment with the surface's program (the same base,
   texture and light passes as opaque samples, over the lists laid out as one
   row of samples) and gives it its opacity: the side's, times the vertex
   opacity, the material's and its texture's; a cut-out material's is 0 or 1;
4. sorts each sample's list nearest first by (depth, primitive id) -- the
   primitive id follows the input order, so ties keep it -- and composites
   front to back over the opaque layer:
   C = sum_i a_i c_i prod_{j<i} (1 - a_j) + prod_i (1 - a_i) C_behind;
   or, for the painter's order (``BLEND_ORDER``), each fragment over the last
   in drawing order;
5. averages each pixel's samples, premultiplied by their coverage, into the
   image: RGB, or RGBA with the coverage as alpha and the colour
   un-premultiplied (``--background none``).

The lists live only while their tile is drawn; they grow to the largest
tile's need, at most ``limit`` fragments (the memory budget's share): a tile
that needs more stops the render with its count in ``stats``.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .atomic import _fetch_add
from .fill import _fill_tile, _lod_sizes
from .program import (BASE_TEXTURE, BLEND_ORDER, OP_COUNT, OP_DRAW, OP_LIST, P_ALPHA, P_BASE, P_BLEND, P_COLOR,
                      P_DUV, P_FILTER, P_LINES, P_TEXALPHA, P_UV, P_WRAP, U_ALPHA_BACK, U_ALPHA_FRONT, U_BACK,
                      U_BG, U_BG_ALPHA, U_FRONT, U_LINE)
from .shade import FAST_CONST, FAST_FACE, FAST_GENERAL, FAST_VARYINGS, _base_pass, _fast_mode, _light_pass, _to_byte
from .texture import _texel_alpha, _texture_pass

CHUNK = 2048            # fragments shaded at a time (the texture pass's scratch grows with it)
STATS = 3               # stats (per thread): [largest tile's fragments, fragments listed, a tile's need over the limit]


@kernel
def _shade_general(prim, vbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                   r0, c0, hs, ws, cbuf, acc):
    """cbuf[:3] = a general program's colour of the drawn samples (r0 + j, c0 + i): base or texture
    pass, then the light pass (as :func:`surfcli.kernels.shade._shade_resolve` does)."""
    if prog[P_BASE] == BASE_TEXTURE:
        _texture_pass(prim, vbuf, prog[P_UV], prog[P_DUV], prog[P_FILTER], prog[P_WRAP], texels, levels, mat,
                      mat_lv, face_mat, r0, c0, hs, ws, cbuf)
    else:
        _base_pass(prim, vbuf, prog, uni, cmap, r0, c0, hs, ws, cbuf)
    _light_pass(prim, vbuf, prog, uni, lights, face_f, face_b, r0, c0, hs, ws, cbuf, acc)


@kernel(inline=True)
def _finished(fast, p, sj, si, vbuf, cv, face_f, face_b, uni):
    """The finished colour of a drawn sample of a fast program (FAST_*: not FAST_GENERAL)."""
    if fast == FAST_VARYINGS:
        return np.float32(vbuf[cv, sj, si]), np.float32(vbuf[cv + 1, sj, si]), np.float32(vbuf[cv + 2, sj, si])
    if fast == FAST_FACE:
        f = p >> 1
        if (p & 1) == 1:
            return face_b[f, 0], face_b[f, 1], face_b[f, 2]
        return face_f[f, 0], face_f[f, 1], face_f[f, 2]
    at = U_BACK if (p & 1) == 1 else U_FRONT
    return np.float32(uni[at]), np.float32(uni[at + 1]), np.float32(uni[at + 2])


@kernel
def _opaque_layer(prim, vbuf, lbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                  r0, c0, hs, ws, cbuf, acc):
    """cbuf (4, hs, ws) f4 = the premultiplied colour and the coverage of what lies behind the
    transparent fragments at samples (r0 + j, c0 + i): a line (lbuf >= 0: its colour faded
    toward the background by the depth cue), the opaque triangle drawn there, or the
    background (its opacity uni[U_BG_ALPHA]: 0 for a transparent background)."""
    fast = _fast_mode(prog)
    if fast == FAST_GENERAL:
        _shade_general(prim, vbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                       r0, c0, hs, ws, cbuf, acc)
    lines = prog[P_LINES] == 1
    cv = prog[P_COLOR]
    ba = np.float32(uni[U_BG_ALPHA])
    bg0 = np.float32(uni[U_BG]) * ba
    bg1 = np.float32(uni[U_BG + 1]) * ba
    bg2 = np.float32(uni[U_BG + 2]) * ba
    ln0 = np.float32(uni[U_LINE])
    ln1 = np.float32(uni[U_LINE + 1])
    ln2 = np.float32(uni[U_LINE + 2])
    one = np.float32(1.0)
    for j in range(hs):
        sj = r0 + j
        for i in range(ws):
            si = c0 + i
            p = prim[sj, si]
            if lines and lbuf[sj, si] >= 0.0:
                q = lbuf[sj, si]
                cbuf[0, j, i] = (one - q) * ln0 + q * bg0
                cbuf[1, j, i] = (one - q) * ln1 + q * bg1
                cbuf[2, j, i] = (one - q) * ln2 + q * bg2
                cbuf[3, j, i] = (one - q) + q * ba
            elif p < 0:
                cbuf[0, j, i] = bg0
                cbuf[1, j, i] = bg1
                cbuf[2, j, i] = bg2
                cbuf[3, j, i] = ba
            else:
                if fast != FAST_GENERAL:
                    r, g, b = _finished(fast, p, sj, si, vbuf, cv, face_f, face_b, uni)
                    cbuf[0, j, i] = r
                    cbuf[1, j, i] = g
                    cbuf[2, j, i] = b
                cbuf[3, j, i] = one


@kernel
def _fragment_colors(n, lp, lv, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                     fcol, cb, acc):
    """fcol (4, >= n) f4 = the colour and opacity of listed fragments 0 .. n - 1 (lp (1, >= n) their
    primitive ids, lv (P, 1, >= n) their varyings), CHUNK at a time through the scratch cb (4, 1, CHUNK).

    Opacity: the side's (uni U_ALPHA_FRONT / U_ALPHA_BACK) times the vertex opacity (plane
    prog[P_ALPHA], if any) and, for a textured program, the face material's alpha mat[m, 3]
    and, where mat[m, 5] says so, its texture's alpha; a cut-out material (mat[m, 4] >= 0,
    glTF alphaMode MASK) is opaque where that reaches its cutoff and absent elsewhere.
    """
    fast = _fast_mode(prog)
    cv = prog[P_COLOR]
    ka = prog[P_ALPHA]
    textured = prog[P_BASE] == BASE_TEXTURE
    texalpha = prog[P_TEXALPHA] == 1
    ku = prog[P_UV]
    kd = prog[P_DUV]
    filt = prog[P_FILTER]
    wrap = prog[P_WRAP]
    per_face = face_mat.shape[0] > 1
    af = uni[U_ALPHA_FRONT]
    ab = uni[U_ALPHA_BACK]
    for c0 in range(0, n, CHUNK):
        ws = min(CHUNK, n - c0)
        if fast == FAST_GENERAL:
            _shade_general(lp, lv, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                           0, c0, 1, ws, cb, acc)
        for i in range(ws):
            f = c0 + i
            p = lp[0, f]
            if fast == FAST_GENERAL:
                fcol[0, f] = cb[0, 0, i]
                fcol[1, f] = cb[1, 0, i]
                fcol[2, f] = cb[2, 0, i]
            else:
                r, g, b = _finished(fast, p, 0, f, lv, cv, face_f, face_b, uni)
                fcol[0, f] = r
                fcol[1, f] = g
                fcol[2, f] = b
            alpha = ab if (p & 1) == 1 else af
            if ka >= 0:
                alpha *= min(max(np.float64(lv[ka, 0, f]), 0.0), 1.0)
            if textured:
                m = face_mat[p >> 1] if per_face else 0
                alpha *= mat[m, 3]
                if texalpha and mat[m, 5] > 0.0 and mat_lv[m, 1] > 0:
                    alpha *= _texel_alpha(np.float64(lv[ku, 0, f]), np.float64(lv[ku + 1, 0, f]), lv[kd, 0, f],
                                          lv[kd + 1, 0, f], lv[kd + 2, 0, f], lv[kd + 3, 0, f], filt, wrap, texels,
                                          levels, mat_lv[m, 0], mat_lv[m, 1])
                if mat[m, 4] >= 0.0:
                    alpha = 1.0 if alpha >= mat[m, 4] else 0.0
            fcol[3, f] = np.float32(alpha)


@kernel(inline=True)
def _before(za, pa, zb, pb):
    """Whether fragment a lies in front of b: nearer, or as near and earlier in the input."""
    return za < zb or (za == zb and pa < pb)


@kernel(inline=True)
def _sort_list(order, n, lz, lp):
    """order[:n] (indices of fragments) sorted nearest first by (depth, primitive id): an insertion
    sort, after reversing a list that arrives back to front (the usual case is one order or the other)."""
    if n > 1 and _before(lz[order[n - 1]], lp[0, order[n - 1]], lz[order[0]], lp[0, order[0]]):
        for k in range(n // 2):
            t = order[k]
            order[k] = order[n - 1 - k]
            order[n - 1 - k] = t
    for k in range(1, n):
        x = order[k]
        zx = lz[x]
        px = lp[0, x]
        m = k - 1
        while m >= 0 and _before(zx, px, lz[order[m]], lp[0, order[m]]):
            order[m + 1] = order[m]
            m -= 1
        order[m + 1] = x


@kernel(inline=True)
def _composite(f0, f1, lz, lp, fcol, order, by_order, r, g, b, a):
    """The premultiplied colour and coverage (r, g, b, a) of a sample whose fragments are
    f0 .. f1 - 1 of the lists over (r, g, b, a) behind them: nearest first (the exact
    result) or, by_order, each over the last in list order (the painter's)."""
    n = f1 - f0
    if n == 0:
        return r, g, b, a
    if by_order:
        for f in range(f0, f1):
            al = np.float64(fcol[3, f])
            k = 1.0 - al
            r = al * fcol[0, f] + k * r
            g = al * fcol[1, f] + k * g
            b = al * fcol[2, f] + k * b
            a = al + k * a
        return r, g, b, a
    for k in range(n):
        order[k] = f0 + k
    _sort_list(order, n, lz, lp)
    cr = 0.0
    cg = 0.0
    cb = 0.0
    ca = 0.0
    t = 1.0                                    # the light still let through
    for k in range(n):
        f = order[k]
        w = t * np.float64(fcol[3, f])
        cr += w * fcol[0, f]
        cg += w * fcol[1, f]
        cb += w * fcol[2, f]
        ca += w
        t -= w
        if t <= 0.0:
            t = 0.0
            break
    return cr + t * r, cg + t * g, cb + t * b, ca + t * a


@kernel
def _blend_tiles(tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, n_opaque, bins, tri, sv, var_f, var_b, nd,
                 depth, prim, vbuf, lbuf, cnt, frame, scratch, mrow, wrow,
                 prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                 aa, out, limit, stats):
    """Draw the tiles of the queue (taken with cursor, as :func:`surfcli.kernels.fill._draw_tiles`
    does) with exact transparency (see the module docstring) into out (H/aa, W/aa, 3 or 4) u1.

    A tile's triangles are bins[tile_start[id]:tile_start[id+1]]; those of faces below
    n_opaque (pid >> 1) are opaque, and come first.  Not frame: depth, prim, vbuf are one
    tile's buffers (tile_h, tile_w), cleared here and drawn into by the opaque triangles, and
    cnt (tile_h, tile_w) i4.  frame: they are the whole frame's, the opaque triangles (skipped
    here) and the lines (lbuf, when prog[P_LINES]) drawn into them already, and cnt is (H, W) i4.  limit: the most
    fragments one tile may list.  stats (STATS,) i8, shared: see STATS.  Returns the number
    of fragments generated.
    """
    frags = 0
    K = var_f.shape[1]
    planes = vbuf.shape[0]
    by_order = prog[P_BLEND] == BLEND_ORDER
    rgba = out.shape[2] == 4
    mat_lod = _lod_sizes(prog, levels, mat_lv)
    cap = 0
    lz = np.empty(0, dtype=np.float32)
    lp = np.empty((1, 0), dtype=np.int32)
    lv = np.empty((planes, 1, 0), dtype=np.float32)
    fcol = np.empty((4, 0), dtype=np.float32)
    order = np.empty(0, dtype=np.int64)
    first = np.empty(tile_w * tile_h + 1, dtype=np.int64)
    cbuf = np.empty((4, tile_h, tile_w), dtype=np.float32)
    cb = np.empty((4, 1, CHUNK), dtype=np.float32)
    acc = np.zeros(12)
    inv = 1.0 / (aa * aa)
    while True:
        tt = _fetch_add(cursor, np.int64(1))
        if tt >= tiles.shape[0] or stats[2] > 0:
            break
        tile = tiles[tt]
        row0 = (tile // n_tx) * tile_h
        row1 = min(H, row0 + tile_h)
        col0 = (tile % n_tx) * tile_w
        col1 = min(W, col0 + tile_w)
        h = row1 - row0
        w = col1 - col0
        lo = tile_start[tile]
        hi = tile_start[tile + 1]
        ox = 0 if frame else col0
        oy = 0 if frame else row0
        r0 = row0 - oy                           # the tile's first sample in the buffers
        c0 = col0 - ox
        if not frame:
            for jl in range(h):
                for il in range(w):
                    depth[jl, il] = np.inf
                    prim[jl, il] = -1
        split = lo
        while split < hi and (tri[bins[split], 3] >> 1) < n_opaque:
            split += 1
        if split > lo and not frame:
            frags += _fill_tile(lo, split, row0, row1, col0, col1, ox, oy, bins, tri, sv, var_f, var_b, nd, face_mat,
                                mat_lod, depth, prim, vbuf, cnt, lz, lp, lv, OP_DRAW, False, scratch, mrow, wrow)
        # the transparent fragments in front of the opaque layer: count, offsets, lists
        for jl in range(h):
            for il in range(w):
                cnt[r0 + jl, c0 + il] = 0
        if split < hi:
            frags += _fill_tile(split, hi, row0, row1, col0, col1, ox, oy, bins, tri, sv, var_f, var_b, nd, face_mat,
                                mat_lod, depth, prim, vbuf, cnt, lz, lp, lv, OP_COUNT, False, scratch, mrow, wrow)
        total = 0
        for jl in range(h):
            for il in range(w):
                c = cnt[r0 + jl, c0 + il]
                first[jl * w + il] = total
                cnt[r0 + jl, c0 + il] = total
                total += c
        first[h * w] = total
        if total > limit:
            stats[2] = total
            break
        if total > cap:
            cap = max(total, min(2 * cap, limit))
            lz = np.empty(cap, dtype=np.float32)
            lp = np.empty((1, cap), dtype=np.int32)
            lv = np.empty((planes, 1, cap), dtype=np.float32)
            fcol = np.empty((4, cap), dtype=np.float32)
            order = np.empty(cap, dtype=np.int64)
        if total > 0:
            _fill_tile(split, hi, row0, row1, col0, col1, ox, oy, bins, tri, sv, var_f, var_b, nd, face_mat,
                       mat_lod, depth, prim, vbuf, cnt, lz, lp, lv, OP_LIST, False, scratch, mrow, wrow)
            _fragment_colors(total, lp, lv, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                             face_mat, fcol, cb, acc)
        if total > stats[0]:
            stats[0] = total
        stats[1] += total
        _opaque_layer(prim, vbuf, lbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                      face_mat, r0, c0, h, w, cbuf, acc)
        # composite each sample and resolve each pixel
        for jo in range(h // aa):
            orow = out[row0 // aa + jo]
            for io in range(w // aa):
                pr = 0.0
                pg = 0.0
                pb = 0.0
                pa = 0.0
                for dj in range(aa):
                    jl = jo * aa + dj
                    for di in range(aa):
                        il = io * aa + di
                        s = jl * w + il
                        r, g, b, a = _composite(first[s], first[s + 1], lz, lp, fcol, order, by_order,
                                                np.float64(cbuf[0, jl, il]), np.float64(cbuf[1, jl, il]),
                                                np.float64(cbuf[2, jl, il]), np.float64(cbuf[3, jl, il]))
                        pr += r
                        pg += g
                        pb += b
                        pa += a
                o = col0 // aa + io
                if rgba:
                    pa *= inv
                    k = 1.0 / pa if pa > 0.0 else 0.0
                    orow[o, 0] = _to_byte(pr * inv * k)
                    orow[o, 1] = _to_byte(pg * inv * k)
                    orow[o, 2] = _to_byte(pb * inv * k)
                    orow[o, 3] = _to_byte(pa)
                else:
                    orow[o, 0] = _to_byte(pr * inv)
                    orow[o, 1] = _to_byte(pg * inv)
                    orow[o, 2] = _to_byte(pb * inv)
    return frags
