"""Geometry kernels: face validity, grid tessellation, the seed's normals, crease fans, bounds and view extents."""

from __future__ import annotations

import math

import numpy as np

from . import kernel


@kernel
def _cross(vertices, a, b, c):
    """The seed's (P2 - P1) x (P3 - P1) for corners a, b, c of vertices (n,3) f8."""
    ux = vertices[b, 0] - vertices[a, 0]
    uy = vertices[b, 1] - vertices[a, 1]
    uz = vertices[b, 2] - vertices[a, 2]
    wx = vertices[c, 0] - vertices[a, 0]
    wy = vertices[c, 1] - vertices[a, 1]
    wz = vertices[c, 2] - vertices[a, 2]
    return uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx


@kernel
def _vertex_normals(vertices, faces, out):
    """out (n,3) f4 = normalised sum over adjacent faces of (P2-P1) x (P3-P1).

    vertices (n,3) f8, faces (m,3) i4.  Summing the unnormalised cross
    products weights each face by its area.  Vertices with a zero sum (unused,
    or only degenerate faces) get a zero normal.
    """
    n = vertices.shape[0]
    acc = out             # sums in float32: they are only normalised
    acc[:] = 0.0
    # one common scale for all faces keeps the area weighting and float32 range
    extent = 0.0
    for v in range(n):
        for d in range(3):
            x = abs(vertices[v, d])
            if math.isfinite(x) and x > extent:
                extent = x
    scale = 1.0 / (extent * extent) if extent > 0.0 and math.isfinite(1.0 / (extent * extent)) else 1.0
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        nx, ny, nz = _cross(vertices, a, b, c)
        if not (math.isfinite(nx) and math.isfinite(ny) and math.isfinite(nz)):
            continue
        # float32 sums: bring the area weight into range (only ratios matter)
        nx *= scale
        ny *= scale
        nz *= scale
        for v in (a, b, c):
            acc[v, 0] += nx
            acc[v, 1] += ny
            acc[v, 2] += nz
    for v in range(n):
        x = acc[v, 0]
        y = acc[v, 1]
        z = acc[v, 2]
        big = max(abs(x), max(abs(y), abs(z)))
        if big > 0.0 and math.isfinite(big):
            x /= big                     # scaled first: no overflow or underflow
            y /= big
            z /= big
        length = math.sqrt(x * x + y * y + z * z)
        if length > 0.0 and math.isfinite(length):
            out[v, 0] = x / length
            out[v, 1] = y / length
            out[v, 2] = z / length
        else:
            out[v, 0] = 0.0
            out[v, 1] = 0.0
            out[v, 2] = 0.0


@kernel
def _valid_faces(vertices, faces, keep):
    """keep (m,) u1 = 1 for faces with finite corners, distinct indices and nonzero area.

    Returns the number kept.  The area test is the seed's cross product
    (P2 - P1) x (P3 - P1) != 0 (finite), so exactly the faces with a normal.
    """
    kept = 0
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ok = a != b and b != c and a != c
        if ok:
            nx, ny, nz = _cross(vertices, a, b, c)
            # componentwise: |n|^2 would underflow (or overflow) at extreme scales
            ok = (math.isfinite(nx) and math.isfinite(ny) and math.isfinite(nz)
                  and (nx != 0.0 or ny != 0.0 or nz != 0.0))
            for v in (a, b, c):
                for d in range(3):
                    if not math.isfinite(vertices[v, d]):
                        ok = False
        keep[f] = 1 if ok else 0
        kept += 1 if ok else 0
    return kept


