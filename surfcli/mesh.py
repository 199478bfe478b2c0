"""The indexed triangle list that every source produces and the renderer eats.

A :class:`Mesh` holds world-space geometry as structure-of-arrays:

* ``vertices``  : (n, 3) float64, world space
* ``faces``     : (m, 3) int32, counter-clockwise seen from the outer side
* ``normals``   : (n, 3) float32 or None, unit vertex normals (outer side)
* ``colors``    : (n, 4) uint8 or None, per-vertex RGBA from a file
* ``back_colors``: (n, 4) uint8 or None, the inner side's (PLY files surfcli wrote)
* ``uv``        : (n, 2) float32 or None, texture coordinates, OBJ/OpenGL
  convention: (0, 0) is the image's bottom-left corner, v grows upwards
* ``materials`` : tuple of :class:`surfcli.texture.Material` (colour factor and
  texture), () when the source has none
* ``face_material``: (m,) int32 or None, each face's index into ``materials``
  (None exactly when there are no materials)
* ``grid``      : (rows, cols) or None; set when the vertices are a row-major
  sample grid (function graphs and parametric surfaces), which later passes
  such as the painter's fixed loop order and parameter lines use.

Normals follow the seed: the outward normal of a triangle P1 P2 P3 in positive
(counter-clockwise) order is n = (P2 - P1) x (P3 - P1) / |...|.  Vertex normals,
where a source has none, are the area-weighted average of those face normals
(the sum of the unnormalised cross products, then normalised); for mesh files,
:func:`crease_normals` averages over the corners welded by position and keeps
sharp edges sharp.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace

import numpy as np


class MeshError(ValueError):
    """A mesh that cannot be rendered (nothing left to draw, bad indices...)."""


@dataclass
class Mesh:
    vertices: np.ndarray                  # (n, 3) float64, world space
    faces: np.ndarray                     # (m, 3) int32
    normals: np.ndarray | None = None     # (n, 3) float32, unit, outer side
    colors: np.ndarray | None = None      # (n, 4) uint8
    uv: np.ndarray | None = None          # (n, 2) float32
    grid: tuple[int, int] | None = None   # (rows, cols) when vertices form a grid
    name: str = ""
    extras: dict = field(default_factory=dict)
    back_colors: np.ndarray | None = None  # (n, 4) uint8, the inner side's (a PLY file surfcli wrote)
    materials: tuple = ()                  # surfcli.texture.Material per material
    face_material: np.ndarray | None = None  # (m,) int32 index into materials, None without materials

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int32)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise MeshError(f"vertices must have shape (n, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise MeshError(f"faces must have shape (m, 3), got {self.faces.shape}")
        n = len(self.vertices)
        if self.normals is not None:
            self.normals = np.ascontiguousarray(self.normals, dtype=np.float32)
            if self.normals.shape != (n, 3):
                raise MeshError("normals must have one row per vertex")
        if self.colors is not None:
            self.colors = np.ascontiguousarray(self.colors, dtype=np.uint8)
            if self.colors.shape != (n, 4):
                raise MeshError("colors must have shape (n, 4) uint8")
        if self.back_colors is not None:
            self.back_colors = np.ascontiguousarray(self.back_colors, dtype=np.uint8)
            if self.back_colors.shape != (n, 4):
                raise MeshError("back_colors must have shape (n, 4) uint8")
        if self.uv is not None:
            self.uv = np.ascontiguousarray(self.uv, dtype=np.float32)
            if self.uv.shape != (n, 2):
                raise MeshError("uv must have shape (n, 2)")
        self.materials = tuple(self.materials)
        if self.materials:
            from .texture import Material
            if not all(isinstance(m, Material) for m in self.materials):
                raise MeshError("materials must be surfcli.texture.Material objects")
            if self.face_material is None:
                raise MeshError("face_material is needed with materials: one index per face")
        if self.face_material is not None:
            if not self.materials:
                raise MeshError("face_material without materials")
            index = np.asarray(self.face_material)
            if index.shape != (len(self.faces),) or (index.size and not np.issubdtype(index.dtype, np.integer)):
                raise MeshError(f"face_material must have shape (m,) = ({len(self.faces)},) of integers, "
                                f"got {index.dtype} {index.shape}")
            if index.size and (index.min() < 0 or index.max() >= len(self.materials)):
                raise MeshError(f"face_material must index materials (0..{len(self.materials) - 1})")
            self.face_material = np.ascontiguousarray(index, dtype=np.int32)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def bounds(self) -> np.ndarray:
        """(2, 3) float64: min and max corner of the vertices that faces use."""
        used = self.vertices[np.unique(self.faces)] if self.n_faces else self.vertices
        return np.stack([used.min(axis=0), used.max(axis=0)])

    def face_normals(self) -> np.ndarray:
        """(m, 3) float64 unit outward normals, the seed's formula.

        Degenerate faces get a zero normal.
        """
        return normalize_rows(self.face_cross())

    def face_cross(self) -> np.ndarray:
        """(m, 3) float64: (P2 - P1) x (P3 - P1), length = twice the area."""
        p1 = self.vertices[self.faces[:, 0]]
        p2 = self.vertices[self.faces[:, 1]]
        p3 = self.vertices[self.faces[:, 2]]
        return np.cross(p2 - p1, p3 - p1)

    def vertex_normals(self) -> np.ndarray:
        """(n, 3) float32 unit vertex normals: the file's, else averaged."""
        if self.normals is not None:
            return self.normals
        return averaged_vertex_normals(self.vertices, self.faces)

    def with_(self, **changes) -> "Mesh":
        return replace(self, **changes)


