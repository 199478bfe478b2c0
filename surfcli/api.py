"""The public Python API: one call per source, each returning a :class:`~surfcli.render.Frame`.

>>> import surfcli
>>> frame = surfcli.plot("sin(x)*cos(y)", shade="gouraud")
>>> frame.color.shape, frame.depth.shape          # (600, 800, 3) uint8, (600, 800) float32
>>> frame.save("surface.png")

Every render option of :class:`~surfcli.render.RenderSettings` is accepted as
a keyword (``size``, ``shade``, ``aa``, ``azimuth``, ``elevation``, ``fov``,
``ortho``, ``zoom``, ``camera``, ``lights``, ``color``, ``back_color``,
``background``, ``cull``, ``hidden``, ``style``, ``lines``, ``line_color``,
``line_width``, ``hide_lines``, ``fill``, ``depth_cue``, ``threads``, ``max_memory``,
``specular``, ``shininess``, ``colormap``, ``clim``, ``nan_color``, ``texture``,
``texture_filter``, ``texture_wrap``, ``opacity``, ``back_opacity``).  Colours may be given as text
(``"steelblue"``, ``"#4682b4"``) or RGB triples in [0, 1] (an alpha, ``#4682b480`` or a fourth
number, is the surface's opacity; ``background="none"`` is a transparent background); lights as
:class:`~surfcli.shading.Light` objects or ``--light`` text; a texture as an
image path, a :class:`~surfcli.texture.Texture` or ``"none"``.  The sources
also take ``color_by``: the value the colour map shows, an expression of the
source's variables (x, y, z for plot and mesh files; u, v, x, y, z for param)
or a Python function of them.
"""

from __future__ import annotations

import functools
import math
import time
from pathlib import Path
from types import MappingProxyType

import numpy as np

from .camera import Camera
from .mesh import DEFAULT_CREASE, Mesh, MeshError
from .render import Frame, RenderSettings, format_bytes, render

MAX_GRID_POINTS = 50_000_000     # samples of one tessellation, before any budget check


#: Options a camera decides: refused together with ``camera`` (``size`` may change, see Camera.resized).
CAMERA_OPTIONS = ("azimuth", "elevation", "fov", "ortho", "zoom")


def settings_from(**options) -> RenderSettings:
    """RenderSettings from keyword options, each checked and coerced the way the command line does.

    Every option takes its Python value or the text the CLI takes for it:
    ``size=(640, 480)`` or ``"640x480"``, ``azimuth=30`` or ``"30"``,
    ``color=(0.2, 0.4, 0.8)`` or ``"steelblue"``, ``lights=["ambient 0.3"]``,
    ``max_memory="512M"``...; ``None`` means the default.  A bad value is a
    ValueError naming the option; an unknown option is a TypeError, as for
    any Python call.  With ``camera``, the view options (azimuth, elevation,
    fov, ortho, zoom) are refused, and ``size`` must keep the camera's aspect
    ratio (the same view, drawn larger or smaller).
    """
    known = RenderSettings.__dataclass_fields__
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise TypeError(f"unknown render option{'s' if len(unknown) > 1 else ''}: {', '.join(unknown)}")
    values = {}
    for name, value in options.items():
        if value is None:
            continue
        values[name] = _coercers()[name](name, value)
    if isinstance(values.get("texture"), Path):
        values["texture"] = _load_texture(values["texture"], values.get("max_memory"))
    texture = values.get("texture")
    if values.get("colormap") is not None and texture is not None and not isinstance(texture, str):
        raise ValueError("colormap and texture both give the surface its colour; choose one")
    camera = values.get("camera")
    if camera is not None:
        clash = [name for name in CAMERA_OPTIONS if name in values]
        if clash:
            raise ValueError(f"camera sets the view; it cannot be combined with {', '.join(clash)}")
        if "size" in values:
            values["camera"] = camera.resized(*values.pop("size"))
    return RenderSettings(**values)


def _as_text_number(name, value):
    """value, or the number its text gives (the CLI's form)."""
    if isinstance(value, str):
        try:
            return float(value.strip())
        except (ValueError, OverflowError):
            raise ValueError(f"{name}: {value!r} is not a number") from None
    return value


def _number(low=None, high=None):
    """A finite float, optionally inside the open interval (low, high)."""
    def coerce(name, value):
        value = _as_text_number(name, value)
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
        if (low is not None and not x > low) or (high is not None and not x < high):
            bound = f"between {low:g} and {high:g}" if high is not None else f"above {low:g}"
            raise ValueError(f"{name} must be {bound}, got {value!r}")
        return x
    return coerce


def _whole_number(low, high=None):
    def coerce(name, value):
        n = _whole(_as_text_number(name, value), name)
        if n < low or (high is not None and n > high):
            allowed = f"from {low} to {high}" if high is not None else f"of at least {low}"
            raise ValueError(f"{name} must be a whole number {allowed}, got {value!r}")
        return n
    return coerce


