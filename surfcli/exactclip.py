"""Exact clipping of the triangles that double precision cannot clip.

A triangle whose corners lie very far from the view -- a ground plane with
corners 1e18 units away, seen from 5 units above it -- crosses the near plane
so far from its corners that float64 cannot place the crossing: ``m @ p``
rounds the eye's offset away (1e18 + 0.3 == 1e18), and the clipped polygon
lands anywhere.  The kernels' float clipping (:func:`surfcli.kernels.raster._clip`)
is exact enough for every other triangle; these few are clipped here instead,
in rational arithmetic (every float64 is a rational, so :class:`fractions.Fraction`
holds the clip-space corners ``m @ p`` and every crossing exactly).  Only
the final corners, which lie inside the clip volume and so are of the view's
own scale, are rounded to float64.

The clip volume is the kernels' own: near (z >= -w), far (z <= w), the guard
band (|x| <= gx w, |y| <= gy w) and w >= W_MIN, in that order.  A rounded
corner that lies exactly on a plane is put exactly on it, as the kernels do.
The crossing of an edge with a plane is a property of the edge alone, so two
triangles that share an edge get the very same clipped corners on it
(watertight across shared edges, like the float clipper).

:func:`far_faces` picks the faces that need this (from outcodes and corner
magnitudes, vectorised); :func:`clip_faces` clips them, and
:func:`split_far_segments` does both for line segments.  Plain Python and
numpy: such faces are rare, and each costs about a millisecond.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

# A clipped face goes the exact way when its largest clip coordinate is more
# than FAR_RATIO times the least w its visible part can have (the near
# plane's, or its corners' least when all are in front of the eye): beyond
# that the float crossing's error (about 2**-52 of the largest coordinate)
# could reach 1e-8 of the view.
FAR_RATIO = float(1 << 26)
MAX_EXACT_FACES = 4096          # about a millisecond each; beyond it the farthest go exact, the rest float

_NEAR, _FAR, _LEFT, _RIGHT, _BOTTOM, _TOP, _WPLANE = range(7)


def near_w(matrix: np.ndarray) -> float:
    """w of the near plane's centre, the scale of the view in clip units (1 if the matrix has no near plane)."""
    try:
        q = np.linalg.solve(np.asarray(matrix, dtype=np.float64), np.array([0.0, 0.0, -1.0, 1.0]))
    except np.linalg.LinAlgError:
        return 1.0
    if not (np.isfinite(q).all() and q[3] != 0):
        return 1.0
    w = abs(1.0 / q[3])
    return w if np.isfinite(w) and w > 0 else 1.0


def _scaled_clip(pos: np.ndarray, matrix: np.ndarray):
    """(clip (k, 4) float64 of pos scaled so it cannot overflow, scale (k,)): clip / scale is m @ p.

    A positive scale does not change which side of a clip plane a point is on,
    so the outcodes of the scaled coordinates are the true ones.
    """
    k = len(pos)
    hom = np.ones((k, 4))
    hom[:, :pos.shape[1]] = pos
    big = np.abs(hom).max(axis=1)
    _, exp = np.frexp(np.maximum(big, 1.0))
    scale = np.ldexp(1.0, -exp)                       # a power of two: the scaling is exact
    return (hom * scale[:, None]) @ np.asarray(matrix, dtype=np.float64).T, scale


def _outcodes(clip: np.ndarray, scale: np.ndarray, gx: float, gy: float, w_min: float) -> np.ndarray:
    """(k,) uint8 outcodes of scaled clip coordinates (bit i: outside plane i, in _clip_polygon's order)."""
    x, y, z, w = clip.T
    planes = [z + w < 0, w - z < 0, x + gx * w < 0, gx * w - x < 0, y + gy * w < 0, gy * w - y < 0,
              ~(w >= w_min * scale)]
    code = np.zeros(len(clip), dtype=np.uint8)
    for bit, outside in enumerate(planes):
        code |= (outside.astype(np.uint8) << bit)
    return code


