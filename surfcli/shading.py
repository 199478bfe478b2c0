"""Light sources and the seed's lighting model (section 6 of the seed).

This module owns everything between "a light the user described" and "the
intensity / apparent colour of each side of a surface point":

* :class:`Light` and :func:`parse_light` -- a light as the user wrote it
  (the CLI's repeatable ``--light``), possibly in camera space and with
  automatic values left open;
* :data:`DEFAULT_LIGHTS` / :func:`default_lights` -- the rig used when the
  user gives no ``--light``;
* :class:`WorldLight` and :func:`resolve_lights` -- lights moved into world
  space with every automatic value filled in;
* :func:`light_intensity` and :func:`apparent_color` -- the lighting model.

The lighting model
------------------
Light kinds (seed names in brackets):

* ``ambient`` (diffuse): intensity I0 only, no direction; it lights both
  sides of every point equally.
* ``directional`` (parallel): one unit direction e, constant intensity I0.
* ``point``: a lamp at c; at a surface point x the intensity is
  I0 / |x - c|^2.
* ``parallel-point``: one direction e and a lighting plane with normal e;
  at distance d from that plane the intensity is I0 / d^2.

At a point with unit outward normal n a non-ambient light contributes
I0 * |<e, n>| = I0 * |cos a|, and the sign of <e, n> says which side it
lights: the outer side when <e, n> > 0, the inner side when <e, n> < 0
(nothing when it is 0).  Per side the intensity is an RGB triple::

    I_side = sum(ambient I0 * ambient colour)
             + sum over lights lighting that side of I0_k * |<e_k, n>| * colour_k

(with I0_k already divided by the distance term for point and
parallel-point lights), and the apparent colour of a side whose true colour
is (r0, g0, b0) is (I_r r0, I_g g0, I_b b0), clamped to [0, 1].

Direction convention
--------------------
**e is always the unit vector from the surface point TOWARD the light.**
For directional and parallel-point lights the user gives that direction
(``dir=``: "where the light comes from").  For a point light
e = (c - x) / |c - x|.  The seed writes the point light's direction as
(x - c) / |x - c|; |<e, n>| is the same either way, and with e pointing
toward the light the seed's side rule lights the side that faces the lamp,
which is the geometric meaning.

Parallel-point lights: the lighting plane passes through p0 (``at=``) with
normal e, and d = <p0 - x, e> is the distance from the plane toward the
scene.  Points with d <= 0 (on the light's side of the plane, i.e. behind
the emitter) get no light from it; to keep the intensity finite, d is
clamped to at least 1e-6 * (scene radius).  Point lights clamp |x - c| the
same way.

Spaces
------
Camera space is OpenGL's: the eye at the origin looking down -Z, +Y up, +X
right.  ``view`` is the 4x4 world->eye matrix, eye = view @ [x, y, z, 1].
Camera-space directions become world directions through the inverse of
``view[:3, :3]`` (then re-normalised); camera-space positions through the
inverse of ``view``.  Lights given in camera space therefore move with the
camera; ``space=world`` pins them to the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .colors import parse_color

KINDS = ("ambient", "directional", "point", "parallel-point")
SPACES = ("camera", "world")

# Other spellings accepted for a kind (the seed's names among them).
_KIND_ALIASES = MappingProxyType({
    "ambient": "ambient",
    "diffuse": "ambient",
    "directional": "directional",
    "parallel": "directional",
    "dir": "directional",
    "point": "point",
    "parallel-point": "parallel-point",
    "parallel_point": "parallel-point",
    "parallelpoint": "parallel-point",
})

# Keys valid for each kind, in the order they are listed in error messages.
_KIND_KEYS = MappingProxyType({
    "ambient": ("intensity", "color"),
    "directional": ("intensity", "color", "dir", "space"),
    "point": ("intensity", "color", "pos", "space"),
    "parallel-point": ("intensity", "color", "dir", "at", "space"),
})
_KEY_ALIASES = MappingProxyType({"i": "intensity", "colour": "color",
                                 "direction": "dir", "position": "pos"})
_ALL_KEYS = ("intensity", "color", "dir", "pos", "at", "space")

# Relative clamp for the distance terms: d >= _MIN_DISTANCE_FRACTION * radius.
_MIN_DISTANCE_FRACTION = 1e-6


@dataclass(frozen=True)
class Light:
    """A light as the user specified it.

    Attributes
    ----------
    kind : str
        ``"ambient"``, ``"directional"``, ``"point"`` or ``"parallel-point"``.
    intensity : float or None
        I0 (>= 0); None = automatic (see :func:`resolve_lights`).
    color : tuple of 3 floats
        Light colour, each channel in [0, 1].
    direction : tuple of 3 floats or None
        Unit vector toward the light (directional, parallel-point).
    position : tuple of 3 floats or None
        Point light: the lamp c.  Parallel-point: a point p0 on the lighting
        plane (None = automatic).
    space : str
        ``"camera"`` or ``"world"``: the frame of position and direction.
    """

    kind: str
    intensity: float | None
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    direction: tuple[float, float, float] | None = None
    position: tuple[float, float, float] | None = None
    space: str = "camera"

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"light kind {self.kind!r} is unknown; expected one of: {', '.join(KINDS)}")
        if self.space not in SPACES:
            raise ValueError(f"light space {self.space!r} is unknown; expected camera or world")
        if self.intensity is not None and not (math.isfinite(self.intensity) and self.intensity >= 0):
            raise ValueError(f"light intensity {self.intensity!r} must be a finite number >= 0")
        if self.kind in ("directional", "parallel-point") and self.direction is None:
            raise ValueError(f"a {self.kind} light needs a direction")
        if self.kind == "point" and self.position is None:
            raise ValueError("a point light needs a position")


@dataclass(frozen=True)
class WorldLight:
    """A light in world space with every automatic value filled in.

    Attributes
    ----------
    kind : str
        As :attr:`Light.kind`.
    intensity : float
        I0 (>= 0).
    color : np.ndarray
        (3,) float64 light colour.
    direction : np.ndarray or None
        (3,) float64 unit vector toward the light (directional,
        parallel-point), else None.
    position : np.ndarray or None
        (3,) float64: point light c, parallel-point plane point p0, else None.
    min_distance : float
        Lower clamp for the point / plane distance (1e-6 * scene radius).
    """

    kind: str
    intensity: float
    color: np.ndarray
    direction: np.ndarray | None = None
    position: np.ndarray | None = None
    min_distance: float = 1e-12


# ---------------------------------------------------------------------------
# parsing

_GRAMMAR = "KIND [I0] [key=value ...]"


def _fail(text: str, item: str, why: str) -> ValueError:
    where = f" at {item!r}" if item else ""
    return ValueError(f"invalid light {text!r}{where}: {why}")


def _parse_float(text: str, item: str, raw: str) -> float:
    try:
        v = float(raw)
    except ValueError:
        raise _fail(text, item, f"{raw!r} is not a number") from None
    if not math.isfinite(v):
        raise _fail(text, item, f"{raw!r} is not finite")
    return v


def _parse_vec3(text: str, item: str, raw: str) -> tuple[float, float, float]:
    parts = raw.split(",")
    if len(parts) != 3:
        raise _fail(text, item, f"expected X,Y,Z (three comma-separated numbers), got {raw!r}")
    x, y, z = (_parse_float(text, item, p.strip()) for p in parts)
    return (x, y, z)


def _parse_intensity(text: str, item: str, raw: str) -> float:
    v = _parse_float(text, item, raw)
    if v < 0:
        raise _fail(text, item, f"intensity must be >= 0, got {raw}")
    return v


def parse_light(text: str) -> Light:
    """Parse one ``--light`` specification.

    Grammar: a kind word, then whitespace-separated ``key=value`` items, or a
    bare number that is the intensity (``ambient 0.2``).

    * kinds: ``ambient`` (alias ``diffuse``), ``directional`` (aliases
      ``parallel``, ``dir``), ``point``, ``parallel-point``;
    * keys: ``intensity=F`` (alias ``i=``), ``color=COLOR`` (any
      :func:`surfcli.colors.parse_color` form without spaces; alias
      ``colour=``), ``dir=X,Y,Z`` (directional, parallel-point; toward the
      light; normalised here), ``pos=X,Y,Z`` (point), ``at=X,Y,Z``
      (parallel-point plane point), ``space=camera|world`` (not for ambient).

    ``dir`` is required for directional and parallel-point lights, ``pos``
    for point lights.  Kinds and keys are case-insensitive.

    Parameters
    ----------
    text : str
        e.g. ``"directional dir=-1,1,2 intensity=0.7"``.

    Returns
    -------
    Light

    Raises
    ------
    ValueError
        One-line message quoting the text, naming the bad item and saying
        what is allowed.
    """
    if not isinstance(text, str):
        raise ValueError(f"invalid light {text!r}: expected a string like {_GRAMMAR!r}")
    tokens = text.split()
    if not tokens:
        raise _fail(text, "", f"empty; expected {_GRAMMAR} with KIND one of: {', '.join(KINDS)}")
    kind = _KIND_ALIASES.get(tokens[0].lower())
    if kind is None:
        raise _fail(text, tokens[0], f"unknown light kind; expected one of: {', '.join(KINDS)}")
    allowed = _KIND_KEYS[kind]
    allowed_text = ", ".join("intensity (i)" if k == "intensity" else k for k in allowed)

    values: dict[str, object] = {}
    for item in tokens[1:]:
        if "=" not in item:
            try:
                float(item)
            except ValueError:
                raise _fail(text, item, f"expected key=value or a bare intensity number; "
                                        f"keys for {kind}: {allowed_text}") from None
            key, raw = "intensity", item
        else:
            key, raw = item.split("=", 1)
            key = key.strip().lower()
            key = _KEY_ALIASES.get(key, key)
            if key not in _ALL_KEYS:
                raise _fail(text, item, f"unknown key; keys for {kind}: {allowed_text}")
            if key not in allowed:
                raise _fail(text, item, f"{key}= is not valid for a {kind} light; "
                                        f"keys for {kind}: {allowed_text}")
            if not raw:
                raise _fail(text, item, f"{key}= needs a value")
        if key in values:
            raise _fail(text, item, f"{key} given more than once")
        if key == "intensity":
            values[key] = _parse_intensity(text, item, raw)
        elif key == "color":
            try:
                values[key] = tuple(float(c) for c in parse_color(raw))
            except ValueError as exc:
                raise _fail(text, item, str(exc)) from None
        elif key == "space":
            space = raw.lower()
            if space not in SPACES:
                raise _fail(text, item, "space must be camera or world")
            values[key] = space
        elif key == "dir":
            vec = np.array(_parse_vec3(text, item, raw), dtype=np.float64)
            big = float(np.abs(vec).max())
            if not (big > 0):
                raise _fail(text, item, "dir is a zero direction; give a nonzero X,Y,Z toward the light")
            vec = vec / big                 # scaled first: 1e308,1e308,1e308 is a fine direction
            values[key] = tuple(float(c) for c in vec / float(np.linalg.norm(vec)))
        else:  # pos, at
            values[key] = _parse_vec3(text, item, raw)

    if kind in ("directional", "parallel-point") and "dir" not in values:
        raise _fail(text, tokens[0], f"a {kind} light needs dir=X,Y,Z (toward the light)")
    if kind == "point" and "pos" not in values:
        raise _fail(text, tokens[0], "a point light needs pos=X,Y,Z")

    return Light(
        kind=kind,
        intensity=values.get("intensity"),
        color=values.get("color", (1.0, 1.0, 1.0)),
        direction=values.get("dir"),
        position=values.get("pos", values.get("at")),
        space=values.get("space", "camera"),
    )


# ---------------------------------------------------------------------------
# default rig

def _unit(x: float, y: float, z: float) -> tuple[float, float, float]:
    n = math.sqrt(x * x + y * y + z * z)
    return (x / n, y / n, z / n)


#: The rig used when no ``--light`` is given (see :func:`default_lights`).
DEFAULT_LIGHTS: tuple[Light, ...] = (
    Light("ambient", 0.25),
    Light("directional", 0.7, direction=_unit(-0.4, 0.6, 1.0)),
    Light("directional", 0.25, direction=_unit(1.0, -0.2, 0.6)),
)


DEFAULT_AMBIENT = 0.25


def light_rig(lights=None, ambient: float | None = None) -> tuple[Light, ...]:
    """The lights a render uses: the user's (or the default rig) and an ambient term.

    * no lights: the default rig (:func:`default_lights`), its ambient light
      set to ``ambient`` when that is given (0 removes it);
    * lights with no ambient light among them: those lights plus an ambient
      light of ``ambient``, by default :data:`DEFAULT_AMBIENT` -- so that one
      lamp does not leave the sides it does not reach pitch black;
    * lights with an ambient light among them: exactly those lights; giving
      ``ambient`` as well is refused (ValueError), since both set the same
      light.
    """
    if ambient is not None and not (math.isfinite(ambient) and ambient >= 0):
        raise ValueError(f"the ambient intensity (--ambient) must be a finite number >= 0, got {ambient!r}")
    if not lights:
        rig = default_lights()
        if ambient is None:
            return rig
        rest = tuple(x for x in rig if x.kind != "ambient")
        return ((Light("ambient", float(ambient)),) if ambient > 0 else ()) + rest
    lights = tuple(lights)
    if any(x.kind == "ambient" for x in lights):
        if ambient is not None:
            raise ValueError("--ambient and an ambient --light both set the ambient light; give one of them")
        return lights
    level = DEFAULT_AMBIENT if ambient is None else float(ambient)
    return ((Light("ambient", level),) if level > 0 else ()) + lights


def default_lights() -> tuple[Light, ...]:
    """The default rig, :data:`DEFAULT_LIGHTS` (immutable, safe to share).

    All three lights are in camera space, so they follow the camera and every
    view of any mesh is lit alike:

    * ambient 0.25: a floor so that no visible side is ever black (grazing
      faces and faces turned away from both lamps still show their colour at
      a quarter strength);
    * key: directional from the upper left, in front of the object
      (dir = -0.4, 0.6, 1, about 36 degrees off the view axis), I0 = 0.7 --
      the classic "light over the left shoulder", which gives a graph such as
      z = sin(x) cos(y) seen from azimuth -60, elevation 30 lit hilltops and
      shaded far slopes, and a sphere a highlight at its upper left;
    * fill: directional from the right and slightly below
      (dir = 1, -0.2, 0.6), I0 = 0.25, which lifts the sides the key does not
      reach so their shape stays readable.

    A face turned straight at the camera, n = (0, 0, 1), gets
    0.25 + 0.7 * 0.811 + 0.25 * 0.507 = 0.945; the brightest possible normal
    (along 0.7 e_key + 0.25 e_fill) gets 0.25 + 0.756 = 1.006, so nothing is
    blown out, and the darkest is the 0.25 ambient floor.  Because both lamps
    sit on the camera's side (positive camera z) and the model uses
    |<e, n>| with the side rule, a visible inner side (outer normal turned
    away from the eye) is lit exactly as a visible outer side would be, so
    open surfaces look right from either side.

    Returns
    -------
    tuple of Light
    """
    return DEFAULT_LIGHTS


# ---------------------------------------------------------------------------
# resolution into world space

def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def resolve_lights(lights, view: np.ndarray, center: np.ndarray, radius: float) -> list[WorldLight]:
    """Move lights into world space and fill in automatic values.

    Parameters
    ----------
    lights : iterable of Light
    view : np.ndarray
        (4, 4) float64 world->eye matrix, eye = view @ [x, y, z, 1].
    center : np.ndarray
        (3,) float64 centre of the object's bounding sphere, world space.
    radius : float
        Bounding-sphere radius (<= 0 or non-finite is treated as 1).

    Returns
    -------
    list of WorldLight
        In input order.  Automatic values:

        * ambient / directional, intensity None -> I0 = 1;
        * point, intensity None -> I0 = |center - c|^2 (I = 1 at the centre;
          radius^2 if the lamp sits at the centre);
        * parallel-point, at None -> plane through center + 2 radius e, so the
          object lies at d in [radius, 3 radius]; intensity None ->
          I0 = d_center^2 (I = 1 at the centre; radius^2 if the centre is
          not in front of the plane).
    """
    view = np.asarray(view, dtype=np.float64)
    if view.shape != (4, 4) or not np.isfinite(view).all():
        raise ValueError(f"view must be a finite (4, 4) matrix, got shape {view.shape}")
    center = np.asarray(center, dtype=np.float64).reshape(3)
    radius = float(radius)
    if not (math.isfinite(radius) and radius > 0):
        radius = 1.0
    min_d = _MIN_DISTANCE_FRACTION * radius
    inv_view = None
    inv_rot = None

    out: list[WorldLight] = []
    for light in lights:
        color = _frozen(light.color)
        direction = None
        position = None
        if light.direction is not None:
            d = np.asarray(light.direction, dtype=np.float64)
            if light.space == "camera":
                if inv_rot is None:
                    inv_rot = np.linalg.inv(view[:3, :3])
                d = inv_rot @ d
            n = float(np.linalg.norm(d))
            if not (n > 0 and math.isfinite(n)):
                raise ValueError(f"light direction {light.direction!r} is zero or not finite")
            direction = d / n
        if light.position is not None:
            p = np.asarray(light.position, dtype=np.float64)
            if light.space == "camera":
                if inv_view is None:
                    inv_view = np.linalg.inv(view)
                h = inv_view @ np.append(p, 1.0)
                p = h[:3] / h[3]
            position = p

        intensity = light.intensity
        if light.kind == "point":
            if intensity is None:
                dist2 = float(np.dot(center - position, center - position))
                intensity = dist2 if dist2 > min_d * min_d else radius * radius
        elif light.kind == "parallel-point":
            if position is None:
                position = center + direction * (2.0 * radius)
            if intensity is None:
                d_center = float(np.dot(position - center, direction))
                intensity = d_center * d_center if d_center > min_d else radius * radius
        elif intensity is None:
            intensity = 1.0

        out.append(WorldLight(
            kind=light.kind,
            intensity=float(intensity),
            color=color,
            direction=None if direction is None else _frozen(direction),
            position=None if position is None else _frozen(position),
            min_distance=min_d,
        ))
    return out


# ---------------------------------------------------------------------------
# the lighting model

def light_intensity(points, normals, lights) -> tuple[np.ndarray, np.ndarray]:
    """Per-side RGB light intensity at surface points (the seed's model).

    Parameters
    ----------
    points : array_like
        (k, 3) float64 world-space positions.
    normals : array_like
        (k, 3) float64 unit outward normals (not re-normalised); zero rows
        are allowed and receive ambient light only.
    lights : list of WorldLight

    Returns
    -------
    outer, inner : np.ndarray
        (k, 3) float64 RGB intensities of the outer and inner side,
        unclamped.
    """
    x = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"points must have shape (k, 3), got {x.shape}")
    if n.shape != x.shape:
        raise ValueError(f"normals must have the shape of points {x.shape}, got {n.shape}")
    k = len(x)
    outer = np.zeros((k, 3), dtype=np.float64)
    inner = np.zeros((k, 3), dtype=np.float64)

    ambient = np.zeros(3, dtype=np.float64)
    for light in lights:
        i0 = float(light.intensity)
        color = np.asarray(light.color, dtype=np.float64)
        if light.kind == "ambient":
            ambient += i0 * color
            continue
        if i0 == 0.0:
            continue
        floor = max(float(light.min_distance), 1e-300)
        if light.kind == "directional":
            # strength = I0 * <e, n> (signed; its sign picks the side)
            strength = n @ (i0 * np.asarray(light.direction, dtype=np.float64))
        elif light.kind == "point":
            to_light = np.asarray(light.position, dtype=np.float64) - x        # c - x
            dist2 = np.einsum("ij,ij->i", to_light, to_light)
            np.maximum(dist2, floor * floor, out=dist2)
            dot = np.einsum("ij,ij->i", to_light, n)                          # |c - x| <e, n>
            # I0 / |c-x|^2 * <e, n> = I0 * dot / |c-x|^3
            strength = dot * (i0 / (dist2 * np.sqrt(dist2)))
        elif light.kind == "parallel-point":
            e = np.asarray(light.direction, dtype=np.float64)
            p0 = np.asarray(light.position, dtype=np.float64)
            d = float(p0 @ e) - x @ e                                         # <p0 - x, e>
            lit = d > 0
            np.maximum(d, floor, out=d)
            strength = (n @ e) * np.where(lit, i0 / (d * d), 0.0)
        else:
            raise ValueError(f"unknown light kind {light.kind!r}")
        pos = np.maximum(strength, 0.0)
        outer += pos[:, None] * color
        np.minimum(strength, 0.0, out=strength)
        inner -= strength[:, None] * color
    if ambient.any():
        outer += ambient
        inner += ambient
    return outer, inner


def apparent_color(intensity, rgb) -> np.ndarray:
    """Apparent colour of a side: (I_r r0, I_g g0, I_b b0), clamped.

    Parameters
    ----------
    intensity : array_like
        (k, 3) float RGB intensity of one side (from :func:`light_intensity`).
    rgb : array_like
        (3,) or (k, 3) float true colour (r0, g0, b0) in [0, 1].

    Returns
    -------
    np.ndarray
        (k, 3) float32 = clip(intensity * rgb, 0, 1).
    """
    c = np.multiply(np.asarray(intensity, dtype=np.float64), np.asarray(rgb, dtype=np.float64))
    np.clip(c, 0.0, 1.0, out=c)
    return c.astype(np.float32)


# ---------------------------------------------------------------------------
# the fast path: the same model in a kernel

_KIND_CODES = MappingProxyType({"ambient": 0, "directional": 1, "point": 2, "parallel-point": 3})


def light_table(lights) -> np.ndarray:
    """(L, 12) float64 rows for :func:`surfcli.kernels.lighting._shade` from WorldLights."""
    table = np.zeros((len(lights), 12), dtype=np.float64)
    for row, light in zip(table, lights):
        row[0] = _KIND_CODES[light.kind]
        row[1] = light.intensity
        row[2:5] = light.color
        if light.direction is not None:
            row[5:8] = light.direction
        if light.position is not None:
            row[8:11] = light.position
        row[11] = light.min_distance
    return table


def shade_points(points, normals, lights, front_rgb, back_rgb, workers=None, specular: float = 0.0,
                 shininess: float = 1.0, eye=None, ortho: bool = False, split: bool = False):
    """Apparent colours of both sides at points: ((k, 3) float32 outer, (k, 3) float32 inner).

    The same model as :func:`light_intensity` followed by :func:`apparent_color`,
    plus Blinn-Phong highlights (KS = specular, P = shininess; eye (3,) is the
    eye's world position, or with ortho the unit direction toward the eye),
    computed in one pass by a kernel.  front_rgb / back_rgb: (3,) or (k, 3)
    true colours.  split=True returns, per side, (k, 6) float32: the clamped
    diffuse D and specular S terms, for a base colour that varies per sample.
    workers: a :class:`surfcli.workers.Workers` to split the points.
    """
    from .kernels import registry
    from .workers import Workers, chunks
    pts = np.ascontiguousarray(points, dtype=np.float64)
    nrm = np.ascontiguousarray(normals, dtype=np.float32)
    k = len(pts)
    base_f = np.ascontiguousarray(np.asarray(front_rgb, dtype=np.float32).reshape(-1, 3))
    base_b = np.ascontiguousarray(np.asarray(back_rgb, dtype=np.float32).reshape(-1, 3))
    for base in (base_f, base_b):
        if len(base) not in (1, k):
            raise ValueError("a true colour must be one RGB triple or one per point")
    table = light_table(lights)
    cols = 6 if split else 3
    out_f = np.empty((k, cols), dtype=np.float32)
    out_b = np.empty((k, cols), dtype=np.float32)
    eye = np.zeros(3) if eye is None else np.ascontiguousarray(eye, dtype=np.float64).reshape(3)
    shade = registry.get()._shade
    workers = workers or Workers(1)
    workers.map(lambda lo, hi: shade(pts, nrm, table, base_f, base_b, out_f, out_b, lo, hi, float(specular),
                                     float(shininess), eye, bool(ortho), bool(split)),
                chunks(k, workers.threads))
    return out_f, out_b


def eye_space_table(lights, view) -> np.ndarray:
    """(L, 12) float64: :func:`light_table` with directions and positions moved into eye space."""
    table = light_table(lights)
    view = np.asarray(view, dtype=np.float64)
    r = view[:3, :3]
    table[:, 5:8] = table[:, 5:8] @ r.T
    table[:, 8:11] = table[:, 8:11] @ r.T + view[:3, 3]
    return table