def normalize_rows(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; zero (or non-finite) rows become zero.

    Each row is divided by its largest component first, so lengths neither
    overflow nor underflow at extreme scales.
    """
    v = np.asarray(v, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        big = np.abs(v).max(axis=1) if len(v) else np.zeros(0)
        ok = (big > 0) & np.isfinite(big)
        w = np.zeros_like(v)
        w[ok] = v[ok] / big[ok, None]
        length = np.sqrt(np.einsum("ij,ij->i", w, w))
    out = np.zeros_like(v)
    out[ok] = w[ok] / length[ok, None]
    return out


def averaged_vertex_normals(vertices, faces) -> np.ndarray:
    """(n, 3) float32: sum of the adjacent faces' cross products, normalised.

    Weighting by the unnormalised cross product (P2 - P1) x (P3 - P1) is area
    weighting.  Vertices no face uses get a zero normal.
    """
    from .kernels import registry
    out = np.empty((len(vertices), 3), dtype=np.float32)
    registry.get()._vertex_normals(np.ascontiguousarray(vertices, dtype=np.float64),
                                   np.ascontiguousarray(faces, dtype=np.int32), out)
    return out


WELD_BITS = 26                 # positions closer than 2^-26 (1.5e-8) of the mesh's size are one position
SHARE_COS = 0.5                # coincident grid points share a normal where theirs are within 60 degrees


def weld_positions(vertices: np.ndarray) -> np.ndarray:
    """(n,) int64: for each vertex, the first vertex at the same position, up to a tolerance.

    Positions are rounded to a grid whose step is a power of two near 2^-26
    (about 1.5e-8) of the mesh's largest extent (and at least a few units in
    the last place of its largest coordinate), so copies of one point that
    float noise moved apart (0.0 against -2.4e-16 on the seam of a sampled
    sphere, the 20 copies of its pole) weld, as trimesh's merge tolerance
    does, while distinct vertices of any real mesh stay apart.  -0.0 and 0.0
    are one position; vertices with a NaN or infinite coordinate weld to
    nothing.  The rounding is a power-of-two scaling, exact at every scale.
    """
    from .kernels import registry
    kr = registry.get()
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    n = len(v)
    box = np.empty(7)
    count = kr._bounds(v, np.ones(n, dtype=np.uint8), box)          # over the finite rows
    every = count == n
    finite = None if every else np.isfinite(v).all(axis=1)
    if count:
        lo, hi = box[0:3], box[3:6]
        extent = float((0.5 * hi - 0.5 * lo).max()) * 2.0          # no overflow at 1e308
        biggest = float(np.maximum(np.abs(lo), np.abs(hi)).max())
        step = -1074                                                   # exponent of the grid step
        if extent > 0 and math.isfinite(extent):
            step = math.frexp(extent)[1] - WELD_BITS
        if biggest > 0:
            step = max(step, math.frexp(biggest)[1] - 50)              # a few ulps of the biggest coordinate
        q = v - (0.5 * lo + 0.5 * hi)
        np.ldexp(q, -step, out=q)                                      # exact: a power of two
        np.rint(q, out=q)
        if not every:
            q[~finite] = 0.0
        keys = q.astype(np.int64)
        del q
    else:
        keys = np.zeros((n, 3), dtype=np.int64)
    if not every:                                                      # unique keys: never welded
        bad = np.flatnonzero(~finite)
        keys[bad, 0] = np.iinfo(np.int64).min
        keys[bad, 1] = bad
        keys[bad, 2] = 0
    position = np.empty(n, dtype=np.int64)
    salt = int.from_bytes(os.urandom(8), "little", signed=True)
    kr._weld_positions(keys, salt, np.empty(1 << max(1, (2 * n - 1).bit_length()), dtype=np.int64), position)
    return position


def collapsed_faces(faces: np.ndarray, position: np.ndarray) -> np.ndarray:
    """(m,) bool: the faces with two corners at one welded position (no area at the weld's scale)."""
    cp = position[faces]
    return (cp[:, 0] == cp[:, 1]) | (cp[:, 1] == cp[:, 2]) | (cp[:, 0] == cp[:, 2])


def shared_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n, 3) float32 unit vertex normals in which coincident vertices share one where theirs agree.

    For sampled surfaces whose grid meets itself: the seam of a torus or a
    sphere, the copies of a pole.  Each vertex's own normal is the seed's
    area-weighted average over its faces; the vertices at one position
    (:func:`weld_positions`) share the average over all their faces when
    every own normal there is within 60 degrees of their mean.  Otherwise the
    position is split by the side its normals face (the two sheets that meet
    on the seam of a Moebius strip or a Klein bottle, whose normals point
    opposite ways), each side sharing where its normals agree; vertices that
    agree with nobody (the apex of a sharp cone) keep their own normal.
    Vertices with no area around them (a zero own normal) join the first side.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    own = averaged_vertex_normals(vertices, faces).astype(np.float64)
    n = len(vertices)
    position = weld_positions(vertices)
    size = np.bincount(position, minlength=n)
    shared = size[position] > 1
    if not shared.any():
        return own.astype(np.float32)
    members = np.flatnonzero(shared)
    label = np.arange(n)                                       # the vertex whose cluster each vertex joins
    zero = ~own[members].any(axis=1)

    def agreeing(idx, group):
        """For members idx in clusters group (ids < n): whether each cluster's members all agree."""
        mean = np.zeros((n, 3))
        for d in range(3):
            mean[:, d] = np.bincount(group, weights=own[idx, d], minlength=n)
        unit = normalize_rows(mean)
        ok = (np.einsum("ij,ij->i", own[idx], unit[group]) >= SHARE_COS) | ~own[idx].any(axis=1)
        return np.bincount(group, weights=~ok, minlength=n)[group] == 0

    group = position[members]
    whole = agreeing(members, group)
    label[members[whole]] = group[whole]
    rest, rest_group, rest_zero = members[~whole], group[~whole], zero[~whole]
    if len(rest):
        # the first vertex of each position with a normal is its reference: split by the side facing it
        first = np.full(n, n, dtype=np.int64)
        np.minimum.at(first, rest_group[~rest_zero], rest[~rest_zero])
        ref = first[rest_group]
        has_ref = ref < n
        side = np.zeros(len(rest), dtype=np.int64)
        side[has_ref] = (np.einsum("ij,ij->i", own[rest[has_ref]], own[ref[has_ref]]) < 0) & ~rest_zero[has_ref]
        # a cluster id per (position, side): the first vertex of that side
        key = rest_group * 2 + side
        rep = np.full(2 * n, n, dtype=np.int64)
        np.minimum.at(rep, key, rest)
        cluster = rep[key]
        ok = agreeing(rest, cluster)
        label[rest[ok]] = cluster[ok]
    normals = averaged_vertex_normals(vertices, label[faces].astype(np.int32))
    return normals[label]


