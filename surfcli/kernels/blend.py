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

import numpy as np

from . import kernel
from .atomic import _fetch_add
from .fill import _fill_tile, _lod_sizes
from .fill import OV_ALPHA, OV_CV, OV_FRONT, OV_KA, OV_ROW, OV_SIZE
from .program import (BASE_TEXTURE, BLEND_DEPTH, BLEND_ORDER, OP_COUNT, OP_DRAW, OP_LIST, OP_OVER, P_ALPHA,
                      P_BASE, P_BLEND, P_COLOR, P_EXTRA, P_FLOOR,
                      P_DUV, P_FILTER, P_LINES, P_TEXALPHA, P_UV, P_WRAP, U_ALPHA_BACK, U_ALPHA_FRONT, U_BACK,
                      U_BG, U_BG_ALPHA, U_FRONT)
from .shade import FAST_CONST, FAST_FACE, FAST_GENERAL, FAST_VARYINGS, _fast_mode, _shade_general
from .texture import _texel_alpha

CHUNK = 2048            # fragments shaded at a time (the texture pass's scratch grows with it)
STATS = 5               # stats (per thread): [largest tile's fragments, fragments listed, a strip's need over the
                        # limit, the longest lists held at once, tiles drawn by the layered path]
LAYERED_MAX = 256       # the most transparent triangles in a tile for the layered path (see _layers_in_order)
LAYER_GAP = 1e-6        # NDC depth: a triangle's computed depths lie within this of its corners' range


@kernel
def _opaque_layer(prim, vbuf, lbuf, lcol, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                  face_mat, shadow_maps, shadow_index, shadow_info, bgimg, lines, aa, gy, gx, r0, c0, hs, ws, cbuf,
                  acc):
    """cbuf (4, hs, ws) f4 = the premultiplied colour and the coverage of what lies behind the
    transparent fragments at samples (r0 + j, c0 + i): a line (when lines, lbuf >= 0: 2k + q, its
    colour lcol[k] faded toward the background by the depth cue q), the opaque triangle drawn
    there, or the background (its opacity uni[U_BG_ALPHA]: 0 for a transparent background).
    The background's colour: bgimg (H/aa, W/aa, 3) f4 per pixel, buffer sample (sj, si) being
    the frame's (gy + sj, gx + si); or, shape (0, 0, 3), uni[U_BG:U_BG+3]."""
    if _fast_mode(prog) == FAST_GENERAL:
        _shade_general(prim, vbuf, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                       shadow_maps, shadow_index, shadow_info, r0, c0, hs, ws, cbuf, acc)
    _opaque_samples(prim, vbuf, lbuf, lcol, prog, uni, face_f, face_b, bgimg, lines, aa, gy, gx, r0, c0, hs, ws,
                    cbuf)


