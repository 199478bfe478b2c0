"""The command line: click options -> RenderSettings -> one library call -> files.

Commands: ``plot`` (z = f(x, y)), ``param`` ((u, v) -> (x, y, z)),
``render`` (a mesh file) and ``batch`` (many mesh files; the work is in
:mod:`surfcli.batch`).  Option values are parsed and validated here, so bad
input ends as a one-line usage error (exit status 2); failures while loading,
rendering or writing end as a one-line error with exit status 1.  ``--debug``
shows the traceback of an unexpected error instead.
"""

from __future__ import annotations

import math
import os
import re
import sys
import textwrap
import time
import warnings
from pathlib import Path

import click
from click.core import ParameterSource

from . import __version__
from .workers import MAX_THREADS

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}

#: The functions of the expression language (surfcli.sources.expression.FUNCTION_NAMES, in the
#: order --help lists them; not imported, so that --help stays light)
EXPRESSION_FUNCTIONS = ("sin cos tan asin acos atan atan2 sinh cosh tanh asinh acosh atanh exp log log10 "
                        "log2 sqrt cbrt abs sign sgn floor ceil int hypot min max pow mod where erf erfc "
                        "gamma lgamma besj0 besj1 besy0 besy1").split()


# ---------------------------------------------------------------------------
# parameter types

class SizeType(click.ParamType):
    name = "WxH"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        from .api import parse_size
        try:
            w, h = parse_size(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)
        if w < 1 or h < 1:
            self.fail(f"width and height must be at least 1, got {value!r}", param, ctx)
        return w, h


class GridType(click.ParamType):
    name = "NxM"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        from .api import MAX_GRID_POINTS, parse_size
        try:
            n, m = parse_size(value)
        except ValueError:
            self.fail(f"expected sample counts NxM such as 150x150, got {value!r}", param, ctx)
        if n < 2 or m < 2:
            self.fail(f"a grid needs at least 2 samples each way, got {value!r}", param, ctx)
        if n * m > MAX_GRID_POINTS:
            from .api import estimate_grid_bytes, format_bytes
            from .render import RenderSettings, make_plan
            need = max(estimate_grid_bytes("graph", (n, m)),
                       make_plan(RenderSettings(size=(1, 1), aa=1), n * m, 2 * (n - 1) * (m - 1), 3).bytes())
            self.fail(f"a {n}x{m} grid has {n * m} samples (about {format_bytes(need)} of buffers), over "
                      f"the limit of {MAX_GRID_POINTS} samples", param, ctx)
        return n, m


class LinesType(click.ParamType):
    name = "MxN"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        from .api import parse_size
        try:
            return parse_size(value)
        except ValueError:
            self.fail(f"expected line counts MxN such as 10x10, got {value!r}", param, ctx)


class FloatType(click.ParamType):
    """A finite float, optionally inside (low, high) (open bounds; closed: [low, high])."""
    name = "FLOAT"

    def __init__(self, low=None, high=None, closed: bool = False):
        self.low, self.high, self.closed = low, high, closed

    def convert(self, value, param, ctx):
        if isinstance(value, float) and math.isfinite(value):
            x = value
        else:
            try:
                x = float(value)
            except (TypeError, ValueError, OverflowError):
                self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        if self.closed:
            if not self.low <= x <= self.high:
                self.fail(f"{value!r} must be between {self.low:g} and {self.high:g}", param, ctx)
            return x
        if self.low is not None and not x > self.low:
            bound = f"between {self.low:g} and {self.high:g}" if self.high is not None else f"above {self.low:g}"
            self.fail(f"{value!r} must be {bound}", param, ctx)
        if self.high is not None and not x < self.high:
            self.fail(f"{value!r} must be between {self.low:g} and {self.high:g}", param, ctx)
        return x


class RangeType(click.ParamType):
    name = "A:B"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        from .sources.expression import ExpressionError, parse_range
        try:
            a, b = parse_range(value)
        except ExpressionError as exc:
            self.fail(_expr_message(exc), param, ctx)
        if not (math.isfinite(a) and math.isfinite(b)):
            self.fail(f"the range {value!r} is not finite ({a}:{b})", param, ctx)
        if a == b:
            self.fail(f"the range {value!r} is empty", param, ctx)
        if not math.isfinite(b - a):
            self.fail(f"the range {value!r} is too wide (its length overflows double precision)", param, ctx)
        return a, b


class ExprType(click.ParamType):
    name = "EXPR"

    def __init__(self, variables):
        self.variables = variables

    def convert(self, value, param, ctx):
        from .sources.expression import Expression, ExpressionError, compile_expression
        if isinstance(value, Expression):
            return value
        try:
            return compile_expression(value, self.variables)
        except ExpressionError as exc:
            self.fail(_expr_message(exc), param, ctx)


class ColorType(click.ParamType):
    name = "COLOR"

    def __init__(self, allow_none: bool = False):
        self.allow_none = allow_none            # "none" (or "transparent"): a transparent colour

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        if self.allow_none and isinstance(value, str) and value.strip().lower() in ("none", "transparent"):
            return (0.0, 0.0, 0.0, 0.0)
        from .colors import coerce_rgba
        try:
            return coerce_rgba(value)
        except ValueError as exc:
            self.fail(str(exc).removeprefix("colour: "), param, ctx)


