"""The render pipeline: mesh + settings -> camera, lighting, raster, resolve -> Frame.

:func:`render` is the one call the CLI and the Python API make.  It

1. frames a camera (unless one is given) and resolves the lights;
2. shades (``shade`` timing): per-vertex lit colours for Gouraud, per-face
   colours for flat, the true colours for ``none``;
3. rasterizes (``raster`` timing: transform to clip space, clipping, setup,
   filling of the z-buffer at aa x aa samples per pixel, and resolving each
   screen tile's samples into the 8-bit image as soon as it is drawn, so no
   full-size sample buffers are needed).

The eye-space depth map is computed on first access of :attr:`Frame.depth`,
from the sample at each pixel centre (for an even ``aa`` that needs one more
depth-only pass at one sample per pixel).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from .camera import DEFAULT_AZIMUTH, DEFAULT_ELEVATION, DEFAULT_FOV, Camera, frame
from .hidden import draw_order
from .mesh import Mesh, MeshError, drop_bad_faces
from .workers import Workers

SHADES = ("gouraud", "flat", "none")
DEFAULT_COLOR = (0x5c / 255, 0x9c / 255, 0xd6 / 255)     # #5c9cd6, a soft blue
DEFAULT_BACKGROUND = (1.0, 1.0, 1.0)
DEFAULT_SIZE = (800, 600)
DEFAULT_AA = 3
DEFAULT_MEMORY_BUDGET = 4 << 30        # bytes; $SURFCLI_MAX_MEMORY or max_memory= raise it
STYLES = ("surface", "wireframe", "lines", "surface+lines", "surface+wireframe")
DEFAULT_LINES = (10, 10)               # parameter lines along the first and the second parameter
DEFAULT_LINE_COLOR = (0.0, 0.0, 0.0)
MAX_LINES = 10_000                     # parameter lines each way
MAX_LINE_WIDTH = 64.0                  # pixels
LINE_OFFSET = 0.01                     # lines are drawn this fraction of the bounding radius toward the eye,
LINE_SLOPE = 2.0                       # plus this many times their half width (see line_offsets)


class BudgetError(ValueError):
    """The buffers a render needs would exceed the memory budget."""


@dataclass
class RenderSettings:
    size: tuple[int, int] = DEFAULT_SIZE            # (width, height); a camera's size wins
    shade: str = "gouraud"
    aa: int = DEFAULT_AA
    azimuth: float = DEFAULT_AZIMUTH
    elevation: float = DEFAULT_ELEVATION
    fov: float = DEFAULT_FOV
    ortho: bool = False
    zoom: float = 1.0
    camera: Camera | None = None
    lights: tuple | None = None                       # None: shading.default_lights()
    ambient: float | None = None                      # None: 0.25 (see shading.light_rig)
    color: tuple | None = None                        # None: the mesh's vertex colours, else DEFAULT_COLOR
    back_color: tuple | None = None                   # None: the same as color
    background: tuple = DEFAULT_BACKGROUND
    cull: str = "none"
    hidden: str = "zbuffer"                           # zbuffer | painter | none (see surfcli.hidden)
    style: str = "surface"                            # one of STYLES
    lines: tuple[int, int] = DEFAULT_LINES            # parameter lines (M along x/u, N along y/v)
    line_color: tuple = DEFAULT_LINE_COLOR
    line_width: float = 1.0                           # pixels
    hide_lines: bool = True                           # fill the polygons (wireframe, lines) to hide lines
    fill: tuple | None = None                         # the hiding fill's colour; None: the background
    depth_cue: float = 0.0                            # 0..1: lines fade toward the background with depth
    threads: int | None = None
    max_memory: int | None = None                     # None: $SURFCLI_MAX_MEMORY or DEFAULT_MEMORY_BUDGET

    def image_size(self) -> tuple[int, int]:
        if self.camera is not None:
            return self.camera.width, self.camera.height
        return int(self.size[0]), int(self.size[1])


@dataclass
class Frame:
    color: np.ndarray                  # (H, W, 3) uint8
    camera: Camera
    mesh: Mesh                         # the triangles as rasterized (world space, before culling)
    vertex_colors: np.ndarray | None   # (n, 3) float32 outer-side Gouraud colours, if Gouraud
    back_vertex_colors: np.ndarray | None = None   # (n, 3) float32 inner side's, if Gouraud
    timings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    _depth_ndc: object = None          # callable -> (H, W) float32 NDC depth at pixel centres
    _depth: np.ndarray | None = None

    @property
    def depth(self) -> np.ndarray:
        """(H, W) float32 eye-space depth (-z_eye) at pixel centres, +inf where empty."""
        if self._depth is None:
            t = time.perf_counter()
            self._depth = self.camera.eye_depth(self._depth_ndc())
            self.timings["depth"] = time.perf_counter() - t
        return self._depth

    def save(self, path) -> None:
        from .output import check_output_path, write_image
        write_image(check_output_path(path, "image"), self.color)


def memory_budget(settings: RenderSettings) -> int:
    if settings.max_memory is not None:
        return int(settings.max_memory)
    env = os.environ.get("SURFCLI_MAX_MEMORY", "").strip()
    if env:
        return parse_bytes(env)
    return DEFAULT_MEMORY_BUDGET


def parse_bytes(text: str) -> int:
    """'512M', '4G', '1.5GiB', '1000000' -> bytes."""
    t = text.strip().upper().removesuffix("IB").removesuffix("B")
    mult = 1
    for suffix, m in (("K", 1 << 10), ("M", 1 << 20), ("G", 1 << 30), ("T", 1 << 40)):
        if t.endswith(suffix):
            t, mult = t[:-1], m
            break
    try:
        value = float(t) * mult
    except ValueError:
        raise ValueError(f"cannot read {text!r} as a size in bytes (e.g. 512M, 4G)") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"a memory budget must be positive, got {text!r}")
    return int(value)


def estimate_render_bytes(width: int, height: int, aa: int, n_vertices: int, n_faces: int,
                          n_varyings: int = 3) -> int:
    """Peak bytes of the buffers a render allocates (samples, vertices, triangles)."""
    samples = width * aa * height * aa
    per_sample = 4 + 4 + 4 * n_varyings           # depth, prim, varyings
    per_vertex = 8 * 3 + 8 * 4 + 8 * 4 + 4 * 2 * n_varyings + 4 * 3 + 1
    per_face = 4 * 3 + 12 + 4 + 16 + 1 + 4 * 2 + 12 * 3
    return samples * per_sample + width * height * 3 + n_vertices * per_vertex + n_faces * per_face


def render_varyings(settings: RenderSettings) -> int:
    """Per-sample float planes the budget counts: 3 colours, and a line buffer with lines."""
    return 3 if settings.style == "surface" else 4


def check_budget(width, height, aa, n_vertices, n_faces, settings: RenderSettings) -> None:
    need = estimate_render_bytes(width, height, aa, n_vertices, n_faces, render_varyings(settings))
    budget = memory_budget(settings)
    if need > budget:
        raise BudgetError(
            f"this render needs about {format_bytes(need)} of buffers ({width}x{height} pixels, "
            f"aa {aa}, {n_faces} triangles), over the budget of {format_bytes(budget)}; "
            "raise it with --max-memory or SURFCLI_MAX_MEMORY")


def format_bytes(n: float) -> str:
    """1536 -> '1.5 KiB'; huge counts stay readable ('1.2e+27 EiB')."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} EiB" if n < 1e6 else f"{n:.3g} EiB"


