"""The render pipeline: mesh + settings -> camera, lighting, raster, resolve -> Frame.

:func:`render` is the one call the CLI and the Python API make.  It

1. frames a camera (unless one is given), plans the passes
   (:func:`make_plan`) and checks their memory against the budget;
2. builds the surface's look (``shade`` timing, :func:`surface_look`): the
   shading program (:mod:`surfcli.pipeline`) and the varyings it needs --
   per-vertex lit colours for Gouraud, per-face colours for flat, normals and
   eye positions for Phong, colour-map values or texture coordinates;
3. rasterizes (``raster`` timing: transform to clip space, clipping, setup,
   the fill at aa x aa samples per pixel, and the shade stage and resolve of
   each screen tile as soon as it is drawn, so no full-size sample buffers are
   needed; styles with lines draw into whole-frame buffers first).

The eye-space depth map is computed on first access of :attr:`Frame.depth`:
for a surface by one more depth-only pass at one sample per pixel (writing
the depth during the render cost 5-8% of a textured frame, for a map few
renders need), with lines from the sample at each pixel centre of their
whole-frame buffers (for an even ``aa``, the depth-only pass).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .camera import DEFAULT_AZIMUTH, DEFAULT_ELEVATION, DEFAULT_FOV, Camera, frame
from .hidden import draw_order
from .mesh import Mesh, MeshError
from .workers import Workers

SHADES = ("gouraud", "flat", "phong", "none")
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
DEFAULT_SPECULAR_PHONG = 0.3           # --specular with --shade phong (0 with the other modes: today's pictures)
DEFAULT_SHININESS = 40.0               # --shininess: the Blinn-Phong exponent P
MAX_SHININESS = 1000.0
DEFAULT_NAN_COLOR = (0.8, 0.8, 0.8)    # faces whose colour-map value is undefined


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
    background: tuple = DEFAULT_BACKGROUND           # RGB, or RGBA: alpha < 1 writes RGBA images (none: alpha 0)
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
    specular: float | None = None                     # KS 0..1; None: DEFAULT_SPECULAR_PHONG for phong, else 0
    shininess: float = DEFAULT_SHININESS              # P 1..1000
    colormap: str | None = None                       # colour by value through this map (surfcli.colormaps)
    clim: tuple | None = None                         # (lo, hi) of the map; None: the drawn vertices' range
    nan_color: tuple = DEFAULT_NAN_COLOR              # faces whose value is undefined
    texture: object = None                            # None: the file's; "none": off; a surfcli.texture.Texture
    texture_filter: str = "trilinear"                 # nearest | bilinear | trilinear
    texture_wrap: str = "repeat"                      # repeat | clamp
    opacity: float | None = None                      # 0..1 both sides; None: --color's alpha, else opaque
    back_opacity: float | None = None                 # 0..1 the inner side; None: the same as the outer side
    shadows: bool = False                             # directional, point and parallel-point lights cast shadows
    shadow_softness: float = 0.0                      # degrees: the lights' angular radius (0: hard shadows)
    floor: bool = False                               # a ground plane under the object (surfcli.shadows)
    floor_color: tuple | None = None                  # None: surfcli.shadows.DEFAULT_FLOOR_COLOR
    # the overlay (surfcli.overlay, surfcli.axes): axes, labels, colour bar, contour lines
    axes: str = "none"                                # box | panes | none
    aspect: object = "equal"                          # box | equal | (X, Y, Z) proportions: world = data x scale
    xlabel: str = "x"
    ylabel: str = "y"
    zlabel: str = "z"
    title: str | None = None
    font_size: float | None = None                    # pixels; None: surfcli.axes.default_font_size
    text_color: tuple | None = None                   # None: black
    colorbar: bool | None = None                      # None: on with a colour map and axes
    clabel: str | None = None                         # the colour bar's label
    zrange: tuple | None = None                       # (lo, hi): the surface is cut at z = lo and z = hi
    contours: object = None                           # a count of nice levels, or a tuple of levels
    contour_base: bool = False                        # the contours also projected onto the box's floor
    contour_color: tuple | None = None                # None: surfcli.overlay.DEFAULT_CONTOUR_COLOR
    contour_labels: bool = False                      # each level's value written on its line

    def specular_ks(self) -> float:
        if self.shade == "none":
            return 0.0
        if self.specular is None:
            return DEFAULT_SPECULAR_PHONG if self.shade == "phong" else 0.0
        return float(self.specular)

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
    base: str = ""                     # where the base colour came from: const, vertex, map, texture (surfaces)
    timings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    _depth_ndc: object = None          # callable -> (H, W) float32 NDC depth at pixel centres
    _depth: np.ndarray | None = None
    axes: dict | None = None           # what the overlay drew (surfcli.overlay: ticks, title, colorbar...)

    @property
    def depth(self) -> np.ndarray:
        """(H, W) float32 eye-space depth (-z_eye) at pixel centres, +inf where empty."""
        if self._depth is None:
            t = time.perf_counter()
            self._depth = self.camera.eye_depth(self._depth_ndc())
            self.timings["depth"] = time.perf_counter() - t
        return self._depth

    def save(self, path, png_level: int | None = None) -> None:
        """Write the picture (the extension picks the format; png_level: PNG's zlib level 0..9)."""
        from .output import check_output_path, write_image
        write_image(check_output_path(path, "image"), self.color, png_level=png_level)

    def _repr_png_(self) -> bytes:
        """PNG bytes of the picture: Jupyter and IPython show a Frame as its image."""
        import io
        from PIL import Image
        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(self.color)).save(buf, format="PNG")
        return buf.getvalue()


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


def check_budget(plan, settings: RenderSettings) -> None:
    """BudgetError when the plan's buffers (:meth:`surfcli.pipeline.Plan.bytes`) exceed the budget."""
    need = plan.bytes()
    budget = memory_budget(settings)
    if need > budget:
        raise BudgetError(
            f"this render needs about {format_bytes(need)} of buffers ({plan.width}x{plan.height} pixels, "
            f"aa {plan.aa}, {plan.n_faces} triangles), over the budget of {format_bytes(budget)}; "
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
    floor = mesh.extras.get("floor")
    if floor is not None:
        # the floor's vertices (the last ones) in the floor's colour
        nv = floor[1]
        fc = rgb(settings.floor_color if settings.floor_color is not None else _floor_default())
        sides = []
        for c in (front, back):
            c = np.array(np.broadcast_to(c, (mesh.n_vertices, 3)), dtype=np.float64)
            c[mesh.n_vertices - nv:] = fc
            sides.append(c)
        front, back = sides if back is not front else (sides[0], sides[0])
    return front, back


def _floor_default():
    from .shadows import DEFAULT_FLOOR_COLOR
    return DEFAULT_FLOOR_COLOR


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
    ks = settings.specular
    if ks is not None and not (math.isfinite(ks) and 0 <= ks <= 1):
        raise ValueError(f"specular must be between 0 and 1, got {ks!r}")
    if not (math.isfinite(settings.shininess) and 1 <= settings.shininess <= MAX_SHININESS):
        raise ValueError(f"shininess must be between 1 and {MAX_SHININESS:g}, got {settings.shininess!r}")
    from .shadows import MAX_SOFTNESS
    soft = settings.shadow_softness
    if not (isinstance(soft, (int, float)) and math.isfinite(soft) and 0 <= soft <= MAX_SOFTNESS):
        raise ValueError(f"shadow softness must be between 0 and {MAX_SOFTNESS:g} degrees, got {soft!r}")
    from .kernels.program import FILTERS, WRAPS
    if settings.texture_filter not in FILTERS:
        raise ValueError(f"texture filter must be one of {', '.join(FILTERS)}, got {settings.texture_filter!r}")
    if settings.texture_wrap not in WRAPS:
        raise ValueError(f"texture wrap must be one of {', '.join(WRAPS)}, got {settings.texture_wrap!r}")
    if settings.colormap is not None:
        from .colormaps import table
        table(settings.colormap)                            # an unknown name lists the known ones
    for name in ("opacity", "back_opacity"):
        a = getattr(settings, name)
        if a is not None and not (isinstance(a, (int, float)) and math.isfinite(a) and 0 <= a <= 1):
            raise ValueError(f"{name.replace('_', ' ')} must be between 0 and 1, got {a!r}")
    if settings.clim is not None:
        lo, hi = (float(settings.clim[0]), float(settings.clim[1]))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"clim must be two finite numbers lo <= hi, got {settings.clim!r}")
    _validate_overlay(settings)