DEFAULT_CREASE = 60.0          # degrees: smooth scans and faceted curves, sharp right angles (see crease_normals)


def crease_normals(vertices: np.ndarray, faces: np.ndarray, crease: float = DEFAULT_CREASE, weld: bool = True,
                   position: np.ndarray | None = None):
    """Smooth vertex normals that keep sharp edges sharp (for meshes without normals).

    Corners are welded by position, up to the tolerance of
    :func:`weld_positions` (so an STL file, whose triangles share no
    vertices, or an OBJ file split at its texture seams, shades smoothly
    across them, also where float noise moved a seam's copies apart), then
    split again at every sharp edge: an edge between two
    faces whose normals differ by more than ``crease`` degrees, an edge of
    more than two faces, or one the two faces traverse the same way (their
    windings disagree).  The corners around a position that are connected
    through smooth edges share one normal, the area-weighted average of
    their faces' (P2 - P1) x (P3 - P1); a vertex whose corners fall into
    several such fans is copied once per fan.  The default, 60 degrees, keeps
    scanned surfaces and curves faceted into six or more sides smooth and
    right-angled edges sharp (Blender's auto smooth and PyVista's
    split_sharp_edges use 30).

    vertices (n, 3) float64, faces (m, 3) int32 (valid faces).  weld: one
    output vertex per position and fan (for meshes without per-vertex
    attributes); otherwise one per input vertex and fan, so that vertices
    which differ in colour or texture coordinates stay apart.  Returns
    (source (k,) int64 -- the input vertex each output vertex copies, so
    per-vertex attributes follow as attr[source] --, faces (m, 3) int32 into
    the k output vertices, normals (k, 3) float32 unit).  Output vertices
    are numbered by position (in the order of each position's first input
    vertex; with weld=False by input vertex), then by fan.  position, if
    given, is :func:`weld_positions` of the vertices (computed otherwise).
    """
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    m = len(faces)
    if m == 0:
        return (np.arange(len(vertices)), faces, np.zeros((len(vertices), 3), dtype=np.float32))
    from .kernels import registry
    kr = registry.get()
    rows = np.ascontiguousarray(np.asarray(vertices, dtype=np.float64) + 0.0)
    n = len(rows)
    # one id per position, equal up to the weld tolerance: the first vertex there
    if position is None:
        position = weld_positions(rows)
    corner_pos = np.ascontiguousarray(position[faces].reshape(-1))     # (3m,) corner c = 3 f + k
    # the edges by position that exactly two faces share, wound alike (traversed
    # both ways): corner c starts edge c, which ends at its face's next corner
    nxt = np.arange(3 * m).reshape(m, 3)[:, [1, 2, 0]].reshape(-1)
    a, b = corner_pos, corner_pos[nxt]
    edge = np.minimum(a, b) * n + np.maximum(a, b)                     # one number per undirected edge
    # a face with two corners welded into one position (a sliver at a pole of
    # float noise) has no area at the weld's scale: its edges join no fan
    # (they would make the edges they lie on look non-manifold); see
    # collapsed_faces, with which loaders drop such faces first
    collapsed = collapsed_faces(faces, position)
    if collapsed.any():
        edge[np.repeat(collapsed, 3)] = -1 - np.flatnonzero(np.repeat(collapsed, 3))    # unique: no pairs
    order = np.argsort(edge)                                           # (which of a pair comes first: either)
    edge_sorted = edge[order]
    first = np.flatnonzero(np.r_[True, edge_sorted[1:] != edge_sorted[:-1]])
    pairs = first[np.diff(np.r_[first, 3 * m]) == 2]
    e1, e2 = order[pairs], order[pairs + 1]
    alike = a[e1] == b[e2]
    e1, e2 = np.ascontiguousarray(e1[alike]), np.ascontiguousarray(e2[alike])
    # the fans (a kernel), after one power-of-two scaling of the mesh into
    # [-1, 1] (exact), so the cross products can neither overflow nor, for
    # faces of the mesh's own size, underflow
    magnitude = np.abs(rows)
    big = float(magnitude.max(initial=0.0, where=np.isfinite(magnitude)))
    if math.isfinite(big) and big > 0:
        rows *= math.ldexp(1.0, -math.frexp(big)[1])                  # our own copy; welding is done
    label = np.empty(3 * m, dtype=np.int64)
    fan_sum = np.empty((3 * m, 3), dtype=np.float64)
    corner_out = np.empty(3 * m, dtype=np.int64)
    source = np.empty(3 * m, dtype=np.int64)
    k = kr._crease_fans(rows, faces, corner_pos, math.cos(math.radians(crease)) - 1e-12, e1, e2, bool(weld),
                        np.empty(n + 1, dtype=np.int64), np.empty(3 * m, dtype=np.int64), label, fan_sum,
                        corner_out, source)
    if weld:
        return (source[:k].copy(), corner_out.reshape(m, 3).astype(np.int32),
                normalize_rows(fan_sum[:k]).astype(np.float32))
    # one output vertex per (input vertex, fan), sorted by both
    corner_vertex = faces.reshape(-1).astype(np.int64)
    _, first, new_index = np.unique(corner_vertex * (3 * m) + label, return_index=True, return_inverse=True)
    return (corner_vertex[first], new_index.reshape(m, 3).astype(np.int32),
            normalize_rows(fan_sum[label[first]]).astype(np.float32))