def _pair(low, form):
    """Two whole numbers (a, b) or the text 'AxB'."""
    def coerce(name, value):
        if isinstance(value, str):
            try:
                return parse_size(value)
            except ValueError:
                raise ValueError(f"{name} must be {form}, got {value!r}") from None
        try:
            a, b = value
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be {form}, got {value!r}") from None
        a, b = _whole(a, name), _whole(b, name)
        if a < low or b < low:
            raise ValueError(f"{name} needs at least {low} each way, got {a}x{b}")
        return a, b
    return coerce


def _choice(*choices):
    def coerce(name, value):
        if not isinstance(value, str) or value not in choices:
            raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
        return value
    return coerce


def _flag(name, value):
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _color(name, value):
    """A colour whose alpha is drawn: --color's and --back-color's are the sides' opacity (unless
    --opacity / --back-opacity say otherwise), the background's its opacity."""
    from .colors import coerce_rgba
    return coerce_rgba(value, name)


def _opaque_color(name, value):
    """A colour drawn opaque (lines, the hiding fill, undefined values): its alpha is ignored, with a warning."""
    rgba = _color(name, value)
    if rgba[3] < 1.0:
        from .notices import warn
        warn(f"{name} (--{name.replace('_', '-')}): the colour's alpha ({rgba[3]:.3g}) is ignored; "
             "lines, the hiding fill and the colour of undefined values are drawn opaque")
    return rgba


def _background(name, value):
    """A background colour, or "none" (also "transparent"): a transparent background, written as RGBA."""
    if isinstance(value, str) and value.strip().lower() in ("none", "transparent"):
        return (0.0, 0.0, 0.0, 0.0)
    return _color(name, value)


def _lights(name, value):
    from .shading import Light, parse_light
    items = [value] if isinstance(value, (str, Light)) else value
    try:
        items = list(items)
    except TypeError:
        raise ValueError(f"{name} must be Light objects or light text such as 'ambient 0.3', got {value!r}") from None
    out = []
    for item in items:
        if isinstance(item, str):
            out.append(parse_light(item))
        elif isinstance(item, Light):
            out.append(item)
        else:
            raise ValueError(f"{name} must be Light objects or light text such as 'ambient 0.3', got {item!r}")
    return tuple(out)


def _camera(name, value):
    if isinstance(value, (str, Path)):
        return read_camera(value)
    if not isinstance(value, Camera):
        raise ValueError(f"{name} must be a Camera or the path of a camera JSON file, got {type(value).__name__}")
    return Camera.from_dict(value.to_dict())     # the file's checks: sizes, matrices


def _bytes(name, value):
    from .render import parse_bytes
    if isinstance(value, str):
        try:
            return parse_bytes(value)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    n = _whole(value, name)
    if n <= 0:
        raise ValueError(f"{name} must be a positive number of bytes, got {value!r}")
    return n


def _unit_interval(name, value):
    x = _number()(name, value)
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"{name} must be between 0 and 1, got {value!r}")
    return x


def _shininess(name, value):
    from .render import MAX_SHININESS
    x = _number()(name, value)
    if not 1.0 <= x <= MAX_SHININESS:
        raise ValueError(f"{name} must be between 1 and {MAX_SHININESS:g}, got {value!r}")
    return x


def _colormap(name, value):
    from .colormaps import table
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a colour map name such as 'viridis', got {value!r}")
    table(value)                                      # unknown: the error lists the maps
    return value


def _clim(name, value):
    from .colormaps import parse_clim
    try:
        return parse_clim(value)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None


def _texture(name, value):
    """"none", a Texture, or a path (loaded by settings_from, within the memory budget)."""
    from .texture import Texture
    if isinstance(value, str) and value.strip().lower() == "none":
        return "none"
    if isinstance(value, Texture):
        return value
    if isinstance(value, (str, Path)):
        return Path(value)
    raise ValueError(f"{name} must be an image path, a Texture or 'none', got {type(value).__name__}")


def _load_texture(path: Path, max_memory):
    from .render import RenderSettings, memory_budget
    from .texture import load_image
    return load_image(path, memory_budget(RenderSettings(max_memory=max_memory)))


@functools.cache
def _coercers() -> MappingProxyType:
    """Option name -> coerce(name, value): one checker per RenderSettings field."""
    from .hidden import HIDDEN
    from .render import SHADES, STYLES
    from .workers import MAX_THREADS
    return MappingProxyType({
        "size": _pair(1, "(width, height) or 'WxH' such as '800x600'"),
        "shade": _choice(*SHADES), "aa": _whole_number(1),
        "azimuth": _number(), "elevation": _number(), "fov": _number(0, 180), "ortho": _flag,
        "zoom": _number(0), "camera": _camera, "lights": _lights, "ambient": _number(),
        "color": _color, "back_color": _color, "background": _background,
        "cull": _choice("none", "back", "front"),
        "hidden": _choice(*HIDDEN), "style": _choice(*STYLES),
        "lines": _pair(0, "(M, N) or 'MxN' such as '10x10'"), "line_color": _opaque_color,
        "line_width": _number(0), "hide_lines": _flag, "fill": _opaque_color, "depth_cue": _number(),
        "threads": _whole_number(1, MAX_THREADS), "max_memory": _bytes,
        "specular": _unit_interval, "shininess": _shininess, "colormap": _colormap, "clim": _clim,
        "nan_color": _opaque_color, "texture": _texture, "texture_filter": _choice("nearest", "bilinear", "trilinear"),
        "texture_wrap": _choice("repeat", "clamp"),
        "opacity": _unit_interval, "back_opacity": _unit_interval,
        "shadows": _flag, "shadow_softness": _softness, "floor": _flag, "floor_color": _opaque_color,
        "axes": _choice("box", "panes", "none"), "aspect": _aspect, "xlabel": _text, "ylabel": _text,
        "zlabel": _text, "title": _text, "clabel": _text, "font_size": _font_size, "text_color": _opaque_color,
        "colorbar": _flag, "zrange": _zrange, "contours": _contours, "contour_base": _flag,
        "contour_color": _opaque_color, "contour_labels": _flag,
    })


