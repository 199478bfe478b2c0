"""The z range of a plot: exact clipping of meshes and lines at z planes, and the default z framing.

This module owns ``--zrange`` geometry: :func:`clip_z` keeps the part of a
mesh between two horizontal planes, cutting triangles exactly where they
cross a plane; :func:`clip_segments_z` does the same for line segments (the
parameter lines); :func:`bulk_range` picks the default z range of a graph
whose values have spikes (poles), which framing everything would flatten.

Clipping.  Each triangle is clipped against z <= hi and z >= lo (Sutherland-
Hodgman), giving a convex polygon of up to 5 corners, fanned into triangles
from its first corner in the triangle's own order, so the winding (the outer
side) is kept.  A corner exactly on a plane is inside.  A new vertex is made
where an edge crosses a plane strictly (one end on each side), once per
(edge, plane) with the edge taken from its smaller vertex index, so the two
triangles of an edge share it: there is no gap along the cut, and its z is
exactly the plane's.  Its other attributes are interpolated along the edge:
x, y, normals (renormalised), texture coordinates, colours (rounded),
``extras["color_values"]``.  Every input vertex is kept, at its index (also
the ones no face uses any more), and new vertices are appended after them.

Default framing (:func:`bulk_range`), in words:

    The bulk of the surface is the middle 90% of its z values: from the 5th
    percentile P5 to the 95th P95; call its height H = P95 - P5.  Values more
    than 2 H above P95 are far out.  When there are any, the top is a *spike*
    if the climb from P95 to the highest value is sparse: at least 40% of it
    is one stretch of heights at which no grid value lies.  A peak that the
    grid resolves climbs through all heights, however narrow and tall it is
    (exp(-20 (x^2 + y^2)) is drawn whole); next to a pole the values jump
    from the bulk to a few huge ones.  Then the default z range ends at
    P95 + 2 H, showing every value that is not far out.  The same holds
    downwards (below P5 - 2 H).  A side without a spike is never cut, and
    nothing is cut when the bulk is flat (H = 0, or below a millionth of the
    whole z extent) or there are fewer than 10 values.

A message for the user could read: "z values up to 2.8e+03 lie far above
the bulk of the surface (90% of z lies in 0.17:3.8); showing z in
0.125:11.1 -- set --zrange to choose".
"""

from __future__ import annotations

import math

import numpy as np

from .mesh import Mesh, normalize_rows

BULK_PERCENTILES = (5.0, 95.0)   # the bulk: the middle 90% of the values
FAR = 2.0                        # far out: more than FAR bulk heights beyond the bulk
GAP = 0.4                        # a spike: one empty stretch of at least GAP of the climb from P95
FLAT = 1e-6                      # a bulk lower than this fraction of the whole z extent is flat
MIN_VALUES = 10


def _check_bounds(lo, hi):
    lo = None if lo is None else float(lo)
    hi = None if hi is None else float(hi)
    for name, v in (("lo", lo), ("hi", hi)):
        if v is not None and math.isnan(v):
            raise ValueError(f"the z range's {name} bound is NaN")
    if lo is not None and hi is not None and lo > hi:
        raise ValueError(f"the z range is empty: {lo:g} > {hi:g}")
    return lo, hi


def _crossing_keys(a, b, plane, n):
    """(k,) int64 keys of the crossings of edges (a, b), a < b, with planes (0 = lo, 1 = hi)."""
    return (a * n + b) * 2 + plane


