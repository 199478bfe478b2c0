"""Axes for a 3-D plot: the data box and its scaling, which edges carry the ticks, the framing.

This module owns the plot's geometry around the surface; :mod:`surfcli.overlay`
draws what it decides (text, the colour bar, the key) once the surface is
rendered, and :mod:`surfcli.ticks` chooses and formats the tick values.

**Scaling** (``--aspect``).  World space, the camera's, is the data scaled
per axis: ``world = data * scale``.  ``equal`` keeps scale (1, 1, 1); ``box``
scales the data box to proportions 4:4:3 (matplotlib's default box);
``X,Y,Z`` to those proportions.  The labels always show data values.

**Which edges carry the ticks** (matplotlib's ``axis3d`` rule).  For each pair
of parallel box faces, the one whose centre lies farther from the eye is the
*far* face (the pane of ``--axes panes``), the other the *near* face.  The x
axis runs along the edge where the near y face meets the far z face (for a
view from above: the floor edge nearer the viewer), the y axis along the near
x face and the far z face, and the z axis up the vertical edge of the near x
face and the far y face, at the side.  Ticks point outward, away from the
box: x's along y, y's and z's along x.  A face pair seen exactly edge-on is
decided as matplotlib decides it.

**Depth.**  Box edges, tick marks and grid lines are lines in world space,
drawn by the line pass and depth-tested like parameter lines: the surface
hides an edge where it lies in front of it, and an edge in front of the
surface is drawn over it.  The panes are the far faces, so nothing in the box
is behind them: they are drawn as the background.

**Framing.**  The camera orbits the box's centre at the distance where the
box's bounding sphere fills the field of view (as :func:`surfcli.camera.frame`
does for a mesh), and its projection window is fitted so that the box, every
tick mark and label and the axis labels lie inside the picture's plot area
(the image less the title's strip, the colour bar's or key's column and a
margin), each label being a fixed size in pixels beside its projected anchor
point: the largest scale that fits is found exactly (a convex,
piecewise-linear condition), the tick counts chosen for that scale, and the
two repeated until they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import Camera, _ortho_window, _perspective_window, look_at, orbit_basis

BOX_PROPORTIONS = (4.0, 4.0, 3.0)     # --aspect box: matplotlib's default box
AXES_STYLES = ("box", "panes", "none")
ASPECTS = ("box", "equal")
TICK_PIXELS = 5.0                     # tick marks' length on screen
PAD = 4.0                             # pixels between a tick mark and its label, and between labels
MIN_FONT = 6                          # pixels: labels are shrunk to this before they are dropped
MIN_AXIS = 4.0                        # font sizes: an axis shorter than this on screen gets no ticks
MIN_BOX = 0.5                         # labels shrink until the box keeps this much of its size without them
EDGE_COLOR = (0.2, 0.2, 0.2)
GRID_COLOR = (0.8, 0.8, 0.8)
PANE_COLOR = (0.95, 0.95, 0.95)
AXES = "xyz"
TICK_DIRECTION = (1, 0, 0)            # the world axis each axis' ticks point along (matplotlib's)


class LayoutError(ValueError):
    """The axes cannot be laid out (bad option values)."""


# ---------------------------------------------------------------------------
# the data box and its scaling

def parse_aspect(value) -> str | tuple[float, float, float]:
    """'box', 'equal', 'X,Y,Z' or three numbers -> 'box', 'equal' or a tuple of positive proportions."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text in ASPECTS:
            return text
        parts = text.split(",")
        if len(parts) != 3:
            raise ValueError(f"aspect must be box, equal or three proportions X,Y,Z such as 1,1,0.5, got {value!r}")
        try:
            value = tuple(float(p) for p in parts)
        except ValueError:
            raise ValueError(f"aspect must be box, equal or three proportions X,Y,Z such as 1,1,0.5, "
                             f"got {value!r}") from None
    try:
        x, y, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"aspect must be box, equal or three proportions X,Y,Z, got {value!r}") from None
    if not all(math.isfinite(v) and v > 0 for v in (x, y, z)):
        raise ValueError(f"aspect proportions must be positive finite numbers, got {value!r}")
    if max(x, y, z) / min(x, y, z) > 1e6:
        raise ValueError(f"aspect proportions {value!r} differ by more than a factor of a million")
    return (x, y, z)