def _aspect(name, value):
    from .axes import parse_aspect
    return parse_aspect(value)


def _text(name, value):
    """Text drawn in the picture: control characters dropped, at most surfcli.text.MAX_TEXT characters."""
    from .text import clean
    if not isinstance(value, str):
        raise ValueError(f"{name} must be text, got {type(value).__name__}")
    clean(value, f"the {name}")
    return value


def _font_size(name, value):
    from .render import MAX_FONT_SIZE
    x = _number()(name, value)
    if not 1 <= x <= MAX_FONT_SIZE:
        raise ValueError(f"{name} must be between 1 and {MAX_FONT_SIZE:g} pixels, got {value!r}")
    return x


def _zrange(name, value):
    lo, hi = _check_range("z", value)
    if not lo < hi:
        raise ValueError(f"zrange must run upwards (A < B), got {lo:g}:{hi:g}")
    return (lo, hi)


def _contours(name, value):
    """A count of nice levels, or levels: 10, "10", "0,0.5,1", [0, 0.5, 1] (see surfcli.contours.parse_contours)."""
    from .contours import MAX_CONTOURS, parse_contours
    if isinstance(value, str):
        return parse_contours(value)
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a count or levels, got {value!r}")
    if isinstance(value, (int, np.integer)):
        if not 1 <= value <= MAX_CONTOURS:
            raise ValueError(f"{name}: the count must be 1..{MAX_CONTOURS}, got {value}")
        return int(value)
    try:
        levels = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a count or a list of levels, got {value!r}") from None
    if not levels or len(levels) > MAX_CONTOURS or not all(math.isfinite(v) for v in levels):
        raise ValueError(f"{name} must be 1..{MAX_CONTOURS} finite levels, got {value!r}")
    return tuple(sorted(set(levels)))


def _softness(name, value):
    from .shadows import MAX_SOFTNESS
    x = _number()(name, value)
    if not 0 <= x <= MAX_SOFTNESS:
        raise ValueError(f"{name} must be between 0 and {MAX_SOFTNESS:g} degrees, got {value!r}")
    return x


def parse_size(text: str) -> tuple[int, int]:
    """'800x600' -> (800, 600)."""
    parts = text.lower().replace("×", "x").split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ValueError(f"expected WIDTHxHEIGHT such as 800x600, got {text!r}")
    return int(parts[0]), int(parts[1])


def _whole(value, what: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer, float, np.floating)):
        raise ValueError(f"{what} must be a whole number, got {value!r}")
    if isinstance(value, (float, np.floating)) and not (math.isfinite(value) and value == int(value)):
        raise ValueError(f"{what} must be a whole number, got {value!r}")
    return int(value)


def _check_grid(grid) -> tuple[int, int]:
    nx, ny = _pair(2, "two sample counts (nx, ny) or 'NxM' such as '150x150'")("grid", grid)
    if nx * ny > MAX_GRID_POINTS:
        raise ValueError(f"a {nx}x{ny} grid has {nx * ny} samples, over the limit of {MAX_GRID_POINTS}")
    return nx, ny