class LightType(click.ParamType):
    name = "SPEC"

    def convert(self, value, param, ctx):
        from .shading import Light, parse_light
        if isinstance(value, Light):
            return value
        try:
            return parse_light(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class AspectType(click.ParamType):
    name = "box|equal|X,Y,Z"

    def convert(self, value, param, ctx):
        if not isinstance(value, str):
            return value
        from .axes import parse_aspect
        try:
            return parse_aspect(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class TextType(click.ParamType):
    """Text drawn in the picture (at most surfcli.text.MAX_TEXT characters)."""
    name = "TEXT"

    def convert(self, value, param, ctx):
        from .text import clean
        try:
            clean(value, param.opts[-1] if param is not None else "text")
        except ValueError as exc:
            self.fail(str(exc), param, ctx)
        return value


class ContoursType(click.ParamType):
    name = "N|L1,L2,..."

    def convert(self, value, param, ctx):
        if not isinstance(value, str):
            return value
        from .contours import parse_contours
        try:
            return parse_contours(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class BytesType(click.ParamType):
    name = "SIZE"

    def convert(self, value, param, ctx):
        from .render import parse_bytes
        try:
            return parse_bytes(str(value))
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


def _expr_message(exc) -> str:
    caret = exc.caret()
    return f"{exc}\n{caret}" if caret else str(exc)


# ---------------------------------------------------------------------------
# commands that accept expressions beginning with '-'

_LONG_OPTION = re.compile(r"--[A-Za-z][A-Za-z0-9_-]*(=|$)")     # what can only be an option


class ExprCommand(click.Command):
    """A command whose positional arguments may start with '-' (``plot "-x^2-y^2"``).

    Before click parses, every token that is neither a known option nor the
    value of one is moved behind a ``--``, so it can only be an argument.
    """

    def parse_args(self, ctx, args):
        takes_value = {}
        for p in self.get_params(ctx):
            if isinstance(p, click.Option):
                for name in p.opts + p.secondary_opts:
                    takes_value[name] = 0 if (p.is_flag or p.count) else p.nargs
        options, positional = [], []
        i = 0
        while i < len(args):
            tok = args[i]
            if tok == "--":
                positional.extend(args[i + 1:])
                break
            name = tok.split("=", 1)[0] if tok.startswith("--") else tok
            if name in takes_value:
                n = 0 if "=" in tok and tok.startswith("--") else takes_value[name]
                options.extend(args[i:i + 1 + n])
                i += 1 + n
                continue
            if (tok.startswith("-") and not tok.startswith("--") and len(tok) > 2
                    and takes_value.get(tok[:2], 0) > 0):
                options.append(tok)          # a short option with its value attached: -oout.png
                i += 1
                continue
            if _LONG_OPTION.match(tok):
                options.append(tok)          # unknown long option: let click report it
                i += 1
                continue
            positional.append(tok)
            i += 1
        return super().parse_args(ctx, options + (["--"] + positional if positional else []))


# ---------------------------------------------------------------------------
# shared options

#: What the shared options mean for each command's source (its --help speaks of that source only).
_VALUE_VARIABLES = {"plot": ("x", "y", "z"), "param": ("u", "v", "x", "y", "z"), "render": ("x", "y", "z")}

_HELP = {
    "plot": {
        "color": "Colour of the graph's outer side, the one facing +z",
        "color_default": "#5c9cd6",
        "back_color": "Colour of the underside (the inner side, facing -z).",
        "style": "Filled and shaded; the triangles' edges; the parameter lines x = x_k and y = y_j; or the "
                 "surface with the lines on it.",
        "lines": "Parameter lines: M lines x = x_k by N lines y = y_j, evenly spaced, independent of --grid.",
        "values": "x, y and z",
        "texture": "Drape an image over the graph: its left edge at the start of --x, its bottom at the start "
                   "of --y.",
    },
    "param": {
        "color": "Colour of the outer side, the side of x_u × x_v",
        "color_default": "#5c9cd6",
        "back_color": "Colour of the inner side (opposite x_u × x_v).",
        "style": "Filled and shaded; the triangles' edges; the parameter lines u = u_k and v = v_j; or the "
                 "surface with the lines on it.",
        "lines": "Parameter lines: M lines u = u_k by N lines v = v_j, evenly spaced, independent of --grid.",
        "values": "u, v, x, y and z",
        "texture": "Drape an image over the surface: u runs left to right and v bottom to top, over their "
                   "ranges.",
    },
    "render": {
        "color": "Colour of the outer side (the file's counter-clockwise side), replacing the file's colours",
        "color_default": "the file's vertex colours, else #5c9cd6",
        "back_color": "Colour of the inner side (the file's clockwise side).",
        "style": "Filled and shaded; the triangles' edges; lines (a mesh file has no parameters: its "
                 "edges, as wireframe); or the surface with its edges on it.",
        "lines": "Not used by mesh files, which have no parameter lines (lines and wireframe draw the "
                 "edges).",
        "values": "the world-space x, y and z (after --up)",
        "texture": "An image replacing the file's textures (the mesh needs texture coordinates), or none "
                   "to switch them off.  [default: the file's: OBJ map_Kd, glTF baseColorTexture]",
    },
}


def _frame_count(ctx, param, value):
    if value is None:
        return None
    from .animation import MAX_FRAMES
    if not 1 <= value <= MAX_FRAMES:
        raise click.BadParameter(f"the frame count must be from 1 to {MAX_FRAMES}, got {value}", ctx=ctx,
                                 param=param)
    return value


def _fps(ctx, param, value):
    from .animation import MAX_FPS
    if value is not None and value > MAX_FPS:
        raise click.BadParameter(f"{value:g} frames a second is over the limit of {MAX_FPS:g}", ctx=ctx, param=param)
    return value


def render_options(kind: str, default_output: str, exclude=()):
    """The options every command shares, with help for command kind ("plot", "param", "render");
    default_output describes -o's default; exclude names options (by parameter name) left out."""
    def decorate(fn):
        return _render_options(fn, kind, default_output, frozenset(exclude))
    return decorate


def _render_options(fn, kind, default_output, exclude=frozenset()):
    text = _HELP[kind]
    opts = [
        click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
                     help=f"Image file to write (.png .jpg .bmp .tif .webp).  [default: {default_output}]"),
        click.option("--size", type=SizeType(), default="800x600", show_default=True,
                     help="Image size in pixels."),
        click.option("--turntable", type=int, default=None, metavar="N", callback=_frame_count,
                     help="Render N frames orbiting 360 degrees in azimuth from --azimuth, at --elevation "
                          "(frame i at azimuth + 360 i / N), all framed alike, into an animation: -o's "
                          "extension picks .gif (looping), .webp, .apng, .mp4 or .webm (mp4/webm need "
                          "surfcli[video]), or a template such as frames/{index:04d}.png writes one image "
                          "per frame.  1..10000.  [default: -o's name with .gif]"),
        click.option("--fps", type=FloatType(0), default=24.0, show_default=True, callback=_fps,
                     help="Frame rate of a --turntable animation."),
        click.option("--shade", type=click.Choice(["gouraud", "flat", "phong", "none"]), default="gouraud",
                     show_default=True,
                     help="gouraud (the light computed per vertex, colours interpolated), flat (per triangle), "
                          "phong (per pixel, from interpolated normals: sharp highlights) or none (unlit)."),
        click.option("--specular", type=FloatType(), default=None, metavar="KS",
                     help="Blinn-Phong highlight strength, 0..1, in the light's colour.  "
                          "[default: 0.3 with --shade phong, else 0]"),
        click.option("--shininess", type=FloatType(), default=40.0, show_default=True, metavar="P",
                     help="Blinn-Phong exponent, 1..1000: larger is a smaller, sharper highlight."),
        click.option("--colormap", type=str, default=None, metavar="NAME",
                     help="Colour the surface by a value (--color-by) through a colour map: viridis, plasma, "
                          "inferno, magma, cividis, turbo, coolwarm, gray, gnuplot (pm3d's default), jet, hot, "
                          "... (NAME_r reversed), lit as --shade says."),
        click.option("--color-by", "color_by", type=ExprType(_VALUE_VARIABLES[kind]), default=None, metavar="EXPR",
                     help=f"The value the colour map shows, an expression of {text['values']}.  [default: z; "
                          "giving it without --colormap uses viridis]"),
        click.option("--clim", type=RangeType(), default=None, metavar="A:B",
                     help="The value range of the colour map; values outside take the end colours.  "
                          "[default: the range over the drawn vertices]"),
        click.option("--nan-color", type=ColorType(), default=None,
                     help="Colour of faces whose --color-by value is undefined (NaN, inf).  [default: #cccccc]"),
        click.option("--texture", type=str, default=None, metavar="IMAGE|none",
                     help=text["texture"]),
        click.option("--texture-filter", type=click.Choice(["nearest", "bilinear", "trilinear"]),
                     default="trilinear", show_default=True,
                     help="Texture sampling, as OpenGL's GL_NEAREST, GL_LINEAR and GL_LINEAR_MIPMAP_LINEAR "
                          "(mipmaps from a 2x2 box filter, the level chosen per pixel)."),
        click.option("--texture-wrap", type=click.Choice(["repeat", "clamp"]), default="repeat",
                     show_default=True, help="Texture coordinates outside 0..1: repeat the image, or clamp to "
                                             "its edge."),
        click.option("--aa", type=click.IntRange(min=1), default=3, show_default=True,
                     help="N x N supersampling; 1 = one sample at each pixel centre."),
        click.option("--azimuth", type=FloatType(), default=-60.0, show_default=True,
                     help="Camera angle around the vertical axis, degrees (as matplotlib's view_init)."),
        click.option("--elevation", type=FloatType(), default=30.0, show_default=True,
                     help="Camera angle above the horizontal plane, degrees."),
        click.option("--fov", type=FloatType(0, 180), default=30.0,
                     show_default=True, help="Vertical field of view, degrees, between 0 and 180 (perspective)."),
        click.option("--ortho", is_flag=True, help="Orthographic instead of perspective projection."),
        click.option("--zoom", type=FloatType(0), default=1.0, show_default=True,
                     help="Enlarge (>1) or shrink (0 < zoom < 1) the framed picture."),
        click.option("--camera", "camera_in", type=click.Path(exists=True, dir_okay=False), default=None,
                     help="Read the camera (and image size) from a JSON file; --size may draw the same "
                          "view larger or smaller, keeping its aspect ratio."),
        click.option("--camera-out", type=click.Path(dir_okay=False), default=None,
                     help="Write the camera used to a JSON file."),
        click.option("--light", "lights", type=LightType(), multiple=True,
                     help="A light (repeatable): 'ambient 0.2', 'directional dir=-1,1,2 intensity=0.7', "
                          "'point pos=3,3,5 space=world', 'parallel-point dir=0,0,1 at=0,0,4'.  "
                          "Directions point toward the light; space=camera (default) or world.  The lights "
                          "given replace the default three, but an ambient light of --ambient is kept unless "
                          "one of them is ambient."),
        click.option("--ambient", type=FloatType(), default=None, metavar="I",
                     help="Ambient intensity, lighting every side alike (0: none).  [default: 0.25, with the "
                          "default lights or with --light lights that include no ambient one]"),
        click.option("--color", type=ColorType(), default=None, multiple=kind == "plot",
                     help=f"{text['color']}: a CSS name (steelblue), #rrggbb, #rrggbbaa or R,G,B in 0..1"
                          + ("; repeat it to colour several surfaces, in order" if kind == "plot" else "")
                          + f".  [default: {text['color_default']}"
                          + ("; several surfaces: matplotlib's tab10 palette" if kind == "plot" else "") + "]"),
        click.option("--back-color", type=ColorType(), default=None,
                     help=f"{text['back_color']}  [default: the same as --color]"),
        click.option("--background", type=ColorType(allow_none=True), default="white", show_default=True,
                     help="Background colour, or none: a transparent background, written as RGBA (png, tif, "
                          "webp) whose alpha is each pixel's coverage."),
        click.option("--opacity", type=FloatType(0, 1, closed=True), default=None, metavar="A",
                     help="Opacity of the surface, 0..1, both sides: exact transparency, every layer blended in "
                          "depth order per sample (e.g. --opacity 0.5).  [default: the alpha of --color "
                          "(#rrggbbaa), else the file's (PLY alpha, MTL d, glTF BLEND/MASK), else 1]"),
        click.option("--back-opacity", type=FloatType(0, 1, closed=True), default=None, metavar="A",
                     help="Opacity of the inner side.  [default: the same as --opacity]"),
        click.option("--cull", type=click.Choice(["none", "back", "front"]), default="none",
                     show_default=True, help="Drop back- or front-facing triangles."),
        click.option("--shadows", is_flag=True,
                     help="Directional, point and parallel-point lights cast shadows (shadow maps; ambient "
                          "light casts none): where another part of the scene lies between a point and a "
                          "light, that light's diffuse and specular terms are dropped."),
        click.option("--shadow-softness", type=FloatType(), default=0.0, show_default=True, metavar="DEG",
                     help="With --shadows: the lights' angular radius in degrees, 0..45 (0 = hard shadows). "
                          "A penumbra then widens with the distance from the shadow's caster, "
                          "(distance) x tan(DEG) each way, as an area light of that size would cast."),
        click.option("--floor", is_flag=True,
                     help="A ground plane under the object, at the bottom of its bounding box along z (after "
                          "--up), 5 bounding radii wide; the camera still frames the object."),
        click.option("--floor-color", type=ColorType(), default=None,
                     help="The floor's colour.  [default: #d9d9d9]"),
        click.option("--hidden", type=click.Choice(["zbuffer", "painter", "none"]), default="zbuffer",
                     show_default=True,
                     help="Hidden surfaces: the depth buffer; the painter's algorithm (back to front, no depth "
                          "buffer); or none (input order, no hiding)."),
        click.option("--style", type=click.Choice(["surface", "wireframe", "lines", "surface+lines",
                                                   "surface+wireframe"]), default="surface", show_default=True,
                     help=text["style"]),
        click.option("--lines", type=LinesType(), default="10x10", show_default=True, help=text["lines"]),
        click.option("--line-color", type=ColorType(), default="black", show_default=True, help="Line colour."),
        click.option("--line-width", type=FloatType(0), default=1.0, show_default=True,
                     help="Line width in pixels."),
        click.option("--hide-lines/--no-hide-lines", default=True, show_default=True,
                     help="wireframe and lines: fill the polygons (with --fill) through the depth buffer, so "
                          "lines behind the surface are hidden."),
        click.option("--fill", type=ColorType(), default=None,
                     help="The hiding fill's colour.  [default: the background]"),
        click.option("--depth-cue", type=FloatType(), default=0.0, show_default=True,
                     help="0..1: lines fade toward the background with depth; 0 = off."),
        click.option("--axes", type=click.Choice(["box", "panes", "none"]),
                     default="box" if kind == "plot" else "none", show_default=True,
                     help="Axes: the data's bounding box with ticks and numbers on three edges (the x and y "
                          "axes along the floor edges nearer the viewer, z up a side edge, as matplotlib "
                          "chooses them); panes: matplotlib's look, grey back panes with grid lines; none."),
        click.option("--aspect", type=AspectType(), default="box" if kind == "plot" else "equal",
                     show_default=True,
                     help="Proportions of the drawn box: box (4:4:3, as matplotlib), equal (the data's true "
                          "proportions) or X,Y,Z.  The labels show the data's values."),
        click.option("--xlabel", type=TextType(), default="x", show_default=True, help="The x axis' label."),
        click.option("--ylabel", type=TextType(), default="y", show_default=True, help="The y axis' label."),
        click.option("--zlabel", type=TextType(), default="z", show_default=True, help="The z axis' label."),
        click.option("--title", type=TextType(), default=None, help="A title above the plot."),
        click.option("--font-size", type=FloatType(0), default=None, metavar="PX",
                     help="Size of the tick labels in pixels (labels the same, the title 1.2x).  "
                          "[default: 2.4% of the image height, 14 at 800x600]"),
        click.option("--text-color", type=ColorType(), default=None,
                     help="Colour of the text, the box and the tick marks.  [default: black]"),
        click.option("--colorbar/--no-colorbar", default=None,
                     help="A colour bar of --colormap at the right, with ticks over the value range.  "
                          "[default: on with a colour map and axes]"),
        click.option("--clabel", type=TextType(), default=None, help="The colour bar's label."),
        click.option("--zrange", type=RangeType(), default=None, metavar="A:B",
                     help="Cut the surface at z = A and z = B (triangles are cut exactly at the planes).  "
                          + ("[default: everything, except a few values far outside the rest (a pole), which "
                             "are left out, with a warning]" if kind == "plot" else "[default: everything]")),
        click.option("--contours", type=ContoursType(), default=None, metavar="N|L1,L2,...",
                     help="Contour lines of the --color-by value (default z) on the surface: about N levels at "
                          "nice values, or the levels given (a number with a comma or a point, such as 2.5 or "
                          "10, is one level)."),
        click.option("--contour-base", is_flag=True,
                     help="Also draw the contour lines projected onto the box's floor (gnuplot's "
                          "'set contour base')."),
        click.option("--contour-color", type=ColorType(), default=None,
                     help="Colour of the contour lines.  [default: #1a1a1a]"),
        click.option("--contour-labels", is_flag=True,
                     help="Write each level's value on its contour line, where there is room."),
        click.option("--axes-out", type=click.Path(dir_okay=False), default=None,
                     help="Write what the axes drew to a JSON file: each tick's axis, value, label, world "
                          "position and pixel, and the label boxes; the title's and the colour bar's."),
        click.option("--png-level", type=click.IntRange(0, 9), default=None, metavar="0..9",
                     help="PNG compression: zlib level 0 (none) to 9 (smallest files, several times slower).  "
                          "[default: 1, the fastest]"),
        click.option("--depth-out", type=click.Path(dir_okay=False), default=None,
                     help="Write eye-space depth (float32 .npy, +inf where empty)."),
        click.option("--mesh-out", type=click.Path(dir_okay=False), default=None,
                     help="Write the rasterized triangles in world space (.ply .obj .stl .tri), with the "
                          "lit Gouraud colours; reading the file back draws the same picture."),
        click.option("--timings", is_flag=True, help="Print 'stage: seconds' lines on stderr."),
        click.option("--stats", is_flag=True,
                     help="Print 'name: count' lines on stderr: triangles, culled, clipped, exact_clipped "
                          "(clipped in exact arithmetic: crossing the view from very far), drawn, fragments, "
                          "vertices; with transparency also listed_fragments, max_tile_fragments, "
                          "max_list_fragments and layered_tiles."),
        click.option("--threads", type=click.IntRange(1, MAX_THREADS), default=None,
                     help="Threads to use.  [default: every core, or $SURFCLI_THREADS]"),
        click.option("--max-memory", type=BytesType(), default=None,
                     help="Memory budget for buffers, e.g. 8G.  [default: 4G, or $SURFCLI_MAX_MEMORY]"),
        click.option("--debug", is_flag=True, help="Show the Python traceback of an unexpected error."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    if exclude:
        fn.__click_params__ = [p for p in fn.__click_params__ if p.name not in exclude]
    return fn


class SurfcliError(click.ClickException):
    """A failure while loading, rendering or writing: exit status 1."""
    exit_code = 1


def _known_errors():
    from .axes import LayoutError
    from .camera import CameraError
    from .mesh import MeshError
    from .output import OutputError
    from .render import BudgetError
    from .sources.expression import ExpressionError
    return (CameraError, MeshError, OutputError, BudgetError, ExpressionError, LayoutError, MemoryError)


def _same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one existing file (also through links)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _environment(opts: dict) -> None:
    """$SURFCLI_MAX_MEMORY and $SURFCLI_THREADS, validated like the options they stand for."""
    from .render import parse_bytes
    if opts.get("max_memory") is None:
        env = os.environ.get("SURFCLI_MAX_MEMORY", "").strip()
        if env:
            try:
                opts["max_memory"] = parse_bytes(env)
            except ValueError as exc:
                raise click.UsageError(f"invalid SURFCLI_MAX_MEMORY: {exc}") from None
    if opts.get("threads") is None:
        env = os.environ.get("SURFCLI_THREADS", "").strip()
        if env:
            try:
                n = int(env)
            except ValueError:
                raise click.UsageError(f"invalid SURFCLI_THREADS: {env!r} is not a whole number") from None
            if not 1 <= n <= MAX_THREADS:
                raise click.UsageError(f"invalid SURFCLI_THREADS: {n} is not in the range 1..{MAX_THREADS}")
            opts["threads"] = n


def _given(ctx, opts: dict) -> set:
    """The names of the options given on the command line."""
    return {name for name in opts if ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE}


def _camera_clash(opts: dict, given: set) -> None:
    from .api import CAMERA_OPTIONS
    if opts["camera_in"]:
        clash = [f"--{n.replace('_', '-')}" for n in CAMERA_OPTIONS if n in given]
        if clash:
            raise click.UsageError(f"--camera sets the view; it cannot be combined with {', '.join(clash)} "
                                   "(--size may change the image size, keeping the camera's aspect ratio)")


def _settings(opts: dict, given: set) -> dict:
    """The library's render options from the shared command-line options (given: the names given on
    the command line); a combination the options refuse is a usage error, a --camera file is read."""
    from . import api
    settings = dict(size=opts["size"], shade=opts["shade"], aa=opts["aa"], azimuth=opts["azimuth"],
                    elevation=opts["elevation"], fov=opts["fov"], ortho=opts["ortho"], zoom=opts["zoom"],
                    lights=opts["lights"] or None, ambient=opts["ambient"], color=opts["color"], back_color=opts["back_color"],
                    background=opts["background"], cull=opts["cull"], hidden=opts["hidden"],
                    style=opts["style"], lines=opts["lines"], line_color=opts["line_color"], line_width=opts["line_width"],
                    hide_lines=opts["hide_lines"], fill=opts["fill"], depth_cue=opts["depth_cue"],
                    threads=opts["threads"],
                    max_memory=opts["max_memory"], specular=opts["specular"], shininess=opts["shininess"],
                    colormap=opts["colormap"], clim=opts["clim"], nan_color=opts["nan_color"],
                    texture=opts["texture"], texture_filter=opts["texture_filter"],
                    texture_wrap=opts["texture_wrap"], opacity=opts["opacity"], back_opacity=opts["back_opacity"],
                    shadows=opts["shadows"], shadow_softness=opts["shadow_softness"], floor=opts["floor"],
                    floor_color=opts["floor_color"], axes=opts["axes"], aspect=opts["aspect"],
                    xlabel=opts["xlabel"], ylabel=opts["ylabel"], zlabel=opts["zlabel"], title=opts["title"],
                    font_size=opts["font_size"], text_color=opts["text_color"], colorbar=opts["colorbar"],
                    clabel=opts["clabel"], zrange=opts["zrange"], contours=opts["contours"],
                    contour_base=opts["contour_base"], contour_color=opts["contour_color"],
                    contour_labels=opts["contour_labels"])
    if opts["color_by"] is not None and opts["colormap"] is None:
        settings["colormap"] = "viridis"
    if opts["colorbar"] and settings["colormap"] is None:
        raise click.UsageError("--colorbar shows the colour map: give --colormap (or --color-by) too")
    if opts["clim"] is not None and settings["colormap"] is None:
        raise click.UsageError("--clim sets the range of a colour map: give --colormap (or --color-by) too")
    if settings["colormap"] is not None and (opts["color"] or opts["back_color"] is not None):
        raise click.UsageError("--colormap colours the surface by value; it cannot be combined with --color or "
                               "--back-color")
    if opts["camera_in"]:
        from .render import memory_budget, RenderSettings
        budget = memory_budget(RenderSettings(max_memory=opts["max_memory"]))
        settings["camera"] = api.read_camera(opts["camera_in"], max_pixels=None if "size" in given else budget // 16)
        for name in api.CAMERA_OPTIONS + (() if "size" in given else ("size",)):
            settings.pop(name)
    return settings


def _run(ctx, kind: str, default_output: str, make_frame, opts: dict, inputs=(), check=None, turntable=None):
    """Validate every option and path, render with make_frame(settings), write the outputs.

    turntable(settings, **animation) renders and writes a --turntable animation (surfcli.api.turntable
    with the command's source).

    check(settings), if given, validates the source's request (ranges, grid,
    budget) before anything is allocated; its ValueError is a usage error.
    """
    from . import api
    from .output import check_output_path
    from .render import BudgetError

    _environment(opts)
    given = _given(ctx, opts)
    spin = opts.get("turntable")
    if spin is not None:
        if opts["png_level"] is not None:
            raise click.UsageError("--png-level sets one PNG image's compression; a --turntable's PNG frames "
                                   "are written at the default level, 1")
        for name in ("camera_in", "camera_out", "depth_out", "mesh_out", "axes_out"):
            if opts[name]:
                option = "--camera" if name == "camera_in" else f"--{name.replace('_', '-')}"
                raise click.UsageError(f"{option} cannot be combined with --turntable (it writes one picture's "
                                       "data; a turntable moves the camera)")
        if turntable is None:
            raise click.UsageError("--turntable is not available for this command")
        default_output = Path(default_output).with_suffix(".gif").name
    elif "fps" in given:
        raise click.UsageError("--fps sets the frame rate of a --turntable animation: give --turntable too")
    _camera_clash(opts, given)
    outputs = {
        "image": (default_output if opts["output"] is None else opts["output"], "image", "--output"),
        "depth": (opts["depth_out"], "depth", "--depth-out"),
        "mesh": (opts["mesh_out"], "mesh", "--mesh-out"),
        "camera": (opts["camera_out"], "json", "--camera-out"),
        "axes": (opts["axes_out"], "json", "--axes-out"),
    }
    inputs = [Path(p) for p in inputs] + ([Path(opts["camera_in"])] if opts["camera_in"] else [])
    paths = {}
    for key, (path, kind_name, option) in outputs.items():
        if path is None:
            continue
        try:
            if key == "image" and spin is not None:
                from .animation import check_path
                p = check_path(path, spin)
            else:
                p = check_output_path(path, kind_name)
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint=option) from None
        for src in inputs:
            if _same_file(p, src) or p.resolve() == src.resolve():
                raise click.BadParameter(f"{path}: would overwrite the input file {src}", param_hint=option)
        paths[key] = p
    if opts["background"][3] < 1.0 and "image" in paths and spin is not None:
        from .animation import alpha_ok
        if not alpha_ok(paths["image"]):
            raise click.BadParameter(f"{paths['image']}: this format has no alpha channel for a transparent "
                                     "--background; write .webp, .apng or a .png/.tif/.webp frame template",
                                     param_hint="--output")
    elif opts["background"][3] < 1.0 and "image" in paths:
        from .output import ALPHA_FORMATS
        ext = paths["image"].suffix.lower()
        if ext not in ALPHA_FORMATS:
            raise click.BadParameter(f"{paths['image']}: {ext} images have no alpha channel for a transparent "
                                     f"--background; write {', '.join(ALPHA_FORMATS)}", param_hint="--output")
    seen: dict[Path, str] = {}
    for key, p in paths.items():
        twin = next((k for q, k in seen.items() if q == p.resolve() or _same_file(p, q)), None)
        if twin:
            raise click.UsageError(f"{outputs[twin][2]} and {outputs[key][2]} name the same file {p}")
        seen[p.resolve()] = key
    t0 = time.perf_counter()
    settings = _settings(opts, given)
    try:
        rs = api.settings_from(**settings)
        if check is not None:
            check(rs)
        else:
            api.preflight(rs)
    except BudgetError as exc:
        if opts["camera_in"] and "size" not in given:     # the size comes from the camera file: not a usage error
            raise SurfcliError(f"{opts['camera_in']}: {exc}") from None
        raise click.UsageError(f"{_size_options(ctx)}: {exc}") from None
    except _known_errors():
        raise
    except ValueError as exc:       # an option value the library refuses
        raise click.UsageError(str(exc)) from None
    if spin is not None:
        from .animation import held_bytes
        from .render import memory_budget
        w, h = rs.image_size()
        need, budget = held_bytes(paths["image"], spin, w, h, 4 if rs.background[3:] and rs.background[3] < 1 else 3), \
            memory_budget(rs)
        if need > budget:
            raise click.UsageError(f"{paths['image'].suffix} animations hold every frame until the end: {spin} "
                                   f"frames of {w}x{h} need about {api.format_bytes(need)}, over the budget of "
                                   f"{api.format_bytes(budget)}; write a frame template, .mp4 or .webm, or raise "
                                   "--max-memory")
        turntable(settings, frames=spin, output=paths["image"], fps=opts["fps"],
                  progress=sys.stderr.isatty(), keep=False)
        if opts["timings"]:
            click.echo(f"frames: {spin}", err=True)
            click.echo(f"total: {time.perf_counter() - t0:.6f}", err=True)
        return
    frame = make_frame(settings)
    writes = api.save(frame, image=paths.get("image"), depth=paths.get("depth"),
                      mesh=paths.get("mesh"), camera=paths.get("camera"), axes=paths.get("axes"),
                      png_level=opts["png_level"])
    if opts["timings"]:
        timings = {**frame.timings, **writes, "total": time.perf_counter() - t0}
        for name, seconds in timings.items():
            click.echo(f"{name}: {seconds:.6f}", err=True)
    if opts["stats"]:
        for name, value in frame.stats.items():
            click.echo(f"{name}: {int(value)}", err=True)


def _size_options(ctx) -> str:
    """The options that set the buffers' size, as given: '--size 100000x100000 --aa 1 --grid 8x8'."""
    parts = []
    for name in ("size", "aa", "grid"):
        if name in ctx.params:
            value = ctx.params[name]
            shown = "x".join(map(str, value)) if isinstance(value, tuple) else str(value)
            parts.append(f"--{name} {shown}")
    return " ".join(parts)


def _surfcli_warning():
    from .notices import SurfcliWarning
    return SurfcliWarning


def _one_line_usage(exc: click.UsageError) -> click.UsageError:
    """The same usage error, shown as one 'Error: ...' line (no usage banner)."""
    new = click.UsageError(exc.format_message(), ctx=None)
    new.exit_code = exc.exit_code
    return new


def _wants_debug(ctx) -> bool:
    return bool(ctx.meta.get("surfcli.debug")) or "--debug" in sys.argv[1:]


class Group(click.Group):
    """Turns known failures into one-line errors (exit 1), unexpected ones too unless --debug.

    Usage errors (exit 2) are shown as one line without the usage banner, and
    Python warnings are silenced (numpy's overflow warnings are expected on
    hostile input) unless --debug is given.
    """

    def make_context(self, info_name, args, parent=None, **extra):
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except click.UsageError as exc:
            raise _one_line_usage(exc) from None

    def invoke(self, ctx):
        args = [*getattr(ctx, "_protected_args", []), *ctx.args]
        debug = "--debug" in args
        try:
            with warnings.catch_warnings(record=not debug) as caught:
                if not debug:
                    warnings.simplefilter("ignore")
                    warnings.simplefilter("always", _surfcli_warning())
                try:
                    return super().invoke(ctx)
                finally:
                    for message in dict.fromkeys(str(w.message) for w in caught or ()):
                        click.echo(f"warning: {message}", err=True)
        except click.UsageError as exc:
            raise _one_line_usage(exc) from None
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise
        except KeyboardInterrupt:
            raise click.Abort() from None
        except _known_errors() as exc:
            if debug or _wants_debug(ctx):
                raise
            raise SurfcliError(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
        except Exception as exc:  # noqa: BLE001 - the last line of defence against tracebacks
            if debug or _wants_debug(ctx):
                raise
            text = " ".join(str(exc).split())[:300]
            raise SurfcliError(f"internal error: {type(exc).__name__}: {text} (run with --debug for details)") from None


@click.group(cls=Group, context_settings=CONTEXT)
@click.version_option(__version__, prog_name="surfcli")
def cli():
    """Render surfaces into image files with a z-buffer rasterizer.

    \b
      surfcli plot "sin(x)*cos(y)" -o surface.png
      surfcli param "(2+cos(v))*cos(u)" "(2+cos(v))*sin(u)" "sin(v)" --u 0:2*pi --v 0:2*pi
      surfcli render bunny.ply --shade flat --azimuth 30
      surfcli batch meshes/ -o renders/ --jobs 4

    Run 'surfcli COMMAND --help' for the options of each command.
    """


def _check_axes(*axes):
    """Each (option, range, samples): neighbouring samples must differ."""
    from .api import _check_axis
    for option, rng, count in axes:
        try:
            _check_axis(option.lstrip("-"), rng, count)
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint=option) from None


def _debug(ctx, opts):
    ctx.meta["surfcli.debug"] = bool(opts.get("debug"))


PLOT_EPILOG = """\b
Examples:
  surfcli plot "sin(x)*cos(y)" --shade gouraud -o surface.png
  surfcli plot "-x^2-y^2" --x -2:2 --y -2:2 --grid 80x80
  surfcli plot "exp(-(x^2+y^2)/4)*cos(2*x)" --azimuth 30 --elevation 45 --size 1280x960
  surfcli plot "besj0(hypot(x,y))" --x -10:10 --y -10:10 --style surface+lines
  surfcli plot "sin(x)*cos(y)" --colormap viridis --shade phong        (colour by z, per-pixel light)
  surfcli plot "x*y" --colormap coolwarm --color-by "x" --clim -5:5
  surfcli plot "sin(x)*cos(y)" --texture photo.jpg
  surfcli plot "x^2+y^2 < 1 ? 1/0 : log(x^2+y^2)" --x -3:3 --y -3:3   (1/0 leaves a hole)
  surfcli plot "x*exp(-x^2-y^2)" --x -2:2 --y -2:2 --colormap viridis --contours 10 --contour-labels
  surfcli plot "sin(x)*cos(y)" --axes panes --zlabel height        (matplotlib's look)
  surfcli plot "x^2-y^2" "2*x*y" --x -2:2 --y -2:2                  (two surfaces and a key)
  surfcli plot "1/(x^2+y^2)" --x -2:2 --y -2:2 --zrange 0:5        (cut at z = 0 and 5)
  surfcli plot "sin(x)*cos(y)" --axes none --aspect equal           (the bare surface, true proportions)

\b
Expressions use x and y, the constants pi and e, + - * / % ^ (or **),
comparisons < <= > >= == !=, and or not (&& || !), c ? a : b, and the functions
"""
PLOT_EPILOG += "\n".join(textwrap.wrap(" ".join(EXPRESSION_FUNCTIONS), 80)) + "."


@cli.command(cls=ExprCommand, context_settings=CONTEXT, epilog=PLOT_EPILOG)
@click.argument("exprs", metavar="EXPR...", nargs=-1, required=True, type=ExprType(("x", "y")))
@click.option("--x", "x_range", type=RangeType(), default="-5:5", show_default=True, help="x range.")
@click.option("--y", "y_range", type=RangeType(), default="-5:5", show_default=True, help="y range.")
@click.option("--grid", type=GridType(), default="150x150", show_default=True,
              help="Samples along x and y.")
@render_options("plot", "plot.png")
@click.pass_context
def plot(ctx, exprs, x_range, y_range, grid, **opts):
    """Render the graph of z = EXPR(x, y), with axes; several EXPRs draw several surfaces in one plot
    (as gnuplot's splot f, g), each in its own colour and named in a key."""
    from . import api
    _debug(ctx, opts)
    colors = list(opts["color"])
    opts["color"] = colors[0] if len(colors) == 1 else None
    many = colors if len(colors) > 1 else None

    def check(settings):
        _check_axes(("--x", x_range, grid[0]), ("--y", y_range, grid[1]))
        for expr in exprs:
            api.check_plot(expr, x_range, y_range, grid, settings)

    _run(ctx, "plot", "plot.png",
         lambda s: api.plot(list(exprs), x=x_range, y=y_range, grid=grid, color_by=opts["color_by"], colors=many,
                            **s), opts, check=check,
         turntable=lambda s, **a: api.turntable("plot", list(exprs), x=x_range, y=y_range, grid=grid,
                                                color_by=opts["color_by"], colors=many, **a, **s))


PARAM_EPILOG = """\b
Examples:
  surfcli param "(2+cos(v))*cos(u)" "(2+cos(v))*sin(u)" "sin(v)" --u 0:2*pi --v 0:2*pi
  surfcli param "cos(u)*cos(v)" "sin(u)*cos(v)" "sin(v)" --u 0:2*pi --v -pi/2:pi/2   (a sphere)
  surfcli param "u*cos(v)" "u*sin(v)" "v/2" --u -1:1 --v 0:4*pi --back-color orange
  surfcli param "(1+v/2*cos(u/2))*cos(u)" "(1+v/2*cos(u/2))*sin(u)" "v/2*sin(u/2)" --u 0:2*pi --v -1:1
                                                                     (a Moebius strip)

The outer side is the side of x_u x x_v; --back-color colours the other side.
Expressions use u and v and the language of 'surfcli plot --help'."""


@cli.command(cls=ExprCommand, context_settings=CONTEXT, epilog=PARAM_EPILOG)
@click.argument("x_expr", metavar="XEXPR", type=ExprType(("u", "v")))
@click.argument("y_expr", metavar="YEXPR", type=ExprType(("u", "v")))
@click.argument("z_expr", metavar="ZEXPR", type=ExprType(("u", "v")))
@click.option("--u", "u_range", type=RangeType(), default="0:1", show_default=True, help="u range.")
@click.option("--v", "v_range", type=RangeType(), default="0:1", show_default=True, help="v range.")
@click.option("--grid", type=GridType(), default="150x150", show_default=True,
              help="Samples along u and v.")
@render_options("param", "param.png")
@click.pass_context
def param(ctx, x_expr, y_expr, z_expr, u_range, v_range, grid, **opts):
    """Render the parametric surface (u, v) -> (XEXPR, YEXPR, ZEXPR)."""
    from . import api
    _debug(ctx, opts)

    def check(settings):
        _check_axes(("--u", u_range, grid[0]), ("--v", v_range, grid[1]))
        api.check_param(x_expr, y_expr, z_expr, u_range, v_range, grid, settings)

    _run(ctx, "param", "param.png",
         lambda s: api.param(x_expr, y_expr, z_expr, u=u_range, v=v_range, grid=grid,
                             color_by=opts["color_by"], **s), opts,
         check=check,
         turntable=lambda s, **a: api.turntable("param", x_expr, y_expr, z_expr, u=u_range, v=v_range, grid=grid,
                                                color_by=opts["color_by"], **a, **s))


CREASE = 60.0           # degrees; surfcli.mesh.DEFAULT_CREASE (not imported: --help stays light)


def _crease(value, param, ctx):
    if value is not None and not 0.0 <= value <= 180.0:
        raise click.BadParameter(f"{value:g} is not an angle from 0 to 180 degrees", ctx=ctx, param=param)
    return value


RENDER_EPILOG = """\b
Examples:
  surfcli render bunny.ply -o bunny.png
  surfcli render Duck.glb --up y --azimuth 30 --elevation 20
  surfcli render fandisk.obj --shade flat --size 1920x1080
  surfcli render part.stl --crease 30
  surfcli render bunny.ply --shade phong --specular 0.6 --shininess 30
  surfcli render fuze.obj --texture-filter nearest          (OBJ + MTL textures are used automatically)
  surfcli render bunny.ply --colormap turbo --color-by "z"

Formats: OBJ, STL, PLY, OFF, glTF/GLB (scenes are flattened) and the seed's .tri list.
--up auto treats glTF/GLB and OBJ as Y-up and the others as Z-up."""


def _mesh_options(fn):
    """--up and --crease, the options of mesh files (render, batch)."""
    fn = click.option("--crease", type=FloatType(), default=None, metavar="DEGREES",
                      callback=lambda ctx, param, value: _crease(value, param, ctx),
                      help="Make normals from the geometry: shade smoothly across edges where the faces' "
                           "normals differ by at most this angle (corners at one position are welded), keep "
                           "sharper edges sharp.  0: faceted; 180: smooth everywhere.  Given, it replaces the "
                           "file's own vertex normals.  [default: the file's normals; for a file without "
                           f"them, {CREASE:g}]")(fn)
    return click.option("--up", type=click.Choice(["auto", "y", "z"]), default="auto", show_default=True,
                        help="The file's up axis.")(fn)


@cli.command(context_settings=CONTEXT, epilog=RENDER_EPILOG)
@click.argument("file", type=click.Path(exists=True, dir_okay=False))
@_mesh_options
@render_options("render", "the mesh file's name with .png, in the current folder")
@click.pass_context
def render(ctx, file, up, crease, **opts):
    """Render a mesh FILE."""
    from . import api
    _debug(ctx, opts)
    default_output = Path(file).with_suffix(".png").name
    if Path(default_output).resolve() == Path(file).resolve():
        default_output = Path(file).stem + "-render.png"
    crease = "auto" if crease is None else crease
    _run(ctx, "render", default_output, lambda s: api.render_file(file, up=up, crease=crease, color_by=opts["color_by"], **s), opts,
         inputs=(file,),
         turntable=lambda s, **a: api.turntable(file, up=up, crease=crease, color_by=opts["color_by"], **a, **s))


BATCH_EPILOG = """\b
Examples:
  surfcli batch meshes/ -o renders/
  surfcli batch "scans/**/*.ply" --recursive -o out/ --jobs 4 --size 640x480
  surfcli batch a.obj b.stl -o out/ --name "{index:04d}-{stem}.jpg" --manifest out/manifest.csv
  surfcli batch meshes/ -o out/ --contact-sheet out/sheet.png --shade flat
  surfcli batch meshes/ -o out/ --scheduler tcp://10.0.0.5:8786

\b
--name fields: {stem} {name} {ext} (no dot) {parent} (the input's folder name) {index} (1-based).
An output whose sidecar .NAME.surfcli.json shows the same input bytes and options is skipped
(--force renders it again).  Exit status 1 if any file failed."""

#: the render options that name one output file: no meaning for many files
BATCH_EXCLUDED = ("output", "camera_out", "axes_out", "depth_out", "mesh_out", "timings", "stats", "png_level")


@cli.command(context_settings=CONTEXT, epilog=BATCH_EPILOG)
@click.argument("inputs", metavar="INPUT...", nargs=-1, required=True)
@click.option("-o", "--output", "outdir", type=click.Path(file_okay=False), required=True, metavar="OUTDIR",
              help="The folder for the images (made if it does not exist).")
@click.option("--name", "name", default=None, metavar="TEMPLATE",
              help="Output file name, in Python format syntax with {stem}, {name}, {ext}, {parent} and "
                   "{index} ({index:04d} works); its extension picks the image format (with --turntable, "
                   "the animation's: .gif .webp .apng .mp4 .webm).  [default: {stem}.png; with --turntable "
                   "{stem}.gif]")
@click.option("--recursive", "-r", is_flag=True, help="Search folders' subfolders too (and ** in patterns).")
@click.option("--jobs", "-j", type=click.IntRange(1, MAX_THREADS), default=None,
              help="Worker processes, each rendering one file at a time.  [default: the number of cores]")
@click.option("--force", is_flag=True, help="Render every file, also those whose output is up to date.")
@click.option("--fail-fast", is_flag=True, help="Stop at the first file that fails.")
@click.option("--manifest", type=click.Path(dir_okay=False), default=None, metavar="FILE.csv|FILE.json",
              help="Write one row per input: input, output, status, error, triangles, seconds.")
@click.option("--contact-sheet", type=click.Path(dir_okay=False), default=None, metavar="FILE.png",
              help="Write a grid of thumbnails with their file names (failures marked in red).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Render on an existing Dask distributed cluster (tcp://HOST:PORT) instead of local "
                   "processes; the inputs' bytes are sent, no shared file system is needed "
                   '(pip install "surfcli[dask]").')
@_mesh_options
@render_options("render", "", exclude=BATCH_EXCLUDED)
@click.pass_context
def batch(ctx, inputs, outdir, name, recursive, jobs, force, fail_fast, manifest, contact_sheet, quiet,
          scheduler, up, crease, **opts):
    """Render many mesh files (files, folders, quoted glob patterns) into OUTDIR, in parallel.

    Every render option applies to every file; each file is framed by the default camera unless
    --camera is given.  --threads is per worker [default: 1]."""
    from . import batch as batch_module
    from .render import BudgetError
    _debug(ctx, opts)
    t0 = time.perf_counter()
    _environment(opts)
    given = _given(ctx, opts)
    _camera_clash(opts, given)
    settings = _settings(opts, given)
    color_by = opts["color_by"].text if opts["color_by"] is not None else None
    if opts["turntable"] is None and "fps" in given:
        raise click.UsageError("--fps sets the frame rate of a --turntable animation: give --turntable too")
    try:
        plan = batch_module.plan(list(inputs), outdir, name=name, jobs=jobs, force=force, fail_fast=fail_fast,
                                 manifest=manifest, contact_sheet=contact_sheet, recursive=recursive, up=up,
                                 crease="auto" if crease is None else crease, color_by=color_by,
                                 turntable=opts["turntable"], fps=opts["fps"], **settings)
    except BudgetError as exc:
        raise click.UsageError(f"{_size_options(ctx)}: {exc}") from None
    except batch_module.BatchError as exc:
        raise click.UsageError(str(exc)) from None
    except _known_errors():
        raise
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    if scheduler is not None:
        from .cluster import ClusterError
        try:
            rows = batch_module.run(plan, bar=not quiet and sys.stderr.isatty(), report=True, scheduler=scheduler)
        except ClusterError as exc:
            raise click.ClickException(str(exc)) from None      # one line, exit status 1
    else:
        rows = batch_module.run(plan, bar=not quiet and sys.stderr.isatty(), report=True)
    click.echo(batch_module.summary(rows, time.perf_counter() - t0), err=True)
    if any(r["status"] == "failed" for r in rows):
        ctx.exit(1)


def main(argv=None):
    """The console-script entry point."""
    cli.main(args=argv, prog_name="surfcli")


if __name__ == "__main__":
    main()
