"""The public wrapper of the rasterizer kernels: clip-space triangles in, buffers out.

:func:`rasterize` validates and coerces its inputs once, allocates the
buffers, and runs the kernels of :mod:`surfcli.kernels.raster` on a thread
pool: vertex ranges, then face ranges, then horizontal screen bands.  No two
concurrent pieces write the same output element, so the result is identical
for every thread count.

Conventions (written down once, tested in tests/test_raster.py):

* clip space is OpenGL's: the visible volume is -w <= x, y, z <= w;
* pixel (column i, row j), row 0 at the top, is the sample at NDC
  x = 2 (i + 0.5) / W - 1, y = 1 - 2 (j + 0.5) / H;
* vertices are snapped to 1/256 pixel; coverage follows the top-left rule;
* depth is NDC z = z_clip / w_clip, linear in screen space; the buffer is
  cleared to +inf and a fragment is kept only where its depth is strictly
  smaller (ties keep the first triangle in face order);
* varyings are interpolated perspective-correctly;
* front faces are counter-clockwise in NDC; ``prim`` holds 2 * face + back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .workers import Workers, chunks

MAX_SIDE = 1 << 18          # the fixed-point range of the kernels allows this many pixels a side
from .pipeline import TILE_H, TILE_W  # noqa: E402  screen tiles: wide spans amortise the per-row work,
#                                     and a tile's depth, id and varyings stay in L2
CULL_MODES = {"none": 0, "back": 1, "front": 2}


@dataclass
class RasterResult:
    depth: np.ndarray            # (H, W) float32 NDC z, +inf where empty
    prim: np.ndarray             # (H, W) int32, 2 * face + back, -1 where empty
    planes: np.ndarray           # (K, H, W) float32 varyings, one plane each, 0 where empty
    count: np.ndarray | None     # (H, W) int32 fragments per pixel, when asked for
    stats: dict = field(default_factory=dict)

    @property
    def varyings(self) -> np.ndarray:
        """(H, W, K) float32 view of :attr:`planes`."""
        return np.moveaxis(self.planes, 0, -1)

    @property
    def height(self) -> int:
        return self.depth.shape[0]

    @property
    def width(self) -> int:
        return self.depth.shape[1]


@dataclass
class LineSet:
    """Segments drawn over a tile-by-tile render (:func:`rasterize_resolved`), depth-tested against it."""
    points: np.ndarray          # (k, 3) float64, world space (already moved toward the eye by the caller if wanted)
    segments: np.ndarray        # (s, 2) int32
    code: np.ndarray            # (s,) int32 colour index into colors
    half_width: np.ndarray      # (s,) float64, half the line width in *pixels* (multiply by aa for samples)
    colors: np.ndarray          # (c, 3) float32 RGB 0..1
    cue: np.ndarray | None = None   # (k,) float64 depth-cue per point, default 0


def new_target(width: int, height: int, n_varyings: int = 0, count: bool = False) -> RasterResult:
    """Cleared buffers to draw into (several draws may share one target)."""
    return RasterResult(
        depth=np.full((height, width), np.inf, dtype=np.float32),
        prim=np.full((height, width), -1, dtype=np.int32),
        planes=np.zeros((n_varyings, height, width), dtype=np.float32),
        count=np.zeros((height, width), dtype=np.int32) if count else None,
        stats={"triangles": 0, "culled": 0, "clipped": 0, "exact_clipped": 0, "drawn": 0, "fragments": 0},
    )


def _as_varyings(v, n, name):
    if v is None:
        return np.zeros((n, 0), dtype=np.float32)
    v = np.ascontiguousarray(v, dtype=np.float32)
    if v.ndim == 1:
        v = v.reshape(n, 1) if len(v) == n else v
    if v.ndim != 2 or v.shape[0] != n:
        raise ValueError(f"{name} must have shape (n_vertices, K), got {v.shape}")
    return v


def _resolved_inputs(points, faces, matrix, width, height, aa, varyings, varyings_back):
    """The checked, contiguous inputs of the tile-by-tile rasterizers: (pos, faces, matrix, aa, W, H,
    var_f, var_b), W x H the sample grid."""
    pos = np.ascontiguousarray(points, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    matrix = np.ascontiguousarray(matrix, dtype=np.float64)
    n = len(pos)
    aa = int(aa)
    W, H = int(width) * aa, int(height) * aa
    if not (1 <= W <= MAX_SIDE and 1 <= H <= MAX_SIDE):
        raise ValueError(f"sample grid {W}x{H} is outside 1..{MAX_SIDE} a side")
    if len(faces) and (faces.min() < 0 or faces.max() >= n):
        raise ValueError("face indices out of range")
    var_f = _as_varyings(varyings, n, "varyings")
    var_b = var_f if varyings_back is None else _as_varyings(varyings_back, n, "varyings_back")
    return pos, faces, matrix, aa, W, H, var_f, var_b


def rasterize_resolved(points, faces, width: int, height: int, aa: int, matrix, program, varyings=None,
                       varyings_back=None, cull: str = "none", op: int | None = None, derivatives: int = 0,
                       workers: Workers | None = None, lines: LineSet | None = None, background=None):
    """Rasterize at aa x aa samples per pixel and shade and resolve tile by tile, straight into an image.

    The single-pass path of :func:`surfcli.render.render`: every tile's
    samples live in a small per-thread buffer, so no full-size sample buffers
    exist.  points (n, 3) float64 go through matrix (4, 4) to clip space;
    program is a :class:`surfcli.pipeline.Program`; varyings / varyings_back
    (n, K) float32 are interpolated for the program, the first `derivatives`
    of them with their screen derivatives.  op is the fragment operation
    (default OP_DRAW, the z-buffer; OP_ALWAYS draws every fragment, the last
    triangle in face order winning: the painter's algorithm when the faces
    come back to front).

    lines: a :class:`LineSet` drawn over the triangles, depth-tested against them (set up once,
    binned to the screen tiles and drawn tile by tile: the same bits as :func:`rasterize`, then
    :func:`rasterize_lines` and the shade stage over whole-frame buffers).  background:
    (height, width, 3) float32 RGB per pixel, instead of the program's uniform background colour
    wherever no triangle or line is drawn (and what depth-cued lines fade toward).

    Returns (color (height, width, 3) uint8, stats), the stats with ``lines`` and ``line_tiles``
    (segment-tile pairs) when lines are given.  No depth map is written:
    it cost 5-8% of a textured 1080p frame, and :attr:`surfcli.render.Frame.depth`
    computes one by a depth-only pass when it is asked for.
    """
    from . import buffers
    from .kernels import registry
    from .kernels.program import OP_DRAW
    kr = registry.get()
    pos, faces, matrix, aa, W, H, var_f, var_b = _resolved_inputs(points, faces, matrix, width, height, aa,
                                                                  varyings, varyings_back)
    # every tile is queued for the threads, and those without triangles are cleared
    # there: allocating and clearing a big image here was a serial ~5 ms at 1080p
    color = buffers.image((int(height), int(width), 3))      # a dropped image's pages, when one is held
    draw = {"program": program.args(), "aa": aa, "out": color, "bgimg": _background(background, width, height)}
    if lines is not None:
        draw["lines"] = _line_inputs(lines.points, lines.segments, lines.cue, lines.code, lines.half_width,
                                     lines.colors, matrix, aa, W, H)
    tile_w = aa * -(-TILE_W // aa)
    tile_h = aa * -(-TILE_H // aa)
    stats = _run(kr, pos, matrix, faces, W, H, var_f, var_b, CULL_MODES[cull], OP_DRAW if op is None else op,
                 False, None, workers or Workers(None), tile_w, tile_h, draw, int(derivatives))
    return color, stats


def rasterize_blended(points, faces, n_opaque: int, width: int, height: int, aa: int, matrix, program,
                      varyings=None, varyings_back=None, cull: str = "none", derivatives: int = 0,
                      workers: Workers | None = None, frame=None, alpha: bool = False, limit: int = 1 << 62,
                      background=None, line_colors=None):
    """Rasterize with exact transparency (:mod:`surfcli.kernels.blend`), tile by tile, straight into an image.

    faces[:n_opaque] are opaque and drawn by the z-buffer; the rest are transparent and
    composited per sample, nearest first (or in face order when the program says
    BLEND_ORDER).  frame: (target, lbuf) whole-frame buffers that already hold the opaque
    triangles and the lines (then n_opaque must be 0).  alpha: an RGBA image, the
    coverage in alpha.  limit: the most fragments a thread may hold listed at once (the lists
    are made a strip of a tile at a time; a strip of aa columns needing more raises
    :class:`FragmentLimit`).  background: (height, width, 3) float32 RGB per pixel behind
    everything, instead of the program's uniform colour (its opacity stays the program's).
    line_colors: (c, 3) float32, the colours of the frame's line codes (default: code 0 in the
    program's line colour).

    Returns (color (height, width, 3 or 4) uint8, stats), the stats with ``max_tile_fragments``
    (the most in one tile), ``max_list_fragments`` (the most held at once) and ``listed_fragments``.
    """
    from . import buffers
    from .kernels import registry
    from .kernels.program import OP_DRAW
    kr = registry.get()
    pos, faces, matrix, aa, W, H, var_f, var_b = _resolved_inputs(points, faces, matrix, width, height, aa,
                                                                  varyings, varyings_back)
    color = buffers.image((int(height), int(width), 4 if alpha else 3))     # every tile is written by the threads
    draw = {"program": program.args(), "aa": aa, "out": color, "blend": True, "n_opaque": int(n_opaque),
            "frame": frame, "limit": int(limit), "stats": [], "bgimg": _background(background, width, height),
            "lcol": line_table(program) if line_colors is None else _line_colors(line_colors)}
    if frame is not None:
        draw["cnt"] = np.zeros((H, W), dtype=np.int32)        # the frame's fragment counts, shared by the threads
    tile_w = aa * -(-TILE_W // aa)
    tile_h = aa * -(-TILE_H // aa)
    # (the fragment operation is the blend kernel's own choice per pass: OP_DRAW stands in)
    stats = _run(kr, pos, matrix, faces, W, H, var_f, var_b, CULL_MODES[cull], OP_DRAW, False, None,
                 workers or Workers(None), tile_w, tile_h, draw, int(derivatives))
    stats.update(draw["summary"])
    return color, stats


class FragmentLimit(ValueError):
    """The fragment lists of the narrowest strip of a screen tile would need more memory than the budget allows."""

    def __init__(self, fragments: int, limit: int):
        super().__init__(f"a strip of one screen tile needs {fragments} transparent fragments at once, over the "
                         f"{limit} the memory budget allows")
        self.fragments = fragments
        self.limit = limit


def _blend(kr, draw, tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, bins, tri, sv, var_f, var_b, nd,
           planes, scratch):
    """One thread's share of a blended render (see :func:`rasterize_blended`)."""
    from .kernels.blend import STATS
    stats = np.zeros(STATS, dtype=np.int64)
    draw["stats"].append(stats)
    if draw["frame"] is not None:
        target, lbuf = draw["frame"]
        depth, prim, vbuf = target.depth, target.prim, target.planes
        mrow = np.empty(W, dtype=np.float32)
        wrow = np.empty(W, dtype=np.float64)
        cnt = draw["cnt"]
        frame = True
    else:
        mrow = np.empty(tile_w, dtype=np.float32)
        wrow = np.empty(tile_w, dtype=np.float64)
        depth = np.empty((tile_h, tile_w), dtype=np.float32)
        prim = np.empty((tile_h, tile_w), dtype=np.int32)
        vbuf = np.empty((planes, tile_h, tile_w), dtype=np.float32)
        lbuf = np.zeros((1, 1), dtype=np.float32)
        cnt = np.zeros((tile_h, tile_w), dtype=np.int32)
        frame = False
    return kr._blend_tiles(tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, draw["n_opaque"], bins, tri, sv,
                           var_f, var_b, nd, depth, prim, vbuf, lbuf, draw["lcol"], cnt, frame, scratch, mrow, wrow,
                           *draw["program"], draw["bgimg"], draw["aa"], draw["out"], draw["limit"], stats)


