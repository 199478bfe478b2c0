"""Triangle rasterization kernels: vertex projection, clipping, setup, binning, fill.

The pipeline (driven by :mod:`surfcli.raster`) is:

1. :func:`_project` — vertices (through a 4x4 matrix to clip space) to snapped
   screen positions ``sv`` = [X, Y, Z, IW]: fixed-point X, Y (8 fractional
   bits, y down), Z = z_clip / w_clip (NDC depth, linear in screen space) and
   IW = 1 / w_clip, plus an outcode per vertex against the clip planes (near,
   far, w > 0 and a wide guard band in x and y).
2. :func:`_setup` — per face: trivial reject, trivial accept, or "needs
   clipping"; accepted faces get a setup record in ``tri``: corners oriented
   for the fill, primitive id (2 * face + back) and the pixel box of the
   centres they may cover.
3. :func:`_clip` — the rare faces that cross a plane are clipped in homogeneous
   clip space (Sutherland-Hodgman), carrying their varyings, and fanned into
   sub-triangles that keep the original face index.
4. :func:`_bin` — triangles are listed per screen tile, in submission order.
5. :func:`_raster_tiles` — each tile is filled independently (so threads never
   write the same pixel, and a tile's buffers stay in cache), with a z-buffer
   (smaller NDC z wins, cleared to +inf), the top-left fill rule on the
   snapped integer coordinates, and perspective-correct interpolation of any
   number of varyings.

A triangle is referred to by an index t into ``tri``: t < m is face t, t >= m
is sub-triangle t - m of a clipped face.

Coverage rule, in y-down fixed-point screen coordinates: a triangle is oriented
so that area = (X1-X0)(Y2-Y0) - (Y1-Y0)(X2-X0) > 0, i.e. clockwise on the
screen (before that swap, area > 0 marks a back face: front faces are
counter-clockwise in NDC, as in OpenGL).  For each edge a->b,
E(p) = (Xb-Xa)(Py-Ya) - (Yb-Ya)(Px-Xa); a sample is inside when every E > 0,
or E == 0 on a top edge (Yb == Ya, Xb > Xa) or a left edge (Yb < Ya).
Pixel (i, j)'s sample is at fixed point (256 i + 128, 256 j + 128).
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .resolve import _resolve

SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS          # 256 fixed-point units per pixel
HALF = SUBPIXEL // 2

from .codes import (OUT_BAD, OUT_BOTTOM, OUT_FAR, OUT_LEFT, OUT_NEAR, OUT_RIGHT, OUT_TOP,  # noqa: F401
                    OUT_W, TRI_CLIP, TRI_DRAW, TRI_EMPTY, W_MIN)

CULL_NONE = 0
CULL_BACK = 1
CULL_FRONT = 2

# Screen positions are kept within +-PIXEL_LIMIT pixels by the guard band, so
# fixed-point coordinates stay below 2**29 and edge functions below 2**60.
PIXEL_LIMIT = float(1 << 20)
MAX_POLY = 12                           # a triangle clipped by 7 planes has <= 10 corners


@kernel
def _project(pos, m, width, height, gx, gy, sv, code, lo, hi):
    """pos (n,3 or 4) f8 through m (4,4) to clip space -> sv (n,4) f8 = [X, Y, Z, IW]; code (n,) u1.

    X, Y are the fixed-point screen position (whole numbers held in float64,
    exact below 2**53), Z = z_clip / w_clip and IW = 1 / w_clip.
    gx, gy: guard-band half-widths in NDC units (>= 1).
    """
    sx = 0.5 * width
    sy = 0.5 * height
    ncol = pos.shape[1]
    for v in range(lo, hi):
        px_ = pos[v, 0]
        py_ = pos[v, 1]
        pz_ = pos[v, 2]
        pw_ = pos[v, 3] if ncol == 4 else 1.0
        x = m[0, 0] * px_ + m[0, 1] * py_ + m[0, 2] * pz_ + m[0, 3] * pw_
        y = m[1, 0] * px_ + m[1, 1] * py_ + m[1, 2] * pz_ + m[1, 3] * pw_
        z = m[2, 0] * px_ + m[2, 1] * py_ + m[2, 2] * pz_ + m[2, 3] * pw_
        w = m[3, 0] * px_ + m[3, 1] * py_ + m[3, 2] * pz_ + m[3, 3] * pw_
        sv[v, 0] = 0.0
        sv[v, 1] = 0.0
        sv[v, 2] = 0.0
        sv[v, 3] = 0.0
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(w)):
            code[v] = OUT_BAD
            continue
        c = 0
        if z < -w:
            c |= OUT_NEAR
        if z > w:
            c |= OUT_FAR
        if x < -gx * w:
            c |= OUT_LEFT
        if x > gx * w:
            c |= OUT_RIGHT
        if y < -gy * w:
            c |= OUT_BOTTOM
        if y > gy * w:
            c |= OUT_TOP
        if not (w >= W_MIN):
            c |= OUT_W
        code[v] = c
        if w > 0.0:
            iw = 1.0 / w
            px = (x * iw + 1.0) * sx
            py = (1.0 - y * iw) * sy
            # only vertices that are outside the guard band can exceed this
            px = min(max(px, -PIXEL_LIMIT), PIXEL_LIMIT)
            py = min(max(py, -PIXEL_LIMIT), PIXEL_LIMIT)
            sv[v, 0] = math.floor(px * SUBPIXEL + 0.5)
            sv[v, 1] = math.floor(py * SUBPIXEL + 0.5)
            sv[v, 2] = z * iw
            sv[v, 3] = iw


@kernel
def _setup_one(t, face, a, b, c, sv, width, height, cull, tri):
    """Orient, cull and bound one triangle; write row t of tri.  Returns 1 if drawn.

    tri (T, 8) i4 rows: v0, v1, v2 (oriented so area > 0), prim, x0, y0, x1, y1
    (inclusive pixel bounds of the centres it may cover; x0 > x1 when empty).
    """
    X0 = np.int64(sv[a, 0])
    Y0 = np.int64(sv[a, 1])
    X1 = np.int64(sv[b, 0])
    Y1 = np.int64(sv[b, 1])
    X2 = np.int64(sv[c, 0])
    Y2 = np.int64(sv[c, 1])
    area = (X1 - X0) * (Y2 - Y0) - (Y1 - Y0) * (X2 - X0)
    tri[t, 4] = 1
    tri[t, 5] = 1
    tri[t, 6] = 0
    tri[t, 7] = 0
    if area == 0:
        return 0
    # area > 0 in y-down screen coordinates is clockwise on screen, which is
    # clockwise in NDC too: a back face (front faces are counter-clockwise)
    back = 0
    if area > 0:
        back = 1
    if (cull == CULL_BACK and back == 1) or (cull == CULL_FRONT and back == 0):
        return -1
    xmin = min(X0, min(X1, X2))
    xmax = max(X0, max(X1, X2))
    ymin = min(Y0, min(Y1, Y2))
    ymax = max(Y0, max(Y1, Y2))
    # pixel centres 256 i + 128 inside [xmin, xmax]
    i0 = (xmin - HALF + SUBPIXEL - 1) // SUBPIXEL
    i1 = (xmax - HALF) // SUBPIXEL
    j0 = (ymin - HALF + SUBPIXEL - 1) // SUBPIXEL
    j1 = (ymax - HALF) // SUBPIXEL
    if i0 < 0:
        i0 = 0
    if j0 < 0:
        j0 = 0
    if i1 > width - 1:
        i1 = width - 1
    if j1 > height - 1:
        j1 = height - 1
    if i0 > i1 or j0 > j1:
        return 0
    tri[t, 0] = a
    if area < 0:
        tri[t, 1] = c
        tri[t, 2] = b
    else:
        tri[t, 1] = b
        tri[t, 2] = c
    tri[t, 3] = 2 * face + back
    tri[t, 4] = i0
    tri[t, 5] = j0
    tri[t, 6] = i1
    tri[t, 7] = j1
    return 1


@kernel
def _setup(faces, code, sv, width, height, cull, tri, state, tile_w, tile_h, n_tx, counts, lo, hi):
    """Classify and set up faces[lo:hi] into slots lo:hi.

    state[f] becomes TRI_DRAW, TRI_EMPTY or TRI_CLIP; every drawn face is
    counted in counts (n_tiles,) i8 for each screen tile its box touches (the
    first half of the binning).  Returns (drawn, culled, needs_clip).
    """
    no_cursor = np.zeros(1, dtype=np.int64)
    no_bins = np.zeros(1, dtype=np.int32)
    drawn = 0
    culled = 0
    nclip = 0
    for f in range(lo, hi):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ca = code[a]
        cb = code[b]
        cc = code[c]
        if ((ca | cb | cc) & OUT_BAD) != 0 or (ca & cb & cc) != 0:
            state[f] = TRI_EMPTY
            tri[f, 4] = 1
            tri[f, 6] = 0
            continue
        if (ca | cb | cc) != 0:
            state[f] = TRI_CLIP
            tri[f, 4] = 1
            tri[f, 6] = 0
            nclip += 1
            continue
        r = _setup_one(f, f, a, b, c, sv, width, height, cull, tri)
        if r == 1:
            state[f] = TRI_DRAW
            drawn += 1
            _bin_one(tri, f, tile_w, tile_h, n_tx, counts, no_cursor, no_bins, False)
        else:
            state[f] = TRI_EMPTY
            if r < 0:
                culled += 1
    return drawn, culled, nclip


@kernel
def _clip(faces, state, pos, m, var_f, var_b, gx, gy, n_base,
          out_clip, out_var_f, out_var_b, sub_faces, sub_face_id, sub_start):
    """Clip every TRI_CLIP face against the clip planes and fan the result.

    The corners' clip coordinates are m @ pos (as in _project).  New vertices
    (clip coordinates in out_clip) are numbered from n_base.  sub_start (m+1,)
    i8 receives, for each face, the first index of its sub-triangles in
    sub_faces (CSR).  Returns (n_new_vertices, n_sub_triangles).
    """
    nf = faces.shape[0]
    K = var_f.shape[1]
    D = 4 + 2 * K
    ncol = pos.shape[1]
    poly = np.empty((MAX_POLY, D))
    tmp = np.empty((MAX_POLY, D))
    dist = np.empty(MAX_POLY)
    nv = 0
    ns = 0
    for f in range(nf):
        sub_start[f] = ns
        if state[f] != TRI_CLIP:
            continue
        for k in range(3):
            v = faces[f, k]
            pw = pos[v, 3] if ncol == 4 else 1.0
            for d in range(4):
                poly[k, d] = m[d, 0] * pos[v, 0] + m[d, 1] * pos[v, 1] + m[d, 2] * pos[v, 2] + m[d, 3] * pw
            for d in range(K):
                poly[k, 4 + d] = var_f[v, d]
                poly[k, 4 + K + d] = var_b[v, d]
        count = 3
        for plane in range(7):
            # signed distance: inside when >= 0
            for k in range(count):
                x = poly[k, 0]
                y = poly[k, 1]
                z = poly[k, 2]
                w = poly[k, 3]
                if plane == 0:
                    dist[k] = z + w
                elif plane == 1:
                    dist[k] = w - z
                elif plane == 2:
                    dist[k] = x + gx * w
                elif plane == 3:
                    dist[k] = gx * w - x
                elif plane == 4:
                    dist[k] = y + gy * w
                elif plane == 5:
                    dist[k] = gy * w - y
                else:
                    dist[k] = w - W_MIN
            out = 0
            for k in range(count):
                k2 = k + 1
                if k2 == count:
                    k2 = 0
                d1 = dist[k]
                d2 = dist[k2]
                if d1 >= 0.0:
                    for d in range(D):
                        tmp[out, d] = poly[k, d]
                    out += 1
                if (d1 >= 0.0) != (d2 >= 0.0):
                    # Interpolate from a canonical end, so that both triangles of
                    # a shared edge compute the very same point: from the inside
                    # corner (precise when the outside one is huge), except for
                    # the w > 0 plane, where the outside corner (e.g. the eye
                    # itself) is left by a tiny step.
                    if (d1 >= 0.0) == (plane != 6):
                        ka = k
                        kb = k2
                        t = d1 / (d1 - d2)
                    else:
                        ka = k2
                        kb = k
                        t = d2 / (d2 - d1)
                    for d in range(D):
                        tmp[out, d] = poly[ka, d] + t * (poly[kb, d] - poly[ka, d])
                    # put the new corner exactly on the plane
                    w = tmp[out, 3]
                    if plane == 0:
                        tmp[out, 2] = -w
                    elif plane == 1:
                        tmp[out, 2] = w
                    elif plane == 2:
                        tmp[out, 0] = -gx * w
                    elif plane == 3:
                        tmp[out, 0] = gx * w
                    elif plane == 4:
                        tmp[out, 1] = -gy * w
                    elif plane == 5:
                        tmp[out, 1] = gy * w
                    elif w < W_MIN:
                        tmp[out, 3] = W_MIN
                    out += 1
            count = out
            for k in range(count):
                for d in range(D):
                    poly[k, d] = tmp[k, d]
            if count < 3:
                break
        if count < 3:
            continue
        base = n_base + nv
        for k in range(count):
            for d in range(4):
                out_clip[nv, d] = poly[k, d]
            for d in range(K):
                out_var_f[nv, d] = poly[k, 4 + d]
                out_var_b[nv, d] = poly[k, 4 + K + d]
            nv += 1
        for k in range(1, count - 1):
            sub_faces[ns, 0] = base
            sub_faces[ns, 1] = base + k
            sub_faces[ns, 2] = base + k + 1
            sub_face_id[ns] = f
            ns += 1
    sub_start[nf] = ns
    return nv, ns


@kernel
def _setup_sub(sub_faces, sub_face_id, sv, width, height, cull, tri, offset):
    """Set up clipped sub-triangles into slots offset + s.  Returns (drawn, culled)."""
    drawn = 0
    culled = 0
    for s in range(sub_faces.shape[0]):
        if not (sv[sub_faces[s, 0], 3] > 0.0 and sv[sub_faces[s, 1], 3] > 0.0 and sv[sub_faces[s, 2], 3] > 0.0):
            tri[offset + s, 4] = 1
            tri[offset + s, 6] = 0
            continue
        r = _setup_one(offset + s, sub_face_id[s], sub_faces[s, 0], sub_faces[s, 1], sub_faces[s, 2],
                       sv, width, height, cull, tri)
        if r == 1:
            drawn += 1
        elif r < 0:
            culled += 1
    return drawn, culled


@kernel
def _bin_one(tri, t, tile_w, tile_h, n_tx, counts, cursor, bins, fill):
    """Count (fill=False) or append (fill=True) triangle t in every tile its box touches."""
    tx0 = tri[t, 4] // tile_w
    tx1 = tri[t, 6] // tile_w
    for ty in range(tri[t, 5] // tile_h, tri[t, 7] // tile_h + 1):
        for tx in range(tx0, tx1 + 1):
            tile = ty * n_tx + tx
            if fill:
                bins[cursor[tile]] = t
                cursor[tile] += 1
            else:
                counts[tile] += 1


@kernel
def _bin(state, sub_start, n_faces, tri, tile_w, tile_h, n_tx, counts, cursor, bins, fill, lo, hi):
    """Bin faces[lo:hi] (and their clipped pieces, right after them) into screen tiles.

    fill=False counts the clipped pieces into counts (n_tiles,) i8 (_setup
    has counted the other faces); fill=True appends triangle indices to bins
    at cursor (n_tiles,) i8, keeping submission order.
    """
    for f in range(lo, hi):
        s = state[f]
        if s == TRI_DRAW and fill:
            _bin_one(tri, f, tile_w, tile_h, n_tx, counts, cursor, bins, fill)
        elif s == TRI_CLIP:
            for t in range(n_faces + sub_start[f], n_faces + sub_start[f + 1]):
                if tri[t, 4] <= tri[t, 6]:
                    _bin_one(tri, t, tile_w, tile_h, n_tx, counts, cursor, bins, fill)


# The span kernels index their rows from 0 through slices: with indices known
# to be non-negative Numba emits no wrap-around code and the compiler
# vectorises the loops, even where they are not inlined.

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
def _span3(i0, i1, pid, zc, dz, wc, dw, c0, d0, c1, d1, c2, d2, drow, prow, r0, r1, r2, test):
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
    d = drow[i0:i1]
    p = prow[i0:i1]
    s0 = r0[i0:i1]
    s1 = r1[i0:i1]
    s2 = r2[i0:i1]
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
def _span_mask(i0, i1, pid, zc, dz, drow, prow, mrow, test):
    """Depth-test columns [i0, i1) of one row (every sample passes when test is
    False), write depth and primitive id, and record the test's outcome (1 or
    0) in mrow[i0:i1] (f4) for the varyings."""
    always = not test
    d = drow[i0:i1]
    p = prow[i0:i1]
    mk = mrow[i0:i1]
    z0 = zc + i0 * dz
    for k in range(i1 - i0):
        zf = np.float32(z0 + k * dz)
        old = d[k]
        po = p[k]
        m = (zf < old) | always
        d[k] = zf if m else old
        p[k] = pid if m else po
        mk[k] = np.float32(1.0) if m else np.float32(0.0)


@kernel
def _span_varying(i0, i1, c, dc, wrow, mrow, vrow):
    """One varying (c + i dc) * wrow[i] written where mrow[i] is set, i in [i0, i1)."""
    w = wrow[i0:i1]
    mk = mrow[i0:i1]
    v = vrow[i0:i1]
    b = c + i0 * dc
    for k in range(i1 - i0):
        x = np.float32((b + k * dc) * w[k])
        o = v[k]
        v[k] = x if mk[k] != 0.0 else o


@kernel
def _raster_tiles(tiles, tile_w, tile_h, n_tx, W, H, tile_start, bins, tri, sv, var_f, var_b,
                  depth, prim, vbuf, cnt, depth_test, do_count, scratch, mrow, wrow,
                  local, face_f, face_b, const_f, const_b, mode, bg, aa, out, depth_out):
    """Fill every screen tile listed in tiles (k,) i4 with its triangles.

    Tile id = ty * n_tx + tx covers sample columns [tx tile_w, (tx+1) tile_w)
    and rows [ty tile_h, (ty+1) tile_h) of the W x H sample grid; its
    triangles are bins[tile_start[id]:tile_start[id+1]], in submission order.
    No two tiles share a sample, so tiles may be filled concurrently.

    local=False: depth (H,W) f4, prim (H,W) i4, vbuf (K,H,W) f4 (one plane
    per varying) and cnt (H,W) i4 (when do_count) are the whole frame.

    local=True: they are one tile's worth (tile_h, tile_w), cleared before each
    tile and, once its triangles are drawn, resolved at once into out
    (H/aa, W/aa, 3) u1 with :func:`surfcli.kernels.resolve._resolve` (mode,
    face_f, face_b, const_f, const_b, bg as there), the depth of the sample at
    each pixel centre going to depth_out (H/aa, W/aa) f4 when aa is odd.  The
    sample buffers then stay in cache and a frame needs no full-size ones;
    tile_w and tile_h must be multiples of aa.

    Scratch: scratch (4, K) f8, mrow (tile width) f4, wrow (tile width) f8.
    Returns the number of fragments generated.
    """
    K = vbuf.shape[0]
    ox = 0
    oy = 0
    frags = 0
    a_base = scratch[0]
    a_di = scratch[1]
    a_dj = scratch[2]
    a_row = scratch[3]
    for tt in range(tiles.shape[0]):
        tile = tiles[tt]
        row0 = (tile // n_tx) * tile_h
        row1 = min(H, row0 + tile_h)
        col0 = (tile % n_tx) * tile_w
        col1 = min(W, col0 + tile_w)
        lo = tile_start[tile]
        hi = tile_start[tile + 1]
        if local:
            ox = col0
            oy = row0
            # the varying planes need no clearing: the resolve reads them only
            # where prim says a triangle was drawn
            for jl in range(row1 - row0):
                drow = depth[jl]
                prow = prim[jl]
                for il in range(col1 - col0):
                    drow[il] = np.inf
                    prow[il] = -1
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
            small = tmax - tmin < 6
            if small:
                # Most triangles of a fine mesh are this narrow and cover a
                # sample or two, or none: test each sample of the box and,
                # only for the covered ones, interpolate from the exact
                # barycentrics (no plane setup, no varying fetched in vain).
                inv_area = 1.0 / area
                z0 = sv[v0, 2]
                z1 = sv[v1, 2]
                z2 = sv[v2, 2]
                iw0 = sv[v0, 3]
                iw1 = sv[v1, 3]
                iw2 = sv[v2, 3]
                var = var_b if (pid & 1) == 1 else var_f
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
                        if depth_test and not (zf < depth[jl, i]):
                            continue
                        depth[jl, i] = zf
                        prim[jl, i] = pid
                        if K > 0:
                            q0 = l0 * iw0
                            q1 = l1 * iw1
                            q2 = l2 * iw2
                            rs = 1.0 / (q0 + q1 + q2)
                            for k in range(K):
                                vbuf[k, jl, i] = np.float32((q0 * var[v0, k] + q1 * var[v1, k]
                                                             + q2 * var[v2, k]) * rs)
                    r0_ += B0 * SUBPIXEL
                    r1_ += B1 * SUBPIXEL
                    r2_ += B2 * SUBPIXEL
                continue
            inv_area = 1.0 / area
            # plane equations relative to pixel (bx0, ry0)
            z0 = sv[v0, 2]
            z1 = sv[v1, 2]
            z2 = sv[v2, 2]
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
            if K > 0:
                iw0 = sv[v0, 3]
                iw1 = sv[v1, 3]
                iw2 = sv[v2, 3]
                w_base = iw0 * l0 + iw1 * l1 + iw2 * l2
                w_di = iw0 * fa0 + iw1 * fa1 + iw2 * fa2
                w_dj = iw0 * fb0 + iw1 * fb1 + iw2 * fb2
                if (pid & 1) == 1:
                    var = var_b
                else:
                    var = var_f
                for k in range(K):
                    q0 = var[v0, k] * iw0
                    q1 = var[v1, k] * iw1
                    q2 = var[v2, k] * iw2
                    a_base[k] = q0 * l0 + q1 * l1 + q2 * l2
                    a_di[k] = q0 * fa0 + q1 * fa1 + q2 * fa2
                    a_dj[k] = q0 * fb0 + q1 * fb1 + q2 * fb2
            else:
                w_base = 0.0
                w_di = 0.0
                w_dj = 0.0
                var = var_f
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
                    for k in range(K):
                        a_row[k] = a_base[k] + dj * a_dj[k]
                    jl = j - oy
                    drow = depth[jl]
                    prow = prim[jl]
                    # a span [i0, i1) known to be covered: branch-free loops
                    # that the compiler vectorises
                    i0 = lbx0 + tlo
                    i1 = lbx0 + thi + 1
                    frags += i1 - i0
                    if do_count:
                        crow = cnt[jl]
                        for i in range(i0, i1):
                            crow[i] += 1
                    zc = zr - lbx0 * z_di
                    # the same span code with and without the depth test, so the
                    # painter's order draws the z-buffer's bits
                    if K == 3:
                        # the common case (Gouraud colours), fused into one loop
                        wc = wr - lbx0 * w_di
                        _span3(i0, i1, pid, zc, z_di, wc, w_di,
                               a_row[0] - lbx0 * a_di[0], a_di[0], a_row[1] - lbx0 * a_di[1], a_di[1],
                               a_row[2] - lbx0 * a_di[2], a_di[2],
                               drow, prow, vbuf[0, jl], vbuf[1, jl], vbuf[2, jl], depth_test)
                    else:
                        # any other varying count: depth and id first (the test's
                        # outcome kept in mrow), then one pass per varying
                        _span_mask(i0, i1, pid, zc, z_di, drow, prow, mrow, depth_test)
                        if K > 0:
                            wc = wr - lbx0 * w_di
                            for i in range(i0, i1):
                                wrow[i] = 1.0 / (wc + i * w_di)
                            for k in range(K):
                                _span_varying(i0, i1, a_row[k] - lbx0 * a_di[k], a_di[k], wrow, mrow, vbuf[k, jl])
                e0r += B0 * SUBPIXEL
                e1r += B1 * SUBPIXEL
                e2r += B2 * SUBPIXEL
        if local:
            ny = (row1 - row0) // aa
            nx = (col1 - col0) // aa
            _resolve(prim, vbuf, face_f, face_b, const_f, const_b, mode, bg, aa, out,
                     row0 // aa, col0 // aa, ny, nx, 0, 0)
            if aa % 2 == 1:
                c = aa // 2
                for jo in range(ny):
                    for io in range(nx):
                        depth_out[row0 // aa + jo, col0 // aa + io] = depth[jo * aa + c, io * aa + c]
    return frags