def nonsingular_box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """The data box with every zero-width side widened as matplotlib widens a singular range."""
    from .ticks import nonsingular
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    for i in range(3):
        a, b = nonsingular(float(lo[i]), float(hi[i]))
        if not b - a > 0 or not math.isfinite(b - a):
            raise LayoutError(f"the data's {AXES[i]} range {lo[i]:g}..{hi[i]:g} cannot be drawn as an axis")
        lo[i], hi[i] = a, b
    return lo, hi


def data_scale(lo, hi, aspect) -> np.ndarray:
    """(3,) float64 world = data * scale for a data box (lo, hi) and an aspect (see parse_aspect).

    Scales are powers of two times the proportions' ratio where that is exact
    enough, so that scaling loses no precision beyond one rounding.
    """
    if aspect == "equal":
        return np.ones(3)
    proportions = np.asarray(BOX_PROPORTIONS if aspect == "box" else aspect, dtype=np.float64)
    lo, hi = nonsingular_box(lo, hi)
    span = hi - lo
    scale = proportions / span
    if not np.isfinite(scale).all() or not (scale > 0).all():
        raise LayoutError("the data box is too large or too small to scale to the --aspect proportions")
    return scale


# ---------------------------------------------------------------------------
# the view and the edges

def _depth(view: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(k,) eye-space distance along the view axis of world points (k, 3)."""
    return -(points @ view[2, :3] + view[2, 3])


def far_faces(view: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(3,) bool: True where the far face of the axis' pair is its hi face (matplotlib's ``highs``)."""
    centre = 0.5 * lo + 0.5 * hi
    d = np.empty((3, 2))
    for i in range(3):
        for k, v in enumerate((lo[i], hi[i])):
            p = centre.copy()
            p[i] = v
            d[i, k] = _depth(view, p[None])[0]
    scale = float(np.abs(d).max()) or 1.0
    highs = d[:, 1] > d[:, 0]
    equal = np.abs(d[:, 1] - d[:, 0]) <= 1e-12 * scale
    if int(equal.sum()) == 2:                       # seen exactly edge-on (matplotlib's special case)
        vertical = int(np.flatnonzero(~equal)[0])
        if vertical == 2:
            highs = np.array([True, True, highs[2]])
        elif vertical == 1:
            highs = np.array([True, highs[1], False])
        else:
            highs = np.array([highs[0], False, False])
    return highs


@dataclass
class Edge:
    """The box edge an axis is drawn along, in world space."""
    axis: int                       # 0, 1, 2: x, y, z
    start: np.ndarray               # (3,) world, at the axis' lo end
    end: np.ndarray                 # (3,) world, at its hi end
    outward: np.ndarray             # (3,) world unit vector the ticks point along


def axis_edges(view: np.ndarray, lo_w: np.ndarray, hi_w: np.ndarray) -> list[Edge]:
    """The three edges carrying the ticks (see the module docstring), for the world box (lo_w, hi_w)."""
    highs = far_faces(view, lo_w, hi_w)
    far = np.where(highs, hi_w, lo_w)
    near = np.where(highs, lo_w, hi_w)
    # x: near y, far z; y: near x, far z; z: near x, far y
    at = {0: {1: near[1], 2: far[2]}, 1: {0: near[0], 2: far[2]}, 2: {0: near[0], 1: far[1]}}
    edges = []
    for axis in range(3):
        start = np.empty(3)
        for j, v in at[axis].items():
            start[j] = v
        start[axis] = lo_w[axis]
        end = start.copy()
        end[axis] = hi_w[axis]
        t = TICK_DIRECTION[axis]
        outward = np.zeros(3)
        outward[t] = 1.0 if near[t] >= far[t] else -1.0
        edges.append(Edge(axis, start, end, outward))
    return edges


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(8, 3) corners; corner k has bit i set where it takes hi along axis i."""
    k = np.arange(8)
    return np.where(((k[:, None] >> np.arange(3)) & 1) == 1, hi, lo).astype(np.float64)


BOX_EDGES = np.array([(a, a | (1 << i)) for a in range(8) for i in range(3) if not a & (1 << i)], dtype=np.int32)


def pane_edges(highs: np.ndarray) -> np.ndarray:
    """(9, 2) the box edges (corner pairs of :func:`box_corners`) on the far faces: the panes' outlines."""
    keep = []
    for a, b in BOX_EDGES:
        on_far = any(((a >> i) & 1) == int(highs[i]) and ((b >> i) & 1) == int(highs[i]) for i in range(3))
        if on_far:
            keep.append((a, b))
    return np.array(keep, dtype=np.int32)


def far_face_corners(highs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The three far faces, each (4, 3) world corners in order around the face."""
    faces = []
    for i in range(3):
        j, k = [a for a in range(3) if a != i]
        quad = []
        for bj, bk in ((0, 0), (1, 0), (1, 1), (0, 1)):
            p = np.empty(3)
            p[i] = hi[i] if highs[i] else lo[i]
            p[j] = hi[j] if bj else lo[j]
            p[k] = hi[k] if bk else lo[k]
            quad.append(p)
        faces.append(np.array(quad))
    return faces


# ---------------------------------------------------------------------------
# projection onto the eye plane and the fit

@dataclass
class View:
    """An orbit camera before its window is chosen: eye-plane coordinates of world points."""
    view: np.ndarray                # (4, 4) world -> eye
    ortho: bool
    near: float
    far: float

    def plane(self, world: np.ndarray) -> np.ndarray:
        """(k, 2) eye-plane coordinates: (x_e, y_e) / -z_e (perspective) or (x_e, y_e) (orthographic)."""
        world = np.atleast_2d(world)
        eye = world @ self.view[:3, :3].T + self.view[:3, 3]
        if self.ortho:
            return eye[:, :2].copy()
        return eye[:, :2] / -eye[:, 2:3]

    def camera(self, width: int, height: int, k: float, cx: float, cy: float) -> Camera:
        """The camera of scale k (pixels per eye-plane unit) and window centre (cx, cy)."""
        half_h = height / (2.0 * k)
        half_w = width / (2.0 * k)
        if self.ortho:
            proj = _ortho_window(1.0 / half_w, 1.0 / half_h, cx, cy, self.near, self.far)
        else:
            proj = _perspective_window(1.0 / half_w, 1.0 / half_h, cx, cy, self.near, self.far)
        return Camera(int(width), int(height), self.view.copy(), proj)


def orbit_view(lo_w: np.ndarray, hi_w: np.ndarray, azimuth: float, elevation: float, fov: float,
               ortho: bool, reach: float = 0.15) -> View:
    """The eye orbiting the box's centre (matplotlib's view_init angles), its depth range taking in the
    box and `reach` of its radius around it (tick marks and lines beside the box)."""
    centre = 0.5 * lo_w + 0.5 * hi_w
    radius = float(np.linalg.norm(0.5 * (hi_w - lo_w)))
    if not (radius > 0 and math.isfinite(radius)):
        raise LayoutError("the data box has no extent to frame")
    direction, up = orbit_basis(azimuth, elevation)
    distance = 3.0 * radius if ortho else radius * (1.0 + reach) / math.sin(math.radians(fov) / 2)
    view = look_at(centre + direction * distance, centre, up)
    d = _depth(view, box_corners(lo_w, hi_w))
    pad = reach * radius
    near = float(d.min()) - pad
    far = float(d.max()) + pad
    if not ortho:
        near = max(near, 1e-3 * float(d.min()))
    return View(view, bool(ortho), near, far)


def fit_scale(anchors: np.ndarray, extents: np.ndarray, region) -> tuple[float, float, float]:
    """(k, sx, sy): the largest scale k (pixels per eye-plane unit) that puts every anchor's box inside
    region (x0, y0, x1, y1) pixels, and the shifts that centre them there: the middle of the boxes'
    span at scale k (pixels k * anchor + extent, y down) minus the region's middle.

    anchors (n, 2) eye-plane points; extents (n, 4) each box's (left, top, right, bottom) in pixels
    relative to its anchor's pixel (left, top <= 0).  The span's width k * (p_i - p_j) + right_i -
    left_j is convex and increasing in k, so the largest k is found by bisection.  k = 0 when the boxes
    alone do not fit.
    """
    x0, y0, x1, y1 = (float(v) for v in region)
    px = anchors[:, 0]
    py = -anchors[:, 1]                 # pixel y grows down
    spans = ((px, extents[:, 0], extents[:, 2], x1 - x0), (py, extents[:, 1], extents[:, 3], y1 - y0))

    def width(k, p, lo, hi):
        return float(np.max(k * p + hi) - np.min(k * p + lo))

    best = math.inf
    for p, lo, hi, room in spans:
        if width(0.0, p, lo, hi) > room:
            return 0.0, 0.0, 0.0
        spread = float(p.max() - p.min())
        if spread <= 0:
            continue
        a, b = 0.0, room / spread        # the scale at which the anchors alone fill the room
        while width(b, p, lo, hi) <= room and b < 1e300:
            a, b = b, 2.0 * b
        for _ in range(60):              # bisection (to 2^-60 of the bracket)
            m = 0.5 * (a + b)
            if width(m, p, lo, hi) <= room:
                a = m
            else:
                b = m
        best = min(best, a)
    if not math.isfinite(best) or best <= 0:
        return 0.0, 0.0, 0.0
    k = best
    # centre: pixel = W/2 + k (p - c); put the boxes' span in the middle of the region
    left = float(np.min(k * px + extents[:, 0]))
    right = float(np.max(k * px + extents[:, 2]))
    top = float(np.min(k * py + extents[:, 1]))
    bottom = float(np.max(k * py + extents[:, 3]))
    return k, (left + right) / 2 - (x0 + x1) / 2, (top + bottom) / 2 - (y0 + y1) / 2


def pixels(camera: Camera, world: np.ndarray) -> np.ndarray:
    """(k, 2) float64 image pixel coordinates (x right, y down, pixel (i, j)'s centre at (i+0.5, j+0.5))."""
    clip = camera.world_to_clip(np.atleast_2d(np.asarray(world, dtype=np.float64)))
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[:, :3] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1.0) * 0.5 * camera.width, (1.0 - ndc[:, 1]) * 0.5 * camera.height], axis=1)


