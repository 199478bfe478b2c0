"""Contour lines (iso-lines) of a per-vertex scalar on a triangle mesh: marching triangles.

This module owns the contour geometry for ``--contours``: which levels a
``--contours`` argument asks for (:func:`parse_contours`), the segments of
the iso-lines at those levels (:func:`contour_segments`) and their chaining
into polylines (:func:`polylines`).  It draws nothing; the caller turns the
result into lines.

The surface is piecewise linear (each triangle interpolates its corners'
values linearly), so the iso-line of a level L is exact: on each triangle it
is one straight segment between two points on the triangle's edges, as
gnuplot's ``set contour surface`` draws on its triangles.  The rules:

* A corner with value v counts as *above* L when v >= L, else *below*
  (symbolic perturbation: a value equal to L is taken as a hair above it).
  A triangle is crossed when its corners are not all on one side; the
  segment joins the crossings of the two edges whose ends differ.  So a
  triangle whose three values equal L (a flat part) draws nothing, and the
  contour of L is the boundary of the region where the value is >= L.
* The crossing on the edge (a, b) is stored once per (edge, level), the
  edge named with its smaller vertex index first, and shared by the two
  triangles of that edge, so the segments of neighbouring triangles meet in
  the same point and chain without gaps.  It lies at t = (L - v_a) / (v_b - v_a)
  from the end a below the level (v_a < L <= v_b), an order that does not
  depend on the numbering, so split copies of an edge give bit-identical points too.  When the above end of the edge lies exactly at L the
  crossing *is* that vertex (one point per (vertex, level)), so a vertex at a
  level gives no zero-length segments; a mesh edge lying exactly at L, with
  both of its triangles below, gives one segment, not two.
* Crossings at bit-identical positions (one level) are one point, which
  also joins the contour across split vertices (an STL file's unwelded
  triangles, the seam of a sampled closed surface); segments that would be
  zero-length after that are dropped, and duplicated segments are kept once.
* Triangles with a non-finite value or coordinate at a corner are skipped.
  Degenerate (zero-area) triangles are fine.

Segments run with the higher values on their left, seen from the outer side
(the side from which the face's corners run counter-clockwise), except the
ones along mesh edges exactly at a level, which keep whichever direction
came first.

Everything is vectorised over (triangle, level) pairs: only the pairs whose
value range straddles a level are made (found with a binary search in the
sorted levels), so the cost grows with the number of segments, not with
triangles x levels.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

MAX_CONTOURS = 1000


@dataclass
class Contours:
    """Iso-line segments at several levels.

    * ``points``   : (p, 3) float64, each crossing point once
    * ``segments`` : (s, 2) int32, indices into points
    * ``level``    : (s,) int32, each segment's index into the ``levels`` passed in
    * ``values``   : (p,) float64, the level value at each point (== levels[level] of its segments)
    """
    points: np.ndarray
    segments: np.ndarray
    level: np.ndarray
    values: np.ndarray


def _empty() -> Contours:
    return Contours(np.zeros((0, 3)), np.zeros((0, 2), dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0))


def contour_segments(vertices, faces, values, levels) -> Contours:
    """The iso-lines of ``values`` at each of ``levels`` on the triangles ``faces``.

    vertices (n, 3) float64, faces (m, 3) int32 (indices in range), values (n,)
    float64 (per vertex; NaN or inf where undefined), levels (k,) float64,
    finite, in any order (a level given twice is drawn once, under its first
    index).  Returns :class:`Contours`; the points are ordered by level, the
    segments by level and then by face.  See the module docstring for the rules.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    levels = np.asarray(levels, dtype=np.float64).reshape(-1)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), got {faces.shape}")
    n = len(vertices)
    if values.shape != (n,):
        raise ValueError(f"values must have one entry per vertex ({n}), got {values.shape}")
    if not np.isfinite(levels).all():
        raise ValueError("contour levels must be finite")
    if len(faces) == 0 or len(levels) == 0:
        return _empty()
    faces = faces.astype(np.int64, copy=False)
    if faces.min() < 0 or faces.max() >= n:
        raise ValueError("faces index vertices out of range")
    lv, first_index = np.unique(levels, return_index=True)            # sorted distinct levels

    # the (face, level) pairs whose corners lie on both sides: vmin < L <= vmax
    fv = values[faces]                                                 # (m, 3)
    ok = np.isfinite(fv).all(axis=1)
    finite_vertex = np.isfinite(vertices).all(axis=1)
    ok &= finite_vertex[faces].all(axis=1)
    vmin = fv.min(axis=1)
    vmax = fv.max(axis=1)
    lo = np.searchsorted(lv, vmin, side="right")
    hi = np.searchsorted(lv, vmax, side="right")
    count = np.where(ok, hi - lo, 0)
    total = int(count.sum())
    if total == 0:
        return _empty()
    face = np.repeat(np.arange(len(faces)), count)
    ends = np.cumsum(count)
    li = np.repeat(lo, count) + (np.arange(total) - np.repeat(ends - count, count))   # index into lv
    L = lv[li]

    # the odd corner (alone on its side) and the two edges from it
    cv = fv[face]                                                      # (P, 3)
    above = cv >= L[:, None]
    n_above = above.sum(axis=1)
    odd_above = n_above == 1
    odd = np.where(odd_above, np.argmax(above, axis=1), np.argmin(above, axis=1))
    fc = faces[face]
    rows = np.arange(total)
    vo = fc[rows, odd]
    v1 = fc[rows, (odd + 1) % 3]
    v2 = fc[rows, (odd + 2) % 3]
    # higher values on the left: from edge (o, o+1) to edge (o, o+2) when the odd corner is above
    start_other = np.where(odd_above, v1, v2)
    end_other = np.where(odd_above, v2, v1)

    # crossings: edge (a, b) with a < b, level li; at a vertex when the above end is exactly at L
    ea = np.concatenate([np.minimum(vo, start_other), np.minimum(vo, end_other)])
    eb = np.concatenate([np.maximum(vo, start_other), np.maximum(vo, end_other)])
    el = np.concatenate([li, li])
    LL = np.concatenate([L, L])
    at_a = values[ea] == LL
    at_b = values[eb] == LL
    key_a = np.where(at_b, eb, ea)
    key_b = np.where(at_a | at_b, key_a, eb)                           # (v, v): the vertex itself
    if n * n * max(len(lv), 1) < (1 << 62):
        key = (el * n + key_a) * n + key_b
        uniq, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    else:                                                              # huge meshes: rows, no packed key
        stacked = np.stack([el, key_a, key_b], axis=1)
        uniq, first, inverse = np.unique(stacked, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    a, b, lvl = ea[first], eb[first], el[first]
    Lp = lv[lvl]
    vertex_point = (values[a] == Lp) | (values[b] == Lp)
    at_vertex = np.where(values[a] == Lp, a, b)
    # computed from the edge's end below the level: the same for both triangles of the edge, and
    # for copies of it numbered differently (split vertices), so their points are bit-identical
    low_first = values[a] < values[b]
    a, b = np.where(low_first, a, b), np.where(low_first, b, a)
    va, vb = values[a], values[b]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(vertex_point, 0.0, (Lp - va) / (vb - va))
    pa, pb = vertices[a], vertices[b]
    pts = pa + t[:, None] * (pb - pa)
    pts[vertex_point] = vertices[at_vertex[vertex_point]]
    pts += 0.0                                                         # -0.0 -> 0.0

    # one point per (level, position): merge crossings at bit-identical places
    order = np.lexsort((pts[:, 2], pts[:, 1], pts[:, 0], lvl))
    sp, sl = pts[order], lvl[order]
    new = np.ones(len(order), dtype=bool)
    new[1:] = (sl[1:] != sl[:-1]) | (sp[1:] != sp[:-1]).any(axis=1)
    group = np.cumsum(new) - 1
    point_of = np.empty(len(order), dtype=np.int64)
    point_of[order] = group
    points = sp[new]
    point_level = sl[new]

    seg = point_of[inverse].reshape(2, total).T                         # (P, 2)
    keep = seg[:, 0] != seg[:, 1]
    seg, seg_level = seg[keep], li[keep]
    if len(seg) == 0:
        return _empty()
    # duplicated segments (a mesh edge at the level between two triangles below it): once
    ukey = np.minimum(seg[:, 0], seg[:, 1]) * len(points) + np.maximum(seg[:, 0], seg[:, 1])
    _, once = np.unique(ukey, return_index=True)
    if len(once) != len(seg):
        once.sort()
        seg, seg_level = seg[once], seg_level[once]
    # drop the points no segment uses (a vertex at the level touched only by zero-length segments)
    used = np.zeros(len(points), dtype=bool)
    used[seg.ravel()] = True
    if not used.all():
        renumber = np.cumsum(used) - 1
        seg = renumber[seg]
        points, point_level = points[used], point_level[used]
    by_level = np.argsort(seg_level, kind="stable")
    seg, seg_level = seg[by_level], seg_level[by_level]
    return Contours(points=np.ascontiguousarray(points),
                    segments=np.ascontiguousarray(seg, dtype=np.int32),
                    level=first_index[seg_level].astype(np.int32),
                    values=lv[point_level].astype(np.float64))


def polylines(c: Contours) -> list[tuple[int, np.ndarray]]:
    """The segments chained into polylines: a list of (level index, (q,) int64 point indices in order).

    A chain runs through points where exactly two segments meet and ends at
    points where one or three or more do (the open end of a contour at the
    mesh's border or a hole, or a saddle exactly at a level); a closed loop
    repeats its first index at the end.  Every segment is in exactly one
    chain.  Chains follow the segments' direction (higher values on the left)
    where most of their segments allow it.  Ordered by level index, then by
    the chain's first segment.  Vectorised (pointer jumping, O(s log s)).
    """
    seg = np.asarray(c.segments, dtype=np.int64).reshape(-1, 2)
    s = len(seg)
    if s == 0:
        return []
    p = len(c.points)
    H = 2 * s                                  # half-edge 2i runs seg[i, 0] -> seg[i, 1], 2i + 1 back
    src = seg.reshape(-1)                      # src[2i] = seg[i, 0], src[2i + 1] = seg[i, 1]
    dst = seg[:, ::-1].reshape(-1)
    deg = np.bincount(src, minlength=p)
    # at a point of degree 2, each outgoing half-edge's partner is the other one
    by_src = np.argsort(src, kind="stable")
    start = np.cumsum(deg) - deg
    other = np.full(H, -1, dtype=np.int64)
    two = np.flatnonzero(deg == 2)
    o1, o2 = by_src[start[two]], by_src[start[two] + 1]
    other[o1], other[o2] = o2, o1
    h = np.arange(H)
    nxt = other[h ^ 1]                         # leave dst[h] by the half-edge that is not h reversed
    rounds = max(1, int(math.ceil(math.log2(H))) + 1)

    # cycles (no end): break each after its smallest half-edge id, which becomes its start
    jump = np.where(nxt >= 0, nxt, h)
    low = h.copy()
    for _ in range(rounds):
        low = np.minimum(low, low[jump])
        jump = jump[jump]
    cyclic = nxt[jump] >= 0
    if cyclic.any():
        breaks = cyclic & (nxt == low)
        nxt = np.where(breaks, -1, nxt)
    # list ranking: each half-edge's distance to its chain's last half-edge (the chain's id)
    jump = np.where(nxt >= 0, nxt, h)
    dist = (nxt >= 0).astype(np.int64)
    for _ in range(rounds):
        dist = dist + dist[jump]
        jump = jump[jump]
    tail = jump
    # each chain and its reverse: keep the one with more forward half-edges (ties: smaller least id)
    n_chain = np.bincount(tail, minlength=H)
    forward = np.bincount(tail, weights=(h & 1) == 0, minlength=H)
    least = np.full(H, H, dtype=np.int64)
    np.minimum.at(least, tail, h)
    least_rev = np.full(H, H, dtype=np.int64)
    np.minimum.at(least_rev, tail, h ^ 1)
    ln, fw = n_chain[tail], forward[tail]
    keep = (2 * fw > ln) | ((2 * fw == ln) & (least[tail] < least_rev[tail]))
    hk, tk, dk = h[keep], tail[keep], dist[keep]
    order = np.lexsort((-dk, least[tk], c.level[hk >> 1]))
    hk, tk = hk[order], tk[order]
    first = np.flatnonzero(np.r_[True, tk[1:] != tk[:-1]])
    last = np.r_[first[1:], len(hk)] - 1
    # each chain: the sources of its half-edges, then the destination of its last one
    out = np.empty(len(hk) + len(first), dtype=np.int64)
    chain_of = np.searchsorted(first, np.arange(len(hk)), side="right") - 1
    slot = np.arange(len(hk)) + chain_of
    out[slot] = src[hk]
    out[last + np.arange(len(first)) + 1] = dst[hk[last]]
    pieces = np.split(out, (last + np.arange(len(first)) + 2)[:-1])
    levels = c.level[hk[first] >> 1]
    return [(int(lv), piece) for lv, piece in zip(levels, pieces)]


_COUNT = re.compile(r"[+-]?[0-9]+")


def parse_contours(text: str) -> int | tuple[float, ...]:
    """The ``--contours`` argument: a count of levels or the levels themselves.

    * an integer without a comma, "10": that many nice levels (an int; the
      caller picks their values), 1 to MAX_CONTOURS;
    * a list, "0,0.5,1" or "-1, 2.5e3": these levels, a tuple of floats,
      sorted, duplicates removed, at most MAX_CONTOURS of them;
    * a single number that is not an integer text ("2.5", "1e3") is one level,
      and so is an integer with a comma ("10," is the level 10).

    Raises ValueError with a one-line message for an empty text, a count
    below 1 or above MAX_CONTOURS, a non-number, a NaN or infinite level, or
    more than MAX_CONTOURS levels.
    """
    raw = str(text).strip()
    if not raw:
        raise ValueError("--contours needs a count of levels or a comma-separated list of levels, got nothing")
    if "," not in raw and _COUNT.fullmatch(raw):
        count = int(raw)
        if count < 1:
            raise ValueError(f"--contours needs at least 1 level, got {raw}")
        if count > MAX_CONTOURS:
            raise ValueError(f"--contours allows at most {MAX_CONTOURS} levels, got {raw}")
        return count
    items = [item.strip() for item in raw.split(",")]
    while items and not items[-1]:                 # "10," -- a trailing comma
        items.pop()
    while items and not items[0]:
        items.pop(0)
    if not items:
        raise ValueError(f"--contours needs at least 1 level, got {raw!r}")
    levels = []
    for item in items:
        if not item:
            raise ValueError(f"--contours: an empty item in {raw!r} (two commas in a row)")
        try:
            value = float(item)
        except ValueError:
            raise ValueError(f"--contours: {item!r} is not a number (give a count such as 10 or levels "
                             "such as 0,0.5,1)") from None
        if not math.isfinite(value):
            raise ValueError(f"--contours: the level {item!r} is not a finite number")
        levels.append(value + 0.0)                 # -0.0 -> 0.0
    unique = sorted(set(levels))
    if len(unique) > MAX_CONTOURS:
        raise ValueError(f"--contours allows at most {MAX_CONTOURS} levels, got {len(unique)}")
    return tuple(unique)