def _check_range(name, rng) -> tuple[float, float]:
    if isinstance(rng, str):                   # the CLI's form, "0:2*pi"
        from .sources.expression import ExpressionError, parse_range
        try:
            rng = parse_range(rng)
        except ExpressionError as exc:
            raise ValueError(f"the {name} range: {exc}") from None
    try:
        a, b = (float(rng[0]), float(rng[1]))
        if len(rng) != 2:
            raise ValueError
    except (TypeError, ValueError, IndexError, OverflowError):
        raise ValueError(f"the {name} range must be two numbers (a, b), got {rng!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"the {name} range must be finite, got {a}:{b}")
    if a == b:
        raise ValueError(f"the {name} range is empty ({a}:{b})")
    if not math.isfinite(b - a):
        raise ValueError(f"the {name} range {a}:{b} is too wide (its length overflows double precision)")
    return a, b


def _check_axis(name: str, rng: tuple[float, float], count: int) -> None:
    """Refuse a range too narrow for its sample count: neighbouring samples must differ."""
    xs = np.linspace(rng[0], rng[1], count)
    steps = np.diff(xs) if rng[1] > rng[0] else -np.diff(xs)
    if not (steps > 0).all():
        raise ValueError(f"the {name} range {rng[0]!r}:{rng[1]!r} is too narrow for {count} samples "
                         "(neighbouring samples coincide in double precision)")


# bytes per grid sample while a source tessellates (measured peaks plus headroom), not
# counting the expression's own temporaries (8 bytes per sample and live array)
_BUILD_BYTES = {"graph": 136, "param": 264}          # (with 8 bytes of texture coordinates)


def estimate_grid_bytes(kind: str, grid, exprs=()) -> int:
    """Peak bytes of tessellating a graph ("graph") or parametric surface ("param") on grid."""
    nx, ny = (int(grid[0]), int(grid[1]))
    n = nx * ny
    peak = max((getattr(e, "peak_arrays", 1) for e in exprs), default=1)
    results = 3 if kind == "param" else 1
    return n * (_BUILD_BYTES[kind] + 8 * (peak + results))


def estimate_line_bytes(lines, grid, exprs=()) -> int:
    """Peak bytes of a source's parameter lines (points, segments, offsets, the expression's temporaries)."""
    from .sources.function import line_samples
    points = int(lines[0]) * line_samples(grid[1]) + int(lines[1]) * line_samples(grid[0])
    peak = max((getattr(e, "peak_arrays", 1) for e in exprs), default=1)
    return points * (160 + 8 * (peak + 3))


def preflight(settings: RenderSettings, kind: str | None = None, grid=None, exprs=()) -> None:
    """Refuse a render that cannot be done, before anything big is allocated.

    Checks the settings, the rasterizer's size limit for image size x aa, and
    the memory budget for the image buffers plus, for a grid source, the
    tessellation (estimated from the grid size and the expressions).
    Raises ValueError for bad settings and BudgetError over a limit.
    """
    from .raster import MAX_SIDE
    from .render import BudgetError, make_plan, max_planes, memory_budget, validate_settings

    validate_settings(settings)
    width, height = settings.image_size()
    aa = int(settings.aa)
    if width * aa > MAX_SIDE or height * aa > MAX_SIDE:
        raise BudgetError(f"a {width}x{height} image with aa {aa} is {width * aa}x{height * aa} samples; "
                          f"the limit is {MAX_SIDE} samples a side")
    n_vertices = n_faces = 0
    build = 0
    if grid is not None:
        nx, ny = (int(grid[0]), int(grid[1]))
        n_vertices, n_faces = nx * ny, 2 * (nx - 1) * (ny - 1)
        build = estimate_grid_bytes(kind or "graph", grid, exprs)
        if settings.style.endswith("lines"):
            build += estimate_line_bytes(settings.lines, grid, exprs)
    need = max(build, make_plan(settings, n_vertices, n_faces, max_planes(settings)).bytes())
    budget = memory_budget(settings)
    if need > budget:
        what = f"{width}x{height} pixels, aa {aa}"
        if grid is not None:
            what += f", a {grid[0]}x{grid[1]} grid"
        raise BudgetError(f"this render needs about {format_bytes(need)} of buffers ({what}), over the "
                          f"budget of {format_bytes(budget)}; raise it with --max-memory or SURFCLI_MAX_MEMORY")


def _nothing_to_draw(values: list[np.ndarray]) -> MeshError:
    """A precise error for a grid whose every triangle was dropped."""
    finite = np.ones(values[0].shape, dtype=bool)
    for v in values:
        finite &= np.isfinite(v)
    k = int(finite.sum())
    if k == 0:
        return MeshError("nothing to draw: the expression is undefined (NaN or inf) everywhere on the grid")
    lo = min(float(v[finite].min()) for v in values)
    hi = max(float(v[finite].max()) for v in values)
    return MeshError(f"nothing to draw: {k} of {finite.size} grid points are defined (values {lo:.3g} to "
                     f"{hi:.3g}), but no triangle has three defined corners and an area that double "
                     "precision can hold")


def _warm() -> dict:
    """Load (or compile) the kernels before any stage uses them; its timing if it happened."""
    from .kernels import warm
    compiled, seconds = warm.ensure_compiled()
    return {} if seconds is None else {("compile" if compiled else "jit-load"): seconds}


def _timed_render(mesh: Mesh, settings: RenderSettings, stage: str, seconds: float, jit: dict) -> Frame:
    frame = render(mesh, settings, owned=True)          # (the sources' own fresh meshes)
    frame.timings = {**jit, stage: seconds, **frame.timings}
    return frame


def turntable(source, *args, frames: int = 36, output=None, fps: float = 24.0, progress: bool = False,
              keep: bool = True, **options) -> list:
    """Render a turntable: ``frames`` frames orbiting 360 degrees in azimuth, as ``--turntable`` does.

    source: ``"plot"`` or ``"param"`` followed by that call's arguments
    (``turntable("plot", "sin(x)*cos(y)", x=(-3, 3), frames=36)``,
    ``turntable("param", "cos(u)", "sin(u)", "v", u=(0, 6.3))``), a :class:`Mesh`, or a mesh file's
    path (``turntable("bunny.ply", up="z")``); the other keywords are that source's and the render
    options.  Frame i is the view at ``azimuth + 360 i / frames`` and ``elevation``, all framed
    alike (see :mod:`surfcli.turntable`).  The source is built (tessellated or loaded) and prepared
    once; only the camera changes from frame to frame.

    output: an animation (.gif .webp .apng .mp4 .webm) or a frame template such as
    ``"frames/{index:04d}.png"``, written atomically; fps: its frame rate; progress: a progress bar
    on stderr.  Returns the list of :class:`Frame` (keep=False: an empty list, the frames only
    written, none held but those an animation format needs; keep="first": the first frame alone).
    """
    from . import animation as tt
    from .render import Scene
    n = tt.check_frames(frames)
    fps = tt.check_fps(fps)
    path = tt.check_path(output, n) if output is not None else None
    if "camera" in options and options["camera"] is not None:
        raise ValueError("a turntable moves the camera around the object; it cannot be combined with camera")
    owned = True
    if isinstance(source, str) and source == "plot":
        built = _plot_scene(*args, **options)
    elif isinstance(source, str) and source == "param":
        built = _param_scene(*args, **options)
    elif isinstance(source, Mesh) or (hasattr(source, "vertices") and hasattr(source, "faces")):
        built = _mesh_scene(source, *args, **options)
        owned = False
    elif isinstance(source, (str, Path)):
        built = _file_scene(source, *args, **options)
    else:
        raise TypeError(f"turntable's source is 'plot', 'param', a Mesh or a mesh file's path, got "
                        f"{type(source).__name__}")
    mesh, settings, stage, seconds, jit = built
    if path is not None and settings.background[3:] and settings.background[3] < 1.0 and not tt.alpha_ok(path):
        raise ValueError(f"{path}: this format has no alpha channel for a transparent background; write "
                         ".webp, .apng or a .png/.tif/.webp frame template")
    scene = Scene(mesh, settings, owned=owned)
    first = {**jit, stage: seconds}
    writer = tt.open_writer(path, fps, n) if path is not None else None
    out = []
    try:
        with tt.progress_bar(n, progress) as bar:
            for f in tt.orbit(scene, n):
                f.timings = {**first, **f.timings}
                first = {}
                if writer is not None:
                    writer.add(f.color)
                if keep is True or (keep == "first" and not out):
                    out.append(f)
                bar.update(1)
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    if writer is not None:
        writer.close()
    return out


def _mesh_scene(mesh, color_by=None, **options):
    """render_mesh's mesh and settings: (mesh, settings, stage, seconds, jit timings)."""
    if not isinstance(mesh, Mesh):
        mesh = Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    settings = settings_from(**options)
    cf, settings = _color_by(color_by, MESH_VALUES, settings)
    preflight(settings)
    if cf is not None:
        mesh = mesh.with_(extras=dict(mesh.extras))
        _set_values(mesh, cf, _xyz(mesh))
    return mesh, settings, "mesh", 0.0, {}


def _compiled(expr, variables):
    """Expression text (compiled), or a vectorised Python function of the variables."""
    from .sources.function import as_function
    try:
        return as_function(expr, variables)
    except TypeError as exc:
        raise ValueError(str(exc)) from None


def check_plot(expr, x=(-5.0, 5.0), y=(-5.0, 5.0), grid=(150, 150), settings: RenderSettings | None = None):
    """Validate a graph request without allocating it: (expression, x, y, grid).

    Raises ExpressionError, ValueError (bad range or grid, settings) or
    BudgetError (over the memory budget or the size limit).
    """
    f = _compiled(expr, ("x", "y"))
    rx, ry = _check_range("x", x), _check_range("y", y)
    nx, ny = _check_grid(grid)
    _check_axis("x", rx, nx)
    _check_axis("y", ry, ny)
    preflight(settings or RenderSettings(), "graph", (nx, ny), [f])
    return f, rx, ry, (nx, ny)


def check_param(x, y, z, u=(0.0, 1.0), v=(0.0, 1.0), grid=(150, 150), settings: RenderSettings | None = None):
    """Validate a parametric request without allocating it: (expressions, u, v, grid)."""
    fns = [_compiled(e, ("u", "v")) for e in (x, y, z)]
    ru, rv = _check_range("u", u), _check_range("v", v)
    nu, nv = _check_grid(grid)
    _check_axis("u", ru, nu)
    _check_axis("v", rv, nv)
    preflight(settings or RenderSettings(), "param", (nu, nv), fns)
    return fns, ru, rv, (nu, nv)


PLOT_VALUES = ("x", "y", "z")
PARAM_VALUES = ("u", "v", "x", "y", "z")
MESH_VALUES = ("x", "y", "z")


def _color_by(color_by, variables, settings: RenderSettings):
    """(the compiled colour-by function or None, settings with a colour map when the value is chosen)."""
    if color_by is None:
        return None, settings
    f = _compiled(color_by, variables)
    if settings.colormap is None:
        from dataclasses import replace
        settings = replace(settings, colormap="viridis")
    return f, settings


def _set_values(mesh: Mesh, f, arrays: dict) -> None:
    """mesh.extras["color_values"] = f(**arrays), one value per vertex (NaN where undefined)."""
    if f is None:
        return
    with np.errstate(all="ignore"):
        values = np.asarray(f(**arrays), dtype=np.float64)
    mesh.extras["color_values"] = np.ascontiguousarray(np.broadcast_to(values, (mesh.n_vertices,)))


def _xyz(mesh: Mesh) -> dict:
    return {"x": mesh.vertices[:, 0], "y": mesh.vertices[:, 1], "z": mesh.vertices[:, 2]}


#: the defaults of ``plot`` that differ from the other sources': a graph gets axes, in a box
PLOT_DEFAULTS = {"axes": "box", "aspect": "box"}


def plot(expr, x=(-5.0, 5.0), y=(-5.0, 5.0), grid=(150, 150), color_by=None, colors=None, **options) -> Frame:
    """Render the graph of z = expr(x, y) over x = (a, b), y = (c, d) on grid = (nx, ny) samples.

    expr: one expression (text or a Python function of x and y), or a list of them: several
    surfaces in one plot, as gnuplot's ``splot f, g``, hidden against each other by one depth
    buffer, each in its own colour (``colors``, else the qualitative palette
    :data:`surfcli.overlay.PALETTE`) and named in a key.  color_by: the colour map's value, an
    expression of x, y and z (default z when a colour map is given; giving it picks viridis
    unless ``colormap`` says otherwise).  A graph has axes in a box (``axes="box"``,
    ``aspect="box"``) unless the options say otherwise; without ``zrange``, a few values far
    outside the rest (a pole) are left out of the picture (:func:`surfcli.zclip.bulk_range`),
    with a warning.  Everything is validated, and the memory budget checked, before the grid is built.
    """
    return _timed_render(*_plot_scene(expr, x, y, grid, color_by, colors, **options))


def _plot_scene(expr, x=(-5.0, 5.0), y=(-5.0, 5.0), grid=(150, 150), color_by=None, colors=None, **options):
    """plot's mesh and settings: (mesh, settings, stage, seconds, jit timings)."""
    from .sources.function import graph
    exprs = list(expr) if isinstance(expr, (list, tuple)) else [expr]
    if not exprs:
        raise ValueError("plot needs at least one expression")
    options = {**PLOT_DEFAULTS, **{k: v for k, v in options.items() if v is not None}}
    settings = settings_from(**options)
    cf, settings = _color_by(color_by, PLOT_VALUES, settings)
    checked = [check_plot(e, x, y, grid, settings) for e in exprs]
    if len(exprs) > 1:
        nx, ny = checked[0][3]
        preflight(settings, "graph", (nx, ny * len(exprs)), [c[0] for c in checked])
    if colors is not None:
        if isinstance(colors, str) or (isinstance(colors, tuple) and colors and isinstance(colors[0], (int, float))):
            colors = [colors]
        colors = [tuple(_color("colors", c)) for c in colors] or None
    jit = _warm()
    t = time.perf_counter()
    meshes = []
    for f, rx, ry, (nx, ny) in checked:
        try:
            mesh = graph(f, rx, ry, (nx, ny))
        except MeshError:
            xs, ys = np.linspace(rx[0], rx[1], nx)[None, :], np.linspace(ry[0], ry[1], ny)[:, None]
            z = f(x=xs, y=ys)
            raise _nothing_to_draw([np.broadcast_to(xs, z.shape), np.broadcast_to(ys, z.shape), z]) from None
        _set_values(mesh, cf, _xyz(mesh))
        if settings.style.endswith("lines"):
            from .sources.function import graph_lines
            mesh.extras["lines"] = graph_lines(f, rx, ry, settings.lines, (nx, ny))
        meshes.append(mesh)
    from dataclasses import replace
    if len(meshes) == 1:
        mesh = meshes[0]
        if colors:
            settings = replace(settings, color=colors[0])
    else:
        mesh = _combined(meshes, [c[0] for c in checked], colors, settings)
        settings = replace(settings, color=None)         # the surfaces' colours are the mesh's
    settings = _spike_range(mesh, settings)
    return mesh, settings, "mesh", time.perf_counter() - t, jit


def _combined(meshes: list, fns: list, colors, settings: RenderSettings) -> Mesh:
    """Several graphs as one mesh: each in its colour (per-vertex), the key's entries in extras."""
    from .overlay import palette
    rgba = [c + (1.0,) for c in palette(len(meshes))]
    given = list(colors or ([settings.color] if settings.color is not None else []))
    rgba = [tuple(given[i]) if i < len(given) else rgba[i] for i in range(len(meshes))]
    rgb = [c[:3] for c in rgba]
    offsets = np.cumsum([0] + [m.n_vertices for m in meshes])
    vertices = np.concatenate([m.vertices for m in meshes])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]).astype(np.int32)
    normals = np.concatenate([m.vertex_normals() for m in meshes]).astype(np.float32)
    uv = np.concatenate([m.uv for m in meshes]) if all(m.uv is not None for m in meshes) else None
    cols = np.concatenate([np.broadcast_to(np.round(np.asarray(c, dtype=np.float64) * 255).astype(np.uint8),
                                           (m.n_vertices, 4)) for m, c in zip(meshes, rgba)])
    extras = {"legend": [(getattr(f, "text", str(f)), c) for f, c in zip(fns, rgb)]}
    if any("color_values" in m.extras for m in meshes):
        extras["color_values"] = np.concatenate([m.extras.get("color_values", m.vertices[:, 2]) for m in meshes])
    if any("lines" in m.extras for m in meshes):
        pts, segs, n = [], [], 0
        for m in meshes:
            p, sg = m.extras["lines"]
            pts.append(p)
            segs.append(np.asarray(sg) + n)
            n += len(p)
        extras["lines"] = (np.concatenate(pts), np.concatenate(segs).astype(np.int32))
    return Mesh(vertices, faces, normals=normals, uv=uv, colors=cols, name=", ".join(m.name for m in meshes),
                extras=extras)