def valid_face_mask(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """(m,) bool: the faces with finite corners, three distinct indices and nonzero area;
    None when every face is (the common case, no mask to apply).  Indices must be in range."""
    from .kernels import registry
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    if len(faces) == 0:
        return None
    keep = np.empty(len(faces), dtype=np.uint8)
    kept = registry.get()._valid_faces(np.ascontiguousarray(vertices, dtype=np.float64), faces, keep)
    return None if kept == len(faces) else keep.view(bool)


def drop_bad_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(k, 3) int32: the faces with finite corners, three distinct indices and nonzero area.

    Indices must already be in range.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    keep = valid_face_mask(vertices, faces)
    return faces if keep is None else np.ascontiguousarray(faces[keep])


def grid_faces(rows: int, cols: int, flip: bool = False) -> np.ndarray:
    """(2 (rows-1) (cols-1), 3) int32 faces of a row-major vertex grid.

    Vertex (r, c) has index r * cols + c; r follows the second parameter
    (y or v), c the first (x or u).  Each cell (r, c)-(r, c+1)-(r+1, c+1)-(r+1, c)
    is split along the same diagonal into two triangles, both counter-clockwise
    when the first parameter runs along +x and the second along +y, so the outer
    side is the side of x_u x x_v (for a graph: +z).  flip reverses the winding
    (for a parameter range that runs backwards).
    """
    from .kernels import registry
    out = np.empty((2 * max(rows - 1, 0) * max(cols - 1, 0), 3), dtype=np.int32)
    registry.get()._grid_faces(int(rows), int(cols), bool(flip), out)
    return out
