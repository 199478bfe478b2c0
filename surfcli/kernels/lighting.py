"""Lighting kernels: the one lighting model (see :mod:`surfcli.shading`), per point or per sample.

:func:`surfcli.shading.light_intensity` is the plain-numpy statement of the
diffuse part of the model and tests/reference.py states the whole of it; these
are the fast paths.  Lights arrive as a table, one row per light, in the space
of the points they light (world space for per-vertex and per-face shading,
eye space for per-sample Phong shading):

    kind, I0, r, g, b, ex, ey, ez, px, py, pz, min_distance

kind: 0 ambient, 1 directional, 2 point, 3 parallel-point; e is the unit
direction toward the light, p the lamp position (point) or a point on the
lighting plane (parallel-point).

The model, for a point x with the unit normal n_s of its visible side, the
unit vector v toward the eye, and per light its colour c_l, intensity I_l at
x and unit direction e_l toward it (h_l = normalize(e_l + v)):

    D = sum_ambient I_a c_a + sum_l I_l c_l max(0, <e_l, n_s>)
    S = sum_l I_l c_l KS max(0, <n_s, h_l>)^P      (lights with <e_l, n_s> > 0)
    colour = clamp(D * c0 + S, 0, 1)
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
def _light_sum(x, y, z, nx, ny, nz, lights, vis, vx, vy, vz, ks, shininess, acc, both):
    """acc[0:3] += D and acc[3:6] += S at point (x, y, z) for the side with unit normal n, and,
    when both, acc[6:9] and acc[9:12] the same for the other side (normal -n), from one pass over
    the lights; v is the unit eye vector, and S is computed only when ks > 0.  vis (L,): the
    fraction of each light that reaches the point (its shadow; 1: all of it, which changes no bit)."""
    for li in range(lights.shape[0]):
        kind = int(lights[li, 0])
        i0 = lights[li, 1]
        cr = lights[li, 2]
        cg = lights[li, 3]
        cb = lights[li, 4]
        if kind == AMBIENT:
            acc[0] += i0 * cr
            acc[1] += i0 * cg
            acc[2] += i0 * cb
            if both:
                acc[6] += i0 * cr
                acc[7] += i0 * cg
                acc[8] += i0 * cb
            continue
        floor = max(lights[li, 11], 1e-300)
        # s = I (e . n): the diffuse factor, in the form the seed's model is written;
        # s > 0 lights the side of n, s < 0 the other side (-s for its normal -n)
        if kind == DIRECTIONAL:
            ex = lights[li, 5]
            ey = lights[li, 6]
            ez = lights[li, 7]
            s = i0 * (nx * ex + ny * ey + nz * ez)
            intensity = i0
        elif kind == POINT:
            tx = lights[li, 8] - x
            ty = lights[li, 9] - y
            tz = lights[li, 10] - z
            d2 = max(tx * tx + ty * ty + tz * tz, floor * floor)
            r = math.sqrt(d2)
            s = (tx * nx + ty * ny + tz * nz) * (i0 / (d2 * r))
            intensity = i0 / d2
            ex = tx / r
            ey = ty / r
            ez = tz / r
        else:
            ex = lights[li, 5]
            ey = lights[li, 6]
            ez = lights[li, 7]
            d = (lights[li, 8] - x) * ex + (lights[li, 9] - y) * ey + (lights[li, 10] - z) * ez
            if d > 0.0:
                d = max(d, floor)
                intensity = i0 / (d * d)
                s = (nx * ex + ny * ey + nz * ez) * intensity
            else:
                s = 0.0
                intensity = 0.0
        if s > 0.0:
            at = 0
            sign = 1.0
        elif s < 0.0 and both:
            at = 6
            sign = -1.0
        else:
            continue
        f = sign * s * vis[li]
        acc[at] += f * cr
        acc[at + 1] += f * cg
        acc[at + 2] += f * cb
        if ks > 0.0:
            hx = ex + vx
            hy = ey + vy
            hz = ez + vz
            hn = math.sqrt(hx * hx + hy * hy + hz * hz)
            if hn > 0.0:
                c = sign * (nx * hx + ny * hy + nz * hz) / hn
                if c > 0.0:
                    g = intensity * ks * c ** shininess * vis[li]
                    acc[at + 3] += g * cr
                    acc[at + 4] += g * cg
                    acc[at + 5] += g * cb


@kernel
def _shade(points, normals, lights, base_f, base_b, out_f, out_b, lo, hi, ks, shininess, eye, ortho, split):
    """The model at points[lo:hi], both sides: out_f / out_b for the outer / inner side.

    points (n,3) f8 world, normals (n,3) f4 unit outward, lights (L,12) f8,
    base_f / base_b (n,3) or (1,3) f4 true colours of the outer / inner side;
    eye (3,) f8: the eye's position, or with ortho the unit direction toward it.
    split=False: out (n,3) f4 = clamp(D c0 + S).  split=True: out (n,6) f4 =
    clamp(D), clamp(S) (for a base colour that varies per sample; base unused).
    """
    nb_f = base_f.shape[0]
    nb_b = base_b.shape[0]
    acc = np.zeros(12)
    vis = np.ones(lights.shape[0])
    for v in range(lo, hi):
        x = points[v, 0]
        y = points[v, 1]
        z = points[v, 2]
        nx = np.float64(normals[v, 0])
        ny = np.float64(normals[v, 1])
        nz = np.float64(normals[v, 2])
        vx = 0.0
        vy = 0.0
        vz = 0.0
        if ks > 0.0:
            if ortho:
                vx = eye[0]
                vy = eye[1]
                vz = eye[2]
            else:
                vx = eye[0] - x
                vy = eye[1] - y
                vz = eye[2] - z
                vn = math.sqrt(vx * vx + vy * vy + vz * vz)
                if vn > 0.0:
                    vx /= vn
                    vy /= vn
                    vz /= vn
        for k in range(12):
            acc[k] = 0.0
        _light_sum(x, y, z, nx, ny, nz, lights, vis, vx, vy, vz, ks, shininess, acc, True)
        if split:
            for k in range(6):
                out_f[v, k] = min(max(acc[k], 0.0), 1.0)
                out_b[v, k] = min(max(acc[6 + k], 0.0), 1.0)
            continue
        bf = v if nb_f > 1 else 0
        bb = v if nb_b > 1 else 0
        for k in range(3):
            out_f[v, k] = min(max(acc[k] * base_f[bf, k] + acc[3 + k], 0.0), 1.0)
            out_b[v, k] = min(max(acc[6 + k] * base_b[bb, k] + acc[9 + k], 0.0), 1.0)