MAX_FONT_SIZE = 500.0                 # pixels


def _validate_overlay(settings: RenderSettings) -> None:
    """The overlay's settings (axes, labels, colour bar, z range, contours)."""
    from .axes import AXES_STYLES, parse_aspect
    if settings.axes not in AXES_STYLES:
        raise ValueError(f"axes must be one of {', '.join(AXES_STYLES)}, got {settings.axes!r}")
    parse_aspect(settings.aspect)
    fs = settings.font_size
    if fs is not None and not (isinstance(fs, (int, float)) and math.isfinite(fs) and 1 <= fs <= MAX_FONT_SIZE):
        raise ValueError(f"font size must be between 1 and {MAX_FONT_SIZE:g} pixels, got {fs!r}")
    from .text import clean
    for name in ("title", "xlabel", "ylabel", "zlabel", "clabel"):
        value = getattr(settings, name)
        if value is not None:
            if not isinstance(value, str):
                raise ValueError(f"{name} must be text, got {type(value).__name__}")
            clean(value, f"the {name}")
    if settings.zrange is not None:
        lo, hi = (float(settings.zrange[0]), float(settings.zrange[1]))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"zrange must be two finite numbers lo < hi, got {settings.zrange!r}")
    if settings.contours is not None:
        from .contours import MAX_CONTOURS
        c = settings.contours
        if isinstance(c, bool):
            raise ValueError(f"contours must be a count or a list of levels, got {c!r}")
        if isinstance(c, (int, np.integer)):
            if not 1 <= c <= MAX_CONTOURS:
                raise ValueError(f"contours: the count must be 1..{MAX_CONTOURS}, got {c}")
        else:
            levels = np.asarray(c, dtype=np.float64).ravel()
            if len(levels) == 0 or len(levels) > MAX_CONTOURS or not np.isfinite(levels).all():
                raise ValueError(f"contours must be 1..{MAX_CONTOURS} finite levels, got {c!r}")
    if settings.colorbar and settings.colormap is None:
        raise ValueError("a colour bar shows the colour map: give a colour map (colormap or color_by) too")


def _valid_faces(mesh: Mesh) -> Mesh:
    """The mesh without the faces that cannot be drawn (non-finite, repeated corners, no area);
    per-face data (materials) follows."""
    from .mesh import valid_face_mask
    keep = valid_face_mask(mesh.vertices, mesh.faces)
    if keep is None:
        return mesh
    changes = {"faces": np.ascontiguousarray(mesh.faces[keep])}
    if getattr(mesh, "face_material", None) is not None:
        changes["face_material"] = np.ascontiguousarray(mesh.face_material[keep])
    return mesh.with_(**changes)


@dataclass
class Look:
    """How the surface is coloured: the program, its varyings and the Gouraud colours it made."""
    program: object                          # surfcli.pipeline.Program
    var_f: np.ndarray | None = None          # (n, K) float32 varyings of the outer side
    var_b: np.ndarray | None = None          # the inner side's (None: the same)
    derivatives: int = 0                     # the first varyings that need screen derivatives
    vertex_colors: np.ndarray | None = None  # Gouraud's lit colours (n, 3), for --mesh-out
    back_vertex_colors: np.ndarray | None = None
    extra_bytes: int = 0                     # textures and tables held for the render
    extra: int = 0                           # the last varyings are extra planes (the shadow lookup's)
    shadow_seconds: float = 0.0              # the shadow maps' passes (part of the "shade" timing)
    base: str = ""                           # const, vertex, map or texture (see _base_kind)

    @property
    def planes(self) -> int:
        k = 0 if self.var_f is None else self.var_f.shape[1]
        return k + 2 * self.derivatives


def render(mesh: Mesh, settings: RenderSettings | None = None, *, owned: bool = False) -> Frame:
    """Render a mesh into a :class:`Frame` (see the module docstring).

    owned: the caller hands the mesh over (a source's fresh tessellation): ``--aspect``'s scaling
    may then change its vertices and normals in place rather than copy them.
    """
    return Scene(mesh, settings, owned=owned).render()


