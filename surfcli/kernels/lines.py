"""Line kernels: depth-tested wide segments into a sample grid, and the resolve that shows them.

:func:`_raster_lines` draws segments (wireframe edges, parameter lines) into
the whole-frame depth buffer the triangles left, at the same sample grid
(aa x aa samples per pixel, so the box-filter resolve anti-aliases them).
Each segment is clipped in homogeneous clip space against the near and far
planes (so nothing behind the eye is drawn), projected, and every sample
whose centre lies within half_width samples of the projected segment is a
line sample: its depth (NDC z, linear in screen space along the segment) is
tested against the buffer (strictly smaller wins), and where it passes it is
stored, and the segment's depth-cue value, interpolated perspective-
correctly, goes to lbuf.  lbuf is -1 where no line was drawn.

The shade stage (:func:`surfcli.kernels.shade._shade_resolve`) then draws a
line sample in the line colour, blended toward the background by its cue value.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel


@kernel
def _raster_lines(pos, m, seg, cue, W, H, hw, depth, lbuf, depth_test):
    """Draw segments seg (s, 2) i4 between points pos (n, 3) f8 mapped by m (4, 4) to clip space.

    cue (n,) f8: a value per point, interpolated along the segment into lbuf
    (H, W) f4; depth (H, W) f4 NDC z; hw: half the line width in samples.
    Returns the number of samples written.
    """
    written = 0
    hw2 = hw * hw
    for s in range(seg.shape[0]):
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
        # sample coordinates: sample (i, j) has its centre at (i + 0.5, j + 0.5)
        iwa = 1.0 / cwa
        iwb = 1.0 / cwb
        sxa = (cxa * iwa * 0.5 + 0.5) * W
        sya = (0.5 - cya * iwa * 0.5) * H
        sza = cza * iwa
        sxb = (cxb * iwb * 0.5 + 0.5) * W
        syb = (0.5 - cyb * iwb * 0.5) * H
        szb = czb * iwb
        qa = cca * iwa
        qb = ccb * iwb
        if not (math.isfinite(sxa) and math.isfinite(sya) and math.isfinite(sxb) and math.isfinite(syb)):
            continue
        dx = sxb - sxa
        dy = syb - sya
        l2 = dx * dx + dy * dy
        inv_l2 = 1.0 / l2 if l2 > 0.0 else 0.0
        ymin = min(sya, syb) - hw
        ymax = max(sya, syb) + hw
        if ymax < 0.0 or ymin > H or max(sxa, sxb) + hw < 0.0 or min(sxa, sxb) - hw > W:
            continue
        j0 = int(math.ceil(max(ymin, -1.0) - 0.5))
        j1 = int(math.floor(min(ymax, H + 1.0) - 0.5))
        if j0 < 0:
            j0 = 0
        if j1 > H - 1:
            j1 = H - 1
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
            i0 = int(math.ceil(max(xl, -1.0) - 0.5))
            i1 = int(math.floor(min(xr, W + 1.0) - 0.5))
            if i0 < 0:
                i0 = 0
            if i1 > W - 1:
                i1 = W - 1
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
                zf = np.float32(sza + t * (szb - sza))
                if depth_test and not (zf < depth[j, i]):
                    continue
                depth[j, i] = zf
                lbuf[j, i] = np.float32((qa + t * (qb - qa)) / (iwa + t * (iwb - iwa)))
                written += 1
    return written
