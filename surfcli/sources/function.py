"""Function graphs z = f(x, y) and parametric surfaces (u, v) -> (x, y, z) as meshes.

Both sample their expressions on a regular grid (vectorised numpy, float64)
and split every grid cell into two triangles with the winding of
:func:`surfcli.mesh.grid_faces`, so the outer side of a graph faces +z and
that of a parametric surface is the side of x_u x x_v.  Grid points where an
expression is undefined (NaN or inf) leave holes: the triangles that touch
them are dropped, as gnuplot does with undefined values.
"""

from __future__ import annotations

import numpy as np

from ..mesh import Mesh, MeshError, averaged_vertex_normals, drop_bad_faces, grid_faces, shared_normals
from .expression import Expression, compile_expression

DEFAULT_RANGE = (-5.0, 5.0)
DEFAULT_GRID = (150, 150)


def _reversed(rng) -> bool:
    return float(rng[1]) < float(rng[0])


def _axis(rng, count):
    a, b = float(rng[0]), float(rng[1])
    return np.linspace(a, b, int(count))


def _finish(vertices, rows, cols, name, flip, weld=False) -> Mesh:
    # flip when exactly one parameter runs backwards: x_u x x_v (or +z) stays outside
    faces = drop_bad_faces(vertices, grid_faces(rows, cols, flip))
    if len(faces) == 0:
        raise MeshError("nothing to draw: the expression is undefined (NaN or inf) everywhere on the grid")
    if weld:
        normals = shared_normals(vertices, faces)
    else:
        normals = averaged_vertex_normals(vertices, faces)
    return Mesh(vertices, faces, normals=normals, grid=(rows, cols), name=name)


def graph(expr: str | Expression, x=DEFAULT_RANGE, y=DEFAULT_RANGE, grid=DEFAULT_GRID) -> Mesh:
    """The graph of z = expr(x, y) sampled on grid = (nx, ny) points.

    Vertex (row r, column c) is (x_c, y_r, f(x_c, y_r)).
    """
    f = expr if isinstance(expr, Expression) else compile_expression(expr, ("x", "y"))
    nx, ny = grid
    xs = _axis(x, nx)
    ys = _axis(y, ny)
    # evaluated on a broadcast grid: terms in x alone (or y alone) cost one
    # row (column), and no full coordinate grids are made
    Z = f(x=xs[None, :], y=ys[:, None])
    vertices = np.empty((nx * ny, 3))
    grid3 = vertices.reshape(ny, nx, 3)
    grid3[:, :, 0] = xs[None, :]
    grid3[:, :, 1] = ys[:, None]
    grid3[:, :, 2] = Z
    mesh = _finish(vertices, ny, nx, f"z = {f.text}", _reversed(x) != _reversed(y))
    mesh.extras["graph"] = True        # a height field: the painter's fixed loop order applies
    return mesh


def parametric(xe: str | Expression, ye: str | Expression, ze: str | Expression,
               u=(0.0, 1.0), v=(0.0, 1.0), grid=DEFAULT_GRID) -> Mesh:
    """The surface (u, v) -> (xe, ye, ze) sampled on grid = (nu, nv) points.

    Vertex (row r, column c) is at (u_c, v_r).  Coincident grid points (the
    seam of a closed surface, a pole) share one averaged normal where their
    normals agree (:func:`surfcli.mesh.shared_normals`); the two sheets on the
    seam of a non-orientable surface (a Moebius strip) keep their own.
    """
    fns = [e if isinstance(e, Expression) else compile_expression(e, ("u", "v")) for e in (xe, ye, ze)]
    nu, nv = grid
    us = _axis(u, nu)
    vs = _axis(v, nv)
    vertices = np.empty((nu * nv, 3))
    grid3 = vertices.reshape(nv, nu, 3)
    for axis, fn in enumerate(fns):
        grid3[:, :, axis] = fn(u=us[None, :], v=vs[:, None])
    bad = ~np.isfinite(vertices).all(axis=1)
    vertices[bad] = np.nan
    return _finish(vertices, nv, nu, "({}, {}, {})".format(*(fn.text for fn in fns)),
                   _reversed(u) != _reversed(v), weld=True)


def line_samples(grid_count: int) -> int:
    """Points along one parameter line: twice as fine as the grid (every grid point is one), at least 65."""
    return max(2 * int(grid_count) - 1, 65)


def _lines(evaluate, a, b, lines, grid):
    """Parameter lines of (s, t) -> points: M lines s = s_k (curves in t), N lines t = t_j (curves in s).

    evaluate(s, t) takes broadcastable arrays and returns three arrays.
    Returns (points (k, 3) float64, segments (e, 2) int32); points where the
    surface is undefined are NaN, and the segments touching them are left out.
    """
    m, n = int(lines[0]), int(lines[1])
    ns, nt = line_samples(grid[0]), line_samples(grid[1])
    parts = []
    if m:
        s_k = _axis(a, m)[:, None] if m > 1 else np.array([[0.5 * (a[0] + a[1])]])
        parts.append((s_k, _axis(b, nt)[None, :]))                # (m, nt): t runs along each line
    if n:
        t_j = _axis(b, n)[:, None] if n > 1 else np.array([[0.5 * (b[0] + b[1])]])
        parts.append((_axis(a, ns)[None, :], t_j))                # (n, ns): s runs along each line
    points, segments = [], []
    offset = 0
    for s_arr, t_arr in parts:
        shape = np.broadcast_shapes(s_arr.shape, t_arr.shape)
        xyz = [np.broadcast_to(np.asarray(c, dtype=np.float64), shape) for c in evaluate(s_arr, t_arr)]
        p = np.stack(xyz, axis=-1).reshape(-1, 3)
        k, length = shape
        idx = offset + np.arange(k * length).reshape(k, length)
        seg = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], axis=1)
        points.append(p)
        segments.append(seg)
        offset += len(p)
    points = np.concatenate(points)
    points[~np.isfinite(points).all(axis=1)] = np.nan
    segments = np.concatenate(segments)
    ok = np.isfinite(points[segments[:, 0]]).all(axis=1) & np.isfinite(points[segments[:, 1]]).all(axis=1)
    return points, np.ascontiguousarray(segments[ok], dtype=np.int32)


def graph_lines(expr, x, y, lines, grid):
    """The graph's parameter lines: M curves y -> (x_k, y, f(x_k, y)), N curves x -> (x, y_j, f(x, y_j))."""
    f = expr if isinstance(expr, Expression) else compile_expression(expr, ("x", "y"))
    return _lines(lambda s, t: (s, t, f(x=s, y=t)), x, y, lines, grid)


def parametric_lines(xe, ye, ze, u, v, lines, grid):
    """The v-lines at M values u_k and the u-lines at N values v_j of (u, v) -> (xe, ye, ze)."""
    fns = [e if isinstance(e, Expression) else compile_expression(e, ("u", "v")) for e in (xe, ye, ze)]
    return _lines(lambda s, t: tuple(fn(u=s, v=t) for fn in fns), u, v, lines, grid)
