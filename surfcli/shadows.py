"""Shadows and the floor: the shadow maps' passes before the main render, and the ground plane.

``--shadows`` casts shadows from every directional, point and parallel-point
light (ambient light casts none).  Each such light gets its own depth-only
passes before the main render, with the ordinary fill (:func:`surfcli.raster.rasterize`):

* directional and parallel-point lights: one orthographic map, looking along
  the light's direction, fitted to the object's footprint seen from the light
  (nothing outside it can shadow anything: the floor casts no shadow on
  itself), with a texel of 1 / :func:`map_size` of the footprint's longer side;
* point lights: a cube map, six 90-degree perspective faces around the lamp
  (each with a one-texel margin, so that every filter tap of a receiver stays
  on its face), storing the depth along the face's axis.

The maps hold world-unit depths (see :mod:`surfcli.kernels.shadow` for the
lookup, its slope-scaled bias and percentage-closer filter).  Faces with an
opacity below 1 (``face_alpha``) are left out of the depth maps and drawn
instead into per-texel lists of (depth, transmission), so that each
transparent surface a ray crosses lets (1 - alpha) of the light through.

``--floor`` (:func:`add_floor`) adds a square ground plane at the bottom of the
object's bounding box along world z, FLOOR_HALF_WIDTH bounding radii from
the centre each way.
"""

from __future__ import annotations

import math

import numpy as np

SHADOW_KINDS = ("directional", "point", "parallel-point")
FLOOR_HALF_WIDTH = 2.5          # bounding radii from the object's centre to the floor's edges
FLOOR_CELLS = 16                # the floor is a FLOOR_CELLS x FLOOR_CELLS grid (Gouraud lights its vertices)
DEFAULT_FLOOR_COLOR = (0.85, 0.85, 0.85)
MAX_SOFTNESS = 45.0             # degrees
SLOPE_CAP = 200.0               # as surfcli.kernels.shadow.SLOPE_CAP
BIAS = 1.0                      # texels, plus SLOPE tan(angle to the light) texels (see kernels.shadow)
SLOPE = 2.0
EPS = 1e-5                      # of the scene's bounding radius (float32 depths and positions)


def map_size(width: int, height: int) -> int:
    """Texels along the longer side of a directional light's map: half the image's longer side, 512..4096.
    The object's footprint seen from the light is about its bounding box, which the default camera
    fits into the picture's shorter side: at 16:9 a texel is then about a pixel, and the bilinear
    filter puts a hard shadow's outline within half a texel of the exact one."""
    return int(min(max(max(width, height) // 2, 512), 4096))


def cube_size(width: int, height: int) -> int:
    """Texels along a side of each face of a point light's cube map: twice the image's longer side, 512..2048."""
    return int(min(max(2 * max(width, height), 512), 2048)) // 4 * 4


def casting(lights) -> list[int]:
    """The indices of the lights (WorldLight) that cast shadows."""
    return [i for i, light in enumerate(lights) if light.kind in SHADOW_KINDS and light.intensity > 0]


def planned_maps(settings, lights) -> tuple:
    """(texels, varying planes) of each shadow map's pass, for the memory budget (Plan.shadow_maps)."""
    width, height = settings.image_size()
    out = []
    for i in casting(lights):
        if lights[i].kind == "point":
            n = cube_size(width, height)
            out.extend([(n * n, 1)] * 6)
        else:
            n = map_size(width, height)
            out.append((n * n, 0))
    return tuple(out)


# ---------------------------------------------------------------------------
# the floor

def add_floor(mesh, used: np.ndarray, sphere, color):
    """(mesh with the floor, number of floor faces, number of floor vertices): the floor's faces
    first (so that drawn face ids 0..k-1 are the floor), its vertices last (so that per-vertex
    arrays of the object keep their rows).  Per-vertex colours, texture coordinates and
    materials are extended: the floor's vertex colours are `color`, its texture coordinates 0,
    and its faces take an extra untextured material of `color`."""
    from .camera import bounds
    lo, hi, _ = bounds(mesh.vertices, used)
    centre, radius = sphere
    h = FLOOR_HALF_WIDTH * radius
    k = FLOOR_CELLS
    s = np.linspace(-h, h, k + 1)
    gx, gy = np.meshgrid(centre[0] + s, centre[1] + s, indexing="xy")
    floor_v = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, lo[2])], axis=1)
    n0 = mesh.n_vertices
    idx = np.arange((k + 1) * (k + 1)).reshape(k + 1, k + 1) + n0
    a = idx[:-1, :-1].ravel()
    b = idx[:-1, 1:].ravel()
    c = idx[1:, 1:].ravel()
    d = idx[1:, :-1].ravel()
    floor_f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int32)   # +z side out
    nf = len(floor_f)
    nv = len(floor_v)
    changes = {"vertices": np.concatenate([mesh.vertices, floor_v]),
               "faces": np.concatenate([floor_f, mesh.faces]), "grid": None}
    rgba = np.round(np.append(np.asarray(color, dtype=np.float64)[:3], 1.0) * 255).astype(np.uint8)
    for name in ("colors", "back_colors"):
        arr = getattr(mesh, name)
        if arr is not None:
            changes[name] = np.concatenate([arr, np.broadcast_to(rgba, (nv, 4))])
    if mesh.normals is not None:
        changes["normals"] = np.concatenate([mesh.normals, np.tile(np.float32([0, 0, 1]), (nv, 1))])
    if mesh.uv is not None:
        changes["uv"] = np.concatenate([mesh.uv, np.zeros((nv, 2), dtype=np.float32)])
    if mesh.materials:
        from .texture import Material
        floor_mat = Material(name="floor", color=tuple(np.append(np.asarray(color, dtype=np.float64)[:3], 1.0)))
        changes["materials"] = tuple(mesh.materials) + (floor_mat,)
        changes["face_material"] = np.concatenate([np.full(nf, len(mesh.materials), dtype=np.int32),
                                                   mesh.face_material])
    extras = dict(mesh.extras)
    values = extras.get("color_values")
    if values is not None:
        extras["color_values"] = np.concatenate([np.asarray(values, dtype=np.float64).ravel(), np.full(nv, np.nan)])
    extras["floor"] = (nf, nv)
    changes["extras"] = extras
    return mesh.with_(**changes), nf, nv