def _far(pos: np.ndarray, matrix: np.ndarray, prims: np.ndarray, gx: float, gy: float, w_min: float,
         near: float) -> np.ndarray:
    """Indices (into prims (c, k), indices into pos) of the far primitives, at most
    MAX_EXACT_FACES of them, the farthest first (then back in their order).

    A primitive is far when it is neither wholly inside nor wholly outside one
    clip plane, and its largest clip coordinate (inf on overflow) is more than
    FAR_RATIO times the least w its visible part can have; near: the near
    plane's w (:func:`near_w`).
    """
    used, inverse = np.unique(prims, return_inverse=True)
    world = pos[used]
    finite = np.isfinite(world).all(axis=1)
    clip, scale = _scaled_clip(np.where(finite[:, None], world, 0.0), matrix)
    code = _outcodes(clip, scale, gx, gy, w_min)
    with np.errstate(over="ignore", invalid="ignore"):
        size = np.abs(clip).max(axis=1) / scale        # inf where m @ p overflows float64
        w = clip[:, 3] / scale
    inverse = inverse.reshape(prims.shape)
    union = np.bitwise_or.reduce(code[inverse], axis=1)
    inter = np.bitwise_and.reduce(code[inverse], axis=1)
    biggest = size[inverse].max(axis=1)
    # the clipped part's w is at least the near plane's, and at least the
    # corners' least when all are in front of the eye
    w_least = w[inverse].min(axis=1)
    view = np.maximum(near, np.where(w_least > 0, w_least, 0.0))
    ok = finite[inverse].all(axis=1)
    chosen = np.flatnonzero(ok & (union != 0) & (inter == 0) & ~(biggest <= FAR_RATIO * view))
    if len(chosen) > MAX_EXACT_FACES:
        chosen = np.sort(chosen[np.argsort(-biggest[chosen], kind="stable")[:MAX_EXACT_FACES]])
    return chosen


def far_faces(pos: np.ndarray, matrix: np.ndarray, faces: np.ndarray, candidates: np.ndarray,
              gx: float, gy: float, w_min: float) -> np.ndarray:
    """Indices (into faces) of the candidate faces that cross a clip plane from very far away.

    candidates (c,) int: the faces to look at (those the float setup marked for
    clipping, and those with a corner whose clip coordinates overflowed).  At
    most MAX_EXACT_FACES, the farthest first.
    """
    if len(candidates) == 0:
        return np.zeros(0, dtype=np.int64)
    return candidates[_far(pos, matrix, faces[candidates], gx, gy, w_min, near_w(matrix))]


def _fractions(values) -> list:
    return [Fraction(float(e)) for e in values]


def _exact_clip_coords(m, p) -> tuple:
    """m @ p exactly: m 4 rows of 4 Fractions, p 4 Fractions."""
    return tuple(sum((row[j] * p[j] for j in range(4)), Fraction(0)) for row in m)


def split_far_segments(points: np.ndarray, segments: np.ndarray, matrix: np.ndarray, gx: float, gy: float,
                       values: np.ndarray):
    """Replace every far segment by its part inside the clip volume, clipped exactly.

    points (n, 3) float64 world, segments (s, 2) int32, values (n,) float64 a
    value per point (interpolated along the segment, as the line kernel does).
    The clipped ends are new points (world space, rounded from the exact
    crossing); a far segment with nothing inside is dropped.  Returns
    (points, segments, values), the inputs themselves when no segment is far.
    At most MAX_EXACT_FACES segments are clipped, the farthest first.
    """
    if len(segments) == 0:
        return points, segments, values
    m = np.asarray(matrix, dtype=np.float64)
    # cheap bound first: no clip coordinate can be far unless some point is big
    with np.errstate(over="ignore", invalid="ignore"):
        bound = (np.abs(m[:, :3]).sum(axis=1) * np.nanmax(np.abs(points), initial=0.0) + np.abs(m[:, 3])).max()
    near = near_w(m)
    if bound <= FAR_RATIO * near:
        return points, segments, values
    chosen = _far(points, m, segments, gx, gy, 0.0, near)
    if len(chosen) == 0:
        return points, segments, values
    mf = [_fractions(row) for row in m]
    fgx, fgy = Fraction(gx), Fraction(gy)
    new_points, new_values, keep = [], [], np.ones(len(segments), dtype=bool)
    new_segments = segments.copy()
    for s in chosen:
        a, b = (int(i) for i in segments[s])
        pa, pb = _fractions(points[a]) + [Fraction(1)], _fractions(points[b]) + [Fraction(1)]
        ca, cb = _exact_clip_coords(mf, pa), _exact_clip_coords(mf, pb)
        t0, t1 = Fraction(0), Fraction(1)
        for plane in range(6):             # Liang-Barsky on the segment's parameter
            da = _plane_distance(plane, ca, fgx, fgy, 0)
            db = _plane_distance(plane, cb, fgx, fgy, 0)
            if da < 0 and db < 0:
                t0, t1 = Fraction(1), Fraction(0)
                break
            if da < 0:
                t0 = max(t0, da / (da - db))
            elif db < 0:
                t1 = min(t1, da / (da - db))
        try:
            ends = [[float(u + t * (v - u)) for u, v in zip(pa[:3], pb[:3])] for t in (t0, t1)]
        except OverflowError:
            ends = None
        if t0 >= t1 or ends is None:
            keep[s] = False
            continue
        va, vb = Fraction(float(values[a])), Fraction(float(values[b]))
        new_segments[s] = (len(points) + len(new_points), len(points) + len(new_points) + 1)
        new_points += ends
        new_values += [float(va + t * (vb - va)) for t in (t0, t1)]
    points = np.concatenate([points, np.array(new_points, dtype=np.float64).reshape(-1, 3)])
    values = np.concatenate([values, np.array(new_values, dtype=np.float64)])
    return points, np.ascontiguousarray(new_segments[keep]), values