def _spike_range(mesh: Mesh, settings: RenderSettings) -> RenderSettings:
    """Settings with a z range that leaves out a graph's spikes (see surfcli.zclip.bulk_range), with a
    warning saying so, unless a z range is given."""
    if settings.zrange is not None:
        return settings
    from .zclip import bulk_range
    z = mesh.vertices[:, 2]
    z = z[np.isfinite(z)]
    rng = bulk_range(z)
    if rng is None:
        return settings
    from dataclasses import replace
    from .notices import warn
    lo, hi = rng
    far = []
    if float(z.max()) > hi:
        far.append(f"up to {float(z.max()):.3g} lie far above")
    if float(z.min()) < lo:
        far.append(f"down to {float(z.min()):.3g} lie far below")
    warn(f"z values {' and '.join(far)} the bulk of the surface; showing z in {lo:.4g}:{hi:.4g} "
         "(set --zrange to choose)")
    return replace(settings, zrange=(lo, hi))


def param(x: str, y: str, z: str, u=(0.0, 1.0), v=(0.0, 1.0), grid=(150, 150), color_by=None,
          **options) -> Frame:
    """Render the parametric surface (u, v) -> (x, y, z) over u = (a, b), v = (c, d).

    color_by: the colour map's value, an expression of u, v, x, y and z (see :func:`plot`).
    """
    return _timed_render(*_param_scene(x, y, z, u, v, grid, color_by, **options))


