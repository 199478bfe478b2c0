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


class PythonFunction:
    """A Python callable standing in for an expression: f(x, y) for a graph, f(u, v) for a surface.

    It is called with float64 numpy arrays of the whole grid's shape (as
    matplotlib users call a function on ``np.meshgrid`` arrays), so it must
    be vectorised (``np.sin``, not ``math.sin``); a scalar result is spread
    over the grid.  Like an expression, it may return NaN or inf where it is
    undefined, which leaves holes; numpy's warnings about that are silenced.
    """

    peak_arrays = 8        # unknown: budgeted like an expression of moderate size

    def __init__(self, fn, variables: tuple[str, ...]):
        if not callable(fn):
            raise TypeError(f"expected a callable, got {type(fn).__name__}")
        self.fn = fn
        self.variables = tuple(variables)
        self.names = frozenset(self.variables)
        name = getattr(fn, "__name__", None) or type(fn).__name__
        self.text = f"{name}({', '.join(self.variables)})"

    def __repr__(self) -> str:
        return f"PythonFunction({self.text})"

    def __call__(self, **arrays) -> np.ndarray:
        args = [np.asarray(arrays[v], dtype=np.float64) for v in self.variables]
        shape = np.broadcast_shapes(*(a.shape for a in args))
        args = [np.array(np.broadcast_to(a, shape)) for a in args]       # writable, full-size, like meshgrid's
        try:
            with np.errstate(all="ignore"):
                result = self.fn(*args)
            values = np.asarray(result)
            if np.iscomplexobj(values):
                raise TypeError(f"it returned complex values ({values.dtype})")
            values = values.astype(np.float64, copy=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{self.text} failed on the grid's numpy arrays ({type(exc).__name__}: {exc}); it "
                             "must take arrays and return numbers of the same shape (use np.sin, not math.sin)"
                             ) from exc
        if values.shape != shape:
            try:
                values = np.broadcast_to(values, shape)
            except ValueError:
                raise ValueError(f"{self.text} returned an array of shape {values.shape} for a grid of shape "
                                 f"{shape}") from None
        return np.array(values, dtype=np.float64, order="C")


def as_function(expr, variables: tuple[str, ...]):
    """An Expression (compiled from text) or a PythonFunction (from a callable) of the variables."""
    if isinstance(expr, (Expression, PythonFunction)):
        return expr
    if isinstance(expr, str):
        return compile_expression(expr, variables)
    if callable(expr):
        return PythonFunction(expr, variables)
    raise TypeError(f"an expression must be text such as 'sin({variables[0]})' or a Python function "
                    f"f({', '.join(variables)}), got {type(expr).__name__}")


def _reversed(rng) -> bool:
    return float(rng[1]) < float(rng[0])


def _axis(rng, count):
    a, b = float(rng[0]), float(rng[1])
    return np.linspace(a, b, int(count))


def grid_uv(rows: int, cols: int) -> np.ndarray:
    """(rows * cols, 2) float32 texture coordinates of a row-major sample grid.

    Vertex (r, c), at the c-th sample of the first range (a, b) and the r-th
    of the second (c, d), gets s = (x_c - a) / (b - a) = c / (cols - 1) and
    t = (y_r - c) / (d - c) = r / (rows - 1), computed from the indices so
    that they are exact: the image's left edge lies at the first range's
    start, its bottom at the second's (also when a range runs backwards:
    then the image runs backwards too).
    """
    s = np.arange(cols) / max(cols - 1, 1)
    t = np.arange(rows) / max(rows - 1, 1)
    uv = np.empty((rows, cols, 2), dtype=np.float32)
    uv[:, :, 0] = s[None, :]
    uv[:, :, 1] = t[:, None]
    return uv.reshape(-1, 2)


def _finish(vertices, rows, cols, name, flip, weld=False) -> Mesh:
    # flip when exactly one parameter runs backwards: x_u x x_v (or +z) stays outside
    faces = drop_bad_faces(vertices, grid_faces(rows, cols, flip))
    if len(faces) == 0:
        raise MeshError("nothing to draw: the expression is undefined (NaN or inf) everywhere on the grid")
    if weld:
        normals = shared_normals(vertices, faces)
    else:
        normals = averaged_vertex_normals(vertices, faces)
    # every grid vertex is kept (holes drop faces only), so the grid's texture coordinates stay aligned
    return Mesh(vertices, faces, normals=normals, uv=grid_uv(rows, cols), grid=(rows, cols), name=name)


def graph(expr: str | Expression, x=DEFAULT_RANGE, y=DEFAULT_RANGE, grid=DEFAULT_GRID) -> Mesh:
    """The graph of z = expr(x, y) sampled on grid = (nx, ny) points.

    Vertex (row r, column c) is (x_c, y_r, f(x_c, y_r)); its texture
    coordinates are s = (x_c - a) / (b - a), t = (y_r - c) / (d - c) for
    x = (a, b), y = (c, d) (:func:`grid_uv`).
    """
    f = as_function(expr, ("x", "y"))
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

    Vertex (row r, column c) is at (u_c, v_r), with texture coordinates
    s = (u_c - u0) / (u1 - u0), t = (v_r - v0) / (v1 - v0) (:func:`grid_uv`).
    Coincident grid points (the
    seam of a closed surface, a pole) share one averaged normal where their
    normals agree (:func:`surfcli.mesh.shared_normals`); the two sheets on the
    seam of a non-orientable surface (a Moebius strip) keep their own.
    """
    fns = [as_function(e, ("u", "v")) for e in (xe, ye, ze)]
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
    f = as_function(expr, ("x", "y"))
    return _lines(lambda s, t: (s, t, f(x=s, y=t)), x, y, lines, grid)


def parametric_lines(xe, ye, ze, u, v, lines, grid):
    """The v-lines at M values u_k and the u-lines at N values v_j of (u, v) -> (xe, ye, ze)."""
    fns = [as_function(e, ("u", "v")) for e in (xe, ye, ze)]
    return _lines(lambda s, t: tuple(fn(u=s, v=t) for fn in fns), u, v, lines, grid)
