"""A render as data: the shading program and the list of passes, and the memory they need.

A :class:`Program` is what the shade stage evaluates per sample (see
:mod:`surfcli.kernels.program` for its fields): codes and varying offsets,
uniforms, and the uniform arrays (lights, per-face tables, colour table,
texture pyramid, materials).  It is plain data, so the kernels stay
monomorphic, cacheable and compiled ahead of time.

A :class:`Pass` is one drawing step over the shared sample targets: which
primitives (triangles or lines), the fragment operation, culling and how many
varying planes it writes.  A :class:`Plan` is the passes of one render, the
targets they share (one tile at a time, resolved as soon as it is drawn, or
whole-frame sample buffers when a later pass needs the earlier ones'
samples, as lines do), and :meth:`Plan.bytes`, the memory budget's one
estimate of what the render allocates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kernels.program import (BASE_LIT, LC, OP_DRAW, P_ALPHA, P_BASE, P_SHADE, PROG_SIZE, S_COLS, SHADE_NONE,
                              U_ALPHA_BACK, U_ALPHA_FRONT, U_BACK, U_BG, U_BG_ALPHA, U_FRONT, U_LINE, UNI_SIZE)


def _f32(color) -> np.ndarray:
    """(3,) float64 holding the float32 rounding of an RGB colour (the buffers' precision)."""
    return np.asarray(color, dtype=np.float32)[:3].astype(np.float64)


@dataclass
class Program:
    """The shading program of a surface (see :mod:`surfcli.kernels.program`)."""
    prog: np.ndarray = field(default_factory=lambda: np.zeros(PROG_SIZE, dtype=np.int64))
    uni: np.ndarray = field(default_factory=lambda: np.zeros(UNI_SIZE, dtype=np.float64))
    lights: np.ndarray = field(default_factory=lambda: np.zeros((0, 12), dtype=np.float64))   # (L, 12) eye space
    face_f: np.ndarray = field(default_factory=lambda: np.zeros((1, 3), dtype=np.float32))   # (F, 3 or 6)
    face_b: np.ndarray = field(default_factory=lambda: np.zeros((1, 3), dtype=np.float32))
    cmap: np.ndarray = field(default_factory=lambda: np.zeros((256, 3), dtype=np.float32))
    texels: np.ndarray = field(default_factory=lambda: np.zeros((1, 4), dtype=np.uint8))     # (N, 4)
    levels: np.ndarray = field(default_factory=lambda: np.zeros((1, 3), dtype=np.int64))     # (V, 3)
    mat: np.ndarray = field(default_factory=lambda: np.array([[1, 1, 1, 1, -1, 0]], dtype=np.float32))  # (k, 6)
    mat_lv: np.ndarray = field(default_factory=lambda: np.zeros((1, 2), dtype=np.int64))     # (k, 2)
    face_mat: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int32))        # (m,) or (1,)
    # shadow maps and the transparent casters' lists (see surfcli.shadows), one info row per map
    shadow_maps: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.float32))
    shadow_index: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    shadow_info: np.ndarray = field(default_factory=lambda: np.zeros((1, S_COLS), dtype=np.float64))

    def __post_init__(self):
        if self.prog[P_ALPHA] == 0 and self.uni[U_ALPHA_FRONT] == 0:    # fresh arrays: opaque, no alpha plane
            self.prog[P_ALPHA] = -1
            self.uni[U_ALPHA_FRONT] = self.uni[U_ALPHA_BACK] = self.uni[U_BG_ALPHA] = 1.0

    def set(self, index: int, value) -> None:
        self.prog[index] = int(value)

    def color(self, index: int, rgb) -> None:
        """uni[index:index + 3] = an RGB colour, as float32 (the precision colours are drawn in)."""
        self.uni[index:index + 3] = _f32(rgb)

    def args(self) -> tuple:
        """The kernels' program arguments, in the manifest's order (``PROGRAM``)."""
        c = np.ascontiguousarray
        return (c(self.prog, dtype=np.int64), c(self.uni, dtype=np.float64), c(self.lights, dtype=np.float64),
                c(self.face_f, dtype=np.float32), c(self.face_b, dtype=np.float32), c(self.cmap, dtype=np.float32),
                c(self.texels, dtype=np.uint8), c(self.levels, dtype=np.int64), c(self.mat, dtype=np.float32),
                c(self.mat_lv, dtype=np.int64), c(self.face_mat, dtype=np.int32),
                c(self.shadow_maps, dtype=np.float32), c(self.shadow_index, dtype=np.int64),
                c(self.shadow_info, dtype=np.float64))

    def reorder_faces(self, order: np.ndarray) -> None:
        """Per-face arrays follow the faces into drawing order (primitive ids count drawn faces)."""
        for name in ("face_f", "face_b", "face_mat"):
            a = getattr(self, name)
            if len(a) == len(order) and len(order) > 1:
                setattr(self, name, np.ascontiguousarray(a[order]))

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.args())


