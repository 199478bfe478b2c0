"""Triangle setup kernels: vertex projection, clipping, setup and binning (the fill is in fill.py).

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
5. :mod:`surfcli.kernels.fill` then fills each tile independently (so threads
   never write the same pixel, and a tile's buffers stay in cache).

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