# ---------------------------------------------------------------------------
# the maps

def apply(points: np.ndarray, m: np.ndarray, t=0.0) -> np.ndarray:
    """points (n, 3) @ m.T + t, column by column (no BLAS call: its threads would compete with the
    render's), float64."""
    p = np.asarray(points, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64).reshape(-1, 3)
    out = np.einsum("ij,kj->ik", p, m, optimize=False)
    out += t
    return out


def vertex_bias(points, cosine, row, view) -> np.ndarray:
    """(k,) float32: the slope-scaled bias of shadow_info row `row` at points (world) whose normals
    make `cosine` with the direction to the light, signed as the cosine (<= 0: facing away), in
    the map's depth units: what :func:`surfcli.kernels.shadow._shadow_pass` computes per sample from
    a normal, made once per vertex (a point light's texel taken at the distance to the lamp, at
    least the depth along any cube face's axis)."""
    from .kernels import program as K
    c = np.clip(np.abs(cosine), 1.0 / SLOPE_CAP, 1.0)
    tan_a = np.sqrt(np.maximum(1.0 - c * c, 0.0)) / c
    texel = row[K.S_TEXEL]
    if row[K.S_KIND] == K.SMAP_CUBE:
        lamp = np.linalg.solve(view[:3, :3], row[K.S_M:K.S_M + 3] - view[:3, 3])      # eye -> world
        texel = texel * np.linalg.norm(np.asarray(points, dtype=np.float64) - lamp, axis=1)
    b = texel * (row[K.S_BIAS] + row[K.S_SLOPE] * tan_a) + row[K.S_EPS]
    return np.where(cosine > 0, b, -b).astype(np.float32)