def constant_program(front, back, background, line=(0.0, 0.0, 0.0)) -> Program:
    """Every sample of a side in one colour (an unlit surface, the hiding fill)."""
    p = Program()
    p.set(P_SHADE, SHADE_NONE)
    p.set(P_BASE, BASE_LIT)
    p.color(U_FRONT, front)
    p.color(U_BACK, back)
    p.color(U_BG, background)
    p.color(U_LINE, line)
    return p


@dataclass(frozen=True)
class Pass:
    name: str                   # what it draws: "surface", "hiding fill", "lines", "depth"
    primitive: str              # "triangles" | "lines"
    op: int = OP_DRAW           # the fragment operation (OP_* of surfcli.kernels.program)
    cull: str = "none"
    planes: int = 0             # varying planes written per sample (with derivative planes)


TILE_W = 512                    # screen tiles of 512 x 16 samples (see surfcli.raster)
TILE_H = 16


@dataclass
class Plan:
    """The passes of one render and the sample targets they share."""
    width: int
    height: int
    aa: int
    passes: list
    target: str                 # "tiles": one tile at a time, resolved when drawn; "frame": whole-frame buffers
    n_vertices: int = 0
    n_faces: int = 0
    n_points: int = 0           # line points and segments
    n_segments: int = 0
    threads: int = 1
    extra: int = 0              # bytes already held for the render (textures, colour values)
    depth_pass: bool = False    # Frame.depth needs one more pass at 1 sample per pixel (surfaces; lines at even aa)
    shadow_maps: tuple = ()     # (texels, planes) of each shadow map's depth pass (see surfcli.shadows)

    @property
    def planes(self) -> int:
        return max((p.planes for p in self.passes), default=0)

    def bytes(self) -> int:
        """Peak bytes the render allocates: the sample targets, the per-vertex and per-face
        arrays of the triangle passes, the line passes' arrays and the image; or, if larger,
        the depth-only pass that computes :attr:`surfcli.render.Frame.depth` on request."""
        W, H = self.width * self.aa, self.height * self.aa
        planes = self.planes
        per_sample = 4 + 4 + 4 * planes                      # depth, primitive id, varyings
        if self.target == "tiles":
            tw = self.aa * -(-TILE_W // self.aa)
            th = self.aa * -(-TILE_H // self.aa)
            lines = any(p.primitive == "lines" for p in self.passes)
            samples = self.threads * (tw * th * (per_sample + (4 if lines else 0)) + tw * 12)
        else:
            lines = any(p.primitive == "lines" for p in self.passes)
            samples = W * H * (per_sample + (4 if lines else 0))
        triangles = [p for p in self.passes if p.primitive == "triangles"]
        geometry = 0
        if triangles:
            # sv, outcode, varyings of both sides; tri, state, about two bins per face; tile counts
            n_tiles = -(-W // TILE_W) * -(-H // TILE_H)
            geometry = (self.n_vertices * (32 + 1 + 8 * planes) + self.n_faces * (32 + 1 + 8)
                        + 4 * self.threads * n_tiles * 8 * 2)
        line_bytes = 0
        if any(p.primitive == "lines" for p in self.passes):
            line_bytes = self.n_points * (24 * 3 + 8 * 3) + self.n_segments * 8
            if self.target == "tiles":
                # set up (LC float64 columns), their codes and widths, about two tiles' bins each
                line_bytes += self.n_segments * (8 * LC + 4 + 8 + 2 * 4)
        pixels = self.width * self.height
        image = pixels * 3
        # lines keep the depth of each pixel's centre sample (odd aa) from their whole-frame buffers
        centre = pixels * 4 if self.target == "frame" and self.aa % 2 == 1 else 0
        main = samples + geometry + line_bytes + image + centre + self.extra
        if self.shadow_maps:
            # the maps are held through the render; each is drawn with whole-map buffers
            # (depth, primitive id, varyings) and the mesh's screen positions, one at a time
            held = sum(4 * t for t, _ in self.shadow_maps)
            drawing = max(t * (8 + 4 * k) for t, k in self.shadow_maps) + self.n_vertices * 33 + self.n_faces * 41
            main += held
            main = max(main, held + drawing)
        # Frame.depth's pass, while the image is held: depth and primitive id, and the eye depth
        depth = pixels * (8 + 4) + image if self.depth_pass else 0
        return max(main, depth)