@kernel
def _opaque_samples(prim, vbuf, lbuf, lcol, prog, uni, face_f, face_b, bgimg, lines, aa, gy, gx, r0, c0, hs, ws,
                    cbuf):
    """:func:`_opaque_layer`'s per-sample part (a kernel of its own, calling only inlined
    helpers, so that Numba prunes its reference counts: none per sample)."""
    fast = _fast_mode(prog)
    cv = prog[P_COLOR]
    has_bg = bgimg.shape[0] > 0
    nl = lcol.shape[0]
    ba = np.float32(uni[U_BG_ALPHA])
    ubg0 = np.float32(uni[U_BG]) * ba
    ubg1 = np.float32(uni[U_BG + 1]) * ba
    ubg2 = np.float32(uni[U_BG + 2]) * ba
    one = np.float32(1.0)
    f0 = np.float32(uni[U_FRONT])
    f1 = np.float32(uni[U_FRONT + 1])
    f2 = np.float32(uni[U_FRONT + 2])
    k0 = np.float32(uni[U_BACK])
    k1 = np.float32(uni[U_BACK + 1])
    k2 = np.float32(uni[U_BACK + 2])
    for j in range(hs):
        sj = r0 + j
        pj = (gy + sj) // aa
        for i in range(ws):
            si = c0 + i
            p = prim[sj, si]
            if has_bg:
                pi = (gx + si) // aa
                bg0 = bgimg[pj, pi, 0] * ba
                bg1 = bgimg[pj, pi, 1] * ba
                bg2 = bgimg[pj, pi, 2] * ba
            else:
                bg0 = ubg0
                bg1 = ubg1
                bg2 = ubg2
            v = lbuf[sj, si] if lines else np.float32(-1.0)
            if v >= 0.0:
                # 2k + q: colour code k, depth cue q
                k = int(v * 0.5)
                q = v - np.float32(2 * k)
                if k >= nl:
                    k = nl - 1
                cbuf[0, j, i] = (one - q) * lcol[k, 0] + q * bg0
                cbuf[1, j, i] = (one - q) * lcol[k, 1] + q * bg1
                cbuf[2, j, i] = (one - q) * lcol[k, 2] + q * bg2
                cbuf[3, j, i] = (one - q) + q * ba
            elif p < 0:
                cbuf[0, j, i] = bg0
                cbuf[1, j, i] = bg1
                cbuf[2, j, i] = bg2
                cbuf[3, j, i] = ba
            else:
                # (written out: a helper taking the arrays would cost reference counts per sample)
                if fast == FAST_VARYINGS:
                    cbuf[0, j, i] = vbuf[cv, sj, si]
                    cbuf[1, j, i] = vbuf[cv + 1, sj, si]
                    cbuf[2, j, i] = vbuf[cv + 2, sj, si]
                elif fast == FAST_FACE and (p & 1) == 1:
                    cbuf[0, j, i] = face_b[p >> 1, 0]
                    cbuf[1, j, i] = face_b[p >> 1, 1]
                    cbuf[2, j, i] = face_b[p >> 1, 2]
                elif fast == FAST_FACE:
                    cbuf[0, j, i] = face_f[p >> 1, 0]
                    cbuf[1, j, i] = face_f[p >> 1, 1]
                    cbuf[2, j, i] = face_f[p >> 1, 2]
                elif fast != FAST_GENERAL:
                    back = (p & 1) == 1
                    cbuf[0, j, i] = k0 if back else f0
                    cbuf[1, j, i] = k1 if back else f1
                    cbuf[2, j, i] = k2 if back else f2
                cbuf[3, j, i] = one


@kernel
def _fragment_colors(n, lp, lv, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                     shadow_maps, shadow_index, shadow_info, fcol, cb, acc):
    """fcol (4, >= n) f4 = the colour and opacity of listed fragments 0 .. n - 1 (lp (1, >= n) their
    primitive ids, lv (P, 1, >= n) their varyings), CHUNK at a time through the scratch cb (4, 1, CHUNK).

    Opacity: the side's (uni U_ALPHA_FRONT / U_ALPHA_BACK) times the vertex opacity (plane
    prog[P_ALPHA], if any) and, for a textured program, the face material's alpha mat[m, 3]
    and, where mat[m, 5] says so, its texture's alpha; a cut-out material (mat[m, 4] >= 0,
    glTF alphaMode MASK) is opaque where that reaches its cutoff and absent elsewhere.
    """
    fast = _fast_mode(prog)
    for c0 in range(0, n, CHUNK):
        ws = min(CHUNK, n - c0)
        if fast == FAST_GENERAL:
            _shade_general(lp, lv, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                           shadow_maps, shadow_index, shadow_info, 0, c0, 1, ws, cb, acc)
        _fragment_rows(c0, ws, lp, lv, prog, uni, face_f, face_b, texels, levels, mat, mat_lv, face_mat, fcol, cb)


@kernel
def _fragment_rows(c0, ws, lp, lv, prog, uni, face_f, face_b, texels, levels, mat, mat_lv, face_mat, fcol, cb):
    """:func:`_fragment_colors` for fragments c0 .. c0 + ws - 1, the general program's colours
    in cb (a kernel of its own, calling only inlined helpers: no reference counts per fragment)."""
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
    n_floor = prog[P_FLOOR]
    for i in range(ws):
        f = c0 + i
        p = lp[0, f]
        if fast == FAST_GENERAL:
            fcol[0, f] = cb[0, 0, i]
            fcol[1, f] = cb[1, 0, i]
            fcol[2, f] = cb[2, 0, i]
        elif fast == FAST_VARYINGS:
            fcol[0, f] = lv[cv, 0, f]
            fcol[1, f] = lv[cv + 1, 0, f]
            fcol[2, f] = lv[cv + 2, 0, f]
        elif fast == FAST_FACE and (p & 1) == 1:
            fcol[0, f] = face_b[p >> 1, 0]
            fcol[1, f] = face_b[p >> 1, 1]
            fcol[2, f] = face_b[p >> 1, 2]
        elif fast == FAST_FACE:
            fcol[0, f] = face_f[p >> 1, 0]
            fcol[1, f] = face_f[p >> 1, 1]
            fcol[2, f] = face_f[p >> 1, 2]
        else:
            at = U_BACK if (p & 1) == 1 else U_FRONT
            fcol[0, f] = uni[at]
            fcol[1, f] = uni[at + 1]
            fcol[2, f] = uni[at + 2]
        alpha = ab if (p & 1) == 1 else af
        if (p >> 1) < n_floor:
            alpha = 1.0                                # the floor is opaque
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
def _byte(v):
    """[0, 1] -> 0..255 as :func:`surfcli.kernels.shade._to_byte` rounds, inlined (a call left in
    a per-sample loop would keep Numba from pruning the loop's reference counts)."""
    return np.uint8(min(max(v * 255.0 + 0.5, 0.0), 255.0))


