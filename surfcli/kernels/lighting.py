"""Lighting kernel: the seed's model (see :mod:`surfcli.shading`) evaluated per point.

:func:`surfcli.shading.light_intensity` is the plain-numpy statement of the
model and the reference this kernel is tested against; this is the fast path
used for rendering.  Lights arrive as a table, one row per light:

    kind, I0, r, g, b, ex, ey, ez, px, py, pz, min_distance

kind: 0 ambient, 1 directional, 2 point, 3 parallel-point; e is the unit
direction toward the light, p the lamp position (point) or a point on the
lighting plane (parallel-point).
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel

AMBIENT = 0
DIRECTIONAL = 1
POINT = 2
PARALLEL_POINT = 3
LIGHT_COLUMNS = 12


@kernel
def _shade(points, normals, lights, base_f, base_b, out_f, out_b, lo, hi):
    """out_f / out_b (n,3) f4 = clamp(I_side * true colour) for points[lo:hi].

    points (n,3) f8 world, normals (n,3) f4 unit outward, lights (L,12) f8,
    base_f / base_b (n,3) or (1,3) f4 true colours of the outer / inner side.
    """
    nb_f = base_f.shape[0]
    nb_b = base_b.shape[0]
    for v in range(lo, hi):
        x = points[v, 0]
        y = points[v, 1]
        z = points[v, 2]
        nx = normals[v, 0]
        ny = normals[v, 1]
        nz = normals[v, 2]
        of0 = 0.0
        of1 = 0.0
        of2 = 0.0
        ob0 = 0.0
        ob1 = 0.0
        ob2 = 0.0
        for li in range(lights.shape[0]):
            kind = int(lights[li, 0])
            i0 = lights[li, 1]
            if kind == AMBIENT:
                of0 += i0 * lights[li, 2]
                of1 += i0 * lights[li, 3]
                of2 += i0 * lights[li, 4]
                ob0 += i0 * lights[li, 2]
                ob1 += i0 * lights[li, 3]
                ob2 += i0 * lights[li, 4]
                continue
            floor = max(lights[li, 11], 1e-300)
            if kind == DIRECTIONAL:
                s = i0 * (nx * lights[li, 5] + ny * lights[li, 6] + nz * lights[li, 7])
            elif kind == POINT:
                tx = lights[li, 8] - x
                ty = lights[li, 9] - y
                tz = lights[li, 10] - z
                d2 = max(tx * tx + ty * ty + tz * tz, floor * floor)
                s = (tx * nx + ty * ny + tz * nz) * (i0 / (d2 * math.sqrt(d2)))
            else:
                ex = lights[li, 5]
                ey = lights[li, 6]
                ez = lights[li, 7]
                d = (lights[li, 8] - x) * ex + (lights[li, 9] - y) * ey + (lights[li, 10] - z) * ez
                if d > 0.0:
                    d = max(d, floor)
                    s = (nx * ex + ny * ey + nz * ez) * (i0 / (d * d))
                else:
                    s = 0.0
            if s > 0.0:
                of0 += s * lights[li, 2]
                of1 += s * lights[li, 3]
                of2 += s * lights[li, 4]
            elif s < 0.0:
                ob0 -= s * lights[li, 2]
                ob1 -= s * lights[li, 3]
                ob2 -= s * lights[li, 4]
        bf = v if nb_f > 1 else 0
        bb = v if nb_b > 1 else 0
        out_f[v, 0] = min(max(of0 * base_f[bf, 0], 0.0), 1.0)
        out_f[v, 1] = min(max(of1 * base_f[bf, 1], 0.0), 1.0)
        out_f[v, 2] = min(max(of2 * base_f[bf, 2], 0.0), 1.0)
        out_b[v, 0] = min(max(ob0 * base_b[bb, 0], 0.0), 1.0)
        out_b[v, 1] = min(max(ob1 * base_b[bb, 1], 0.0), 1.0)
        out_b[v, 2] = min(max(ob2 * base_b[bb, 2], 0.0), 1.0)