def clip_z(mesh: Mesh, lo: float | None, hi: float | None) -> Mesh:
    """The part of ``mesh`` with lo <= z <= hi (None: no bound on that side).

    Triangles are cut exactly at the planes (see the module docstring); faces
    keep their order, a cut face being replaced in place by the 0 to 3
    triangles of its clipped polygon.  Faces with a non-finite coordinate at
    a corner are kept as they are (the renderer's usual handling drops
    them).  Every input vertex is kept at its index and the new ones are
    appended; ``grid`` becomes None when new vertices were made (the faces
    no longer index a grid), and stays when faces were only dropped.
    ``face_material`` follows the faces, ``extras["lines"]`` is cut with
    :func:`clip_segments_z`, ``extras["color_values"]`` interpolated, other
    extras are copied.  When nothing is cut or dropped (faces nor lines),
    ``mesh`` itself is returned.  With no triangle left the result has zero
    faces.  lo == hi keeps only faces lying in that plane.
    """
    lo, hi = _check_bounds(lo, hi)
    if lo is None and hi is None:
        return mesh
    V = mesh.vertices
    F = mesh.faces.astype(np.int64)
    n = len(V)
    lines = mesh.extras.get("lines")
    new_lines = None
    if lines is not None:
        lp, ls = lines
        cut_p, cut_s = clip_segments_z(lp, ls, lo, hi)
        if cut_p is not lp or cut_s is not ls:
            new_lines = (cut_p, cut_s)
    z = V[:, 2]
    zf = z[F]                                                           # (m, 3)
    finite = np.isfinite(V).all(axis=1)[F].all(axis=1)
    up = np.full(zf.shape, False) if hi is None else zf > hi
    down = np.full(zf.shape, False) if lo is None else zf < lo
    inside = ~(up | down)
    keep = ~finite | inside.all(axis=1)
    drop = finite & (up.all(axis=1) | down.all(axis=1))
    cut = ~keep & ~drop
    if lo is not None and hi is not None and lo == hi:
        drop |= cut                                                     # a plane: the cut parts have no area
        cut[:] = False
    if not cut.any() and not drop.any():
        if new_lines is None:
            return mesh
        extras = dict(mesh.extras)
        extras["lines"] = new_lines
        return mesh.with_(extras=extras)

    ci = np.flatnonzero(cut)
    c = len(ci)
    cf = F[ci]                                                          # (c, 3) corners
    cz = zf[ci]
    cin = inside[ci]
    # the polygon: for each edge j (corner j -> j + 1): [corner j if inside, its crossings in order]
    slots = np.full((c, 9), -1, dtype=np.int64)                         # >= 0 vertex, < -1: -(2 + crossing)
    valid = np.zeros((c, 9), dtype=bool)
    cross_a, cross_b, cross_plane = [], [], []
    cross_slot = []
    for j in range(3):                                                  # three edges, not a loop per face
        k = (j + 1) % 3
        p, q = cf[:, j], cf[:, k]
        zp, zq = cz[:, j], cz[:, k]
        slots[:, 3 * j] = p
        valid[:, 3 * j] = cin[:, j]
        descending = zp > zq
        a, b = np.minimum(p, q), np.maximum(p, q)
        for plane, value in ((1, hi), (0, lo)):
            if value is None:
                continue
            strict = ((zp > value) & (zq < value)) | ((zp < value) & (zq > value))
            # along p -> q: descending meets hi first, ascending lo first
            first = descending if plane == 1 else ~descending
            col = 3 * j + np.where(first, 1, 2)
            rows = np.flatnonzero(strict)
            cross_a.append(a[rows])
            cross_b.append(b[rows])
            cross_plane.append(np.full(len(rows), plane, dtype=np.int64))
            cross_slot.append((rows, col[rows]))
    ca = np.concatenate(cross_a)
    cb = np.concatenate(cross_b)
    cp = np.concatenate(cross_plane)
    keys = _crossing_keys(ca, cb, cp, n)
    ukeys, first_of, which = np.unique(keys, return_index=True, return_inverse=True)
    which = which.reshape(-1)
    offset = 0
    for rows, cols in cross_slot:
        slots[rows, cols] = n + which[offset:offset + len(rows)]
        valid[rows, cols] = True
        offset += len(rows)
    # compact each polygon's corners to the front, in order
    order = np.argsort(~valid, axis=1, kind="stable")[:, :5]
    count = valid.sum(axis=1)
    poly = np.take_along_axis(slots, order, axis=1)                     # (c, 5)
    tri_per = np.clip(count - 2, 0, 3)

    # the new vertices
    na, nb, nplane = ca[first_of], cb[first_of], cp[first_of]
    plane_z = np.where(nplane == 1, hi if hi is not None else 0.0, lo if lo is not None else 0.0)
    za, zb = z[na], z[nb]
    t = (plane_z - za) / (zb - za)
    t = np.clip(t, 0.0, 1.0)
    tc = t[:, None]
    new_v = V[na] + tc * (V[nb] - V[na])
    new_v[:, 2] = plane_z

    # faces: kept ones in place, cut ones replaced by their fans
    per_face = np.where(keep, 1, 0)
    per_face[ci] = tri_per
    total = int(per_face.sum())
    out = np.empty((total, 3), dtype=np.int64)
    start = np.cumsum(per_face) - per_face
    kept_faces = np.flatnonzero(keep)
    out[start[kept_faces]] = F[kept_faces]
    for fan in range(3):                                                # triangle (0, fan + 1, fan + 2)
        has = tri_per > fan
        rows = ci[has]
        out[start[rows] + fan] = poly[has][:, [0, fan + 1, fan + 2]]
    source_face = np.repeat(np.arange(len(F)), per_face)

    changes = {"vertices": np.concatenate([V, new_v]), "faces": out.astype(np.int32)}
    if mesh.normals is not None:
        nrm = mesh.normals.astype(np.float64)
        mix = nrm[na] + tc * (nrm[nb] - nrm[na])
        unit = normalize_rows(mix)
        fallback = ~unit.any(axis=1)                                    # opposite normals: the nearer end's
        if fallback.any():
            near = np.where(t < 0.5, na, nb)
            unit[fallback] = nrm[near[fallback]]
        changes["normals"] = np.concatenate([mesh.normals, unit.astype(np.float32)])
    if mesh.uv is not None:
        uv = mesh.uv.astype(np.float64)
        changes["uv"] = np.concatenate([mesh.uv, (uv[na] + tc * (uv[nb] - uv[na])).astype(np.float32)])
    for name in ("colors", "back_colors"):
        arr = getattr(mesh, name)
        if arr is not None:
            col = arr.astype(np.float64)
            mixed = np.clip(np.rint(col[na] + tc * (col[nb] - col[na])), 0, 255).astype(np.uint8)
            changes[name] = np.concatenate([arr, mixed])
    if mesh.face_material is not None:
        changes["face_material"] = mesh.face_material[source_face]
    extras = dict(mesh.extras)
    values = extras.get("color_values")
    if values is not None:
        vals = np.asarray(values, dtype=np.float64).reshape(n)
        extras["color_values"] = np.concatenate([vals, vals[na] + t * (vals[nb] - vals[na])])
    if new_lines is not None:
        extras["lines"] = new_lines
    changes["extras"] = extras
    if len(new_v):
        changes["grid"] = None
    return mesh.with_(**changes)


