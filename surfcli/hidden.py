"""Hidden-surface methods without a depth buffer: the order in which triangles are drawn.

``--hidden painter`` draws with the depth test off, so the last triangle drawn
at a sample wins; the rasterizer keeps submission order inside every screen
tile, so drawing the faces in the order returned here is the painter's
algorithm.  ``--hidden none`` draws in input order (no hiding at all).

* :func:`centroid_order` -- the seed's painter's algorithm: faces sorted back
  to front by the eye-space depth (-z_eye) of their centroids, computed from
  the camera for every render.
* :func:`graph_order` -- the seed's fixed loop order for a function graph
  z = f(x, y), which needs no sort.  The loop directions come from the eye:
  along each axis the cells farther from the eye (in that coordinate) are
  drawn first, rows in the outer loop and columns in the inner loop, and in
  each cell the triangle on the far side of the cell's diagonal first.  For a
  graph this is exact from every view: if a point P hides a point Q, Q lies on
  the ray from the eye E through P beyond P, Q = E + t (P - E) with t > 1, so
  Q is at least as far from E as P in x and in y (on the same side), and Q's
  cell (or triangle) is drawn before P's.  With an orthographic camera the eye
  is at infinity and "farther" is measured along the view direction.

Both return a permutation of the face indices (int64), back to front.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera

HIDDEN = ("zbuffer", "painter", "none")


def centroid_order(vertices: np.ndarray, faces: np.ndarray, camera: Camera) -> np.ndarray:
    """Face indices sorted back to front by the eye-space depth of the centroids (stable)."""
    v = camera.view
    # eye-space depth is linear: the centroid's depth is the mean of the corners' depths
    d = -(vertices @ v[2, :3] + v[2, 3])
    depth = d[faces[:, 0]] + d[faces[:, 1]] + d[faces[:, 2]]
    depth = np.where(np.isfinite(depth), depth, np.inf)
    return np.argsort(-depth, kind="stable")


def _viewpoint(camera: Camera):
    """(eye (3,), None) for a perspective camera, (None, direction into the scene (3,)) for a parallel one.

    The centre of projection is the point that clip x, y and w all map to 0,
    i.e. the null vector of rows 0, 1 and 3 of projection @ view.
    """
    m = (camera.projection @ camera.view)[[0, 1, 3]]
    c = np.linalg.svd(m)[2][-1]
    if abs(c[3]) > 1e-12 * np.abs(c[:3]).max():
        return c[:3] / c[3], None
    return None, -camera.view[2, :3]      # world direction of -z_eye: away from the viewer


def _farness(coords: np.ndarray, eye, direction, axis: int) -> np.ndarray:
    """How far each cell interval [coords[k], coords[k+1]] is from the eye along one axis."""
    a = coords[:-1]
    b = coords[1:]
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    if eye is not None:
        e = eye[axis]
        return np.maximum(np.maximum(lo - e, e - hi), 0.0)
    return direction[axis] * (0.5 * a + 0.5 * b)


def graph_order(vertices: np.ndarray, faces: np.ndarray, grid, camera: Camera) -> np.ndarray:
    """The fixed loop order for faces of a graph on a row-major grid (see the module docstring).

    vertices (rows * cols, 3) with x along columns and y along rows; faces are
    the grid's two triangles per cell (a subset, where holes dropped some).
    """
    rows, cols = int(grid[0]), int(grid[1])
    xs = vertices[:cols, 0]
    ys = vertices[::cols, 1][:rows]
    eye, direction = _viewpoint(camera)
    # rank of each row and column in the loops: farthest first (stable: ties keep index order)
    row_rank = np.empty(rows - 1, dtype=np.int64)
    row_rank[np.argsort(-_farness(ys, eye, direction, 1), kind="stable")] = np.arange(rows - 1)
    col_rank = np.empty(cols - 1, dtype=np.int64)
    col_rank[np.argsort(-_farness(xs, eye, direction, 0), kind="stable")] = np.arange(cols - 1)

    f = faces.astype(np.int64)
    a = f.min(axis=1)                      # the cell's corner (r, c): both triangles contain it
    r = a // cols
    c = a % cols
    # triangle 0 of a cell holds corner (r, c+1), triangle 1 corner (r+1, c)
    second = (f == (a + cols)[:, None]).any(axis=1)
    # which side of the diagonal (r, c)-(r+1, c+1) the eye is on, against the side of (r, c+1)
    ax, ay = xs[c], ys[r]
    ex_, ey_ = xs[c + 1] - ax, ys[r + 1] - ay           # the diagonal
    bx, by = xs[c + 1] - ax, 0.0                        # corner (r, c+1), from (r, c)
    side_b = ex_ * by - ey_ * bx
    if eye is not None:
        side_eye = ex_ * (eye[1] - ay) - ey_ * (eye[0] - ax)
    else:
        side_eye = ex_ * (-direction[1]) - ey_ * (-direction[0])
    # the triangle on the side away from the eye goes first
    zero_first = side_eye * side_b <= 0
    within = np.where(second, zero_first, ~zero_first).astype(np.int64)
    key = (row_rank[r] * (cols - 1) + col_rank[c]) * 2 + within
    # a fixed loop, not a sort: every cell's triangles have their own slot
    slots = np.full(2 * (rows - 1) * (cols - 1), -1, dtype=np.int64)
    slots[key] = np.arange(len(f))
    return slots[slots >= 0]


def draw_order(mesh, camera: Camera, hidden: str) -> np.ndarray | None:
    """The face order for a hidden-surface method: None for input order (zbuffer, none)."""
    if hidden != "painter":
        return None
    if mesh.grid is not None and mesh.extras.get("graph"):
        return graph_order(mesh.vertices, mesh.faces, mesh.grid, camera)
    return centroid_order(mesh.vertices, mesh.faces, camera)