def _blend_stats(draw) -> None:
    """draw["summary"] from the threads' stats; FragmentLimit when a tile needed more than the limit."""
    rows = draw["stats"]
    over = max((int(s[2]) for s in rows), default=0)
    if over:
        raise FragmentLimit(over, draw["limit"])
    draw["summary"] = {"max_tile_fragments": max((int(s[0]) for s in rows), default=0),
                       "listed_fragments": sum(int(s[1]) for s in rows),
                       "max_list_fragments": max((int(s[3]) for s in rows), default=0),
                       "layered_tiles": sum(int(s[4]) for s in rows)}


def _queue(work: np.ndarray, threads: int) -> np.ndarray:
    """The tiles with work (> 0) in the order the threads take them: heaviest first (so that
    the last tiles taken are small and the threads finish together), or in tile order for one
    thread.  Which thread fills a tile never changes the picture: tiles do not overlap."""
    tiles = np.flatnonzero(work)
    if threads > 1:
        tiles = tiles[np.argsort(-work[tiles], kind="stable")]
    return tiles.astype(np.int32)


CLEAR_WORK = 4.0               # a tile's clear (an empty tile's only work), in triangles
LINE_WORK = 2.0                # a segment drawn in a tile, in triangles
BUSY_WORK = 64.0               # a drawn tile's clear, shading and resolve, in triangles