@kernel
def _root(parent, x):
    """The root of corner x in the union-find forest parent, halving the path on the way."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@kernel
def _next_corner(c):
    """Corner c = 3 f + k -> the next corner of face f (counter-clockwise)."""
    return c - c % 3 + (c % 3 + 1) % 3


@kernel
def _weld_positions(bits, salt, table, position):
    """position (n,) i8 = the first vertex with the same coordinates as each vertex.

    bits (n,3) i8: the vertices' float64 bit patterns (-0.0 already made 0.0,
    so equal coordinates have equal bits); salt: a random number mixed into
    the hash, so that no file can be made to collide on purpose (the result
    does not depend on it); table (T,) i8 scratch, T a power of two >= 2n: an
    open-addressing hash table of first vertices.
    """
    mask = table.shape[0] - 1
    table[:] = -1
    for v in range(bits.shape[0]):
        x = bits[v, 0]
        y = bits[v, 1]
        z = bits[v, 2]
        h = (x ^ salt) * -7046029254386353131 ^ (y ^ salt) * -4658895280553007687 ^ z * 1609587929392839161
        h ^= h >> 31
        h *= -4658895280553007687
        h ^= h >> 29
        i = h & mask
        while True:
            u = table[i]
            if u < 0:
                table[i] = v
                position[v] = v
                break
            if bits[u, 0] == x and bits[u, 1] == y and bits[u, 2] == z:
                position[v] = u
                break
            i = (i + 1) & mask


@kernel
def _crease_fans(vertices, faces, corner_pos, cos_crease, e1, e2, weld, start, members, parent,
                 fan_sum, corner_out, source):
    """The fans (and, with weld, the output vertices) of surfcli.mesh.crease_normals.

    vertices (n,3) f8, scaled into [-1, 1] (so the cross products neither
    overflow nor underflow); faces (m,3) i4, corner c = 3 f + k; corner_pos
    (3m,) i8 the position id (< n, the first vertex there) of each corner;
    cos_crease the cosine of the crease angle; e1, e2 (p,) i8: the two corners that start
    each edge of exactly two faces wound alike (e1 at the edge's start, e2 at
    its end).  An edge is smooth when its faces' unit normals have a dot
    product of at least cos_crease; its two ends then join the two faces'
    corners there into one fan (union-find; the root is the fan's smallest
    corner).

    Out: parent (3m,) i8 the fan (root) of each corner; fan_sum (3m, 3) f8
    the sums of the fans' cross products (P2-P1) x (P3-P1): without weld at
    each root, with weld in the first k rows, one per output vertex.  With
    weld, the output vertices are one per position and fan, numbered by
    position (in id order), then by fan: corner_out (3m,) i8, source (3m,) i8
    (first k: the input vertex each copies); returns k (0 without weld).
    Scratch: start (n+1,) i8, members (3m,) i8.
    """
    m = faces.shape[0]
    n = start.shape[0] - 1
    cross = np.empty((m, 3))
    inv_length = np.empty(m)
    for f in range(m):
        nx, ny, nz = _cross(vertices, faces[f, 0], faces[f, 1], faces[f, 2])
        cross[f, 0] = nx
        cross[f, 1] = ny
        cross[f, 2] = nz
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
        inv_length[f] = 1.0 / length if length > 0.0 and math.isfinite(length) else 0.0
    for c in range(3 * m):
        parent[c] = c
    for i in range(e1.shape[0]):
        c = e1[i]
        d = e2[i]
        f = c // 3
        g = d // 3
        dot = cross[f, 0] * cross[g, 0] + cross[f, 1] * cross[g, 1] + cross[f, 2] * cross[g, 2]
        if dot * inv_length[f] * inv_length[g] < cos_crease:
            continue
        # c (at the start) meets d's next corner; c's next corner (at the end) meets d
        for x, y in ((c, _next_corner(d)), (_next_corner(c), d)):
            rx = _root(parent, x)
            ry = _root(parent, y)
            if rx < ry:
                parent[ry] = rx
            elif ry < rx:
                parent[rx] = ry
    for c in range(3 * m):
        parent[c] = _root(parent, c)
    if not weld:
        # the sums at the roots; a root is its fan's smallest corner, so it comes first
        for c in range(3 * m):
            r = parent[c]
            f = c // 3
            if r == c:
                fan_sum[r, 0] = 0.0
                fan_sum[r, 1] = 0.0
                fan_sum[r, 2] = 0.0
            fan_sum[r, 0] += cross[f, 0]
            fan_sum[r, 1] += cross[f, 1]
            fan_sum[r, 2] += cross[f, 2]
        return 0
    # output vertices: position by position (a counting sort of the corners), one per fan
    for p in range(n + 1):
        start[p] = 0
    for c in range(3 * m):
        start[corner_pos[c] + 1] += 1
    for p in range(n):
        start[p + 1] += start[p]
    fill = start[:n].copy()
    for c in range(3 * m):
        p = corner_pos[c]
        members[fill[p]] = c
        fill[p] += 1
    for c in range(3 * m):
        corner_out[c] = -1
    k = 0
    for i in range(3 * m):
        c = members[i]
        r = parent[c]
        if corner_out[r] < 0:          # the root's slot holds its fan's output vertex
            corner_out[r] = k
            source[k] = faces[c // 3, c % 3]
            fan_sum[k, 0] = 0.0        # only the first k rows are written (and so ever touched)
            fan_sum[k, 1] = 0.0
            fan_sum[k, 2] = 0.0
            k += 1
        out = corner_out[r]
        corner_out[c] = out
        f = c // 3
        fan_sum[out, 0] += cross[f, 0]
        fan_sum[out, 1] += cross[f, 1]
        fan_sum[out, 2] += cross[f, 2]
    return k


@kernel
def _grid_faces(rows, cols, flip, out):
    """out (2 (rows-1) (cols-1), 3) i4: two triangles per cell of a row-major grid.

    Cell (r, c) with corners a = r*cols + c, b = a + 1, d = a + cols, e = d + 1
    becomes (a, b, e) and (a, e, d), counter-clockwise when columns run along
    +x and rows along +y; flip reverses both.
    """
    t = 0
    for r in range(rows - 1):
        for c in range(cols - 1):
            a = r * cols + c
            b = a + 1
            d = a + cols
            e = d + 1
            if flip:
                out[t, 0] = a
                out[t, 1] = e
                out[t, 2] = b
                out[t + 1, 0] = a
                out[t + 1, 1] = d
                out[t + 1, 2] = e
            else:
                out[t, 0] = a
                out[t, 1] = b
                out[t, 2] = e
                out[t + 1, 0] = a
                out[t + 1, 1] = e
                out[t + 1, 2] = d
            t += 2


@kernel
def _used_mask(faces, used):
    """used (n,) u1 = 1 for every vertex some face refers to."""
    used[:] = 0
    for f in range(faces.shape[0]):
        used[faces[f, 0]] = 1
        used[faces[f, 1]] = 1
        used[faces[f, 2]] = 1


@kernel
def _usable(points, used, v):
    """Point v is used by a face and finite."""
    return used[v] != 0 and (math.isfinite(points[v, 0]) and math.isfinite(points[v, 1])
                             and math.isfinite(points[v, 2]))


@kernel
def _bounds(points, used, out):
    """out (7,) f8 = bbox min (3), bbox max (3) of the used finite points, then
    their largest distance from the bbox centre.  Returns the count of such points."""
    lo0 = np.inf
    lo1 = np.inf
    lo2 = np.inf
    hi0 = -np.inf
    hi1 = -np.inf
    hi2 = -np.inf
    count = 0
    for v in range(points.shape[0]):
        if not _usable(points, used, v):
            continue
        x = points[v, 0]
        y = points[v, 1]
        z = points[v, 2]
        count += 1
        lo0 = min(lo0, x)
        lo1 = min(lo1, y)
        lo2 = min(lo2, z)
        hi0 = max(hi0, x)
        hi1 = max(hi1, y)
        hi2 = max(hi2, z)
    c0 = 0.5 * lo0 + 0.5 * hi0       # (halves first: no overflow near the float limit)
    c1 = 0.5 * lo1 + 0.5 * hi1
    c2 = 0.5 * lo2 + 0.5 * hi2
    radius = 0.0
    for v in range(points.shape[0]):
        if not _usable(points, used, v):
            continue
        x = points[v, 0]
        y = points[v, 1]
        z = points[v, 2]
        dx = abs(x - c0)
        dy = abs(y - c1)
        dz = abs(z - c2)
        big = max(dx, max(dy, dz))
        if big > 0.0:
            d = big * math.sqrt((dx / big) ** 2 + (dy / big) ** 2 + (dz / big) ** 2)
            radius = max(radius, d)
    out[0] = lo0
    out[1] = lo1
    out[2] = lo2
    out[3] = hi0
    out[4] = hi1
    out[5] = hi2
    out[6] = radius
    return count


@kernel
def _view_extents(points, used, view, ortho, out):
    """out (6,) f8 = min/max of the projected x, y and of the depth -z_eye of
    the used finite points: x' = x_eye / depth (perspective) or x_eye (ortho)."""
    xmin = np.inf
    xmax = -np.inf
    ymin = np.inf
    ymax = -np.inf
    dmin = np.inf
    dmax = -np.inf
    for v in range(points.shape[0]):
        if not _usable(points, used, v):
            continue
        x = points[v, 0]
        y = points[v, 1]
        z = points[v, 2]
        ex = view[0, 0] * x + view[0, 1] * y + view[0, 2] * z + view[0, 3]
        ey = view[1, 0] * x + view[1, 1] * y + view[1, 2] * z + view[1, 3]
        ez = view[2, 0] * x + view[2, 1] * y + view[2, 2] * z + view[2, 3]
        d = -ez
        if ortho:
            px = ex
            py = ey
        else:
            px = ex / d
            py = ey / d
        xmin = min(xmin, px)
        xmax = max(xmax, px)
        ymin = min(ymin, py)
        ymax = max(ymax, py)
        dmin = min(dmin, d)
        dmax = max(dmax, d)
    out[0] = xmin
    out[1] = xmax
    out[2] = ymin
    out[3] = ymax
    out[4] = dmin
    out[5] = dmax