def _param_scene(x, y, z, u=(0.0, 1.0), v=(0.0, 1.0), grid=(150, 150), color_by=None, **options):
    """param's mesh and settings: (mesh, settings, stage, seconds, jit timings)."""
    from .sources.function import parametric
    settings = settings_from(**options)
    cf, settings = _color_by(color_by, PARAM_VALUES, settings)
    fns, ru, rv, (nu, nv) = check_param(x, y, z, u, v, grid, settings)
    jit = _warm()
    t = time.perf_counter()
    try:
        mesh = parametric(*fns, ru, rv, (nu, nv))
    except MeshError:
        us, vs = np.linspace(ru[0], ru[1], nu)[None, :], np.linspace(rv[0], rv[1], nv)[:, None]
        raise _nothing_to_draw([fn(u=us, v=vs) for fn in fns]) from None
    if cf is not None:
        # vertex (row r, column c) sits at (u_c, v_r)
        uu = np.broadcast_to(np.linspace(ru[0], ru[1], nu)[None, :], (nv, nu)).ravel()
        vv = np.broadcast_to(np.linspace(rv[0], rv[1], nv)[:, None], (nv, nu)).ravel()
        _set_values(mesh, cf, {"u": uu, "v": vv, **_xyz(mesh)})
    if settings.style.endswith("lines"):
        from .sources.function import parametric_lines
        mesh.extras["lines"] = parametric_lines(*fns, ru, rv, settings.lines, (nu, nv))
    return mesh, settings, "mesh", time.perf_counter() - t, jit