@kernel(inline=True)
def _before(za, pa, zb, pb):
    """Whether fragment a lies in front of b: nearer, or as near and earlier in the input."""
    return za < zb or (za == zb and pa < pb)


STRIP_FRAGMENTS = 32768   # about this many fragments listed at a time (see _blend_tiles)


@kernel
def _over_constants(prog, uni):
    """The OP_OVER constants (surfcli.kernels.fill.OV_*) of a program whose colours are finished:
    the colour's and the vertex opacity's varying planes, the sides' opacities and colours."""
    ov = np.zeros(OV_SIZE)
    ov[OV_CV] = prog[P_COLOR] if _fast_mode(prog) == FAST_VARYINGS else -1
    ov[OV_KA] = prog[P_ALPHA]
    ov[OV_ALPHA] = uni[U_ALPHA_FRONT]
    ov[OV_ALPHA + 1] = uni[U_ALPHA_BACK]
    for c in range(3):
        ov[OV_FRONT + c] = uni[U_FRONT + c]
        ov[OV_FRONT + 3 + c] = uni[U_BACK + c]
    return ov


@kernel(inline=True)
def _outside(sv, p, q, a, b, c):
    """Whether points a, b, c (vertex indices) all lie on the outer side of the directed edge p -> q
    of a fill-oriented triangle (inside: the fill's edge function >= 0), or on its line only
    at p or q themselves: then no sample is covered on both sides (on a shared edge or vertex
    the fill rule gives a sample to one triangle alone).  Exact: snapped integer coordinates."""
    px = np.int64(sv[p, 0])
    py = np.int64(sv[p, 1])
    ex = np.int64(sv[q, 0]) - px
    ey = np.int64(sv[q, 1]) - py
    for k in range(3):
        v = a if k == 0 else (b if k == 1 else c)
        e = ex * (np.int64(sv[v, 1]) - py) - ey * (np.int64(sv[v, 0]) - px)
        if e > 0:
            return False
        if e == 0 and not ((sv[v, 0] == sv[p, 0] and sv[v, 1] == sv[p, 1])
                           or (sv[v, 0] == sv[q, 0] and sv[v, 1] == sv[q, 1])):
            return False
    return True


@kernel(inline=True)
def _apart(sv, tri, s, t):
    """Whether triangles s and t (rows of tri) cover no sample in common: an edge of one has the
    other wholly outside it (see _outside)."""
    for k in range(3):
        p = tri[s, (k + 1) % 3]
        q = tri[s, (k + 2) % 3]
        if _outside(sv, p, q, tri[t, 0], tri[t, 1], tri[t, 2]):
            return True
        p = tri[t, (k + 1) % 3]
        q = tri[t, (k + 2) % 3]
        if _outside(sv, p, q, tri[s, 0], tri[s, 1], tri[s, 2]):
            return True
    return False