def _plane_distance(plane: int, c, gx, gy, w_min):
    x, y, z, w = c
    if plane == _NEAR:
        return z + w
    if plane == _FAR:
        return w - z
    if plane == _LEFT:
        return x + gx * w
    if plane == _RIGHT:
        return gx * w - x
    if plane == _BOTTOM:
        return y + gy * w
    if plane == _TOP:
        return gy * w - y
    return w - w_min


def _clip_polygon(clip, gx, gy, w_min):
    """Sutherland-Hodgman in exact arithmetic.

    clip: three corners, each (x, y, z, w) of Fractions.  Returns the clipped
    polygon as a list of (clip corner, barycentric weights, planes it lies on).
    """
    one, zero = Fraction(1), Fraction(0)
    poly = [(c, tuple(one if j == i else zero for j in range(3)), frozenset()) for i, c in enumerate(clip)]
    for plane in range(7):
        dist = [_plane_distance(plane, c, gx, gy, w_min) for c, _, _ in poly]
        if all(d >= 0 for d in dist):
            continue
        out = []
        for k in range(len(poly)):
            k2 = (k + 1) % len(poly)
            d1, d2 = dist[k], dist[k2]
            if d1 >= 0:
                c, bary, on = poly[k]
                out.append((c, bary, on | {plane} if d1 == 0 else on))
            if (d1 >= 0) != (d2 >= 0) and d1 != 0 and d2 != 0:
                # the crossing (an inside end on the plane is the crossing itself, kept as it is);
                # exact, so it is the same point whichever end it is computed from
                a, b, da, db = (k, k2, d1, d2) if d1 >= 0 else (k2, k, d2, d1)
                t = da / (da - db)
                ca, ba, on_a = poly[a]
                cb, bb, on_b = poly[b]
                c = tuple(p + t * (q - p) for p, q in zip(ca, cb))
                bary = tuple(p + t * (q - p) for p, q in zip(ba, bb))
                out.append((c, bary, (on_a & on_b) | {plane}))
        poly = out
        if len(poly) < 3:
            return []
    return poly


def _on_planes(c: list, on, gx: float, gy: float, w_min: float) -> None:
    """Put a rounded clip corner c (x, y, z, w floats) exactly on the planes it lies on (as the kernels do)."""
    w = c[3]
    if _WPLANE in on:
        c[3] = w = w_min
    if _NEAR in on:
        c[2] = -w
    if _FAR in on:
        c[2] = w
    if _LEFT in on:
        c[0] = -gx * w
    if _RIGHT in on:
        c[0] = gx * w
    if _BOTTOM in on:
        c[1] = -gy * w
    if _TOP in on:
        c[1] = gy * w


def clip_faces(pos: np.ndarray, matrix: np.ndarray, faces: np.ndarray, chosen: np.ndarray,
               gx: float, gy: float, w_min: float):
    """Clip faces[chosen] exactly against the clip volume and fan the pieces.

    Returns (clip (v, 4) float64 corners, bary (v, 3) float64 weights of each
    corner on its face's corners, sub_faces (s, 3) int64 indices into those
    corners, sub_face_id (s,) int64 face of each piece, corner_face (v,) int64
    face of each corner), pieces in the order of chosen.
    """
    m = [_fractions(row) for row in np.asarray(matrix, dtype=np.float64)]
    fgx, fgy, fw = Fraction(gx), Fraction(gy), Fraction(w_min)
    corners: list = []
    weights: list = []
    corner_face: list = []
    sub_faces: list = []
    sub_id: list = []
    cache: dict = {}
    for f in chosen:
        clip = []
        for v in faces[f]:
            v = int(v)
            if v not in cache:
                p = _fractions(pos[v]) + ([Fraction(1)] if pos.shape[1] == 3 else [])
                cache[v] = _exact_clip_coords(m, p)
            clip.append(cache[v])
        poly = _clip_polygon(clip, fgx, fgy, fw)
        rounded = []
        try:
            for c, bary, on in poly:
                r = [float(e) for e in c]
                _on_planes(r, on, gx, gy, w_min)
                rounded.append((r, [float(b) for b in bary]))
        except OverflowError:          # a corner beyond float64 (a far plane near the float limit)
            continue
        base = len(corners)
        for r, b in rounded:
            corners.append(r)
            weights.append(b)
            corner_face.append(int(f))
        for k in range(1, len(rounded) - 1):
            sub_faces.append((base, base + k, base + k + 1))
            sub_id.append(int(f))
    return (np.array(corners, dtype=np.float64).reshape(-1, 4), np.array(weights, dtype=np.float64).reshape(-1, 3),
            np.array(sub_faces, dtype=np.int64).reshape(-1, 3), np.array(sub_id, dtype=np.int64),
            np.array(corner_face, dtype=np.int64))