class Scene:
    """A mesh prepared for rendering once and drawn from any number of views (a turntable).

    What does not depend on the view is done here: the settings' checks, the kernels' loading,
    the valid faces, the cut at ``zrange`` and the ``aspect`` scaling, the line geometry, the
    bounding sphere, the floor and the memory check.  :meth:`render` then frames (or takes) a
    camera, builds the overlay, lights and shades for that view, and rasterizes.
    """

    def __init__(self, mesh: Mesh, settings: RenderSettings | None = None, *, owned: bool = False):
        from .kernels import warm
        settings = settings or RenderSettings()
        validate_settings(settings)
        self.settings = settings
        self.timings: dict = {}          # the preparation's, given to the first frame
        compiled, seconds = warm.ensure_compiled()
        if seconds is not None:
            self.timings["compile" if compiled else "jit-load"] = seconds
        mesh = _valid_faces(mesh)
        if mesh.n_faces == 0:
            raise MeshError("nothing to draw: no valid triangles")
        mesh, self.scale, self.data_box = _world(mesh, settings, owned)
        self.points = self.segments = None
        if settings.style != "surface":
            self.points, self.segments = line_geometry(mesh, settings.style)
        self.floor_extra = (FLOOR_VERTICES, FLOOR_FACES) if settings.floor else (0, 0)
        self.mesh = mesh                 # the object (without the floor), in world space
        check_budget(self.plan_for(settings, max_planes(settings)), settings)
        self.used = used_mask(mesh)
        self.sphere = bounding_sphere(mesh.vertices, self.used)
        self.scene_mesh, self.scene_used, self.n_floor, self.nv_floor = mesh, self.used, 0, 0
        if settings.floor:
            from .shadows import add_floor
            self.scene_mesh, self.n_floor, self.nv_floor = add_floor(mesh, self.used, self.sphere,
                                                                     settings.floor_color or _floor_default())
            self.scene_used = np.concatenate([self.used, np.zeros(self.nv_floor, dtype=np.uint8)])

    def plan_for(self, settings: RenderSettings, planes: int, extra: int = 0, shadow_maps=()):
        plan = make_plan(settings, self.mesh.n_vertices + self.floor_extra[0],
                         self.mesh.n_faces + self.floor_extra[1], planes,
                         0 if self.points is None else len(self.points),
                         0 if self.segments is None else len(self.segments), extra)
        plan.shadow_maps = shadow_maps
        return plan

    def overlay(self, azimuth: float | None = None, axes_fit=None):
        """The overlay of the view at azimuth (default the settings'), or None when there is none.

        axes_fit: (scale, font) fixing the axes' scale and font (see surfcli.axes.layout)."""
        from .overlay import prepare, wanted
        settings = self.settings if azimuth is None else replace(self.settings, azimuth=float(azimuth))
        if not wanted(settings, self.mesh):
            return None
        width, height = settings.image_size()
        return prepare(self.mesh, settings, self.used, self.scale, self.data_box, width, height, self.sphere,
                       rgb(settings.background), axes_fit=axes_fit)

    def render(self, azimuth: float | None = None, camera: Camera | None = None, *, framing=None,
               axes_fit=None) -> Frame:
        """One frame: at azimuth (default the settings'), with camera if given (it frames the object:
        the floor's depth is still taken in), else framed as the settings say.

        framing(width, height) -> Camera: the camera for a picture of that size (an orbit's common
        framing; for an overlay without axes, the plot area's size).  axes_fit: see :meth:`overlay`.
        """
        from . import raster
        from .kernels.program import OP_ALWAYS, OP_DRAW

        settings = self.settings if azimuth is None else replace(self.settings, azimuth=float(azimuth))
        timings, self.timings = self.timings, {}
        mesh, used, sphere, n_floor = self.mesh, self.used, self.sphere, self.n_floor
        aa = int(settings.aa)
        width, height = settings.image_size()
        surface = settings.style.startswith("surface")
        lines = settings.style != "surface"
        polygons = surface or settings.hide_lines
        op = OP_DRAW if settings.hidden == "zbuffer" else OP_ALWAYS
        points, segments = self.points, self.segments
        shadow_maps = ()

        framed = camera is not None or framing is not None
        if camera is None:
            camera = settings.camera
        overlay = None
        from .overlay import wanted
        if wanted(settings, mesh):
            from .overlay import prepare
            t = time.perf_counter()
            overlay = prepare(mesh, settings, used, self.scale, self.data_box, width, height, sphere,
                              rgb(settings.background), axes_fit=axes_fit, framing=framing)
            camera = overlay.camera
            timings["overlay"] = time.perf_counter() - t
        if camera is None and framing is not None:
            camera = framing(width, height)
        if camera is None:
            camera = frame(mesh.vertices, width, height, settings.azimuth, settings.elevation, settings.fov,
                           settings.ortho, settings.zoom, used=used)
        if settings.floor:
            mesh, used = self.scene_mesh, self.scene_used
            if settings.camera is None or framed:
                # the framing is the object's; the depth range takes in the floor too
                camera = _fit_depth(camera, mesh.vertices[mesh.n_vertices - self.nv_floor:])
        if settings.shadows and surface and settings.shade != "none":
            from .shadows import planned_maps
            shadow_maps = planned_maps(settings, _lights(settings, camera, sphere))
            check_budget(self.plan_for(settings, max_planes(settings), shadow_maps=shadow_maps), settings)
        with Workers(settings.threads) as workers:
            t = time.perf_counter()
            if surface:
                look = surface_look(mesh, camera, settings, sphere, used, workers)
            else:                              # only the hiding fill (or nothing) under the lines
                from .pipeline import constant_program
                fill = rgb(settings.background if settings.fill is None else settings.fill)
                look = Look(constant_program(fill, fill, rgb(settings.background), rgb(settings.line_color)))
            alpha = _opacity_program(mesh, settings, look, surface)
            timings["shade"] = time.perf_counter() - t
            if look.shadow_seconds:
                timings["shadows"] = look.shadow_seconds
            held = overlay.background.nbytes if overlay is not None and overlay.background is not None else 0
            plan = self.plan_for(settings, look.planes if polygons else 0, look.extra_bytes + held,
                                 shadow_maps)      # (+ the panes' image)
            check_budget(plan, settings)
            limit = _fragment_budget(plan, settings, look.planes if polygons else 0) if alpha.blended else 0

            t = time.perf_counter()
            # hidden surfaces: the z-buffer, or no depth test and the faces in drawing order
            order = draw_order(mesh, camera, settings.hidden)
            if order is not None and n_floor:
                order = np.concatenate([np.arange(n_floor), order[order >= n_floor]])     # the floor first
            n_opaque = mesh.n_faces
            if alpha.blended:
                from .kernels.program import BLEND_DEPTH, BLEND_ORDER, P_BLEND
                if settings.hidden == "zbuffer":
                    look.program.set(P_BLEND, BLEND_DEPTH)
                    if alpha.transparent:        # the opaque faces first, drawn by the z-buffer
                        from .transparency import partition
                        order, n_opaque = partition(alpha.faces)
                else:                            # every face blended in drawing order (the painter's wrong answer)
                    look.program.set(P_BLEND, BLEND_ORDER)
                    n_opaque = 0
            draw_faces = mesh.faces
            if order is not None:
                draw_faces = np.ascontiguousarray(mesh.faces[order])
                look.program.reorder_faces(order)
            mvp = camera.view_projection()
            blend = dict(n_opaque=n_opaque, alpha=alpha.background < 1.0, limit=limit) if alpha.blended else None
            over_lines = overlay is not None and overlay.has_lines
            background = overlay.background if overlay is not None else None
            if lines or (over_lines and blend is not None):
                if not lines:                    # transparency under the overlay's lines: whole-frame buffers
                    points, segments = np.zeros((0, 3)), np.zeros((0, 2), dtype=np.int32)
                color, depth_ndc, rstats = _render_lines(
                    mesh, draw_faces, camera, settings, sphere, width, height, aa, mvp, look, op, polygons,
                    points, segments, workers, blend, overlay)
            elif blend is not None:
                color, rstats = _blended(raster.rasterize_blended, settings, plan.threads, look, mesh.vertices, draw_faces,
                                         n_opaque, width, height, aa, mvp, look.program, look.var_f,
                                         None if look.var_b is look.var_f else look.var_b, cull=settings.cull,
                                         derivatives=look.derivatives, workers=workers, alpha=blend["alpha"],
                                         limit=limit, background=background)

                def depth_ndc():
                    one = raster.rasterize(mesh.vertices, draw_faces, width, height, cull=settings.cull, op=op,
                                           threads=settings.threads, matrix=mvp)
                    return one.depth
            else:
                color, rstats = raster.rasterize_resolved(
                    mesh.vertices, draw_faces, width, height, aa, mvp, look.program, look.var_f,
                    None if look.var_b is look.var_f else look.var_b, cull=settings.cull, op=op,
                    derivatives=look.derivatives, workers=workers,
                    lines=_overlay_lines(overlay, camera, sphere) if over_lines else None, background=background)

                def depth_ndc():
                    one = raster.rasterize(mesh.vertices, draw_faces, width, height, cull=settings.cull, op=op,
                                           threads=settings.threads, matrix=mvp)
                    return one.depth
            timings["raster"] = time.perf_counter() - t

        stats = dict(rstats)
        stats["vertices"] = mesh.n_vertices
        _warn_if_empty(stats, settings)
        result = Frame(color=color, camera=camera, mesh=mesh, vertex_colors=look.vertex_colors,
                       back_vertex_colors=look.back_vertex_colors, base=look.base, timings=timings, stats=stats,
                       _depth_ndc=depth_ndc)
        if overlay is not None:
            t = time.perf_counter()
            result.axes = overlay.finish(result.color, depth=lambda: result.depth)
            timings["overlay"] = timings.get("overlay", 0.0) + time.perf_counter() - t
        return result