@kernel
def _layers_in_order(bins, lo, hi, tri, sv, sbins, zlo, zhi):
    """Whether triangles bins[lo:hi] can be gathered in one order, nearest first, at every sample:
    any two whose depth ranges overlap cover no sample in common.  A range is the corners' NDC
    depths widened by LAYER_GAP and rounded to float32 as the fill rounds depths, so two
    triangles with ranges apart compare as their ranges do at any sample both cover, never
    equal.  If so, sbins[:hi - lo] holds them in order of their ranges.  Gives up (False) after
    LAYERED_MAX pair tests, where the lists are cheaper."""
    n = hi - lo
    for k in range(n):
        t = bins[lo + k]
        za = sv[tri[t, 0], 2]
        zb = sv[tri[t, 1], 2]
        zc = sv[tri[t, 2], 2]
        lo_z = np.float32(min(za, min(zb, zc)) - LAYER_GAP)
        hi_z = np.float32(max(za, max(zb, zc)) + LAYER_GAP)
        m = k - 1
        while m >= 0 and zlo[m] > lo_z:
            sbins[m + 1] = sbins[m]
            zlo[m + 1] = zlo[m]
            zhi[m + 1] = zhi[m]
            m -= 1
        sbins[m + 1] = t
        zlo[m + 1] = lo_z
        zhi[m + 1] = hi_z
    tests = 0
    for k in range(n):
        m = k + 1
        while m < n and zlo[m] <= zhi[k]:
            tests += 1
            if tests > LAYERED_MAX or not _apart(sv, tri, sbins[k], sbins[m]):
                return False
            m += 1
    return True


@kernel
def _clear_gathered(acc5, h, w):
    """acc5 (5, >= h, >= w): nothing gathered yet, all the light let through."""
    for c in range(4):
        for j in range(h):
            for i in range(w):
                acc5[c, j, i] = 0.0
    for j in range(h):
        for i in range(w):
            acc5[4, j, i] = 1.0


@kernel
def _strip_end(cnt, r0, c0, h, c, w, aa, most):
    """(e, n): the end column of the strip of a tile that starts at column c -- whole groups of aa
    columns while its fragments stay within most, at least one group -- and its
    fragment count n (cnt: the counts of the tile's samples from (r0, c0))."""
    n = 0
    e = c
    while e < w:
        g = 0
        for il in range(e, min(e + aa, w)):
            for jl in range(h):
                g += cnt[r0 + jl, c0 + il]
        if e > c and n + g > most:
            break
        n += g
        e = min(e + aa, w)
    return e, n


@kernel
def _offsets(cnt, r0, c0, h, c, e, first):
    """The list offsets of strip columns [c, e) of a tile: first[s] for its samples s = jl (e - c) + il
    (and first[h (e - c)] = the strip's total), each sample's count in cnt replaced by its offset
    (the next free slot, which the list pass advances)."""
    ws = e - c
    total = 0
    for jl in range(h):
        for il in range(ws):
            k = cnt[r0 + jl, c0 + c + il]
            first[jl * ws + il] = total
            cnt[r0 + jl, c0 + c + il] = total
            total += k
    first[h * ws] = total