def _tile_work(per_tile) -> np.ndarray:
    """Each tile's estimated work, for the order of the queue: its triangles and a constant for
    the rest of a drawn tile.  Rough on purpose: the threads take tiles as they become free,
    so a misjudged tile costs at most one tile's time at the end (an estimate from the
    triangles' areas cost about 1 ms at 10,000 triangles, more than it saved)."""
    return per_tile + BUSY_WORK * (per_tile > 0)


def rasterize(clip, faces, width: int, height: int, varyings=None, varyings_back=None,
              cull: str = "none", depth_test: bool = True, count: bool = False,
              threads: int | None = None, target: RasterResult | None = None,
              workers: Workers | None = None, matrix=None, op: int | None = None,
              derivatives: int = 0, extra: int = 0) -> RasterResult:
    """Rasterize triangles given in clip space (or mapped to it by `matrix`).

    Parameters
    ----------
    clip : (n, 4) float64
        Clip-space vertex positions; or (n, 3) float64 points when `matrix`
        is given.
    faces : (m, 3) int32
        Vertex indices; counter-clockwise in NDC is front-facing.
    width, height : int
        Buffer size in pixels (samples).
    varyings : (n, K) float32, optional
        Per-vertex attributes, interpolated perspective-correctly.
    varyings_back : (n, K) float32, optional
        Attributes used by back-facing triangles (default: ``varyings``).
    cull : "none" | "back" | "front"
    depth_test : bool
        False writes every fragment (last wins): the fragment operation
        OP_ALWAYS instead of OP_DRAW.
    op : int, optional
        The fragment operation (OP_* of :mod:`surfcli.kernels.program`);
        overrides depth_test.
    derivatives : int
        The first this many varyings also get their screen derivatives per
        sample step, in planes K + 2k (d/dx) and K + 2k + 1 (d/dy).
    extra : int
        The last this many varyings are extra planes: they go after the
        derivative planes (see :func:`surfcli.kernels.fill._fill_tile`), so
        the others are laid out, and interpolated, as without them.
    count : bool
        Also count the fragments generated at every pixel (before the depth
        test) into ``result.count``: the watertightness check.
    threads : int, optional
        Thread count (default: every usable core).
    target : RasterResult, optional
        Existing buffers to draw into (multi-pass rendering).
    matrix : (4, 4) float64, optional
        Maps [x, y, z, 1] of (n, 3) points to clip space (e.g. projection @
        view for world-space vertices), applied inside the kernels, so no
        clip-space copy of the vertices is made.

    Returns
    -------
    RasterResult
    """
    from .kernels import registry

    kr = registry.get()

    clip = np.ascontiguousarray(clip, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    if matrix is None:
        if clip.ndim != 2 or clip.shape[1] != 4:
            raise ValueError(f"clip must have shape (n, 4), got {clip.shape}")
        matrix = np.eye(4)
    else:
        matrix = np.ascontiguousarray(matrix, dtype=np.float64)
        if clip.ndim != 2 or clip.shape[1] != 3 or matrix.shape != (4, 4):
            raise ValueError("with a matrix, rasterize takes (n, 3) points and a (4, 4) matrix")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), got {faces.shape}")
    width = int(width)
    height = int(height)
    if not (1 <= width <= MAX_SIDE and 1 <= height <= MAX_SIDE):
        raise ValueError(f"buffer size {width}x{height} is outside 1..{MAX_SIDE} a side")
    if cull not in CULL_MODES:
        raise ValueError(f"cull must be one of {', '.join(CULL_MODES)}, got {cull!r}")
    n = len(clip)
    m = len(faces)
    if m and (faces.min() < 0 or faces.max() >= n):
        raise ValueError("face indices out of range")
    var_f = _as_varyings(varyings, n, "varyings")
    var_b = var_f if varyings_back is None else _as_varyings(varyings_back, n, "varyings_back")
    if var_b.shape != var_f.shape:
        raise ValueError("varyings_back must have the same shape as varyings")
    K = var_f.shape[1]
    derivatives = int(derivatives)
    if not 0 <= derivatives <= K:
        raise ValueError(f"derivatives must be 0..{K} (the varying count), got {derivatives}")
    planes = K + 2 * derivatives
    from .kernels.program import OP_ALWAYS, OP_DRAW
    if op is None:
        op = OP_DRAW if depth_test else OP_ALWAYS

    if target is None:
        target = new_target(width, height, planes, count)
    elif target.depth.shape != (height, width) or target.planes.shape[0] != planes:
        raise ValueError("target buffers do not match the size or varying count")
    if count and target.count is None:
        target.count = np.zeros((height, width), dtype=np.int32)

    extra = int(extra)
    if not 0 <= extra <= K - derivatives:
        raise ValueError(f"extra must be 0..{K - derivatives} (the varyings without derivatives), got {extra}")
    stats = _run(kr, clip, matrix, faces, width, height, var_f, var_b, CULL_MODES[cull],
                 int(op), count, target, workers or Workers(threads), nd=derivatives, kx=extra)
    for key, value in stats.items():
        target.stats[key] = target.stats.get(key, 0) + value
    return target