def clip_segments_z(points, segments, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Line segments cut at the planes z = lo and z = hi: the parts with lo <= z <= hi.

    points (k, 3) float64, segments (s, 2) int32 indices into points; lo, hi
    floats or None (no bound).  Returns (points (k', 3) float64, segments
    (s', 2) int32): the input points at their indices followed by the new
    ends made where a segment crosses a plane strictly (z exactly the
    plane's; one per (segment, plane), the segment taken from its smaller
    index, so a repeated segment gets the same point).  A segment keeps its
    direction; segments wholly beyond a plane, or touching it in a single
    point, are dropped; segments with a non-finite end are kept unchanged.
    When nothing is cut or dropped, the inputs themselves are returned.
    """
    lo, hi = _check_bounds(lo, hi)
    points_in, segments_in = points, segments
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    S = np.asarray(segments).reshape(-1, 2).astype(np.int64)
    if (lo is None and hi is None) or len(S) == 0:
        return points_in, segments_in
    k = len(P)
    z = P[:, 2]
    z0, z1 = z[S[:, 0]], z[S[:, 1]]
    finite = np.isfinite(P).all(axis=1)
    fin = finite[S[:, 0]] & finite[S[:, 1]]

    def side(zv):
        s = np.zeros(len(zv), dtype=np.int8)
        if hi is not None:
            s[zv > hi] = 1
        if lo is not None:
            s[zv < lo] = -1
        return s

    s0, s1 = side(z0), side(z1)
    whole = ~fin | ((s0 == 0) & (s1 == 0))
    if whole.all():
        return points_in, segments_in
    gone = fin & (s0 == s1) & (s0 != 0)
    work = np.flatnonzero(~whole & ~gone)
    a, b = np.minimum(S[work, 0], S[work, 1]), np.maximum(S[work, 0], S[work, 1])
    zw0, zw1 = z0[work], z1[work]
    new_keys, new_rows, new_plane = [], [], []
    start = S[work, 0].copy()
    end = S[work, 1].copy()
    ok = np.ones(len(work), dtype=bool)
    for which_end, zs, zo, ss in ((0, zw0, zw1, s0[work]), (1, zw1, zw0, s1[work])):
        # an end beyond a plane moves to where the segment crosses that plane, if it does strictly
        for plane, value, sgn in ((1, hi, 1), (0, lo, -1)):
            if value is None:
                continue
            beyond = ss == sgn
            strict = beyond & ((zo < value) if sgn == 1 else (zo > value))
            ok &= ~(beyond & ~strict)
            rows = np.flatnonzero(strict)
            new_keys.append(_crossing_keys(a[rows], b[rows], plane, k))
            new_rows.append((which_end, rows))
            new_plane.append(np.full(len(rows), plane))
    keys = np.concatenate(new_keys)
    ukeys, first_of, inv = np.unique(keys, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    all_rows = np.concatenate([r for _, r in new_rows])
    pa, pb = a[all_rows][first_of], b[all_rows][first_of]
    plane = np.concatenate(new_plane)[first_of]
    plane_z = np.where(plane == 1, hi if hi is not None else 0.0, lo if lo is not None else 0.0)
    t = np.clip((plane_z - z[pa]) / (z[pb] - z[pa]), 0.0, 1.0)
    new_p = P[pa] + t[:, None] * (P[pb] - P[pa])
    new_p[:, 2] = plane_z
    offset = 0
    for which_end, rows in new_rows:
        idx = k + inv[offset:offset + len(rows)]
        if which_end == 0:
            start[rows] = idx
        else:
            end[rows] = idx
        offset += len(rows)
    ok &= start != end
    keep = whole.copy()
    cut_rows = work[ok]
    out = S.copy()
    out[cut_rows, 0] = start[ok]
    out[cut_rows, 1] = end[ok]
    keep[cut_rows] = True
    used_new = np.zeros(len(new_p), dtype=bool)
    refs = out[cut_rows].ravel()
    used_new[refs[refs >= k] - k] = True
    if not used_new.all():                          # ends of segments dropped after all: renumber
        renumber = np.full(len(new_p), -1, dtype=np.int64)
        renumber[used_new] = k + np.arange(int(used_new.sum()))
        sub = out[cut_rows]
        sub = np.where(sub >= k, renumber[np.maximum(sub - k, 0)], sub)
        out[cut_rows] = sub
        new_p = new_p[used_new]
    return (np.concatenate([P, new_p]), np.ascontiguousarray(out[keep], dtype=np.int32))


def bulk_range(z: np.ndarray) -> tuple[float, float] | None:
    """(lo, hi) of the bulk of the surface when spikes lie far outside it, else None.

    z: the z values of a graph's grid, any shape (e.g. (rows, cols) or (n,)),
    float64; non-finite values are ignored.  The rule is the module
    docstring's: a side with a spike ends at P95 + 2 H (P5 - 2 H below); the
    other side is the values' max (min).
    """
    v = np.asarray(z, dtype=np.float64).reshape(-1)
    v = v[np.isfinite(v)]
    if len(v) < MIN_VALUES:
        return None
    p_lo, p_hi = np.percentile(v, BULK_PERCENTILES)
    height = float(p_hi - p_lo)
    if not (height > 0) or not math.isfinite(height):
        return None
    vmin, vmax = float(v.min()), float(v.max())
    vmin, vmax = float(v.min()), float(v.max())
    if height < FLAT * (vmax - vmin):
        return None
    top = _spiky(v, float(p_hi), float(p_hi) + FAR * height)
    bottom = _spiky(-v, -float(p_lo), FAR * height - float(p_lo))
    if not top and not bottom:
        return None
    hi = float(p_hi) + FAR * height if top else vmax
    lo = float(p_lo) - FAR * height if bottom else vmin
    return lo, hi


def _spiky(v: np.ndarray, top: float, fence: float) -> bool:
    """Whether some value lies above fence and the climb from top (P95) to the max is sparse:
    one empty stretch holds at least GAP of it.  v (n,) float64 finite (the lower side: this on -v).
    """
    if not (v.max() > fence):
        return False
    climb = np.sort(np.concatenate([[top], v[v > top]])) * 0.5          # halved: no overflow near 1e308
    return bool(np.diff(climb).max() >= GAP * (climb[-1] - climb[0]))