# ---------------------------------------------------------------------------
# labels: boxes beside anchors

@dataclass
class Label:
    """A piece of text placed beside an anchor point."""
    text: str
    size: float
    anchor: np.ndarray               # (2,) eye-plane point it is placed beside
    offset: np.ndarray               # (2,) pixels from the anchor's pixel to the text's ink centre
    half: np.ndarray                 # (2,) half the ink box's width and height, pixels
    kind: str = "tick"               # tick | label | offset
    axis: str = ""
    value: float = 0.0
    world: np.ndarray | None = None  # the tick mark's world position (ticks)
    ink: tuple = (0, 0, 0, 0)        # measured ink box relative to the text's anchor (text.measure)
    centre: np.ndarray | None = None  # (2,) image pixels of the ink box's centre, once placed

    def extents(self) -> np.ndarray:
        return np.array([self.offset[0] - self.half[0], self.offset[1] - self.half[1],
                         self.offset[0] + self.half[0], self.offset[1] + self.half[1]])


def _boxes_overlap(a: np.ndarray, b: np.ndarray, gap: float = 1.0) -> bool:
    return not (a[2] + gap <= b[0] or b[2] + gap <= a[0] or a[3] + gap <= b[1] or b[3] + gap <= a[1])


def _support(half: np.ndarray, u: np.ndarray) -> float:
    """How far a box of half extents reaches along unit direction u from its centre."""
    return abs(u[0]) * half[0] + abs(u[1]) * half[1]


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 1e-12 else np.zeros(2)


