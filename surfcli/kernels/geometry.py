"""Geometry kernels: the seed's face normals and their per-vertex averages."""

from __future__ import annotations

import math

from . import kernel


@kernel
def _vertex_normals(vertices, faces, out):
    """out (n,3) f4 = normalised sum over adjacent faces of (P2-P1) x (P3-P1).

    vertices (n,3) f8, faces (m,3) i4.  Summing the unnormalised cross
    products weights each face by its area.  Vertices with a zero sum (unused,
    or only degenerate faces) get a zero normal.
    """
    n = vertices.shape[0]
    acc = out.astype(vertices.dtype)
    acc[:] = 0.0
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ux = vertices[b, 0] - vertices[a, 0]
        uy = vertices[b, 1] - vertices[a, 1]
        uz = vertices[b, 2] - vertices[a, 2]
        wx = vertices[c, 0] - vertices[a, 0]
        wy = vertices[c, 1] - vertices[a, 1]
        wz = vertices[c, 2] - vertices[a, 2]
        nx = uy * wz - uz * wy
        ny = uz * wx - ux * wz
        nz = ux * wy - uy * wx
        if not (math.isfinite(nx) and math.isfinite(ny) and math.isfinite(nz)):
            continue
        for v in (a, b, c):
            acc[v, 0] += nx
            acc[v, 1] += ny
            acc[v, 2] += nz
    for v in range(n):
        x = acc[v, 0]
        y = acc[v, 1]
        z = acc[v, 2]
        length = math.sqrt(x * x + y * y + z * z)
        if length > 0.0 and math.isfinite(length):
            out[v, 0] = x / length
            out[v, 1] = y / length
            out[v, 2] = z / length
        else:
            out[v, 0] = 0.0
            out[v, 1] = 0.0
            out[v, 2] = 0.0