def used_mask(mesh: Mesh) -> np.ndarray:
    """(n,) uint8: 1 for the vertices that faces use."""
    from .kernels import registry
    used = np.empty(mesh.n_vertices, dtype=np.uint8)
    registry.get()._used_mask(mesh.faces, used)
    return used


def bounding_sphere(points: np.ndarray, used: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """(centre (3,) float64, radius) of the (used) finite rows of points (k, 3): bbox centre."""
    from .camera import bounds
    lo, hi, r = bounds(points, used)
    return 0.5 * lo + 0.5 * hi, (r if r > 0 else 1.0)


def rgb(color, dtype=np.float64) -> np.ndarray:
    """(3,) the RGB of a settings colour (3 numbers, or 4 with alpha: alpha is not drawn yet)."""
    return np.asarray(color, dtype=dtype)[:3].copy()


def _base_colors(mesh: Mesh, settings: RenderSettings):
    """True colours (front, back): each (3,) or (n, 3) float64.

    The inner side's default is the file's inner-side colours (a PLY file
    surfcli wrote) when the file has them and --color does not replace the
    file's colours, else the outer side's colour.
    """
    if settings.color is not None:
        front = rgb(settings.color)
    elif mesh.colors is not None:
        front = mesh.colors[:, :3].astype(np.float64) / 255.0
    else:
        front = np.asarray(DEFAULT_COLOR, dtype=np.float64)
    if settings.back_color is not None:
        back = rgb(settings.back_color)
    elif settings.color is None and mesh.back_colors is not None:
        back = mesh.back_colors[:, :3].astype(np.float64) / 255.0
    else:
        back = front
    return front, back


def prelit_sides(mesh: Mesh, settings: RenderSettings) -> tuple[bool, bool]:
    """(front, back): whether each side's colours are the file's already-lit ones, drawn as they are.

    A mesh file surfcli wrote from a Gouraud render says so in its header
    (``surfcli colors=lit``); its colours are then the picture's, and lighting
    them again would darken them.  --color (--back-color for the inner side)
    replaces them with a true colour that is lit as usual.
    """
    if not (mesh.extras.get("lit") and mesh.colors is not None and settings.color is None):
        return False, False
    return True, settings.back_color is None


def _prelit(mesh: Mesh, settings: RenderSettings, lit, true):
    """The lit colours (front, back) with the sides prelit_sides names replaced by their true colours
    (the file's, already lit, per vertex or per face as ``lit``), as float32."""
    use = prelit_sides(mesh, settings)
    return tuple(np.ascontiguousarray(t, dtype=np.float32) if u else c for u, c, t in zip(use, lit, true))


def _lights(settings: RenderSettings, camera: Camera, sphere):
    from .shading import light_rig, resolve_lights
    center, radius = sphere
    return resolve_lights(light_rig(settings.lights, settings.ambient), camera.view, center, radius)


def shade_vertices(mesh: Mesh, camera: Camera, settings: RenderSettings, sphere, workers=None):
    """Gouraud: per-vertex lit colours, (n, 3) float32 for the outer and inner side.

    sphere: (centre, radius) of the object, for the lights' automatic values.
    """
    from .shading import shade_points
    lights = _lights(settings, camera, sphere)
    front, back = _base_colors(mesh, settings)
    lit = shade_points(mesh.vertices, mesh.vertex_normals(), lights, front, back, workers)
    return _prelit(mesh, settings, lit, (front, back))


def shade_faces(mesh: Mesh, camera: Camera, settings: RenderSettings, sphere, workers=None):
    """Flat: one lit colour per face and side, (m, 3) float32 each, from the seed's face normal."""
    from .shading import shade_points
    lights = _lights(settings, camera, sphere)
    f = mesh.faces
    centroids = (mesh.vertices[f[:, 0]] + mesh.vertices[f[:, 1]] + mesh.vertices[f[:, 2]]) / 3.0
    front, back = _base_colors(mesh, settings)
    if front.ndim == 2:
        front = (front[f[:, 0]] + front[f[:, 1]] + front[f[:, 2]]) / 3.0
    if back.ndim == 2:
        back = (back[f[:, 0]] + back[f[:, 1]] + back[f[:, 2]]) / 3.0
    lit = shade_points(centroids, mesh.face_normals(), lights, front, back, workers)
    return _prelit(mesh, settings, lit, (front, back))


def validate_settings(settings: RenderSettings) -> None:
    if settings.shade not in SHADES:
        raise ValueError(f"shade must be one of {', '.join(SHADES)}, got {settings.shade!r}")
    from .hidden import HIDDEN
    if settings.hidden not in HIDDEN:
        raise ValueError(f"hidden must be one of {', '.join(HIDDEN)}, got {settings.hidden!r}")
    if settings.style not in STYLES:
        raise ValueError(f"style must be one of {', '.join(STYLES)}, got {settings.style!r}")
    try:
        m, n = (int(settings.lines[0]), int(settings.lines[1]))
        if len(settings.lines) != 2 or (m, n) != tuple(settings.lines):
            raise ValueError
    except (TypeError, ValueError, IndexError):
        raise ValueError(f"lines must be two whole numbers (M, N), got {settings.lines!r}") from None
    if not (0 <= m <= MAX_LINES and 0 <= n <= MAX_LINES) or m + n == 0:
        raise ValueError(f"lines M x N must each be 0..{MAX_LINES} and not both 0, got {m}x{n}")
    if not (math.isfinite(settings.line_width) and 0 < settings.line_width <= MAX_LINE_WIDTH):
        raise ValueError(f"line width must be above 0 and at most {MAX_LINE_WIDTH:g} pixels, "
                         f"got {settings.line_width!r}")
    if not (math.isfinite(settings.depth_cue) and 0 <= settings.depth_cue <= 1):
        raise ValueError(f"depth cue must be between 0 and 1, got {settings.depth_cue!r}")
    if int(settings.aa) != settings.aa or settings.aa < 1:
        raise ValueError(f"aa must be a whole number >= 1, got {settings.aa!r}")
    w, h = settings.image_size()
    if w < 1 or h < 1:
        raise ValueError(f"image size must be at least 1x1, got {w}x{h}")
    if not (0 < settings.fov < 180):
        raise ValueError(f"fov must be between 0 and 180 degrees, got {settings.fov!r}")
    if not (math.isfinite(settings.zoom) and settings.zoom > 0):
        raise ValueError(f"zoom must be a positive number, got {settings.zoom!r}")
    for name in ("azimuth", "elevation"):
        if not math.isfinite(getattr(settings, name)):
            raise ValueError(f"{name} must be finite")
    from .shading import light_rig
    light_rig(settings.lights, settings.ambient)           # ambient given twice, or not a level


def render(mesh: Mesh, settings: RenderSettings | None = None) -> Frame:
    """Render a mesh into a :class:`Frame` (see the module docstring)."""
    from . import raster
    from .kernels import warm
    from .kernels.modes import MODE_CONSTANT, MODE_FACE, MODE_VARYINGS

    settings = settings or RenderSettings()
    validate_settings(settings)
    timings: dict = {}
    compiled, seconds = warm.ensure_compiled()
    if seconds is not None:
        timings["compile" if compiled else "jit-load"] = seconds

    faces = drop_bad_faces(mesh.vertices, mesh.faces)
    if len(faces) == 0:
        raise MeshError("nothing to draw: no valid triangles")
    if len(faces) != mesh.n_faces:
        mesh = mesh.with_(faces=faces)
    aa = int(settings.aa)
    width, height = settings.image_size()
    check_budget(width, height, aa, mesh.n_vertices, mesh.n_faces, settings)

    used = used_mask(mesh)
    sphere = bounding_sphere(mesh.vertices, used)
    camera = settings.camera
    if camera is None:
        camera = frame(mesh.vertices, width, height, settings.azimuth, settings.elevation, settings.fov,
                       settings.ortho, settings.zoom, used=used)
    with Workers(settings.threads) as workers:
        t = time.perf_counter()
        vertex_colors = back_vertex_colors = None
        face_f = face_b = np.zeros((1, 3), dtype=np.float32)
        var_f = var_b = None
        front, back = _base_colors(mesh, settings)
        surface = settings.style.startswith("surface")
        if not surface:                    # only the hiding fill (or nothing) under the lines
            front = back = rgb(settings.background if settings.fill is None else settings.fill)
            mode = MODE_CONSTANT
        elif settings.shade == "gouraud":
            var_f, var_b = shade_vertices(mesh, camera, settings, sphere, workers)
            vertex_colors, back_vertex_colors = var_f, var_b
            mode = MODE_VARYINGS
        elif settings.shade == "flat":
            face_f, face_b = shade_faces(mesh, camera, settings, sphere, workers)
            mode = MODE_FACE
        elif front.ndim == 2 or back.ndim == 2:
            n = mesh.n_vertices
            var_f = np.ascontiguousarray(np.broadcast_to(front, (n, 3)), dtype=np.float32)
            var_b = np.ascontiguousarray(np.broadcast_to(back, (n, 3)), dtype=np.float32)
            mode = MODE_VARYINGS
        else:
            mode = MODE_CONSTANT
        timings["shade"] = time.perf_counter() - t

        t = time.perf_counter()
        # hidden surfaces: the z-buffer, or no depth test and the faces in drawing order
        order = draw_order(mesh, camera, settings.hidden)
        draw_faces = mesh.faces
        if order is not None:
            draw_faces = np.ascontiguousarray(mesh.faces[order])
            if mode == MODE_FACE:          # flat colours are looked up by primitive id (2 face + back)
                face_f = np.ascontiguousarray(face_f[order])
                face_b = np.ascontiguousarray(face_b[order])
        depth_test = settings.hidden == "zbuffer"
        mvp = camera.view_projection()
        cf = np.asarray(front if front.ndim == 1 else DEFAULT_COLOR, dtype=np.float32)
        cb = np.asarray(back if back.ndim == 1 else DEFAULT_COLOR, dtype=np.float32)
        if settings.style != "surface":
            color, depth_ndc, rstats = _render_lines(
                mesh, draw_faces, camera, settings, sphere, width, height, aa, mvp, var_f, var_b, mode,
                face_f, face_b, cf, cb, depth_test, surface or settings.hide_lines, workers)
            timings["raster"] = time.perf_counter() - t
            stats = dict(rstats)
            stats["vertices"] = mesh.n_vertices
            _warn_if_empty(stats, settings)
            return Frame(color=color, camera=camera, mesh=mesh, vertex_colors=vertex_colors,
                         back_vertex_colors=back_vertex_colors, timings=timings, stats=stats,
                         _depth_ndc=depth_ndc)
        color, centre_depth, rstats = raster.rasterize_resolved(
            mesh.vertices, draw_faces, width, height, aa, mvp, var_f, None if var_b is var_f else var_b,
            cull=settings.cull, depth_test=depth_test, mode=mode, face_front=face_f, face_back=face_b, const_front=cf,
            const_back=cb, background=rgb(settings.background), workers=workers)
        timings["raster"] = time.perf_counter() - t

    def depth_ndc():
        if centre_depth is not None:
            return centre_depth
        one = raster.rasterize(mesh.vertices, draw_faces, width, height, cull=settings.cull,
                               depth_test=depth_test, threads=settings.threads, matrix=mvp)
        return one.depth

    stats = dict(rstats)
    stats["vertices"] = mesh.n_vertices
    _warn_if_empty(stats, settings)
    return Frame(color=color, camera=camera, mesh=mesh, vertex_colors=vertex_colors,
                 back_vertex_colors=back_vertex_colors, timings=timings, stats=stats, _depth_ndc=depth_ndc)


def _warn_if_empty(stats: dict, settings: RenderSettings) -> None:
    """A SurfcliWarning when the picture is only the background, saying why it probably is."""
    if stats.get("fragments", 0) or stats.get("line_samples", 0):
        return
    from .notices import warn
    n = stats.get("triangles", 0)
    drawn = stats.get("drawn", 0)
    if n and stats.get("culled", 0) >= n:
        why = f"--cull {settings.cull} removed {'the triangle' if n == 1 else f'all {n} triangles'} (facing the other way)"
    elif drawn == 0:
        why = (f"{'the triangle covers no pixel' if n == 1 else f'none of the {n} triangles covers a pixel'}: "
               "the surface is seen edge-on (a flat surface at --elevation 0) or lies outside the camera's view")
    else:
        why = f"{'the triangle in view covers' if drawn == 1 else f'the {drawn} triangles in view cover'} no sample (too thin)"
    warn(f"nothing is visible: {why}; the image shows only the background")


def wireframe_edges(faces: np.ndarray) -> np.ndarray:
    """(e, 2) int32: every edge of the triangles once."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0).astype(np.int32)


def line_geometry(mesh: Mesh, style: str):
    """(points (k, 3) float64, segments (s, 2) int32) of the lines a style draws.

    wireframe styles: the triangles' edges.  lines styles: the parameter lines
    a source left in ``mesh.extras["lines"]`` (graphs and parametric
    surfaces); a mesh file has no parameters, so its lines are its edges.
    """
    if style.endswith("lines") and mesh.extras.get("lines") is not None:
        points, segments = mesh.extras["lines"]
        return np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(segments, dtype=np.int32)
    return mesh.vertices, wireframe_edges(mesh.faces)


def _toward_eye(points: np.ndarray, camera: Camera, offset) -> np.ndarray:
    """points moved by offset (scalar or (n,)) along their rays toward the eye (their pixels stay the same)."""
    from .hidden import _viewpoint
    eye, direction = _viewpoint(camera)
    offset = np.broadcast_to(np.asarray(offset, dtype=np.float64), (len(points),))[:, None]
    if eye is None:
        return points - offset * (direction / np.linalg.norm(direction))
    d = eye - points
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):     # far points: n = inf, not moved
        n = np.linalg.norm(d, axis=1, keepdims=True)
        step = np.where(n > offset, offset / n, 0.0)
    return points + step * d


def line_offsets(eye_depth: np.ndarray, camera: Camera, radius: float, line_width: float) -> np.ndarray:
    """How far each line point is drawn toward the eye: LINE_OFFSET of the bounding radius, plus
    LINE_SLOPE x (half the line width + half a pixel) in world units at the point's depth, so that
    a wide line's samples beside the curve stay in front of a surface sloping up to about 60 degrees."""
    p = camera.projection
    perspective = abs(p[3, 2]) > abs(p[3, 3])
    size = 2.0 / (abs(p[1, 1]) * camera.height)            # a pixel's height at eye depth 1 (or anywhere: ortho)
    pixel = size * np.abs(eye_depth) if perspective else np.full(len(eye_depth), size)
    pixel = np.where(np.isfinite(pixel), pixel, 0.0)
    offset = LINE_OFFSET * radius + LINE_SLOPE * (0.5 * line_width + 0.5) * pixel
    # never across the near plane, where the clipping would cut the line away
    near = np.linalg.inv(p) @ np.array([0.0, 0.0, -1.0, 1.0])
    near_depth = -near[2] / near[3]
    with np.errstate(invalid="ignore"):
        room = np.maximum(0.5 * (eye_depth - near_depth), 0.0)
    return np.where(np.isfinite(room), np.minimum(offset, room), 0.0)


def _render_lines(mesh, draw_faces, camera, settings, sphere, width, height, aa, mvp, var_f, var_b, mode,
                  face_f, face_b, cf, cb, depth_test, polygons, workers):
    """The styles with lines: whole-frame sample buffers, polygons first, then lines, then the resolve.

    Returns (color, depth_ndc callable, stats).
    """
    from . import raster
    points, segments = line_geometry(mesh, settings.style)
    centre, radius = sphere
    v = camera.view
    eye_depth = -(points @ v[2, :3] + v[2, 3])
    if settings.depth_cue > 0:
        near = -(centre @ v[2, :3] + v[2, 3]) - radius
        cue = settings.depth_cue * np.clip((eye_depth - near) / (2.0 * radius), 0.0, 1.0)
        cue = np.where(np.isfinite(cue), cue, 0.0)
    else:
        cue = np.zeros(len(points))
    moved = _toward_eye(points, camera, line_offsets(eye_depth, camera, radius, settings.line_width))

    def draw(a, colours, pool):
        Ws, Hs = width * a, height * a
        if polygons:
            target = raster.rasterize(mesh.vertices, draw_faces, Ws, Hs,
                                      varyings=var_f if colours else None,
                                      varyings_back=(None if var_b is var_f else var_b) if colours else None,
                                      cull=settings.cull, depth_test=depth_test, threads=settings.threads,
                                      workers=pool, matrix=mvp)
        else:
            target = raster.new_target(Ws, Hs, var_f.shape[1] if (colours and var_f is not None) else 0)
        lbuf = np.full((Hs, Ws), -1.0, dtype=np.float32)
        drawn = raster.rasterize_lines(moved, segments, target.depth, lbuf, mvp, 0.5 * settings.line_width * a,
                                       cue=cue)
        return target, lbuf, drawn

    target, lbuf, drawn = draw(aa, True, workers)
    color = np.empty((height, width, 3), dtype=np.uint8)
    from .kernels import registry
    bg = rgb(settings.background, np.float32)
    registry.get()._resolve_lines(target.prim, target.planes, np.ascontiguousarray(face_f, dtype=np.float32),
                                  np.ascontiguousarray(face_b, dtype=np.float32), cf.reshape(1, 3),
                                  cb.reshape(1, 3), int(mode), bg, int(aa), lbuf,
                                  rgb(settings.line_color, np.float32), color)
    centre_depth = target.depth[aa // 2::aa, aa // 2::aa].copy() if aa % 2 == 1 else None

    def depth_ndc():
        if centre_depth is not None:
            return centre_depth
        return draw(1, False, None)[0].depth       # later, when the render's thread pool is closed

    stats = dict(target.stats)
    stats["lines"] = len(segments)
    stats["line_samples"] = drawn
    return color, depth_ndc, stats