def _world(mesh: Mesh, settings: RenderSettings, owned: bool = False):
    """(mesh in world space, scale (3,), data box (lo, hi)): the mesh cut at --zrange's planes, then
    scaled per axis by --aspect (world = data x scale; see surfcli.axes).  The colour-by value stays
    the data's (a scaled mesh keeps its data z as its colour values, when a colour map or contours
    use them).  owned: the mesh's vertices and normals may be scaled in place (no copies)."""
    from .axes import data_scale, nonsingular_box, parse_aspect
    from .camera import bounds
    aspect = parse_aspect(settings.aspect)
    if settings.zrange is None and aspect == "equal" and settings.axes == "none" and not settings.contour_base:
        return mesh, np.ones(3), None
    if settings.zrange is not None:
        from .zclip import clip_z
        lo_z, hi_z = (float(settings.zrange[0]), float(settings.zrange[1]))
        mesh = clip_z(mesh, lo_z, hi_z)
        if mesh.n_faces == 0:
            raise MeshError(f"nothing to draw: no part of the surface lies inside the z range {lo_z:g}:{hi_z:g}")
    lo, hi, _ = bounds(mesh.vertices, used_mask(mesh))
    if settings.zrange is not None:
        lo[2], hi[2] = (float(settings.zrange[0]), float(settings.zrange[1]))
    lo, hi = nonsingular_box(lo, hi)
    scale = data_scale(lo, hi, aspect)
    if (scale == 1.0).all():
        return mesh, scale, (lo, hi)
    extras = dict(mesh.extras)
    if extras.get("color_values") is None and (settings.colormap is not None or settings.contours is not None):
        extras["color_values"] = mesh.vertices[:, 2].copy()
    if extras.get("lines") is not None:
        pts, segs = extras["lines"]
        extras["lines"] = (np.asarray(pts, dtype=np.float64) * scale, segs)
    if owned and mesh.vertices.flags.writeable:
        vertices = mesh.vertices
        vertices *= scale
    else:
        vertices = mesh.vertices * scale
    changes = {"vertices": vertices, "extras": extras}
    if mesh.normals is not None:
        # normals transform by the inverse transpose: n / scale, renormalised (exact for the
        # area-weighted sums of cross products the sources make); divided by scale / min(scale),
        # every component stays <= 1, so nothing overflows
        ratio = (scale / scale.min()).astype(np.float32)
        if owned and mesh.normals.flags.writeable:
            n = mesh.normals
            n /= ratio
        else:
            n = mesh.normals / ratio
        length = np.sqrt(np.einsum("ij,ij->i", n, n))
        bad = ~(length > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            n /= length[:, None]
        if bad.any():
            # normals the data's scale could not hold (a plane at 1e308): from the scaled geometry
            from .mesh import averaged_vertex_normals
            n[bad] = averaged_vertex_normals(changes["vertices"], mesh.faces)[bad]
        changes["normals"] = n
    return mesh.with_(**changes), scale, (lo, hi)


def _overlay_lines(overlay, camera: Camera, sphere):
    """The overlay's lines for the raster (surfcli.raster.LineSet), moved toward the eye as parameter
    lines are (:func:`line_offsets`), so that the surface they lie on does not hide them."""
    from .raster import LineSet
    v = camera.view
    eye_depth = -(overlay.points @ v[2, :3] + v[2, 3])
    moved = _toward_eye(overlay.points, camera,
                        line_offsets(eye_depth, camera, sphere[1], float(overlay.width.max())))
    return LineSet(moved, overlay.segments, overlay.code, 0.5 * overlay.width, overlay.colors)


def _opacity_program(mesh: Mesh, settings: RenderSettings, look: Look, surface: bool):
    """The render's opacities (:func:`surfcli.transparency.opacity`) put into its program: the sides'
    and the background's, and a varying plane of the vertex opacities when a file has them."""
    from .kernels import program as K
    from .transparency import opacity
    alpha = opacity(mesh, settings, look.base, surface)
    prog = look.program
    prog.uni[K.U_ALPHA_FRONT] = alpha.front
    prog.uni[K.U_ALPHA_BACK] = alpha.back
    prog.uni[K.U_BG_ALPHA] = alpha.background
    if not surface and alpha.background < 1.0 and settings.fill is None:
        # the hiding fill of a transparent background hides the lines behind it and is itself unseen
        prog.uni[K.U_ALPHA_FRONT] = prog.uni[K.U_ALPHA_BACK] = 0.0
    if alpha.vertex is not None and alpha.transparent:
        # the vertex opacity as one more *extra* plane (after the derivative planes, see
        # surfcli.kernels.fill._fill_tile): the other planes keep their places and paths
        plane = alpha.vertex.reshape(-1, 1)
        same = look.var_b is look.var_f
        k = 0 if look.var_f is None else look.var_f.shape[1]
        prog.set(K.P_ALPHA, k + 2 * look.derivatives)
        look.var_f = np.ascontiguousarray(plane if look.var_f is None else
                                          np.concatenate([look.var_f, plane], axis=1), dtype=np.float32)
        look.var_b = look.var_f if same or look.var_b is None else np.ascontiguousarray(
            np.concatenate([look.var_b, plane], axis=1), dtype=np.float32)
        look.extra += 1
        prog.set(K.P_EXTRA, look.extra)
    return alpha


def _fragment_budget(plan, settings: RenderSettings, planes: int) -> int:
    """The most fragments one tile's lists may hold: what the memory budget leaves after the
    plan's buffers and the blended path's own, shared by the threads.  BudgetError when that
    is not even transparency.MIN_LAYERS layers of one tile."""
    from .pipeline import TILE_H
    from .transparency import MIN_LAYERS, fragment_bytes, fragment_limit, tile_bytes
    extra = tile_bytes(plan.aa, plan.threads)
    if plan.target == "frame":
        extra += plan.width * plan.aa * plan.height * plan.aa * 4       # the frame's fragment counts
    free = memory_budget(settings) - plan.bytes() - extra
    limit = fragment_limit(free, planes, plan.threads)
    need = MIN_LAYERS * plan.aa * (plan.aa * -(-TILE_H // plan.aa))      # layers of the narrowest strip
    if limit < need:
        raise BudgetError(
            f"transparency needs room for at least {need} fragments per thread "
            f"({format_bytes(need * fragment_bytes(planes) * plan.threads + extra)} with this plan's "
            f"{format_bytes(plan.bytes())}), over the budget of {format_bytes(memory_budget(settings))}; "
            "raise it with --max-memory or SURFCLI_MAX_MEMORY")
    return limit


def _blended(fn, settings: RenderSettings, threads: int, look: Look, *args, **kwargs):
    """fn(*args, **kwargs) (a blended raster), its FragmentLimit turned into a BudgetError that says
    what one tile needed."""
    from .raster import FragmentLimit
    from .transparency import fragment_bytes
    try:
        return fn(*args, **kwargs)
    except FragmentLimit as exc:
        per = fragment_bytes(look.planes)
        raise BudgetError(
            f"one screen tile of this render has {exc.fragments} transparent fragments in "
            f"{'one column' if int(settings.aa) == 1 else f'a strip {int(settings.aa)} columns wide'} of samples "
            f"({format_bytes(exc.fragments * per * threads)} of fragment lists for {threads} "
            f"thread{'s' if threads > 1 else ''}), over what the budget of "
            f"{format_bytes(memory_budget(settings))} leaves; raise it with --max-memory or SURFCLI_MAX_MEMORY, "
            "or draw at a lower --aa") from None


FLOOR_VERTICES = 17 * 17           # surfcli.shadows.add_floor's grid
FLOOR_FACES = 2 * 16 * 16


def _fit_depth(camera: Camera, points: np.ndarray) -> Camera:
    """The camera with its near and far planes moved out (never in) to take in every finite point
    (the floor's), its window unchanged (a perspective near plane no nearer than 1/20 of the object's)."""
    p = camera.projection.copy()
    v = camera.view
    pts = points[np.isfinite(points).all(axis=1)]
    d = -(pts @ v[2, :3] + v[2, 3])
    dmin, dmax = float(d.min()), float(d.max())
    perspective = abs(p[3, 2]) > abs(p[3, 3])
    if perspective:
        sc = -p[3, 2]
        a, b = p[2, 2] / sc, p[2, 3] / sc
        near, far = b / (a - 1.0), b / (a + 1.0)
    else:
        sc = p[3, 3]
        a, b = p[2, 2] / sc, p[2, 3] / sc
        span = -2.0 / a
        near = (-b * span - span) / 2.0
        far = near + span
    pad = 0.02 * (dmax - dmin)
    new_near = min(near, dmin - pad)
    new_far = max(far, dmax + pad)
    if perspective:
        new_near = max(new_near, 0.05 * near)
        p[2, 2] = sc * (-(new_far + new_near) / (new_far - new_near))
        p[2, 3] = sc * (-2.0 * new_far * new_near / (new_far - new_near))
    else:
        p[2, 2] = sc * (-2.0 / (new_far - new_near))
        p[2, 3] = sc * (-(new_far + new_near) / (new_far - new_near))
    from dataclasses import replace
    return replace(camera, projection=p)


def make_plan(settings: RenderSettings, n_vertices: int, n_faces: int, planes: int, n_points: int = 0,
              n_segments: int = 0, extra: int = 0):
    """The passes of a render with these settings (:class:`surfcli.pipeline.Plan`): the surface or the
    hiding fill, then the lines; one tile at a time unless lines need whole-frame samples."""
    from .kernels.program import OP_ALWAYS, OP_DRAW
    from .pipeline import Pass, Plan
    from .workers import thread_count
    width, height = settings.image_size()
    aa = int(settings.aa)
    surface = settings.style.startswith("surface")
    lines = settings.style != "surface"
    op = OP_DRAW if settings.hidden == "zbuffer" else OP_ALWAYS
    passes = []
    if surface or settings.hide_lines:
        passes.append(Pass("surface" if surface else "hiding fill", "triangles", op, settings.cull,
                           planes if surface else 0))
    if lines:
        passes.append(Pass("lines", "lines", OP_DRAW, "none", 0))
    return Plan(width, height, aa, passes, "frame" if lines else "tiles", n_vertices, n_faces, n_points,
                n_segments, thread_count(settings.threads), extra,
                depth_pass=aa % 2 == 0 or not lines)


def max_planes(settings: RenderSettings) -> int:
    """The most varying planes a surface look of these settings can need (for the first budget check)."""
    base = 6 if (settings.colormap is None) else 1      # uv and its derivatives, or a value
    extra = 0
    if settings.shadows and settings.shade != "none":
        from .shading import light_rig
        casting = sum(1 for x in light_rig(settings.lights, settings.ambient) if x.kind != "ambient")
        extra = 6 + 6 * casting                       # eye position and normal, each light's own terms
    if settings.shade == "phong":
        return 6 + max(base, 3)
    if settings.shade == "gouraud":
        return 6 + base + extra
    return max(base, 3) + extra


def _eye(camera: Camera) -> tuple[np.ndarray, bool]:
    """(the eye's world position, False), or for a parallel projection (unit direction toward it, True)."""
    from .hidden import _viewpoint
    eye, direction = _viewpoint(camera)
    if eye is None:
        return -direction / np.linalg.norm(direction), True
    return eye, False


def surface_look(mesh: Mesh, camera: Camera, settings: RenderSettings, sphere, used, workers=None) -> Look:
    """The program and varyings of the surface: base colour (constant, vertex colours, colour map or
    texture) x shade mode (none, Gouraud, flat, Phong), as the lighting model of
    :mod:`surfcli.kernels.lighting` states it."""
    from .kernels import program as K
    from .pipeline import Program
    from .shading import eye_space_table, shade_points

    prog = Program()
    prog.color(K.U_BG, rgb(settings.background))
    prog.color(K.U_LINE, rgb(settings.line_color))
    prog.color(K.U_NAN, rgb(settings.nan_color))
    ks = settings.specular_ks()
    prog.uni[K.U_KS] = ks
    prog.uni[K.U_SHININESS] = float(settings.shininess)
    front, back = _base_colors(mesh, settings)
    prog.color(K.U_FRONT, front if front.ndim == 1 else DEFAULT_COLOR)
    prog.color(K.U_BACK, back if back.ndim == 1 else DEFAULT_COLOR)
    n = mesh.n_vertices
    look = Look(prog)
    shade = settings.shade
    floor = mesh.extras.get("floor")
    if floor is not None:                              # the floor's faces come first (see add_floor)
        prog.set(K.P_FLOOR, floor[0])
        prog.color(K.U_FLOOR, rgb(settings.floor_color if settings.floor_color is not None else _floor_default()))
    prelit = prelit_sides(mesh, settings)
    kind = _base_kind(mesh, settings, front, back)
    look.base = kind
    if shade == "phong" and kind in ("const", "vertex") and any(prelit):
        shade = "gouraud"                  # the file's colours are the picture's already

    # per-sample base colours: their varyings come first (texture coordinates need derivatives)
    base_planes = []
    if kind == "map":
        values = color_values(mesh, settings)
        lo, hi = _clim(values, used, settings)
        prog.uni[K.U_CLIM:K.U_CLIM + 2] = (lo, hi)
        from .colormaps import table
        prog.cmap = table(settings.colormap)
        prog.set(K.P_BASE, K.BASE_MAP)
        base_planes.append(values.astype(np.float32).reshape(n, 1))
    elif kind == "texture":
        _texture_program(prog, mesh, settings)
        look.extra_bytes = prog.texels.nbytes
        prog.set(K.P_BASE, K.BASE_TEXTURE)
        base_planes.append(mesh.uv if mesh.uv is not None else np.zeros((n, 2), dtype=np.float32))
        look.derivatives = 2
    per_sample = kind in ("map", "texture")

    lights = eye = None
    ortho = False
    shadow = None
    if shade != "none":
        lights = _lights(settings, camera, sphere)
        eye, ortho = _eye(camera)
        if settings.shadows:
            shadow, look.shadow_seconds = _shadow_maps(mesh, camera, settings, lights, used, workers, sphere)
    if shadow is not None:
        prog.shadow_maps, prog.shadow_index, prog.shadow_info = shadow
        prog.set(K.P_SHADOWS, len(prog.shadow_info))
        prog.set(K.P_SHADOW_COS, -1)                       # Phong: from the normal planes
        look.extra_bytes += sum(a.nbytes for a in shadow)
        cast = [int(i) for i in prog.shadow_info[:, K.S_LIGHT]]
        v = camera.view
        from .shadows import apply

        def eye_positions():
            return apply(mesh.vertices, v[:3, :3], v[:3, 3]).astype(np.float32)

        def own_terms(points, normals, ff, fb, split, prelit=(False, False)):
            """Each shadowed light's own terms at points (C_l, or D_l [S_l]), both sides, concatenated."""
            tf, tb = [], []
            for li in cast:
                a, b = shade_points(points, normals, [lights[li]], ff, fb, workers, ks, settings.shininess, eye,
                                    ortho, split=split)
                if split and ks == 0:
                    a, b = a[:, :3], b[:, :3]
                tf.append(np.zeros_like(a) if prelit[0] else a)
                tb.append(np.zeros_like(b) if prelit[1] else b)
            return np.concatenate(tf, axis=1), np.concatenate(tb, axis=1)

        def cosines(points, normals):
            """(k, L) float32: each shadowed light's bias at points, signed as <n, e> (outer normals n)."""
            from .shadows import vertex_bias
            return np.stack([vertex_bias(points, _cosine(points, normals, lights[li]), row, camera.view)
                             for li, row in zip(cast, prog.shadow_info)], axis=1).astype(np.float32)

        def ratios(normals, prelit):
            """Each shadowed light's share D_l / D of the diffuse light at the vertices, both sides, or None
            unless every light is grey and there is no specular term (then the share is the colour's)."""
            if ks != 0 or any(not (light.color[0] == light.color[1] == light.color[2]) for light in lights):
                return None
            one = np.ones(3)
            total = shade_points(mesh.vertices, normals, lights, one, one, workers, 0.0, 1.0, eye, ortho, split=True)
            sides = ([], [])
            for li in cast:
                own = shade_points(mesh.vertices, normals, [lights[li]], one, one, workers, 0.0, 1.0, eye, ortho,
                                   split=True)
                for s in range(2):
                    with np.errstate(divide="ignore", invalid="ignore"):
                        q = np.where(total[s][:, 0] > 0, own[s][:, 0] / total[s][:, 0], np.float32(0.0))
                    sides[s].append(np.zeros_like(q) if prelit[s] else q)
            return tuple(np.stack(x, axis=1).astype(np.float32) for x in sides)
    nb = sum(p.shape[1] for p in base_planes)
    if shade == "none":
        prog.set(K.P_SHADE, K.SHADE_NONE)
        if per_sample:
            pass                                         # c0 per sample, shown as it is (below)
        elif front.ndim == 2 or back.ndim == 2:
            prog.set(K.P_SHADE, K.SHADE_VERTEX)        # the finished colour interpolated from the vertices
            prog.set(K.P_BASE, K.BASE_LIT)
            prog.set(K.P_COLOR, 0)
            look.var_f = _rows(front, n)
            look.var_b = look.var_f if back is front else _rows(back, n)
            return look
        else:
            prog.set(K.P_BASE, K.BASE_LIT)
            return look
    elif shade == "gouraud":
        prog.set(K.P_SHADE, K.SHADE_VERTEX)
        normals = mesh.vertex_normals()
        lit_f, lit_b = shade_points(mesh.vertices, normals, lights, front, back, workers, ks, settings.shininess,
                                    eye, ortho, split=per_sample)
        if not per_sample:
            lit_f, lit_b = _prelit(mesh, settings, (lit_f, lit_b), (front, back))
            prog.set(K.P_BASE, K.BASE_LIT)
            prog.set(K.P_COLOR, 0)
            look.var_f, look.var_b = lit_f, lit_b
            look.vertex_colors, look.back_vertex_colors = lit_f, lit_b
            if shadow is not None and _mapped_vertices(look, prog, mesh, normals, lights, camera, ks,
                                                       prelit_sides(mesh, settings), workers):
                return look
            if shadow is not None:
                share = ratios(normals, prelit_sides(mesh, settings))
                if share is not None:
                    tf, tb = share
                    prog.set(K.P_SHADOW_RATIO, 1)
                else:
                    tf, tb = own_terms(mesh.vertices, normals, front, back, False, prelit_sides(mesh, settings))
                _vertex_extras(look, prog, 3, 0, eye_positions(), cosines(mesh.vertices, normals), tf, tb)
            return look
        prog.set(K.P_LIGHT, nb)
        if ks == 0:
            # S is 0 at every vertex: only D is interpolated (the light pass takes S = 0)
            lit_f, lit_b = lit_f[:, :3], lit_b[:, :3]
        base_planes_b = list(base_planes)
        base_planes.append(lit_f)
        base_planes_b.append(lit_b)
        look.var_f = np.ascontiguousarray(np.concatenate(base_planes, axis=1), dtype=np.float32)
        look.var_b = np.ascontiguousarray(np.concatenate(base_planes_b, axis=1), dtype=np.float32)
        if shadow is not None:
            tf, tb = own_terms(mesh.vertices, normals, front, back, True)
            _vertex_extras(look, prog, look.var_f.shape[1], look.derivatives, eye_positions(),
                           cosines(mesh.vertices, normals), tf, tb)
    elif shade == "flat":
        prog.set(K.P_SHADE, K.SHADE_FACE)
        f = mesh.faces
        centroids = (mesh.vertices[f[:, 0]] + mesh.vertices[f[:, 1]] + mesh.vertices[f[:, 2]]) / 3.0
        ff, fb = front, back
        if ff.ndim == 2:
            ff = (ff[f[:, 0]] + ff[f[:, 1]] + ff[f[:, 2]]) / 3.0
        if fb.ndim == 2:
            fb = (fb[f[:, 0]] + fb[f[:, 1]] + fb[f[:, 2]]) / 3.0
        lit = shade_points(centroids, mesh.face_normals(), lights, ff, fb, workers, ks, settings.shininess,
                           eye, ortho, split=per_sample)
        if not per_sample:
            lit = _prelit(mesh, settings, lit, (ff, fb))
            prog.set(K.P_BASE, K.BASE_LIT)
        prog.face_f, prog.face_b = lit
        if shadow is not None:
            tf, tb = own_terms(centroids, mesh.face_normals(), ff, fb, per_sample,
                               (False, False) if per_sample else prelit_sides(mesh, settings))
            nrm = cosines(centroids, mesh.face_normals())
            prog.set(K.P_SHADOW_COS, lit[0].shape[1])
            prog.set(K.P_SHADOW_TERMS, lit[0].shape[1] + len(cast))
            prog.face_f = np.ascontiguousarray(np.concatenate([lit[0], nrm, tf], axis=1), dtype=np.float32)
            prog.face_b = np.ascontiguousarray(np.concatenate([lit[1], nrm, tb], axis=1), dtype=np.float32)
            k0 = sum(p.shape[1] for p in base_planes)
            lead = (np.concatenate(base_planes, axis=1) if base_planes else np.zeros((n, 0)))
            look.var_f = np.ascontiguousarray(np.concatenate([lead, eye_positions()], axis=1), dtype=np.float32)
            look.var_b = look.var_f
            look.extra = 3
            prog.set(K.P_EXTRA, 3)
            prog.set(K.P_POS, k0 + 2 * look.derivatives)
        if not per_sample:
            return look
    else:                                                # phong: the model per sample
        prog.set(K.P_SHADE, K.SHADE_PIXEL)
        prog.set(K.P_ORTHO, 1 if ortho else 0)
        prog.lights = eye_space_table(lights, camera.view)
        v = camera.view
        eye_pos = mesh.vertices @ v[:3, :3].T + v[:3, 3]
        eye_nrm = mesh.vertex_normals().astype(np.float64) @ v[:3, :3].T
        prog.set(K.P_NORMAL, nb)
        prog.set(K.P_POS, nb + 3)
        planes = base_planes + [eye_nrm, eye_pos]          # the inner side uses -normal (in the shader)
        back_colors = None
        if not per_sample:
            if front.ndim == 2 or back.ndim == 2:
                prog.set(K.P_BASE, K.BASE_VERTEX)
                prog.set(K.P_COLOR, nb + 6)
                back_colors = None if back is front else _rows(back, n)
                planes = planes + [_rows(front, n)]
            else:
                prog.set(K.P_BASE, K.BASE_CONST)
        look.var_f = np.ascontiguousarray(np.concatenate(planes, axis=1), dtype=np.float32)
        look.var_b = look.var_f
        if back_colors is not None:                         # the inner side's vertex colours differ
            look.var_b = look.var_f.copy()
            look.var_b[:, nb + 6:nb + 9] = back_colors
    if per_sample:
        if kind == "map":
            prog.set(K.P_VALUE, 0)
        else:
            prog.set(K.P_UV, 0)
        if look.var_f is None:                           # none and flat: only the base colour's varyings
            look.var_f = np.ascontiguousarray(np.concatenate(base_planes, axis=1), dtype=np.float32)
            look.var_b = look.var_f
        if kind == "texture":
            k = look.var_f.shape[1] - look.extra
            prog.set(K.P_DUV, k)                         # ds/dx, ds/dy, dt/dx, dt/dy after the varyings
    return look


def _mapped_vertices(look: Look, prog, mesh: Mesh, normals, lights, camera: Camera, ks: float, prelit,
                     workers) -> bool:
    """Gouraud's finished colours with shadows, in one kernel (surfcli.kernels.shadow._shadow_vertices),
    when every light is grey, there is no specular term and every map is orthographic, hard and opaque
    (P_SHADOW_MAPPED, P_SHADOW_RATIO): each vertex carries each light's (u, v, d - bias) and its share of
    the colour.  False (nothing done) otherwise."""
    from .kernels import program as K
    from .kernels import registry
    from .shading import light_table
    from .workers import chunks
    info = prog.shadow_info
    if ks != 0 or any(not (x.color[0] == x.color[1] == x.color[2]) for x in lights) or \
            not ((info[:, K.S_KIND] == K.SMAP_ORTHO).all() and (info[:, K.S_LISTS] < 0).all()
                 and (info[:, K.S_SOFT] == 0).all()):
        return False
    ns = len(info)
    cast = np.ascontiguousarray(info[:, K.S_LIGHT], dtype=np.int64)
    mw = np.empty((ns, 12))
    for k, row in enumerate(info):
        m = row[K.S_M:K.S_M + 12].reshape(3, 4)
        mw[k] = np.c_[m[:, :3] @ camera.view[:3, :3], m[:, :3] @ camera.view[:3, 3] + m[:, 3]].ravel()
    bias = np.ascontiguousarray(info[:, [K.S_TEXEL, K.S_BIAS, K.S_SLOPE, K.S_EPS]])
    n = mesh.n_vertices
    out_f = np.empty((n, 3 + 4 * ns), dtype=np.float32)
    out_b = np.empty((n, 3 + 4 * ns), dtype=np.float32)
    pts = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    nrm = np.ascontiguousarray(normals, dtype=np.float32)
    table = light_table(lights)
    lit_f = np.ascontiguousarray(look.var_f, dtype=np.float32)
    lit_b = np.ascontiguousarray(look.var_b, dtype=np.float32)
    kernel = registry.get()._shadow_vertices
    workers.map(lambda lo, hi: kernel(pts, nrm, table, cast, mw, bias, lit_f, lit_b, bool(prelit[0]),
                                      bool(prelit[1]), out_f, out_b, lo, hi), chunks(n, workers.threads))
    look.var_f, look.var_b = out_f, out_b
    look.extra = 4 * ns
    prog.set(K.P_EXTRA, look.extra)
    prog.set(K.P_POS, 3)
    prog.set(K.P_SHADOW_COS, -1)
    prog.set(K.P_SHADOW_MAPPED, 1)
    prog.set(K.P_SHADOW_RATIO, 1)
    prog.set(K.P_SHADOW_TERMS, 3 + 3 * ns)
    return True


def _vertex_extras(look: Look, prog, k0: int, nd: int, eye_pos, cos, terms_f, terms_b) -> None:
    """Append the shadow lookup's extra planes to Gouraud's varyings (k0 lead planes, nd of them with
    derivatives): the eye-space position and each shadowed light's signed bias (cos), then the
    lights' own terms.  (The common case takes _mapped_vertices instead.)"""
    from .kernels import program as K
    common = [eye_pos, cos]
    look.var_f = np.ascontiguousarray(np.concatenate([look.var_f] + common + [terms_f], axis=1), dtype=np.float32)
    look.var_b = np.ascontiguousarray(np.concatenate([look.var_b] + common + [terms_b], axis=1), dtype=np.float32)
    k = sum(c.shape[1] for c in common)
    look.extra = k + terms_f.shape[1]
    base = k0 + 2 * nd
    prog.set(K.P_EXTRA, look.extra)
    prog.set(K.P_POS, base)
    prog.set(K.P_SHADOW_COS, base + 3)
    prog.set(K.P_SHADOW_MAPPED, 0)
    prog.set(K.P_SHADOW_TERMS, base + k)


def _cosine(points, normals, light) -> np.ndarray:
    """(k,) <n, e> at points for a light (e toward it), n the outer normals."""
    n = np.asarray(normals, dtype=np.float64)
    if light.kind == "point":
        t = np.asarray(light.position, dtype=np.float64) - np.asarray(points, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = t / np.linalg.norm(t, axis=1, keepdims=True)
        return np.nan_to_num(np.einsum("ij,ij->i", n, t))
    e = np.asarray(light.direction, dtype=np.float64)
    return n[:, 0] * e[0] + n[:, 1] * e[1] + n[:, 2] * e[2]


def _face_alpha(mesh: Mesh, settings: RenderSettings):
    """(m,) float32 opacity per face for the shadow maps (1: opaque; the floor stays opaque), or None
    when every face is opaque (see surfcli.transparency.face_opacity)."""
    from .transparency import face_opacity
    front, back = _base_colors(mesh, settings)
    return face_opacity(mesh, settings, _base_kind(mesh, settings, front, back))


def _shadow_maps(mesh: Mesh, camera: Camera, settings: RenderSettings, lights, used, workers, sphere):
    """The shadow program arrays of the casting lights (see surfcli.shadows.build), or None."""
    from .shadows import build
    t = time.perf_counter()
    from .shadows import FLOOR_HALF_WIDTH
    # the scene's size, for the depth tolerance: the object's radius, or the floor's half diagonal
    scene_radius = sphere[1] * (1.5 * FLOOR_HALF_WIDTH if mesh.extras.get("floor") else 1.0)
    out = build(mesh.vertices, mesh.faces, used, _face_alpha(mesh, settings), lights, camera.view, scene_radius,
                settings.image_size(), settings.shadow_softness, workers=workers, threads=settings.threads)
    return out, time.perf_counter() - t


def _rows(color: np.ndarray, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(color, (n, 3)), dtype=np.float32)


def _base_kind(mesh: Mesh, settings: RenderSettings, front, back) -> str:
    """Where the base colour comes from: "map", "texture", "vertex" or "const" (front, back:
    the true colours of :func:`_base_colors`)."""
    if settings.colormap is not None:
        return "map"
    if _texture_in_use(mesh, settings):
        return "texture"
    return "vertex" if front.ndim == 2 or back.ndim == 2 else "const"


def _texture_in_use(mesh: Mesh, settings: RenderSettings) -> bool:
    """Whether the base colour is the materials' (colour times texture): --texture IMAGE on a mesh
    with texture coordinates, or a file's materials unless --color replaces them.  --texture none
    keeps the materials' colours and drops their textures."""
    if isinstance(settings.texture, str):               # "none"
        return bool(mesh.materials) and settings.color is None
    if settings.texture is not None:
        return mesh.uv is not None
    return bool(mesh.materials) and settings.color is None


def _texture_program(prog, mesh: Mesh, settings: RenderSettings) -> None:
    """The texture pyramids, the materials and the sampler state of a textured surface."""
    from .kernels import program as K
    prog.set(K.P_FILTER, K.FILTERS[settings.texture_filter])
    prog.set(K.P_WRAP, K.WRAPS[settings.texture_wrap])
    from .texture import Material
    if settings.texture is not None and not isinstance(settings.texture, str):
        materials = [Material("", np.ones(4), settings.texture)]     # --texture IMAGE: one texture, white material
        face_mat = np.zeros(1, dtype=np.int32)
        floor = mesh.extras.get("floor")
        if floor is not None:                            # the floor: an untextured material of its colour
            fc = rgb(settings.floor_color if settings.floor_color is not None else _floor_default())
            materials.append(Material("floor", np.append(fc, 1.0), None))
            face_mat = np.zeros(mesh.n_faces, dtype=np.int32)
            face_mat[:floor[0]] = 1
    else:
        off = isinstance(settings.texture, str)           # --texture none: the materials' colours only
        materials = [m if not off else Material(m.name, m.color, None, m.alpha_mode, m.alpha_cutoff)
                     for m in mesh.materials]
        face_mat = mesh.face_material
    texels, levels, mat, mat_lv = [], [], [], []
    offset = 0
    cache = {}
    for material in materials:
        texture = material.texture
        # r, g, b, then the opacity's alpha, cut-out threshold and texture-alpha flag (see Material.opacity_row)
        mat.append(np.r_[np.asarray(material.color, dtype=np.float64)[:3], material.opacity_row()])
        if texture is None:
            mat_lv.append((0, 0))
            continue
        if id(texture) not in cache:
            pyr = texture.pyramid()
            lv = np.asarray(pyr.levels, dtype=np.int64).copy()
            lv[:, 0] += offset
            cache[id(texture)] = (len(levels), len(lv))
            levels.extend(lv.tolist())
            texels.append(pyr.texels)
            offset += len(pyr.texels)
        mat_lv.append(cache[id(texture)])
    prog.mat = np.asarray(mat, dtype=np.float32).reshape(-1, 6)
    prog.set(K.P_TEXALPHA, 1 if any(row[5] > 0 for row in mat) else 0)
    prog.mat_lv = np.asarray(mat_lv, dtype=np.int64).reshape(-1, 2)
    if texels:
        prog.texels = texels[0] if len(texels) == 1 else np.ascontiguousarray(np.concatenate(texels))
        prog.levels = np.asarray(levels, dtype=np.int64).reshape(-1, 3)
    prog.face_mat = np.ascontiguousarray(face_mat, dtype=np.int32)


def color_values(mesh: Mesh, settings: RenderSettings) -> np.ndarray:
    """(n,) float64: the colour-by value per vertex (the source's, else z), NaN where undefined."""
    values = mesh.extras.get("color_values")
    if values is None:
        values = mesh.vertices[:, 2]
    values = np.asarray(values, dtype=np.float64).reshape(mesh.n_vertices)
    return np.where(np.isfinite(values), values, np.nan)


def _clim(values: np.ndarray, used: np.ndarray, settings: RenderSettings) -> tuple[float, float]:
    if settings.clim is not None:
        return float(settings.clim[0]), float(settings.clim[1])
    v = values[used.view(bool) & np.isfinite(values)]
    if len(v) == 0:
        from .notices import warn
        warn("the colour-by value is undefined (NaN or inf) at every vertex: the surface is drawn in --nan-color")
        return 0.0, 1.0
    return float(v.min()), float(v.max())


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


def _render_lines(mesh, draw_faces, camera, settings, sphere, width, height, aa, mvp, look, op, polygons,
                  points, segments, workers, blend=None, overlay=None):
    """The styles with lines: whole-frame sample buffers, the polygons' pass, then the lines' pass,
    then the shade stage with the lines on top.  With blend (n_opaque, alpha, limit: a blended
    render), only the opaque faces draw before the lines, and the transparent ones are then
    composited over both (:func:`surfcli.raster.rasterize_blended`).  Returns (color, depth_ndc
    callable, stats)."""
    from . import raster
    from .kernels import program as K
    from .kernels import registry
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
    # the parameter lines are colour 0, the overlay's lines (axes, contours) follow with their own colours
    code = np.zeros(len(segments), dtype=np.int32)
    half = np.full(len(segments), 0.5 * settings.line_width)
    lcol = np.asarray(rgb(settings.line_color), dtype=np.float32).reshape(1, 3)
    if overlay is not None and overlay.has_lines:
        extra = _overlay_lines(overlay, camera, sphere)
        segments = np.concatenate([segments, extra.segments + len(moved)]).astype(np.int32)
        moved = np.concatenate([moved, extra.points])
        cue = np.concatenate([cue, np.zeros(len(extra.points))])
        code = np.concatenate([code, extra.code + 1]).astype(np.int32)
        half = np.concatenate([half, extra.half_width])
        lcol = np.concatenate([lcol, extra.colors]).astype(np.float32)
    background = overlay.background if overlay is not None else None

    def draw(a, shaded, pool):
        Ws, Hs = width * a, height * a
        faces = draw_faces if blend is None or not shaded else draw_faces[:blend["n_opaque"]]
        if polygons and len(faces):
            target = raster.rasterize(mesh.vertices, faces, Ws, Hs,
                                      varyings=look.var_f if shaded else None,
                                      varyings_back=(None if look.var_b is look.var_f else look.var_b) if shaded else None,
                                      cull=settings.cull, op=op, threads=settings.threads, workers=pool, matrix=mvp,
                                      derivatives=look.derivatives if shaded else 0,
                                      extra=look.extra if shaded else 0)
        else:
            target = raster.new_target(Ws, Hs, look.planes if shaded else 0)
        lbuf = np.full((Hs, Ws), -1.0, dtype=np.float32)
        drawn = raster.rasterize_lines(moved, segments, target.depth, lbuf, mvp, half * a, cue=cue, code=code)
        return target, lbuf, drawn

    target, lbuf, drawn = draw(aa, True, workers)
    look.program.set(K.P_LINES, 1)
    bstats = {}
    if blend is not None:
        # the centre depth before the transparent faces: theirs is added by the depth pass below
        centre_depth = None
        from .workers import thread_count
        color, bstats = _blended(raster.rasterize_blended, settings, thread_count(settings.threads), look,
                                 mesh.vertices, draw_faces,
                                 blend["n_opaque"], width, height, aa, mvp, look.program, look.var_f,
                                 None if look.var_b is look.var_f else look.var_b, cull=settings.cull,
                                 derivatives=look.derivatives, workers=workers, frame=(target, lbuf),
                                 alpha=blend["alpha"], limit=blend["limit"], background=background,
                                 line_colors=lcol)
    else:
        color = np.empty((height, width, 3), dtype=np.uint8)
        registry.get()._shade_resolve(target.prim, target.planes, lbuf, lcol, *look.program.args(),
                                      raster._background(background, width, height), True, int(aa), color,
                                      0, 0, height, width, 0, 0)
        centre_depth = target.depth[aa // 2::aa, aa // 2::aa].copy() if aa % 2 == 1 else None

    def depth_ndc():
        if centre_depth is not None:
            return centre_depth
        return draw(1, False, None)[0].depth       # later, when the render's thread pool is closed

    stats = dict(target.stats)
    for key in ("max_tile_fragments", "listed_fragments"):
        if key in bstats:
            stats[key] = bstats[key]
    if blend is not None:
        stats["fragments"] = stats.get("fragments", 0) + bstats.get("fragments", 0)
    stats["lines"] = len(segments)
    stats["line_samples"] = drawn
    return color, depth_ndc, stats