class Placer:
    """The axes' labels for one view: tick choice, placement and overlap tests at a scale k."""

    def __init__(self, view: View, edges: list, lo: np.ndarray, hi: np.ndarray, scale: np.ndarray,
                 labels: tuple, font: float):
        self.view = view
        self.edges = edges
        self.lo, self.hi, self.scale = lo, hi, scale
        self.names = labels
        self.font = font
        self.centre_w = (0.5 * lo + 0.5 * hi) * scale
        self.offsets = {}                   # axis -> its tick labels' offset or scale text

    def _pix(self, k: float, world: np.ndarray) -> np.ndarray:
        """Pixel offsets k * eye-plane point (y down), up to the window's translation."""
        return k * self.view.plane(world) * np.array([1.0, -1.0])

    def _outward(self, edge: Edge, world: np.ndarray) -> np.ndarray:
        """Unit pixel direction the ticks at world points point along, away from the box."""
        a = self.view.plane(world) * np.array([1.0, -1.0])
        step = 1e-3 * float(np.linalg.norm(self.hi * self.scale - self.lo * self.scale))
        b = self.view.plane(world + edge.outward * step) * np.array([1.0, -1.0])
        out = np.array([_unit(v) for v in (b - a)])
        # seen along the tick direction: perpendicular to the axis, away from the box's centre
        along = _unit((self.view.plane(edge.end[None]) - self.view.plane(edge.start[None]))[0] * np.array([1, -1]))
        c = self.view.plane(self.centre_w[None])[0] * np.array([1.0, -1.0])
        for i in range(len(out)):
            if not out[i].any():
                perp = np.array([-along[1], along[0]])
                if float(np.dot(perp, a[i] - c)) < 0:
                    perp = -perp
                out[i] = perp if perp.any() else np.array([0.0, 1.0])
        return out

    def ticks(self, axis: int, k: float, placed: list, nbins_cap: int | None = None) -> list:
        """The tick labels of one axis at scale k that overlap neither each other nor `placed`."""
        from . import text as T
        from .ticks import format_ticks, locate
        edge = self.edges[axis]
        length = float(np.linalg.norm(self._pix(k, edge.end[None])[0] - self._pix(k, edge.start[None])[0]))
        if length < MIN_AXIS * self.font:              # seen (nearly) end-on: no ticks
            return []
        size = self.font
        nmax = int(np.clip(length // (3.0 * size), 1, 9))
        if nbins_cap is not None:
            nmax = min(nmax, nbins_cap)
        lo, hi = float(self.lo[axis]), float(self.hi[axis])
        best = []
        for nbins in range(nmax, 0, -1):
            values, step = locate(lo, hi, nbins)
            if len(values) == 0:
                continue
            fmt = format_ticks(values, step)
            world = np.repeat(edge.start[None], len(values), axis=0)
            world[:, axis] = values * self.scale[axis]
            u = self._outward(edge, world)
            base = self._pix(k, world)
            labels = []
            for i, (v, s) in enumerate(zip(values, fmt.labels)):
                ink = T.measure(s, size)
                half = np.array([(ink[2] - ink[0]) / 2.0, (ink[3] - ink[1]) / 2.0])
                off = u[i] * (TICK_PIXELS + PAD + _support(half, u[i]))
                labels.append(Label(s, size, self.view.plane(world[i:i + 1])[0], off, half, "tick", AXES[axis],
                                    float(v), world[i], ink))
            boxes = [base[i] + lab.extents().reshape(2, 2) for i, lab in enumerate(labels)]
            boxes = [b.ravel() for b in boxes]
            ok = all(not _boxes_overlap(boxes[i], boxes[j]) for i in range(len(boxes)) for j in range(i))
            ok = ok and all(not _boxes_overlap(b, self.box(k, q)) for b in boxes for q in placed)
            if ok:
                self.offsets[axis] = fmt.offset
                return labels
            if not best:
                best = labels
        # even one interval crowds (a very short axis): keep the labels that fit, greedily
        if best:
            self.offsets[axis] = format_ticks(np.array([lab.value for lab in best]), step).offset
        kept = []
        for lab in best:
            b = self.box(k, lab)
            if all(not _boxes_overlap(b, self.box(k, q)) for q in placed + kept):
                kept.append(lab)
        return kept

    def box(self, k: float, lab: Label) -> np.ndarray:
        """(4,) the label's box (x0, y0, x1, y1) in pixel offsets at scale k."""
        c = k * lab.anchor * np.array([1.0, -1.0]) + lab.offset
        return np.array([c[0] - lab.half[0], c[1] - lab.half[1], c[0] + lab.half[0], c[1] + lab.half[1]])

    def axis_label(self, axis: int, k: float, ticks: list, placed: list, text: str, kind: str = "label",
                   at: float = 0.5) -> Label | None:
        """The axis' name (or offset text, at=1) beyond its tick labels, moved out until it overlaps nothing."""
        from . import text as T
        if not text:
            return None
        edge = self.edges[axis]
        if float(np.linalg.norm(self._pix(k, edge.end[None])[0] - self._pix(k, edge.start[None])[0])) < MIN_AXIS * self.font:
            return None
        world = edge.start + at * (edge.end - edge.start)
        u = self._outward(edge, world[None])[0]
        ink = T.measure(text, self.font)
        half = np.array([(ink[2] - ink[0]) / 2.0, (ink[3] - ink[1]) / 2.0])
        along = _unit(self._pix(1.0, edge.end[None])[0] - self._pix(1.0, edge.start[None])[0])
        if kind == "offset":
            # beyond the axis' hi end, as far out as a tick label
            step = along * 2.0 + u * 0.5
            offset = u * (TICK_PIXELS + PAD + _support(half, u)) + along * (PAD + _support(half, along))
        else:
            # perpendicular to the axis on screen, on the ticks' side, beyond every tick label
            n = np.array([-along[1], along[0]])
            if float(np.dot(n, u)) < 0:
                n = -n
            if not n.any():
                n = u
            reach = max((float(np.dot(n, t.offset)) + _support(t.half, n) for t in ticks),
                        default=TICK_PIXELS)
            step = n * 2.0
            offset = n * (max(reach, TICK_PIXELS) + PAD + _support(half, n))
        lab = Label(text, self.font, self.view.plane(world[None])[0], offset, half, kind, AXES[axis], 0.0, None, ink)
        for _ in range(40):
            b = self.box(k, lab)
            if all(not _boxes_overlap(b, self.box(k, q)) for q in placed):
                return lab
            lab.offset = lab.offset + step
        return lab

    def anchors(self, labels: list, k: float) -> tuple[np.ndarray, np.ndarray]:
        """The fit's anchors and extents: the box corners, the tick marks' ends and every label."""
        corners = box_corners(self.lo * self.scale, self.hi * self.scale)
        pts = [self.view.plane(corners)]
        ext = [np.zeros((8, 4))]
        for lab in labels:
            pts.append(lab.anchor[None])
            ext.append(lab.extents()[None])
            if lab.kind == "tick":
                u = _unit(lab.offset)
                tip = u * TICK_PIXELS
                ext.append(np.array([[min(0.0, tip[0]), min(0.0, tip[1]), max(0.0, tip[0]), max(0.0, tip[1])]]))
                pts.append(lab.anchor[None])
        return np.concatenate(pts), np.concatenate(ext)

    def place(self, k: float) -> list:
        """Every label at scale k: the ticks of x, y, z (in that order of priority), offsets, axis names."""
        self.offsets = {}
        out: list = []
        per_axis = []
        for axis in range(3):
            ticks = self.ticks(axis, k, out)
            per_axis.append(ticks)
            out.extend(ticks)
        for axis in range(3):
            ticks = per_axis[axis]
            offset = self.offsets.get(axis, "") if ticks else ""
            lab = self.axis_label(axis, k, ticks, out, offset, kind="offset", at=1.0) if offset else None
            if lab is not None:
                out.append(lab)
        for axis in range(3):
            if self.names[axis] and per_axis[axis]:
                lab = self.axis_label(axis, k, per_axis[axis], out, self.names[axis])
                if lab is not None:
                    out.append(lab)
        return out


def _signature(labels: list) -> tuple:
    return tuple((lab.kind, lab.axis, lab.text) for lab in labels)


def fit_labels(placer: Placer, region) -> tuple[float, float, float, list]:
    """(k, cx, cy, labels): the scale that fits the box and its labels into region, and the labels at it."""
    anchors, ext = placer.anchors([], 0.0)
    k, _, _ = fit_scale(anchors, ext, region)
    if k <= 0:
        return 0.0, 0.0, 0.0, []
    seen = {}
    labels = []
    for _ in range(6):
        labels = placer.place(k)
        anchors, ext = placer.anchors(labels, k)
        k_new, sx, sy = fit_scale(anchors, ext, region)
        if k_new <= 0:
            return 0.0, 0.0, 0.0, []
        sig = _signature(labels)
        if sig in seen and k_new <= k * (1 + 1e-9):
            k = k_new
            break
        seen[sig] = k_new
        if abs(k_new - k) <= 1e-6 * k:
            k = k_new
            break
        k = k_new
    # the final labels at the final scale, then the fit of exactly those
    labels = placer.place(k)
    anchors, ext = placer.anchors(labels, k)
    k2, sx, sy = fit_scale(anchors, ext, region)
    if k2 < k * (1 - 1e-9):
        # the labels chosen at k need a little more room: keep them, at the smaller scale, where they
        # may crowd; drop the ones that then overlap
        k = k2
        labels = _without_overlaps(placer, labels, k)
        anchors, ext = placer.anchors(labels, k)
        k, sx, sy = fit_scale(anchors, ext, region)
        labels = _without_overlaps(placer, labels, k)
    return k, sx, sy, labels


def _without_overlaps(placer: Placer, labels: list, k: float) -> list:
    kept: list = []
    for lab in labels:
        b = placer.box(k, lab)
        if all(not _boxes_overlap(b, placer.box(k, q)) for q in kept):
            kept.append(lab)
    return kept


# ---------------------------------------------------------------------------
# the layout of one picture

@dataclass
class AxesLayout:
    """What the axes add to a picture: its camera, lines in world space, panes and placed labels."""
    camera: Camera
    points: np.ndarray               # (k, 3) float64 world: the lines' ends
    segments: np.ndarray             # (s, 2) int32
    code: np.ndarray                 # (s,) int32: index into colors
    width: np.ndarray                # (s,) float64 line width, pixels
    colors: list                     # RGB of each code
    panes: list                      # (4, 2) float64 pixel polygons of the far faces (panes style)
    labels: list                     # Label, placed: .centre (2,) pixels
    ticks: list                      # the tick labels (Label) with their world positions
    font: float
    fit: float = 0.0                 # the scale fitted (pixels per eye-plane unit, before zoom)


def default_font_size(width: int, height: int) -> float:
    """The tick labels' size in pixels for an image: about 2.4% of its height (14 px at 800x600)."""
    return float(max(8, round(0.024 * min(height, 0.75 * width))))


def layout(lo, hi, scale, width: int, height: int, region, *, style: str = "box", names=("x", "y", "z"),
           font: float, azimuth: float, elevation: float, fov: float, ortho: bool, zoom: float = 1.0,
           camera: Camera | None = None, edge_color=EDGE_COLOR, fixed_scale: float | None = None) -> AxesLayout:
    """The axes of the data box (lo, hi) (3,) scaled by scale (3,) into world space, in an image of
    width x height whose plot area is region (x0, y0, x1, y1) pixels.

    Without a camera, one is made (see the module docstring: orbit, then the fit of the box and its
    labels).  A given camera is kept, and the labels are placed for it.  The font shrinks, down to
    MIN_FONT pixels, until the labels fit with the box at least MIN_BOX of the size it has without
    them; if even that does not fit, the axes are drawn without labels.

    fixed_scale: the scale (pixels per eye-plane unit, before zoom) to draw at, with the labels in
    ``font``, instead of the fitted one: the frames of a turntable take the smallest of their fits
    (:attr:`AxesLayout.fit`, :attr:`AxesLayout.font`), so that they do not change size; the box and
    its labels are centred in the region at that scale.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    scale = np.asarray(scale, dtype=np.float64)
    lo_w, hi_w = lo * scale, hi * scale
    if camera is not None:
        view = View(camera.view, abs(camera.projection[3, 2]) <= abs(camera.projection[3, 3]), 0.0, 0.0)
    else:
        view = orbit_view(lo_w, hi_w, azimuth, elevation, fov, ortho)
    edges = axis_edges(view.view, lo_w, hi_w)
    size = float(font)
    labels: list = []
    k = sx = sy = 0.0
    k_box = fit_scale(*Placer(view, edges, lo, hi, scale, names, size).anchors([], 0.0), region)[0]
    if fixed_scale is not None and camera is None:
        placer = Placer(view, edges, lo, hi, scale, names, size)
        k = float(fixed_scale)
        labels = _without_overlaps(placer, placer.place(k), k)
        sx, sy = _centring(k, *placer.anchors(labels, k), region)
    else:
        while True:
            placer = Placer(view, edges, lo, hi, scale, names, size)
            if camera is not None:
                k = _camera_scale(camera)
                labels = placer.place(k)
                break
            k, sx, sy, labels = fit_labels(placer, region)
            if k >= MIN_BOX * k_box:
                break
            k = 0.0                                       # the labels would squeeze the box: smaller ones
            if size <= MIN_FONT:
                break
            size = max(MIN_FONT, math.floor(size * 0.8))
    if camera is None:
        if k <= 0:                                    # not even the smallest labels fit: the box alone
            labels = []
            anchors, ext = placer.anchors([], 0.0)
            k, sx, sy = fit_scale(anchors, ext, region)
            if k <= 0:
                raise LayoutError(f"a {width}x{height} image has no room for the axes")
        x0, y0, x1, y1 = (float(v) for v in region)
        fit = k
        cx = (width / 2.0 + sx) / k
        cy = (-sy - height / 2.0) / k
        if zoom != 1.0:                              # about the plot area's centre
            px = cx + ((x0 + x1) / 2 - width / 2) / k
            py = cy - ((y0 + y1) / 2 - height / 2) / k
            k *= zoom
            cx = px - ((x0 + x1) / 2 - width / 2) / k
            cy = py + ((y0 + y1) / 2 - height / 2) / k
        camera = view.camera(width, height, k, cx, cy)
    else:
        fit = k
    _place_in_image(camera, view, labels, k)
    highs = far_faces(view.view, lo_w, hi_w)
    lines = _lines(camera, edges, labels, lo_w, hi_w, highs, style, scale, edge_color)
    panes = []
    if style == "panes":
        panes = [pixels(camera, quad) for quad in far_face_corners(highs, lo_w, hi_w)]
    ticks = [lab for lab in labels if lab.kind == "tick"]
    return AxesLayout(camera, *lines, panes, labels, ticks, size, fit)


def _centring(k: float, anchors: np.ndarray, extents: np.ndarray, region) -> tuple[float, float]:
    """(sx, sy): the shifts that centre the boxes at scale k in region (as :func:`fit_scale`'s)."""
    x0, y0, x1, y1 = (float(v) for v in region)
    px, py = anchors[:, 0], -anchors[:, 1]
    left = float(np.min(k * px + extents[:, 0]))
    right = float(np.max(k * px + extents[:, 2]))
    top = float(np.min(k * py + extents[:, 1]))
    bottom = float(np.max(k * py + extents[:, 3]))
    return (left + right) / 2 - (x0 + x1) / 2, (top + bottom) / 2 - (y0 + y1) / 2


def _camera_scale(camera: Camera) -> float:
    """Pixels per eye-plane unit of a camera (its projection's y scale)."""
    return abs(camera.projection[1, 1]) * camera.height / 2.0 / (
        abs(camera.projection[3, 2]) if abs(camera.projection[3, 2]) > abs(camera.projection[3, 3])
        else abs(camera.projection[3, 3]))


def _place_in_image(camera: Camera, view: View, labels: list, k: float) -> None:
    """Each label's ink centre in image pixels: its anchor's pixel plus its offset."""
    if not labels:
        return
    anchors = np.array([lab.anchor for lab in labels])
    # the anchor's pixel: the eye-plane point through the camera's window
    p = camera.projection
    if view.ortho:
        ndc_x = (p[0, 0] * anchors[:, 0] + p[0, 3]) / p[3, 3]
        ndc_y = (p[1, 1] * anchors[:, 1] + p[1, 3]) / p[3, 3]
    else:
        # NDC x = (p00 x_e + p02 z_e) / -z_e = p00 * X - p02, X = x_e / -z_e (p[3, 2] = -1 up to scale)
        w = -p[3, 2]
        ndc_x = (p[0, 0] * anchors[:, 0] - p[0, 2]) / w
        ndc_y = (p[1, 1] * anchors[:, 1] - p[1, 2]) / w
    px = (ndc_x + 1.0) * 0.5 * camera.width
    py = (1.0 - ndc_y) * 0.5 * camera.height
    for lab, x, y in zip(labels, px, py):
        lab.centre = np.array([x, y]) + lab.offset


def _lines(camera: Camera, edges, labels, lo_w, hi_w, highs, style: str, scale, edge_color):
    """(points, segments, code, width, colors) of the box edges, tick marks and (panes) grid lines."""
    corners = box_corners(lo_w, hi_w)
    pts = [corners]
    segs = [BOX_EDGES if style == "box" else pane_edges(highs)]
    code = [np.zeros(len(segs[0]), dtype=np.int32)]
    width = [np.full(len(segs[0]), 1.0)]

    def add(pairs, colour: int, line_width: float) -> None:
        """Segments (p, q) of world points, in colour code `colour` and `line_width` pixels."""
        if not pairs:
            return
        m = np.array(pairs).reshape(-1, 3)
        n = sum(len(q) for q in pts)
        pts.append(m)
        segs.append(n + np.arange(len(m), dtype=np.int32).reshape(-1, 2))
        code.append(np.full(len(m) // 2, colour, dtype=np.int32))
        width.append(np.full(len(m) // 2, line_width))

    # tick marks: TICK_PIXELS long on screen, outward
    marks = []
    for lab in labels:
        if lab.kind != "tick":
            continue
        edge = edges[AXES.index(lab.axis)]
        a = pixels(camera, lab.world[None])[0]
        b = pixels(camera, (lab.world + edge.outward * 1e-3 * float(np.linalg.norm(hi_w - lo_w)))[None])[0]
        per = float(np.hypot(*(b - a))) / (1e-3 * float(np.linalg.norm(hi_w - lo_w)))
        length = TICK_PIXELS / per if per > 0 else 0.0
        marks.append((lab.world, lab.world + edge.outward * length))
    add(marks, 0, 1.0)
    if style == "panes":
        grid = []
        for i in range(3):                            # the far face across axis i
            at = hi_w[i] if highs[i] else lo_w[i]
            for j in range(3):
                if j == i:
                    continue
                kk = 3 - i - j
                for lab in labels:
                    if lab.kind != "tick" or lab.axis != AXES[j]:
                        continue
                    p = np.empty(3)
                    p[i] = at
                    p[j] = lab.value * scale[j]
                    p[kk] = lo_w[kk]
                    q = p.copy()
                    q[kk] = hi_w[kk]
                    grid.append((p, q))
        add(grid, 1, 0.8)
    return (np.concatenate(pts), np.concatenate(segs).astype(np.int32), np.concatenate(code),
            np.concatenate(width), [tuple(edge_color), GRID_COLOR])