def _guard_band(W: int, H: int) -> tuple[float, float]:
    """Guard-band half-widths in NDC units: about 2**18 samples beyond the buffer's edge each way."""
    return max(1.0, float(1 << 19) / W), max(1.0, float(1 << 19) / H)


def _run(kr, pos, M, faces, W, H, var_f, var_b, cull, op, count, target, workers,
         tile_w=None, tile_h=None, draw=None, nd=0, kx=0):
    """Project, set up, clip, bin and fill: into target's whole-frame buffers, or (with draw:
    the program, aa and out of :func:`rasterize_resolved`) one tile at a time,
    each shaded and resolved as soon as it is drawn."""
    n = len(pos)
    m = len(faces)
    T = workers.threads
    gx, gy = _guard_band(W, H)

    # 1. vertices -> snapped screen positions and outcodes
    sv = np.empty((n, 4), dtype=np.float64)
    code = np.empty(n, dtype=np.uint8)
    workers.map(lambda lo, hi: kr._project(pos, M, W, H, gx, gy, sv, code, lo, hi), chunks(n, T))

    # 2. face setup: reject, accept (and count per screen tile), or mark for clipping
    tri = np.empty((m, 8), dtype=np.int32)
    state = np.empty(m, dtype=np.uint8)
    tile_w = tile_w or TILE_W
    tile_h = tile_h or TILE_H
    n_tx = -(-W // tile_w)
    n_ty = -(-H // tile_h)
    n_tiles = n_tx * n_ty
    face_chunks = chunks(m, 4 * T)
    counts = np.zeros((len(face_chunks), n_tiles), dtype=np.int64)
    res = workers.map(lambda c, lo, hi: kr._setup(faces, code, sv, W, H, cull, tri, state, tile_w, tile_h,
                                                  n_tx, counts[c], lo, hi),
                      [(c, lo, hi) for c, (lo, hi) in enumerate(face_chunks)])
    drawn = sum(r[0] for r in res)
    culled = sum(r[1] for r in res)
    nclip = sum(r[2] for r in res)

    # 3. clip the faces that cross a plane (rare: serial); those that cross
    # from so far away that float64 cannot place the crossing, exactly
    from .kernels.codes import TRI_CLIP, TRI_EMPTY
    exact = _far_faces(pos, M, faces, state, code, gx, gy)
    if len(exact):
        nclip -= int(np.count_nonzero(state[exact] == TRI_CLIP))
        state[exact] = TRI_EMPTY
    sub_start = np.zeros(1, dtype=np.int64)
    n_sub = 0
    if nclip or len(exact):
        K = var_f.shape[1]
        out_clip = np.empty((10 * nclip, 4), dtype=np.float64)
        out_f = np.empty((10 * nclip, K), dtype=np.float32)
        out_b = np.empty((10 * nclip, K), dtype=np.float32)
        sub_faces = np.empty((8 * nclip, 3), dtype=np.int32)
        sub_id = np.empty(8 * nclip, dtype=np.int32)
        sub_start = np.zeros(m + 1, dtype=np.int64)
        nv = 0
        if nclip:
            nv, n_sub = kr._clip(faces, state, pos, M, var_f, var_b, gx, gy, n, out_clip, out_f, out_b,
                                 sub_faces, sub_id, sub_start)
        out_clip, out_f, out_b, sub_faces, sub_id = out_clip[:nv], out_f[:nv], out_b[:nv], sub_faces[:n_sub], \
            sub_id[:n_sub]
        if len(exact):
            out_clip, out_f, out_b, sub_faces, sub_id, sub_start = _exact_clip(
                pos, M, faces, exact, state, var_f, var_b, gx, gy, n, out_clip, out_f, out_b, sub_faces, sub_id)
            nv, n_sub = len(out_clip), len(sub_faces)
            nclip += len(exact)
        if n_sub:
            svn = np.empty((nv, 4), dtype=np.float64)
            coden = np.empty(nv, dtype=np.uint8)
            kr._project(np.ascontiguousarray(out_clip), np.eye(4), W, H, gx, gy, svn, coden, 0, nv)
            sv = np.concatenate([sv, svn])
            same_back = var_b is var_f
            var_f = np.concatenate([var_f, out_f])
            var_b = var_f if same_back else np.concatenate([var_b, out_b])
            tri = np.concatenate([tri, np.empty((n_sub, 8), dtype=np.int32)])
            d2, c2 = kr._setup_sub(np.ascontiguousarray(sub_faces), np.ascontiguousarray(sub_id),
                                   sv, W, H, cull, tri, m)
            drawn += d2
            culled += c2

    # 4. bin by screen tile, keeping submission order inside each tile
    none = np.zeros(1, dtype=np.int64)
    no_bins = np.zeros(1, dtype=np.int32)
    if n_sub:
        # the clipped pieces join their face's chunk count
        workers.map(lambda c, lo, hi: kr._bin(state, sub_start, m, tri, tile_w, tile_h, n_tx, counts[c], none,
                                              no_bins, False, lo, hi),
                    [(c, lo, hi) for c, (lo, hi) in enumerate(face_chunks)])
    per_tile = counts.sum(axis=0)
    tile_start = np.zeros(n_tiles + 1, dtype=np.int64)
    np.cumsum(per_tile, out=tile_start[1:])
    cursor = np.ascontiguousarray(tile_start[None, :-1] + np.cumsum(counts, axis=0) - counts)
    bins = np.empty(int(tile_start[-1]), dtype=np.int32)
    workers.map(lambda c, lo, hi: kr._bin(state, sub_start, m, tri, tile_w, tile_h, n_tx, none, cursor[c],
                                          bins, True, lo, hi),
                [(c, lo, hi) for c, (lo, hi) in enumerate(face_chunks)])

    # 5. fill the tiles: the threads take them from one queue, the heaviest (by estimated work) first
    cnt = target.count if count else np.zeros((1, 1), dtype=np.int32)
    K = var_f.shape[1]
    planes = K + 2 * nd
    work = _tile_work(per_tile)
    line_stats = {}
    if draw is not None:
        work += CLEAR_WORK          # every tile, empty ones too, is written by the threads
        if "blend" not in draw:
            setup = _tile_lines(kr, draw.get("lines"), M, W, H, tile_w, tile_h, n_tx, n_tiles, workers)
            draw["tile_lines"] = setup
            per_tile_lines = np.diff(setup[1])
            work += LINE_WORK * per_tile_lines + BUSY_WORK * ((per_tile_lines > 0) & (per_tile == 0))
            if "lines" in draw:
                line_stats = {"lines": len(draw["lines"][1]), "line_tiles": int(setup[1][-1])}
    tiles = _queue(work, T)
    cursor = np.zeros(1, dtype=np.int64)     # the next tile of the queue, taken by whichever thread is free

    def fill():
        scratch = np.empty((4, max(K, 1)), dtype=np.float64)
        if draw is None:
            mrow = np.empty(W, dtype=np.float32)
            wrow = np.empty(W, dtype=np.float64)
            return kr._fill_tiles(tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, bins, tri, sv, var_f,
                                  var_b, nd, kx, target.depth, target.prim, target.planes, cnt, op, bool(count),
                                  scratch, mrow, wrow)
        if "blend" in draw:
            return _blend(kr, draw, tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, bins, tri, sv, var_f,
                          var_b, nd, planes, scratch)
        mrow = np.empty(tile_w, dtype=np.float32)
        wrow = np.empty(tile_w, dtype=np.float64)
        depth = np.empty((tile_h, tile_w), dtype=np.float32)
        prim = np.empty((tile_h, tile_w), dtype=np.int32)
        vbuf = np.empty((planes, tile_h, tile_w), dtype=np.float32)
        L, line_start, line_bins, lcol = draw["tile_lines"]
        lbuf = np.empty((tile_h, tile_w) if len(line_bins) else (1, 1), dtype=np.float32)
        return kr._draw_tiles(tiles, cursor, tile_w, tile_h, n_tx, W, H, tile_start, bins, tri, sv, var_f, var_b,
                              nd, depth, prim, vbuf, op, scratch, mrow, wrow, L, line_start, line_bins, lbuf, lcol,
                              *draw["program"], draw["bgimg"], draw["aa"], draw["out"])

    frags = workers.map(fill, [()] * min(T, len(tiles)))
    if draw is not None and "blend" in draw:
        _blend_stats(draw)
    return {"triangles": m, "culled": culled, "clipped": nclip, "exact_clipped": len(exact), "drawn": drawn,
            "fragments": int(sum(frags)), **line_stats}


def _far_faces(pos, M, faces, state, code, gx, gy) -> np.ndarray:
    """The faces to clip exactly (see surfcli.exactclip): marked for clipping, or with a corner
    whose clip coordinates overflowed though its position is finite; and far from the view."""
    from .kernels.codes import OUT_BAD, TRI_CLIP, W_MIN
    candidates = np.flatnonzero(state == TRI_CLIP)
    bad = np.flatnonzero(code == OUT_BAD)
    if len(bad):
        overflowed = np.zeros(len(pos), dtype=bool)
        overflowed[bad[np.isfinite(pos[bad]).all(axis=1)]] = True
        if overflowed.any():
            touched = np.flatnonzero(overflowed[faces].any(axis=1))
            candidates = np.union1d(candidates, touched)
    if len(candidates) == 0:
        return candidates
    from .exactclip import far_faces
    return far_faces(pos, M, faces, candidates, gx, gy, W_MIN)


def _exact_clip(pos, M, faces, exact, state, var_f, var_b, gx, gy, n, out_clip, out_f, out_b, sub_faces, sub_id):
    """Clip faces[exact] in exact arithmetic and merge the pieces with the float clipper's.

    The new corners are numbered after the float clipper's (from n + len(out_clip));
    the pieces of all faces are put back in face order, so that sub_start (m + 1,)
    is again the CSR index of each face's pieces, and the faces that got pieces
    are marked TRI_CLIP.  Returns the merged (out_clip, out_f, out_b, sub_faces,
    sub_id, sub_start).
    """
    from .exactclip import clip_faces
    from .kernels.codes import TRI_CLIP, W_MIN
    clip_e, bary, sub_e, id_e, corner_face = clip_faces(pos, M, faces, exact, gx, gy, W_MIN)
    corners = faces[corner_face]                                   # (v, 3) vertices each corner mixes

    def mix(var):
        return np.einsum("vj,vjk->vk", bary, var[corners].astype(np.float64)).astype(np.float32)

    same_back = var_b is var_f
    new_f = mix(var_f)
    new_b = new_f if same_back else mix(var_b)
    all_faces = np.concatenate([sub_faces.astype(np.int64), sub_e + n + len(out_clip)])
    all_id = np.concatenate([sub_id.astype(np.int64), id_e])
    order = np.argsort(all_id, kind="stable")
    m = len(faces)
    sub_start = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(all_id, minlength=m), out=sub_start[1:])
    state[np.unique(id_e)] = TRI_CLIP
    return (np.concatenate([out_clip, clip_e]), np.concatenate([out_f, new_f]), np.concatenate([out_b, new_b]),
            all_faces[order].astype(np.int32), all_id[order].astype(np.int32), sub_start)


def rasterize_lines(points, segments, depth, lbuf, matrix, half_width, cue=None,
                    depth_test: bool = True, code=None) -> int:
    """Draw segments (s, 2) between points (n, 3) mapped by matrix (4, 4) to clip space.

    depth (H, W) float32 is the sample grid's depth buffer (NDC z, shared
    with the triangles); lbuf (H, W) float32 receives, at every line sample
    drawn, 2k + q: the segment's colour code k (code (s,) int, default 0: an
    index into the shade stage's line colour table) and its interpolated cue
    value q (cue (n,), default 0), and keeps -1 elsewhere.  Segments are
    clipped at the near and far planes; a sample is a line sample when its
    centre is within half_width samples (a scalar, or one per segment) of the
    projected segment, and it is drawn only where its depth is strictly
    smaller than the buffer's (with depth_test).  Segments are drawn in
    order.  Returns the samples drawn.
    """
    from .kernels import registry
    if depth.dtype != np.float32 or lbuf.dtype != np.float32 or depth.shape != lbuf.shape:
        raise ValueError("depth and lbuf must be float32 buffers of one shape")
    H, W = depth.shape
    pos, seg, cue, code, hw, _ = _line_inputs(points, segments, cue, code, half_width, None, matrix, 1, W, H)
    return int(registry.get()._raster_lines(pos, np.ascontiguousarray(matrix, dtype=np.float64), seg, cue, code, hw,
                                            int(W), int(H), depth, lbuf, bool(depth_test)))


def _line_inputs(points, segments, cue, code, half_width, colors, matrix, scale, W, H):
    """The checked, contiguous inputs of the line kernels on a W x H sample grid: (pos, seg, cue,
    code, hw, lcol), hw the half widths times scale (samples per pixel), one per segment, and
    lcol the colour table ((1, 3) zeros without colors).  Segments that cross the view from
    very far are clipped exactly first (see surfcli.exactclip), their codes and widths kept."""
    pos = np.ascontiguousarray(points, dtype=np.float64)
    seg = np.ascontiguousarray(segments, dtype=np.int32).reshape(-1, 2)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {pos.shape}")
    if len(seg) and (seg.min() < 0 or seg.max() >= len(pos)):
        raise ValueError("segment indices out of range")
    s = len(seg)
    cue = np.zeros(len(pos)) if cue is None else np.ascontiguousarray(cue, dtype=np.float64)
    if cue.shape != (len(pos),):
        raise ValueError("cue must have one value per point")
    code = np.zeros(s, dtype=np.int32) if code is None else np.ascontiguousarray(code, dtype=np.int32).reshape(-1)
    if code.shape != (s,):
        raise ValueError("code must have one value per segment")
    if s and code.min() < 0:
        raise ValueError("line colour codes must be >= 0")
    hw = np.asarray(half_width, dtype=np.float64)
    hw = np.full(s, float(hw) * scale) if hw.ndim == 0 else np.ascontiguousarray(hw.reshape(-1) * scale)
    if hw.shape != (s,):
        raise ValueError("half_width must be a scalar or one value per segment")
    if s and not (np.isfinite(hw).all() and hw.min() >= 0):
        raise ValueError("half widths must be finite and >= 0")
    if colors is None:
        lcol = np.zeros((1, 3), dtype=np.float32)
    else:
        lcol = _line_colors(colors)
        if s and code.max() >= len(lcol):
            raise ValueError(f"line colour code {int(code.max())} is beyond the {len(lcol)} colours")
    from .exactclip import split_far_segments
    gx, gy = _guard_band(W, H)
    new_pos, new_seg, new_cue = split_far_segments(pos, seg, matrix, gx, gy, cue)
    if new_seg is not seg:
        # some segment was clipped exactly (or dropped): again on a copy with each segment's own
        # two points, carrying the segment's index as the value (constant along it, so exact)
        own = pos[seg.reshape(-1)]
        own_seg = np.arange(2 * s, dtype=np.int32).reshape(s, 2)
        ids = np.repeat(np.arange(s, dtype=np.float64), 2)
        new_pos, new_seg, new_cue = split_far_segments(own, own_seg, matrix, gx, gy, cue[seg.reshape(-1)])
        _, seg2, new_ids = split_far_segments(own, own_seg, matrix, gx, gy, ids)
        keep = new_ids[seg2[:, 0]].astype(np.int64)
        code = np.ascontiguousarray(code[keep])
        hw = np.ascontiguousarray(hw[keep])
    return new_pos, new_seg, new_cue, code, hw, lcol


def _line_colors(colors) -> np.ndarray:
    lcol = np.ascontiguousarray(colors, dtype=np.float32)
    if lcol.ndim != 2 or lcol.shape[1] != 3 or len(lcol) == 0:
        raise ValueError(f"line colours must have shape (c, 3), c >= 1, got {lcol.shape}")
    return lcol


def line_table(program) -> np.ndarray:
    """(1, 3) float32: the program's one line colour (uni[U_LINE:]) as the table of line code 0."""
    from .kernels.program import U_LINE
    return np.ascontiguousarray(np.asarray(program.uni[U_LINE:U_LINE + 3], dtype=np.float32).reshape(1, 3))


NO_BACKGROUND = np.zeros((0, 0, 3), dtype=np.float32)


def _background(background, width, height) -> np.ndarray:
    """The shade stage's bgimg: (height, width, 3) float32, or the (0, 0, 3) "none"."""
    if background is None:
        return NO_BACKGROUND
    bg = np.ascontiguousarray(background, dtype=np.float32)
    if bg.shape != (int(height), int(width), 3):
        raise ValueError(f"background must have shape ({int(height)}, {int(width)}, 3), got {bg.shape}")
    return bg


LINE_CHUNK = 8192             # segments set up and binned per piece of work (fewer: one piece, no threads)


def _tile_lines(kr, lines, M, W, H, tile_w, tile_h, n_tx, n_tiles, workers):
    """(L, line_start, line_bins, lcol) for :func:`surfcli.kernels.fill._draw_tiles`: the segments
    set up (clipped and projected once), and binned to the tiles they may touch, each tile's in
    input order (pieces of segments counted, then placed, as the triangles are)."""
    from .kernels.program import LC
    if lines is None:
        return np.zeros((0, LC)), np.zeros(n_tiles + 1, dtype=np.int64), np.zeros(0, dtype=np.int32), \
            np.zeros((1, 3), dtype=np.float32)
    pos, seg, cue, code, hw, lcol = lines
    s = len(seg)
    L = np.empty((s, LC))
    pieces = chunks(s, 4 * workers.threads, LINE_CHUNK)
    workers.map(lambda lo, hi: kr._setup_lines(pos, M, seg, cue, code, hw, W, H, L, lo, hi), pieces)
    counts = np.zeros((len(pieces), n_tiles), dtype=np.int64)
    none = np.zeros(1, dtype=np.int64)
    no_bins = np.zeros(1, dtype=np.int32)
    workers.map(lambda c, lo, hi: kr._bin_lines(L, lo, hi, W, H, tile_w, tile_h, n_tx, counts[c], none, no_bins,
                                                False), [(c, lo, hi) for c, (lo, hi) in enumerate(pieces)])
    line_start = np.zeros(n_tiles + 1, dtype=np.int64)
    np.cumsum(counts.sum(axis=0), out=line_start[1:])
    cursor = np.ascontiguousarray(line_start[None, :-1] + np.cumsum(counts, axis=0) - counts)
    line_bins = np.empty(int(line_start[-1]), dtype=np.int32)
    workers.map(lambda c, lo, hi: kr._bin_lines(L, lo, hi, W, H, tile_w, tile_h, n_tx, none, cursor[c], line_bins,
                                                True), [(c, lo, hi) for c, (lo, hi) in enumerate(pieces)])
    return L, line_start, line_bins, lcol