@kernel
def _sort_lists(first, ns, lz, lp, order):
    """order[first[s]:first[s + 1]] = the indices of sample s's fragments sorted nearest first by
    (depth, primitive id), for every sample s < ns: an insertion sort, after reversing a list
    that arrives back to front (the usual case is one order or the other, both then linear)."""
    for s in range(ns):
        f0 = first[s]
        f1 = first[s + 1]
        for f in range(f0, f1):
            order[f] = f
        if f1 - f0 < 2:
            continue
        if _before(lz[f1 - 1], lp[0, f1 - 1], lz[f0], lp[0, f0]):
            for k in range((f1 - f0) // 2):
                t = order[f0 + k]
                order[f0 + k] = order[f1 - 1 - k]
                order[f1 - 1 - k] = t
        for k in range(f0 + 1, f1):
            x = order[k]
            zx = lz[x]
            px = lp[0, x]
            m = k - 1
            while m >= f0 and _before(zx, px, lz[order[m]], lp[0, order[m]]):
                order[m + 1] = order[m]
                m -= 1
            order[m + 1] = x


@kernel
def _blend_tiles(tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, n_opaque, bins, tri, sv, var_f, var_b, nd,
                 depth, prim, vbuf, lbuf, lcol, cnt, frame, scratch, mrow, wrow,
                 prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv, face_mat,
                 shadow_maps, shadow_index, shadow_info, bgimg, aa, out, limit, stats):
    """Draw the tiles of the queue (taken with cursor, as :func:`surfcli.kernels.fill._draw_tiles`
    does) with exact transparency (see the module docstring) into out (H/aa, W/aa, 3 or 4) u1.

    A tile's triangles are bins[tile_start[id]:tile_start[id+1]]; those of faces below
    n_opaque (pid >> 1) are opaque, and come first.  Not frame: depth, prim, vbuf are one
    tile's buffers (tile_h, tile_w), cleared here and drawn into by the opaque triangles, and
    cnt (tile_h, tile_w) i4.  frame: they are the whole frame's, the opaque triangles (skipped
    here) and the lines (lbuf, when prog[P_LINES]: 2k + q per line sample, drawn in the colours lcol (c, 3) f4)
    drawn into them already, and cnt is (H, W) i4.  bgimg (H/aa, W/aa, 3) f4: the background's colour per pixel,
    or (0, 0, 3) for uni[U_BG:U_BG+3] (its opacity is uni[U_BG_ALPHA] either way).  limit: the most
    fragments one tile may list.  stats (STATS,) i8, shared: see STATS.  Returns the number
    of fragments generated.
    """
    frags = 0
    kx = prog[P_EXTRA]
    lines = frame and prog[P_LINES] == 1
    planes = vbuf.shape[0]
    by_order = prog[P_BLEND] == BLEND_ORDER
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
    # the layered path (see _layers_in_order): its gathered colours and the tile's sorted triangles
    fast = _fast_mode(prog)
    layered = prog[P_BLEND] == BLEND_DEPTH and (fast == FAST_VARYINGS or fast == FAST_CONST)
    acc5 = np.empty((5, tile_h, tile_w) if layered else (5, 1, 1))
    ov = _over_constants(prog, uni)
    sbins = np.empty(LAYERED_MAX, dtype=np.int32)
    zlo = np.empty(LAYERED_MAX, dtype=np.float32)
    zhi = np.empty(LAYERED_MAX, dtype=np.float32)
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
            frags += _fill_tile(lo, split, row0, row1, col0, col1, ox, oy, bins, tri, sv, var_f, var_b, nd, kx, face_mat,
                                mat_lod, depth, prim, vbuf, cnt, lz, lp, lv, acc5, ov, OP_DRAW, False, scratch, mrow,
                                wrow)
        if layered and 0 < hi - split <= LAYERED_MAX and _layers_in_order(bins, split, hi, tri, sv, sbins, zlo, zhi):
            # the tile's transparent triangles lie in depth ranges that do not overlap: each
            # sample's fragments come in their order, so they are gathered triangle by
            # triangle, nearest first, with no lists (the same numbers as the lists give)
            _opaque_layer(prim, vbuf, lbuf, lcol, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat,
                          mat_lv, face_mat, shadow_maps, shadow_index, shadow_info, bgimg, lines, aa, oy, ox, r0, c0,
                          h, w, cbuf, acc)
            _clear_gathered(acc5, h, w)
            ov[OV_ROW] = r0
            ov[OV_ROW + 1] = c0
            frags += _fill_tile(0, hi - split, row0, row1, col0, col1, ox, oy, sbins, tri, sv, var_f, var_b, nd, kx,
                                face_mat, mat_lod, depth, prim, vbuf, cnt, lz, lp, lv, acc5, ov, OP_OVER, False,
                                scratch, mrow, wrow)
            _resolve_lists(first, fcol, order, by_order, cbuf, 0, h, w, aa, out, row0 // aa, col0 // aa, acc5, True)
            stats[4] += 1
            continue
        # the transparent fragments in front of the opaque layer: count, offsets, lists
        for jl in range(h):
            for il in range(w):
                cnt[r0 + jl, c0 + il] = 0
        if split < hi:
            frags += _fill_tile(split, hi, row0, row1, col0, col1, ox, oy, bins, tri, sv, var_f, var_b, nd, kx, face_mat,
                                mat_lod, depth, prim, vbuf, cnt, lz, lp, lv, acc5, ov, OP_COUNT, False, scratch, mrow,
                                wrow)
        _opaque_layer(prim, vbuf, lbuf, lcol, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                      face_mat, shadow_maps, shadow_index, shadow_info, bgimg, lines, aa, oy, ox, r0, c0, h, w, cbuf,
                      acc)
        # the tile's lists are made, shaded and composited a strip of columns at a time, each
        # strip's lists about STRIP_FRAGMENTS long: they stay in the cache (a whole tile's would
        # not, and every fragment stored would miss it), and memory is the largest strip's
        tile_total = 0
        c = 0
        while c < w:
            e, need = _strip_end(cnt, r0, c0, h, c, w, aa, min(STRIP_FRAGMENTS, limit))
            tile_total += need
            if need > limit:
                stats[2] = need
                break
            if need > cap:
                cap = max(need, min(2 * cap, limit))
                lz = np.empty(cap, dtype=np.float32)
                lp = np.empty((1, cap), dtype=np.int32)
                lv = np.empty((planes, 1, cap), dtype=np.float32)
                fcol = np.empty((4, cap), dtype=np.float32)
                order = np.empty(cap, dtype=np.int64)
            _offsets(cnt, r0, c0, h, c, e, first)
            if need > 0:
                _fill_tile(split, hi, row0, row1, col0 + c, col0 + e, ox, oy, bins, tri, sv, var_f, var_b, nd, kx,
                           face_mat, mat_lod, depth, prim, vbuf, cnt, lz, lp, lv, acc5, ov, OP_LIST, False, scratch,
                           mrow, wrow)
                _fragment_colors(need, lp, lv, prog, uni, lights, face_f, face_b, cmap, texels, levels, mat, mat_lv,
                                 face_mat, shadow_maps, shadow_index, shadow_info, fcol, cb, acc)
                if not by_order:
                    _sort_lists(first, h * (e - c), lz, lp, order)
            if need > stats[3]:
                stats[3] = need
            _resolve_lists(first, fcol, order, by_order, cbuf, c, h, e - c, aa, out, row0 // aa, (col0 + c) // aa,
                           acc5, False)
            c = e
        if tile_total > stats[0]:
            stats[0] = tile_total
        stats[1] += tile_total
    return frags


@kernel
def _resolve_lists(first, fcol, order, by_order, cbuf, cx, h, w, aa, out, oy, ox, acc5, layered):
    """Composite each sample of an h x w strip over cbuf's opaque layer (premultiplied colour and
    coverage; the strip's columns from cx) and average each aa x aa block into pixel (oy + jo, ox + io) of out: RGB, or RGBA
    with the colour un-premultiplied.  Sample s's fragments are first[s] .. first[s + 1] - 1,
    taken nearest first through order (:func:`_sort_lists`) and composited front to back,
    C = sum_i a_i c_i prod_{j<i} (1 - a_j) + prod_i (1 - a_i) C_behind; or, by_order, in list
    order, each over the last (the painter's); or, layered, the fragments gathered already into
    acc5 (:func:`surfcli.kernels.fill._span_over`: colour, coverage, the light let through).
    (The loops are written out here, without helpers taking arrays: Numba then keeps no
    reference counts per sample.)"""
    rgba = out.shape[2] == 4
    inv = 1.0 / (aa * aa)
    for jo in range(h // aa):
        orow = out[oy + jo]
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
                    r = np.float64(cbuf[0, jl, cx + il])
                    g = np.float64(cbuf[1, jl, cx + il])
                    b = np.float64(cbuf[2, jl, cx + il])
                    a = np.float64(cbuf[3, jl, cx + il])
                    if layered:
                        t = acc5[4, jl, cx + il]
                        r = acc5[0, jl, cx + il] + t * r
                        g = acc5[1, jl, cx + il] + t * g
                        b = acc5[2, jl, cx + il] + t * b
                        a = acc5[3, jl, cx + il] + t * a
                        pr += r
                        pg += g
                        pb += b
                        pa += a
                        continue
                    f0 = first[s]
                    f1 = first[s + 1]
                    if by_order:
                        for f in range(f0, f1):
                            al = np.float64(fcol[3, f])
                            k = 1.0 - al
                            r = al * fcol[0, f] + k * r
                            g = al * fcol[1, f] + k * g
                            b = al * fcol[2, f] + k * b
                            a = al + k * a
                    elif f1 > f0:
                        cr = 0.0
                        cg = 0.0
                        cb = 0.0
                        ca = 0.0
                        t = 1.0                # the light still let through
                        for q in range(f0, f1):
                            f = order[q]
                            wt = t * np.float64(fcol[3, f])
                            cr += wt * fcol[0, f]
                            cg += wt * fcol[1, f]
                            cb += wt * fcol[2, f]
                            ca += wt
                            t -= wt
                            if t <= 0.0:
                                t = 0.0
                                break
                        r = cr + t * r
                        g = cg + t * g
                        b = cb + t * b
                        a = ca + t * a
                    pr += r
                    pg += g
                    pb += b
                    pa += a
            o = ox + io
            if rgba:
                pa *= inv
                k = 1.0 / pa if pa > 0.0 else 0.0
                orow[o, 0] = _byte(pr * inv * k)
                orow[o, 1] = _byte(pg * inv * k)
                orow[o, 2] = _byte(pb * inv * k)
                orow[o, 3] = _byte(pa)
            else:
                orow[o, 0] = _byte(pr * inv)
                orow[o, 1] = _byte(pg * inv)
                orow[o, 2] = _byte(pb * inv)