def load(path, up: str = "auto", crease: float | str | None = "auto", *, textures: bool = True,
         max_texture_bytes: int | None = None) -> Mesh:
    """Load a mesh file (OBJ, STL, PLY, OFF, glTF/GLB, .tri) into a world-space, Z-up Mesh.

    crease: "auto" keeps the file's vertex normals and gives a file without
    them crease-angle normals at 60 degrees (see
    :func:`surfcli.mesh.crease_normals`); an angle in degrees (0..180) makes
    crease normals from the geometry, replacing the file's (as ``--crease``
    does); None keeps the file's vertices as they are.  textures=False reads no texture
    images (the materials' colours stay); max_texture_bytes caps an image's pyramid
    (default: the default memory budget).
    """
    from .sources.meshfile import load_mesh
    return load_mesh(path, up=up, crease=crease, textures=textures, max_texture_bytes=max_texture_bytes)


def render_file(path, up: str = "auto", crease: float | str | None = "auto", color_by=None,
                **options) -> Frame:
    """Render a mesh file (any format :func:`load` reads; ``up`` and ``crease`` as there).

    color_by: the colour map's value, an expression of the world-space x, y
    and z (after ``up``; see :func:`plot`).  Textures the file names that are
    missing or unreadable are warned about, and their material's colour drawn.
    """
    return _timed_render(*_file_scene(path, up, crease, color_by, **options))


