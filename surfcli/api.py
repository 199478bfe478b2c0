"""The public Python API: one call per source, each returning a :class:`~surfcli.render.Frame`.

>>> import surfcli
>>> frame = surfcli.plot("sin(x)*cos(y)", shade="gouraud")
>>> frame.color.shape, frame.depth.shape          # (600, 800, 3) uint8, (600, 800) float32
>>> frame.save("surface.png")

Every render option of :class:`~surfcli.render.RenderSettings` is accepted as
a keyword (``size``, ``shade``, ``aa``, ``azimuth``, ``elevation``, ``fov``,
``ortho``, ``zoom``, ``camera``, ``lights``, ``color``, ``back_color``,
``background``, ``cull``, ``threads``, ``max_memory``).  Colours may be given as
text (``"steelblue"``, ``"#4682b4"``) or RGB triples in [0, 1]; lights as
:class:`~surfcli.shading.Light` objects or ``--light`` text.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .camera import Camera
from .mesh import Mesh, MeshError
from .render import Frame, RenderSettings, render

MAX_GRID_POINTS = 50_000_000     # samples of one tessellation, before any budget check


def settings_from(**options) -> RenderSettings:
    """RenderSettings from keyword options, parsing colour and light text."""
    from .colors import parse_color
    from .shading import Light, parse_light
    known = RenderSettings.__dataclass_fields__
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise TypeError(f"unknown render option{'s' if len(unknown) > 1 else ''}: {', '.join(unknown)}")
    for key in ("color", "back_color", "background"):
        value = options.get(key)
        if isinstance(value, str):
            options[key] = tuple(parse_color(value))
        elif value is not None:
            options[key] = tuple(float(c) for c in value)
    lights = options.get("lights")
    if lights is not None:
        options["lights"] = tuple(parse_light(x) if isinstance(x, str) else x for x in lights)
        if not all(isinstance(x, Light) for x in options["lights"]):
            raise TypeError("lights must be Light objects or light text")
    if isinstance(options.get("size"), str):
        options["size"] = parse_size(options["size"])
    return RenderSettings(**options)


def parse_size(text: str) -> tuple[int, int]:
    """'800x600' -> (800, 600)."""
    parts = text.lower().replace("×", "x").split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ValueError(f"expected WIDTHxHEIGHT such as 800x600, got {text!r}")
    return int(parts[0]), int(parts[1])


def _check_grid(grid) -> tuple[int, int]:
    nx, ny = (int(grid[0]), int(grid[1]))
    if nx < 2 or ny < 2:
        raise ValueError(f"a grid needs at least 2 samples each way, got {nx}x{ny}")
    if nx * ny > MAX_GRID_POINTS:
        raise ValueError(f"a {nx}x{ny} grid has {nx * ny} samples, over the limit of {MAX_GRID_POINTS}")
    return nx, ny


def _check_range(name, rng) -> tuple[float, float]:
    a, b = float(rng[0]), float(rng[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"the {name} range must be finite, got {a}:{b}")
    if a == b:
        raise ValueError(f"the {name} range is empty ({a}:{b})")
    return a, b


def _warm() -> dict:
    """Load (or compile) the kernels before any stage uses them; its timing if it happened."""
    from .kernels import warm
    compiled, seconds = warm.ensure_compiled()
    return {} if seconds is None else {("compile" if compiled else "jit-load"): seconds}


def _timed_render(mesh: Mesh, settings: RenderSettings, stage: str, seconds: float, jit: dict) -> Frame:
    frame = render(mesh, settings)
    frame.timings = {**jit, stage: seconds, **frame.timings}
    return frame


def plot(expr: str, x=(-5.0, 5.0), y=(-5.0, 5.0), grid=(150, 150), **options) -> Frame:
    """Render the graph of z = expr(x, y) over x = (a, b), y = (c, d) on grid = (nx, ny) samples."""
    from .sources.function import graph
    settings = settings_from(**options)
    jit = _warm()
    t = time.perf_counter()
    mesh = graph(expr, _check_range("x", x), _check_range("y", y), _check_grid(grid))
    return _timed_render(mesh, settings, "mesh", time.perf_counter() - t, jit)


def param(x: str, y: str, z: str, u=(0.0, 1.0), v=(0.0, 1.0), grid=(150, 150), **options) -> Frame:
    """Render the parametric surface (u, v) -> (x, y, z) over u = (a, b), v = (c, d)."""
    from .sources.function import parametric
    settings = settings_from(**options)
    jit = _warm()
    t = time.perf_counter()
    mesh = parametric(x, y, z, _check_range("u", u), _check_range("v", v), _check_grid(grid))
    return _timed_render(mesh, settings, "mesh", time.perf_counter() - t, jit)


def load(path, up: str = "auto") -> Mesh:
    """Load a mesh file (OBJ, STL, PLY, OFF, glTF/GLB, .tri) into a world-space, Z-up Mesh."""
    from .sources.meshfile import load_mesh
    return load_mesh(path, up=up)


def render_file(path, up: str = "auto", **options) -> Frame:
    """Render a mesh file (any format :func:`load` reads)."""
    settings = settings_from(**options)
    jit = _warm()
    t = time.perf_counter()
    mesh = load(path, up)
    return _timed_render(mesh, settings, "load", time.perf_counter() - t, jit)


def render_mesh(mesh: Mesh, **options) -> Frame:
    """Render a :class:`~surfcli.mesh.Mesh` (or anything with vertices and faces)."""
    if not isinstance(mesh, Mesh):
        mesh = Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    return render(mesh, settings_from(**options))


def save(frame: Frame, image=None, depth=None, mesh=None, camera=None) -> dict:
    """Write a frame's outputs atomically; returns {"write": seconds}.

    image: png/jpg/bmp/tiff path; depth: .npy of eye depth; mesh: .ply/.obj/.stl/.tri
    of the triangles as rasterized (with the outer side's Gouraud colours);
    camera: .json of the camera used.
    """
    from . import output
    t = time.perf_counter()
    if image is not None:
        output.write_image(image, frame.color)
    if depth is not None:
        output.write_depth(depth, frame.depth)
    if mesh is not None:
        write_mesh(mesh, frame)
    if camera is not None:
        output.write_json(camera, frame.camera.to_dict())
    return {"write": time.perf_counter() - t}


def write_mesh(path, frame: Frame) -> None:
    """The frame's triangles in world space, unused vertices dropped, colours if Gouraud."""
    from . import output
    from .colors import to_uint8
    m = frame.mesh
    used = np.unique(m.faces)
    remap = np.full(m.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    faces = remap[m.faces].astype(np.int32)
    colors = None if frame.vertex_colors is None else to_uint8(frame.vertex_colors[used])
    output.write_mesh(path, m.vertices[used], faces, colors)


def read_camera(path, max_pixels: int | None = None) -> Camera:
    """A camera from a JSON file written by :func:`save` or ``--camera-out``."""
    from .camera import CameraError
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise CameraError(f"{p}: not a text file") from None
    except OSError as exc:
        raise CameraError(f"{p}: {exc.strerror or exc}") from None
    try:
        return Camera.from_json(text, max_pixels)
    except CameraError as exc:
        raise CameraError(f"{p}: {exc}") from None


__all__ = ["Camera", "Frame", "Mesh", "MeshError", "RenderSettings", "load", "param", "plot",
           "read_camera", "render_file", "render_mesh", "save", "settings_from"]