def blocked(depth: np.ndarray) -> np.ndarray:
    """(nv, nu) map -> its texels in 4 x 4 blocks (see surfcli.kernels.shadow._block), flat."""
    nv, nu = depth.shape
    return np.ascontiguousarray(depth.reshape(nv // 4, 4, nu // 4, 4).transpose(0, 2, 1, 3)).ravel()


def _basis(e: np.ndarray):
    """Two unit vectors completing unit e to an orthonormal basis."""
    a = np.array([1.0, 0.0, 0.0]) if abs(e[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    ru = np.cross(a, e)
    ru /= np.linalg.norm(ru)
    rv = np.cross(e, ru)
    return ru, rv


def build(vertices, faces, used_object, face_alpha, lights, view, scene_radius, size, softness=0.0,
          workers=None, threads=None):
    """The shadow program arrays (shadow_maps (f4), shadow_index (i8), shadow_info (ns, S_COLS) f8) for
    the casting lights among `lights` (WorldLight, world space), the camera's `view` (world -> eye).

    vertices (n, 3) f8 / faces (m, 3) i4: the whole scene (floor included); used_object (n,) u1: the
    object's vertices (an orthographic map's footprint); face_alpha (m,) f4 or None (opaque); size: the
    image's (width, height); softness: the lights' angular radius in degrees (0: hard)."""
    from .kernels import program as K
    from .kernels import registry
    from . import raster
    from .camera import _perspective_window
    kr = registry.get()
    width, height = size
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    view = np.asarray(view, dtype=np.float64)
    inv_view = np.linalg.inv(view)
    rot = view[:3, :3]
    soft = math.tan(math.radians(softness)) if softness > 0 else 0.0
    eps = EPS * scene_radius
    transparent = None
    if face_alpha is not None:
        face_alpha = np.ascontiguousarray(face_alpha, dtype=np.float32)
        transparent = face_alpha < 1.0
        if not transparent.any():
            transparent = None
    opaque_faces = faces if transparent is None else np.ascontiguousarray(faces[~transparent])
    layer_valid = None if transparent is None else transparent.astype(np.uint8)
    used_object = np.ascontiguousarray(used_object, dtype=np.uint8)
    fin = None
    others = None

    maps, index, rows = [], [], []
    n_maps = 0
    n_index = 0

    def lists(pts, nu, nv, persp, base_entries):
        """The transparent casters' lists of one map: (starts (nu nv + 1,) i8 global, data (2 k,) f4)."""
        start = np.zeros(nu * nv + 1, dtype=np.int64)
        dummy_i = np.zeros(1, dtype=np.int64)
        dummy_f = np.zeros(2, dtype=np.float32)
        kr._layer_count(pts, faces, valid_now, nu, nv, persp, start, dummy_i, dummy_f, face_alpha, False)
        np.cumsum(start, out=start)
        data = np.empty(2 * int(start[-1]), dtype=np.float32)
        cursor = start[:-1].copy()
        kr._layer_count(pts, faces, valid_now, nu, nv, persp, start, cursor, data, face_alpha, True)
        kr._layer_sort(start, data)
        return start + base_entries, data

    for li in casting(lights):
        light = lights[li]
        row = np.zeros(K.S_COLS)
        row[K.S_LIGHT] = li
        row[K.S_BIAS] = BIAS
        row[K.S_SLOPE] = SLOPE
        row[K.S_SOFT] = soft
        row[K.S_EPS] = eps
        if light.kind == "point":
            n = cube_size(width, height)
            P = np.asarray(light.position, dtype=np.float64)
            if fin is None:
                fin = np.isfinite(vertices).all(axis=1)
            d_all = np.linalg.norm(vertices[fin] - P, axis=1)
            far = float(d_all.max()) * 1.01 + eps if len(d_all) else 1.0
            near = max(1e-4 * scene_radius, 1e-7 * far)
            row[K.S_KIND] = K.SMAP_CUBE
            row[K.S_NU] = row[K.S_NV] = n
            row[K.S_OFFSET] = n_maps
            row[K.S_TEXEL] = 2.0 / (n - 2)
            row[K.S_UNIT] = 1.0
            row[K.S_M:K.S_M + 3] = rot @ P + view[:3, 3]
            sx = (n - 2) / n
            proj = _perspective_window(sx, sx, 0.0, 0.0, near, far)
            face_starts, face_data = [], []
            entries = 0
            for F, R, U in K.CUBE_FACES:
                Fw, Rw, Uw = (rot.T @ np.asarray(a) for a in (F, R, U))
                fv = np.eye(4)
                fv[0, :3], fv[1, :3], fv[2, :3] = Rw, Uw, -Fw
                fv[:3, 3] = -fv[:3, :3] @ P
                m_axis = apply(vertices, Fw, -float(Fw @ P)).astype(np.float32)
                target = raster.rasterize(vertices, opaque_faces, n, n, varyings=m_axis, cull="none",
                                          threads=threads, workers=workers, matrix=proj @ fv)
                depth = np.where(target.prim >= 0, target.planes[0], np.float32(np.inf))
                maps.append(blocked(depth))
                n_maps += n * n
                if transparent is not None:
                    r = apply(vertices, np.array([Rw, Uw, Fw]), -np.array([Rw, Uw, Fw]) @ P)
                    mm = r[:, 2]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        pts = np.stack([r[:, 0] / mm * (0.5 * (n - 2)) + 0.5 * n,
                                        0.5 * n - r[:, 1] / mm * (0.5 * (n - 2)), mm], axis=1)
                    ok = (mm > near) & fin
                    valid_now = (layer_valid & ok[faces].all(axis=1)).astype(np.uint8)
                    start, data = lists(np.ascontiguousarray(pts), n, n, True, entries)
                    entries += len(data) // 2
                    face_starts.append(start)
                    face_data.append(data)
            if transparent is not None:
                row[K.S_LISTS] = n_index
                row[K.S_LIST_DATA] = n_maps
                index.extend(face_starts)
                n_index += sum(len(s) for s in face_starts)
                maps.extend(face_data)
                n_maps += sum(len(d) for d in face_data)
            else:
                row[K.S_LISTS] = -1
        else:
            e = np.asarray(light.direction, dtype=np.float64)
            e = e / np.linalg.norm(e)
            ru, rv = _basis(e)
            # the object's footprint seen from the light, and the whole scene's depth range along it
            light_view = np.eye(4)
            light_view[0, :3], light_view[1, :3], light_view[2, :3] = ru, rv, e
            ext = np.empty(6)
            kr._view_extents(vertices, used_object, light_view, True, ext)
            u0, u1, v0, v1 = (float(x) for x in ext[:4])
            depth_lo, depth_hi = float(ext[4]), float(ext[5])
            if others is None:                     # the rest (the floor): a few vertices
                others = vertices[used_object == 0]
                others = others[np.isfinite(others).all(axis=1)]
            if len(others):
                d_rest = -(others @ e)
                depth_lo, depth_hi = min(depth_lo, float(d_rest.min())), max(depth_hi, float(d_rest.max()))
            if not (math.isfinite(u0) and math.isfinite(depth_lo)):
                continue
            n = map_size(width, height)
            texel = max(u1 - u0, v1 - v0, 1e-12 * scene_radius) / (n - 4)
            nu = -(-(int(math.ceil((u1 - u0) / texel)) + 4) // 4) * 4
            nv = -(-(int(math.ceil((v1 - v0) / texel)) + 4) // 4) * 4
            u0 -= 2 * texel
            v0 -= 2 * texel
            pad = 0.01 * scene_radius
            dmin = depth_lo - pad
            dmax = depth_hi + pad
            # world -> (u texels, v texels, depth from dmin)
            L = np.zeros((3, 4))
            L[0, :3], L[0, 3] = ru / texel, -u0 / texel
            L[1, :3], L[1, 3] = rv / texel, -v0 / texel
            L[2, :3], L[2, 3] = -e, -dmin
            # clip: x = 2 u / nu - 1, y = 1 - 2 v / nv, z = 2 depth / (dmax - dmin) - 1
            span = dmax - dmin
            C = np.array([[2.0 / nu, 0, 0, -1.0], [0, -2.0 / nv, 0, 1.0], [0, 0, 2.0 / span, -1.0],
                          [0, 0, 0, 1.0]])
            Lh = np.vstack([L, [0, 0, 0, 1.0]])
            from .kernels.program import OP_DEPTH
            target = raster.rasterize(vertices, opaque_faces, nu, nv, cull="none", op=OP_DEPTH, threads=threads,
                                      workers=workers, matrix=C @ Lh)
            # the map keeps the fill's NDC depth; the receiver's depth is mapped to the same units
            depth = target.depth
            to_ndc = 2.0 / span
            L[2] *= to_ndc
            L[2, 3] -= 1.0
            row[K.S_EPS] = eps * to_ndc
            row[K.S_BIAS] = BIAS * to_ndc
            row[K.S_SLOPE] = SLOPE * to_ndc
            row[K.S_UNIT] = 0.5 * span
            row[K.S_KIND] = K.SMAP_ORTHO
            row[K.S_NU] = nu
            row[K.S_NV] = nv
            row[K.S_OFFSET] = n_maps
            row[K.S_TEXEL] = texel
            M = L @ inv_view                       # eye -> map
            row[K.S_M:K.S_M + 12] = M.ravel()
            row[K.S_DIR:K.S_DIR + 3] = rot @ e
            maps.append(blocked(depth))
            n_maps += nu * nv
            row[K.S_LISTS] = -1
            if transparent is not None:
                pts = np.ascontiguousarray(apply(vertices, L[:, :3], L[:, 3]))
                valid_now = layer_valid
                start, data = lists(pts, nu, nv, False, 0)
                row[K.S_LISTS] = n_index
                row[K.S_LIST_DATA] = n_maps
                index.append(start)
                n_index += len(start)
                maps.append(data)
                n_maps += len(data)
        rows.append(row)
    if not rows:
        return None
    smaps = np.ascontiguousarray(maps[0] if len(maps) == 1 else np.concatenate(maps), dtype=np.float32).ravel()
    sindex = np.ascontiguousarray(np.concatenate(index) if index else np.zeros(1), dtype=np.int64)
    return smaps, sindex, np.ascontiguousarray(np.array(rows), dtype=np.float64)
