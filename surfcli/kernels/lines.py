"""Line kernels: depth-tested wide segments into a sample grid, set up once and drawn by rectangles.

A segment (wireframe edge, parameter line, axis, grid or contour line) is
drawn at the sample grid of the triangles (aa x aa samples per pixel, so the
box-filter resolve anti-aliases it), in two steps:

* :func:`_setup_lines` clips each segment in homogeneous clip space against
  the near and far planes (so nothing behind the eye is drawn), projects its
  ends once and stores them in a row of a (s, LC) f8 array ``L`` (columns
  ``L_*`` of :mod:`surfcli.kernels.program`): both ends' sample x, y (sample (i, j) has its centre at
  (i + 0.5, j + 0.5)), NDC z, 1/w and cue/w, the half width in samples, the
  colour code 2k, and L_OK (0: nothing to draw: wholly behind the eye or
  beyond the far plane, not finite, or off the grid);
* :func:`_draw_segment` draws one set-up segment into a rectangle of the
  grid (rows r0..r1, columns c0..c1; the buffers hold sample (j, i) at
  (j - oy, i - ox)): every sample whose centre lies within the half width
  of the projected segment is a line sample; its depth (NDC z, linear in
  screen space along the segment) is tested against the buffer (strictly
  smaller wins), and where it passes it is stored, and lbuf gets 2k + q:
  the segment's colour code k and its depth-cue value q in [0, 1],
  interpolated perspective-correctly (decoded as k = int(v / 2),
  q = v - 2k; for k = 0 the cue is stored as it is, for k > 0 clamped to
  [0, 1]).  lbuf is -1 where no line was drawn.  The rectangle changes only
  which samples are visited, never a sample's value, so drawing a frame
  tile by tile gives the whole frame's bits.

:func:`_raster_lines` draws segments into whole-frame buffers (the frame
path), in input order; :func:`_bin_lines` bins set-up segments to the
screen tiles they may touch, for the tile-by-tile path
(:func:`surfcli.kernels.fill._draw_tiles`).

The shade stage (:func:`surfcli.kernels.shade._shade_resolve`) then draws a
line sample in its colour lcol[k], blended toward the background by q.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .program import (L_CODE, L_HW, L_IWA, L_IWB, L_OK, L_QA, L_QB, L_XA, L_XB, L_YA, L_YB, L_ZA, L_ZB,
                      LC)


@kernel
def _setup_lines(pos, m, seg, cue, code, hw, W, H, out, lo, hi):
    """Set up segments lo..hi-1 of seg (s, 2) i4 between points pos (n, 3) f8 mapped by m (4, 4)
    to clip space into rows of out (s, LC) f8 (see the module docstring): clipped at the near
    and far planes, projected to the W x H sample grid.  cue (n,) f8 a value per point; code
    (s,) i4 each segment's colour code; hw (s,) f8 each segment's half width in samples."""
    for s in range(lo, hi):
        out[s, L_OK] = 0.0
        a = seg[s, 0]
        b = seg[s, 1]
        # clip coordinates of both ends (and the cue)
        xa = m[0, 0] * pos[a, 0] + m[0, 1] * pos[a, 1] + m[0, 2] * pos[a, 2] + m[0, 3]
        ya = m[1, 0] * pos[a, 0] + m[1, 1] * pos[a, 1] + m[1, 2] * pos[a, 2] + m[1, 3]
        za = m[2, 0] * pos[a, 0] + m[2, 1] * pos[a, 1] + m[2, 2] * pos[a, 2] + m[2, 3]
        wa = m[3, 0] * pos[a, 0] + m[3, 1] * pos[a, 1] + m[3, 2] * pos[a, 2] + m[3, 3]
        xb = m[0, 0] * pos[b, 0] + m[0, 1] * pos[b, 1] + m[0, 2] * pos[b, 2] + m[0, 3]
        yb = m[1, 0] * pos[b, 0] + m[1, 1] * pos[b, 1] + m[1, 2] * pos[b, 2] + m[1, 3]
        zb = m[2, 0] * pos[b, 0] + m[2, 1] * pos[b, 1] + m[2, 2] * pos[b, 2] + m[2, 3]
        wb = m[3, 0] * pos[b, 0] + m[3, 1] * pos[b, 1] + m[3, 2] * pos[b, 2] + m[3, 3]
        ca = cue[a]
        cb = cue[b]
        if not (math.isfinite(xa) and math.isfinite(ya) and math.isfinite(za) and math.isfinite(wa)
                and math.isfinite(xb) and math.isfinite(yb) and math.isfinite(zb) and math.isfinite(wb)):
            continue
        # near plane z >= -w, then far plane z <= w (Liang-Barsky on the parameter)
        t0 = 0.0
        t1 = 1.0
        ok = True
        for plane in range(2):
            if plane == 0:
                da = za + wa
                db = zb + wb
            else:
                da = wa - za
                db = wb - zb
            if da < 0.0 and db < 0.0:
                ok = False
                break
            if da < 0.0:
                t = da / (da - db)
                if t > t0:
                    t0 = t
            elif db < 0.0:
                t = da / (da - db)
                if t < t1:
                    t1 = t
        if not ok or t0 > t1:
            continue
        cxa = xa + t0 * (xb - xa)
        cya = ya + t0 * (yb - ya)
        cza = za + t0 * (zb - za)
        cwa = wa + t0 * (wb - wa)
        cca = ca + t0 * (cb - ca)
        cxb = xa + t1 * (xb - xa)
        cyb = ya + t1 * (yb - ya)
        czb = za + t1 * (zb - za)
        cwb = wa + t1 * (wb - wa)
        ccb = ca + t1 * (cb - ca)
        if not (cwa > 1e-300 and cwb > 1e-300):
            continue
        iwa = 1.0 / cwa
        iwb = 1.0 / cwb
        sxa = (cxa * iwa * 0.5 + 0.5) * W
        sya = (0.5 - cya * iwa * 0.5) * H
        sxb = (cxb * iwb * 0.5 + 0.5) * W
        syb = (0.5 - cyb * iwb * 0.5) * H
        if not (math.isfinite(sxa) and math.isfinite(sya) and math.isfinite(sxb) and math.isfinite(syb)):
            continue
        h = hw[s]
        if (max(sya, syb) + h < 0.0 or min(sya, syb) - h > H or max(sxa, sxb) + h < 0.0
                or min(sxa, sxb) - h > W):
            continue
        out[s, L_XA] = sxa
        out[s, L_YA] = sya
        out[s, L_ZA] = cza * iwa
        out[s, L_XB] = sxb
        out[s, L_YB] = syb
        out[s, L_ZB] = czb * iwb
        out[s, L_IWA] = iwa
        out[s, L_IWB] = iwb
        out[s, L_QA] = cca * iwa
        out[s, L_QB] = ccb * iwb
        out[s, L_HW] = h
        out[s, L_CODE] = 2.0 * code[s]
        out[s, L_OK] = 1.0


@kernel
def _draw_segment(L, s, r0, r1, c0, c1, oy, ox, depth, lbuf, depth_test):
    """Draw set-up segment s of L (see :func:`_setup_lines`) into sample rows r0..r1 and columns
    c0..c1 (inclusive) of the grid, held by depth and lbuf (f4) at (j - oy, i - ox): depth-tested
    (strictly smaller wins) when depth_test, lbuf = 2k + q.  Returns the samples written."""
    if L[s, L_OK] == 0.0:
        return 0
    written = 0
    sxa = L[s, L_XA]
    sya = L[s, L_YA]
    sza = L[s, L_ZA]
    sxb = L[s, L_XB]
    syb = L[s, L_YB]
    szb = L[s, L_ZB]
    iwa = L[s, L_IWA]
    iwb = L[s, L_IWB]
    qa = L[s, L_QA]
    qb = L[s, L_QB]
    hw = L[s, L_HW]
    k2 = L[s, L_CODE]
    hw2 = hw * hw
    dx = sxb - sxa
    dy = syb - sya
    l2 = dx * dx + dy * dy
    inv_l2 = 1.0 / l2 if l2 > 0.0 else 0.0
    ymin = min(sya, syb) - hw
    ymax = max(sya, syb) + hw
    # (the bounds r0 - 1 and r1 + 2 only keep the conversions to int in range)
    j0 = int(math.ceil(max(ymin, r0 - 1.0) - 0.5))
    j1 = int(math.floor(min(ymax, r1 + 2.0) - 0.5))
    if j0 < r0:
        j0 = r0
    if j1 > r1:
        j1 = r1
    for j in range(j0, j1 + 1):
        py = j + 0.5
        # the part of the segment within hw of this row bounds the covered columns
        if dy != 0.0:
            ta = (py - hw - sya) / dy
            tb = (py + hw - sya) / dy
            if ta > tb:
                ta, tb = tb, ta
            if ta < 0.0:
                ta = 0.0
            if tb > 1.0:
                tb = 1.0
            if ta > tb:
                continue
        else:
            if abs(py - sya) > hw:
                continue
            ta = 0.0
            tb = 1.0
        xl = min(sxa + ta * dx, sxa + tb * dx) - hw
        xr = max(sxa + ta * dx, sxa + tb * dx) + hw
        i0 = int(math.ceil(max(xl, c0 - 1.0) - 0.5))
        i1 = int(math.floor(min(xr, c1 + 2.0) - 0.5))
        if i0 < c0:
            i0 = c0
        if i1 > c1:
            i1 = c1
        jb = j - oy
        for i in range(i0, i1 + 1):
            px = i + 0.5
            t = ((px - sxa) * dx + (py - sya) * dy) * inv_l2
            if t < 0.0:
                t = 0.0
            elif t > 1.0:
                t = 1.0
            ex = px - (sxa + t * dx)
            ey = py - (sya + t * dy)
            if ex * ex + ey * ey > hw2:
                continue
            ib = i - ox
            zf = np.float32(sza + t * (szb - sza))
            if depth_test and not (zf < depth[jb, ib]):
                continue
            depth[jb, ib] = zf
            q = (qa + t * (qb - qa)) / (iwa + t * (iwb - iwa))
            if k2 > 0.0:
                q = k2 + min(max(q, 0.0), 1.0)
            lbuf[jb, ib] = np.float32(q)
            written += 1
    return written


@kernel
def _raster_lines(pos, m, seg, cue, code, hw, W, H, depth, lbuf, depth_test):
    """Draw segments seg (s, 2) i4 between points pos (n, 3) f8 mapped by m (4, 4) to clip space,
    in order, into the whole W x H sample grid.

    cue (n,) f8: a value per point, interpolated along the segment; code (s,) i4 each segment's
    colour code k; hw (s,) f8 each segment's half width in samples; depth (H, W) f4 NDC z; lbuf
    (H, W) f4 gets 2k + q (see the module docstring).  Returns the number of samples written.
    """
    L = np.empty((seg.shape[0], LC))
    _setup_lines(pos, m, seg, cue, code, hw, W, H, L, 0, seg.shape[0])
    written = 0
    for s in range(seg.shape[0]):
        written += _draw_segment(L, s, 0, H - 1, 0, W - 1, 0, 0, depth, lbuf, depth_test)
    return written


@kernel
def _bin_lines(L, lo, hi, W, H, tile_w, tile_h, n_tx, counts, cursor, bins, fill):
    """Bin set-up segments lo..hi-1 of L to the screen tiles (tile id = ty * n_tx + tx) they may
    touch: per row of tiles, the part of the segment within its rows widened by the half width
    (and a sample of margin), widened again across.  Without fill, counts[tile] += 1 per
    (segment, tile); with fill, bins[cursor[tile]] = s and cursor[tile] += 1, so that each
    tile's segments come in input order."""
    for s in range(lo, hi):
        if L[s, L_OK] == 0.0:
            continue
        xa = L[s, L_XA]
        ya = L[s, L_YA]
        xb = L[s, L_XB]
        yb = L[s, L_YB]
        h = L[s, L_HW] + 1.0
        dx = xb - xa
        dy = yb - ya
        y0 = max(min(ya, yb) - h, 0.0)
        y1 = min(max(ya, yb) + h, H - 1.0)
        if not (y0 <= y1):
            continue
        ty0 = int(y0) // tile_h
        ty1 = int(y1) // tile_h
        for ty in range(ty0, ty1 + 1):
            if dy != 0.0:
                ta = (ty * tile_h - h - ya) / dy
                tb = ((ty + 1) * tile_h + h - ya) / dy
                if ta > tb:
                    ta, tb = tb, ta
                if ta < 0.0:
                    ta = 0.0
                if tb > 1.0:
                    tb = 1.0
                if ta > tb:
                    continue
            else:
                ta = 0.0
                tb = 1.0
            x0 = max(min(xa + ta * dx, xa + tb * dx) - h, 0.0)
            x1 = min(max(xa + ta * dx, xa + tb * dx) + h, W - 1.0)
            if not (x0 <= x1):
                continue
            for tx in range(int(x0) // tile_w, int(x1) // tile_w + 1):
                tile = ty * n_tx + tx
                if fill:
                    bins[cursor[tile]] = s
                    cursor[tile] += 1
                else:
                    counts[tile] += 1