def _file_scene(path, up: str = "auto", crease: float | str | None = "auto", color_by=None, **options):
    """render_file's mesh and settings: (mesh, settings, stage, seconds, jit timings)."""
    settings = settings_from(**options)
    cf, settings = _color_by(color_by, MESH_VALUES, settings)
    preflight(settings)
    jit = _warm()
    t = time.perf_counter()
    from .render import memory_budget
    mesh = load(path, up, crease, max_texture_bytes=memory_budget(settings),
                textures=settings.texture is None and settings.colormap is None and settings.color is None)
    _texture_warnings(mesh, settings)
    _set_values(mesh, cf, _xyz(mesh))
    return mesh, settings, "load", time.perf_counter() - t, jit


def _texture_warnings(mesh: Mesh, settings: RenderSettings) -> None:
    """The loader's notes on textures it could not use, as warnings (unless --texture replaces
    the file's textures, or a colour map or ``none`` switches them off)."""
    from .notices import warn
    from .texture import Texture
    if isinstance(settings.texture, Texture) and mesh.uv is None and settings.colormap is None:
        warn(f"{mesh.name or 'the mesh'} has no texture coordinates, so --texture is not drawn")
    notes = mesh.extras.get("texture_warnings") or ()
    if not notes or settings.texture is not None or settings.colormap is not None:
        return
    for note in notes:
        warn(note)


def render_mesh(mesh: Mesh, color_by=None, **options) -> Frame:
    """Render a :class:`~surfcli.mesh.Mesh` (or anything with vertices and faces)."""
    if not isinstance(mesh, Mesh):
        mesh = Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    settings = settings_from(**options)
    cf, settings = _color_by(color_by, MESH_VALUES, settings)
    preflight(settings)
    if cf is not None:
        mesh = mesh.with_(extras=dict(mesh.extras))
        _set_values(mesh, cf, _xyz(mesh))
    return render(mesh, settings)


def save(frame: Frame, image=None, depth=None, mesh=None, camera=None, axes=None, png_level=None) -> dict:
    """Write a frame's outputs atomically, all or none; returns {"write": seconds}.

    image: png/jpg/bmp/tiff path; depth: .npy of eye depth; mesh: .ply/.obj/.stl/.tri
    of the triangles as rasterized (with the outer side's Gouraud colours);
    png_level: a PNG image's zlib level, 0..9 (default 1, the fastest; 9 the smallest);
    camera: .json of the camera used; axes: .json of what the overlay drew (``Frame.axes``: ticks,
    title, colour bar; see surfcli.overlay).  Every file is written to a temporary file
    in its folder first; only when all of them are written are they renamed into
    place, so a failure leaves every existing file as it was.
    """
    from . import output
    t = time.perf_counter()
    with output.Staged() as stage:
        if image is not None:
            output.write_image(image, frame.color, stage=stage, png_level=png_level)
        if depth is not None:
            output.write_depth(depth, frame.depth, stage=stage)
        if mesh is not None:
            write_mesh(mesh, frame, stage=stage)
        if camera is not None:
            output.write_json(camera, frame.camera.to_dict(), stage=stage)
        if axes is not None:
            output.write_json(axes, frame.axes if frame.axes is not None else {"ticks": []}, stage=stage)
    return {"write": time.perf_counter() - t}


def write_mesh(path, frame: Frame, stage=None) -> None:
    """The frame's triangles in world space, unused vertices dropped, lit colours if Gouraud.

    PLY files also get the vertex normals used and the texture coordinates
    (see :func:`_file_uv`).  With Gouraud shading the outer side's lit vertex colours are the file's
    colours (and, in PLY, the inner side's too where they differ), marked as
    lit, so that reading the file back draws them as they are.
    """
    from . import output
    from .colors import to_uint8
    m = frame.mesh
    used = np.unique(m.faces)
    remap = np.full(m.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    faces = remap[m.faces].astype(np.int32)
    colors = back = None
    if frame.vertex_colors is not None:
        colors = to_uint8(frame.vertex_colors[used])
        if frame.back_vertex_colors is not None:
            back = to_uint8(frame.back_vertex_colors[used])
            if np.array_equal(back, colors):
                back = None
    output.write_mesh(path, m.vertices[used], faces, colors, stage=stage, back_colors=back, lit=colors is not None,
                      normals=m.vertex_normals()[used], uv=m.uv[used] if _file_uv(frame) else None)


def _file_uv(frame: Frame) -> bool:
    """Whether --mesh-out writes texture coordinates: a mesh file's own, or those a texture used
    (a graph's or surface's are implied by its parameters otherwise, and readers such as trimesh
    drop vertex colours beside them)."""
    m = frame.mesh
    return m.uv is not None and (m.grid is None or frame.base == "texture")


def read_camera(path, max_pixels: int | None = None) -> Camera:
    """A camera from a JSON file written by :func:`save` or ``--camera-out``."""
    from .camera import CameraError
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise CameraError(f"{p}: not a text file") from None
    except OSError as exc:
        raise CameraError(f"{p}: {exc.strerror or exc}") from None
    try:
        return Camera.from_json(text, max_pixels)
    except CameraError as exc:
        raise CameraError(f"{p}: {exc}") from None


__all__ = ["Camera", "Frame", "Mesh", "MeshError", "RenderSettings", "load", "param", "plot",
           "read_camera", "render_file", "render_mesh", "save", "settings_from", "turntable"]
