"""The overlay of a plot: axes, labels, title, colour bar, key and contour lines, around the render.

:func:`prepare` runs before the surface is rasterized.  It decides the picture's
layout -- the title's strip at the top, the colour bar's or key's column at the
right, the plot area left for the 3-D view -- asks :mod:`surfcli.axes` for the
camera and the axes' lines, computes the contour lines (:mod:`surfcli.contours`),
and paints the panes into a background image.  The lines (world space) and the
background go to the raster with the surface, so the surface hides what lies
behind it at every sample.  :meth:`Overlay.finish` then writes the text, the
colour bar and the key onto the resolved image, and returns the record that
``--axes-out`` writes and ``Frame.axes`` holds (see :func:`Overlay.record`).

Text is anti-aliased TrueType (:mod:`surfcli.text`, the shipped DejaVu Sans).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .axes import PAD, AxesLayout

DEFAULT_TEXT_COLOR = (0.0, 0.0, 0.0)
DEFAULT_CONTOUR_COLOR = (0.1, 0.1, 0.1)
#: the key's colours for several surfaces: matplotlib's "tab10" qualitative palette
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
           "#bcbd22", "#17becf")
MARGIN = 0.02                   # of the image's smaller side, at least 2 pixels, around everything
TITLE_SCALE = 1.2               # the title's size, times the tick labels'
BAR_TICK = 4.0                  # pixels: the colour bar's tick marks


def palette(n: int) -> list[tuple[float, float, float]]:
    """n colours of the qualitative palette (repeating after 10)."""
    from .colors import coerce_rgba
    return [tuple(coerce_rgba(PALETTE[i % len(PALETTE)])[:3]) for i in range(n)]


@dataclass
class TextItem:
    text: str
    x: float
    y: float
    size: float
    anchor: str = "mm"
    angle: int = 0
    halo: tuple | None = None
    bbox: tuple | None = None


@dataclass
class Colorbar:
    table: np.ndarray            # (256, 3) float32
    lo: float
    hi: float
    box: tuple                   # (x0, y0, x1, y1) pixel rows/columns of the bar, x1, y1 exclusive
    ticks: list                  # (value, label, TextItem, y pixel)
    items: list                  # offset text, colour-bar label


@dataclass
class Legend:
    entries: list                # (TextItem, rgb, (x0, y0, x1, y1) swatch)
    box: tuple


@dataclass
class Overlay:
    """What a render draws around its surface (see the module docstring)."""
    camera: object
    points: np.ndarray           # (k, 3) float64 world: every overlay line's ends
    segments: np.ndarray         # (s, 2) int32
    code: np.ndarray             # (s,) int32 into colors
    width: np.ndarray            # (s,) float64 pixels
    colors: np.ndarray           # (c, 3) float32
    background: np.ndarray | None      # (H, W, 3) float32: the panes over the background colour, or None
    text_color: tuple = DEFAULT_TEXT_COLOR
    axes: AxesLayout | None = None
    title: TextItem | None = None
    colorbar: Colorbar | None = None
    legend: Legend | None = None
    contour_labels: list = field(default_factory=list)   # (level value, label, points (q, 3) world) candidates
    contour_font: float = 0.0
    halo: tuple = (1.0, 1.0, 1.0)      # behind contour labels: the background colour
    record_: dict | None = None

    @property
    def has_lines(self) -> bool:
        return len(self.segments) > 0

    def finish(self, image: np.ndarray, depth=None) -> dict:
        """Draw the text, colour bar and key onto image ((H, W, 3 or 4) uint8, in place); the record.

        depth: a callable giving the frame's eye depth map, needed only for contour labels (a label is
        written where its contour is visible)."""
        from . import text as T
        rec: dict = {"ticks": []}
        color = self.text_color
        if self.axes is not None:
            for lab in self.axes.labels:
                bbox = _draw(image, lab.text, lab.centre[0], lab.centre[1], lab.size, color)
                if lab.kind == "tick":
                    px = _pixel(self.camera, lab.world)
                    rec["ticks"].append({"axis": lab.axis, "value": float(lab.value), "label": lab.text,
                                         "world": [float(v) for v in lab.world], "pixel": px,
                                         "bbox": _box(bbox)})
                else:
                    rec.setdefault("labels", []).append({"axis": lab.axis, "kind": lab.kind, "text": lab.text,
                                                         "bbox": _box(bbox)})
        if self.title is not None:
            t = self.title
            bbox = _draw(image, t.text, t.x, t.y, t.size, color, anchor=t.anchor)
            rec["title"] = {"text": t.text, "bbox": _box(bbox)}
        if self.colorbar is not None:
            rec["colorbar"] = _draw_colorbar(image, self.colorbar, color)
        if self.legend is not None:
            rec["legend"] = _draw_legend(image, self.legend, color)
        if self.contour_labels and depth is not None:
            rec["contour_labels"] = _draw_contour_labels(image, self, depth(), T)
        self.record_ = rec
        return rec


def _box(bbox) -> list | None:
    return None if bbox is None else [int(v) for v in bbox]


def _pixel(camera, world) -> list:
    from .axes import pixels
    p = pixels(camera, np.asarray(world, dtype=np.float64)[None])[0]
    return [float(p[0]), float(p[1])]


def _draw(image, text, x, y, size, color, anchor="mm", angle=0, halo=None):
    """text.draw on an RGB or RGBA image (the alpha channel takes the text's coverage)."""
    from . import text as T
    if image.shape[2] == 3:
        return T.draw(image, text, x, y, size, color, anchor=anchor, angle=angle, halo=halo)
    mask, ox, oy = T.render_mask(text, size, angle)
    bbox = T.draw(np.zeros((0, 0, 3), dtype=np.uint8), text, x, y, size, color, anchor=anchor, angle=angle)
    if bbox is None:
        return None
    _composite_rgba(image, mask, bbox[0], bbox[1], color)
    return bbox


def _composite_rgba(image, mask, x0, y0, color) -> None:
    """Composite coverage mask (h, w) u1 of color at (x0, y0) over an RGBA uint8 image (straight alpha)."""
    h, w = mask.shape
    H, W = image.shape[:2]
    a0, b0 = max(0, -y0), max(0, -x0)
    a1, b1 = min(h, H - y0), min(w, W - x0)
    if a1 <= a0 or b1 <= b0:
        return
    cov = mask[a0:a1, b0:b1].astype(np.float64)[..., None] / 255.0
    region = image[y0 + a0:y0 + a1, x0 + b0:x0 + b1].astype(np.float64) / 255.0
    alpha = region[..., 3:4]
    out_a = cov + alpha * (1.0 - cov)
    with np.errstate(invalid="ignore", divide="ignore"):
        rgb = (np.asarray(color, dtype=np.float64)[:3] * cov + region[..., :3] * alpha * (1.0 - cov)) / out_a
    rgb = np.where(out_a > 0, rgb, 0.0)
    image[y0 + a0:y0 + a1, x0 + b0:x0 + b1, :3] = np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
    image[y0 + a0:y0 + a1, x0 + b0:x0 + b1, 3:4] = np.clip(out_a * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _fill(image, x0, y0, x1, y1, rgb) -> None:
    """Fill pixel columns x0..x1 and rows y0..y1 (exclusive, clipped) with an opaque colour."""
    H, W = image.shape[:2]
    x0, x1 = max(0, int(x0)), min(W, int(x1))
    y0, y1 = max(0, int(y0)), min(H, int(y1))
    if x1 <= x0 or y1 <= y0:
        return
    image[y0:y1, x0:x1, :3] = rgb
    if image.shape[2] == 4:
        image[y0:y1, x0:x1, 3] = 255


def _to_bytes(rgb) -> np.ndarray:
    """Colours in [0, 1] -> uint8, rounded as the renderer rounds (v * 255 + 0.5, clamped)."""
    v = np.asarray(rgb, dtype=np.float32).astype(np.float64)
    return np.clip(np.floor(v * 255.0 + 0.5), 0, 255).astype(np.uint8)


def _draw_colorbar(image, bar: Colorbar, color) -> dict:
    x0, y0, x1, y1 = bar.box
    h = y1 - y0
    rows = np.arange(h)
    t = (h - (rows + 0.5)) / h                        # 1 at the top row, 0 at the bottom
    idx = np.minimum((t * len(bar.table)).astype(np.int64), len(bar.table) - 1)
    colours = _to_bytes(bar.table)[idx]
    H, W = image.shape[:2]
    ys = slice(max(0, y0), min(H, y1))
    xs = slice(max(0, x0), min(W, x1))
    if ys.stop > ys.start and xs.stop > xs.start:
        image[ys, xs, :3] = colours[ys.start - y0:ys.stop - y0, None, :]
        if image.shape[2] == 4:
            image[ys, xs, 3] = 255
    edge = _to_bytes(color)
    _fill(image, x0 - 1, y0 - 1, x1 + 1, y0, edge)       # the outline, just outside the bar
    _fill(image, x0 - 1, y1, x1 + 1, y1 + 1, edge)
    _fill(image, x0 - 1, y0, x0, y1, edge)
    _fill(image, x1, y0, x1 + 1, y1, edge)
    ticks = []
    for value, label, item, y in bar.ticks:
        yy = int(math.floor(y))
        _fill(image, x1 + 1, yy, x1 + 1 + BAR_TICK, yy + 1, edge)
        bbox = _draw(image, item.text, item.x, item.y, item.size, color, anchor=item.anchor)
        ticks.append({"value": float(value), "label": label, "pixel": [float(x1), float(y)], "bbox": _box(bbox)})
    out = {"bbox": [int(x0), int(y0), int(x1), int(y1)], "ticks": ticks}
    for item in bar.items:
        bbox = _draw(image, item.text, item.x, item.y, item.size, color, anchor=item.anchor, angle=item.angle)
        out.setdefault("labels", []).append({"text": item.text, "bbox": _box(bbox)})
    return out


def _draw_legend(image, legend: Legend, color) -> dict:
    x0, y0, x1, y1 = legend.box
    grey = _to_bytes((0.8, 0.8, 0.8))
    _fill(image, x0, y0, x1, y0 + 1, grey)
    _fill(image, x0, y1 - 1, x1, y1, grey)
    _fill(image, x0, y0, x0 + 1, y1, grey)
    _fill(image, x1 - 1, y0, x1, y1, grey)
    entries = []
    for item, rgb, (sx0, sy0, sx1, sy1) in legend.entries:
        _fill(image, sx0, sy0, sx1, sy1, _to_bytes(rgb))
        bbox = _draw(image, item.text, item.x, item.y, item.size, color, anchor=item.anchor)
        entries.append({"text": item.text, "color": "#{:02x}{:02x}{:02x}".format(*_to_bytes(rgb)),
                        "bbox": _box(bbox), "swatch": [int(sx0), int(sy0), int(sx1), int(sy1)]})
    return {"bbox": [int(x0), int(y0), int(x1), int(y1)], "entries": entries}


def _draw_contour_labels(image, ov: Overlay, depth_map: np.ndarray, T) -> list:
    """Each level's value written on its longest visible stretch of line, where the label's box is free."""
    from .axes import pixels
    boxes = []
    if ov.axes is not None:
        for lab in ov.axes.labels:
            half = lab.half
            boxes.append((lab.centre[0] - half[0], lab.centre[1] - half[1], lab.centre[0] + half[0],
                          lab.centre[1] + half[1]))
    H, W = depth_map.shape
    cam = ov.camera
    v = cam.view
    out = []
    size = ov.contour_font
    for value, label, pts in ov.contour_labels:
        if len(pts) < 2:
            continue
        px = pixels(cam, pts)
        ink = T.measure(label, size)
        lw, lh = ink[2] - ink[0], ink[3] - ink[1]
        eye = -(pts @ v[2, :3] + v[2, 3])
        ii = np.clip(np.floor(px[:, 0]).astype(np.int64), 0, W - 1)
        jj = np.clip(np.floor(px[:, 1]).astype(np.int64), 0, H - 1)
        inside = (px[:, 0] >= 0) & (px[:, 0] < W) & (px[:, 1] >= 0) & (px[:, 1] < H)
        d = depth_map[jj, ii]
        visible = inside & np.isfinite(d) & (eye <= d * (1 + 1e-3) + 1e-9 * abs(d))
        # candidate: the middle of a run of visible points whose screen length is at least twice the label
        best = None
        n = len(px)
        i = 0
        while i < n:
            if not visible[i]:
                i += 1
                continue
            j = i
            while j + 1 < n and visible[j + 1]:
                j += 1
            seg = np.hypot(*np.diff(px[i:j + 1], axis=0).T) if j > i else np.zeros(0)
            length = float(seg.sum())
            if length >= 2.0 * lw and (best is None or length > best[0]):
                cum = np.concatenate([[0.0], np.cumsum(seg)])
                m = i + int(np.searchsorted(cum, length / 2))
                best = (length, min(m, j))
            i = j + 1
        if best is None:
            continue
        cx, cy = px[best[1]]
        box = (cx - lw / 2 - 1, cy - lh / 2 - 1, cx + lw / 2 + 1, cy + lh / 2 + 1)
        if box[0] < 0 or box[1] < 0 or box[2] > W or box[3] > H:
            continue
        if any(not (box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1]) for b in boxes):
            continue
        bbox = _draw(image, label, cx, cy, size, ov.text_color, halo=ov.halo)
        boxes.append(box)
        out.append({"value": float(value), "label": label, "pixel": [float(cx), float(cy)], "bbox": _box(bbox)})
    return out


# ---------------------------------------------------------------------------
# the layout, before the surface is drawn

def wanted(settings, mesh) -> bool:
    """Whether a render with these settings draws any overlay."""
    return bool(settings.axes != "none" or settings.title or _colorbar_on(settings) or _legend(mesh, settings)
                or settings.contours is not None)


def _colorbar_on(settings) -> bool:
    if settings.colorbar is not None:
        return bool(settings.colorbar)
    return settings.colormap is not None and settings.axes != "none"


def _legend(mesh, settings) -> list:
    entries = mesh.extras.get("legend") or []
    return entries if len(entries) >= 2 and settings.colormap is None else []


def into_region(camera, width: int, height: int, region):
    """A camera framed for a region-sized image, moved into region (x0, y0, x1, y1) of a width x height
    image: the same picture, drawn inside the region (an affine map of normalised device coordinates)."""
    from .camera import Camera
    x0, y0, x1, y1 = (float(v) for v in region)
    rw, rh = x1 - x0, y1 - y0
    a = np.eye(4)
    a[0, 0] = rw / width
    a[0, 3] = (2.0 * x0 + rw) / width - 1.0
    a[1, 1] = rh / height
    a[1, 3] = 1.0 - (2.0 * y0 + rh) / height
    return Camera(int(width), int(height), camera.view.copy(), a @ camera.projection)


def _region(width: int, height: int) -> tuple[float, list]:
    m = float(max(2, round(MARGIN * min(width, height))))
    return m, [m, m, width - m, height - m]


def prepare(mesh, settings, used, scale, data_box, width: int, height: int, sphere, background_rgb, *,
            axes_fit=None, framing=None) -> Overlay | None:
    """The overlay of a render (see the module docstring), or None when it draws none.

    mesh: world space (data x scale); data_box: (lo, hi) (3,) the axes' data ranges; sphere: the
    mesh's bounding sphere (centre, radius); background_rgb: (3,) the background colour.
    axes_fit: (scale, font): the axes drawn at this scale (pixels per eye-plane unit, before zoom) and
    font size, not fitted to this view (the frames of a turntable share them; see
    surfcli.axes.layout's ``fixed_scale``).  framing(width, height) -> Camera: without axes, the
    camera of the plot area (default: surfcli.camera.frame's).
    """
    from . import text as T
    from .axes import default_font_size, layout
    if not wanted(settings, mesh):
        return None
    W, H = int(width), int(height)
    font = float(settings.font_size) if settings.font_size else default_font_size(W, H)
    fixed_scale = None
    if axes_fit is not None and settings.axes != "none" and settings.camera is None:
        fixed_scale, axes_font = (float(v) for v in axes_fit)
    text_color = tuple(settings.text_color[:3]) if settings.text_color is not None else DEFAULT_TEXT_COLOR
    m, region = _region(W, H)
    ov = Overlay(None, np.zeros((0, 3)), np.zeros((0, 2), dtype=np.int32), np.zeros(0, dtype=np.int32),
                 np.zeros(0), np.zeros((0, 3), dtype=np.float32), None, text_color)
    ov.halo = tuple(float(v) for v in np.asarray(background_rgb, dtype=np.float64)[:3])
    # the title's strip
    if settings.title:
        size = TITLE_SCALE * font
        text = T.fit(T.clean(settings.title, "the title"), size, W - 2 * m)
        if text:
            ink = T.measure(text, size)
            h = ink[3] - ink[1]
            ov.title = TextItem(text, W / 2.0, m + h / 2.0, size)
            region[1] = m + h + 2 * PAD
    # the colour bar's or the key's column
    values_range = None
    if _colorbar_on(settings):
        values_range = _value_range(mesh, settings, used)
        ov.colorbar = _plan_colorbar(settings, values_range, font, region, W, m)
        region[2] = ov.colorbar.box[0] - int(round(1.5 * font))
    else:
        entries = _legend(mesh, settings)
        if entries:
            ov.legend = _plan_legend(entries, font, region, W, m)
            region[2] = ov.legend.box[0] - 2 * PAD
    # the plot keeps at least half the image each way: else the column or the title is left out
    # (with a warning when it was asked for, not when it is a default)
    if region[2] - region[0] < 0.5 * (W - 2 * m) and (ov.colorbar is not None or ov.legend is not None):
        if settings.colorbar:
            _warn_left_out(W, H, "colour bar")
        ov.colorbar = ov.legend = None
        region[2] = W - m
    if region[3] - region[1] < 0.5 * (H - 2 * m) and ov.title is not None:
        _warn_left_out(W, H, "title")
        ov.title = None
        region[1] = m
    lines = []                                    # (points, segments, code, width) in world space
    colors: list = []
    if settings.axes != "none":
        lo, hi = data_box
        names = tuple(T.fit(T.clean(n or "", "an axis label"), font, 0.45 * W) for n in
                      (settings.xlabel, settings.ylabel, settings.zlabel))
        ax = layout(lo, hi, scale, W, H, region, style=settings.axes, names=names,
                    font=font if fixed_scale is None else axes_font,
                    azimuth=settings.azimuth, elevation=settings.elevation, fov=settings.fov,
                    ortho=settings.ortho, zoom=settings.zoom, camera=settings.camera, edge_color=text_color,
                    fixed_scale=fixed_scale)
        ov.axes = ax
        ov.camera = ax.camera
        lines.append((ax.points, ax.segments, ax.code, ax.width))
        colors.extend(ax.colors)
        if ax.panes:
            _check_panes_budget(settings, W, H)
            ov.background = _panes(ax.panes, W, H, background_rgb)
    else:
        if settings.camera is not None:
            ov.camera = settings.camera
        elif framing is not None:
            rw, rh = int(round(region[2] - region[0])), int(round(region[3] - region[1]))
            ov.camera = into_region(framing(max(1, rw), max(1, rh)), W, H, region)
        else:
            from .camera import frame
            rw, rh = int(round(region[2] - region[0])), int(round(region[3] - region[1]))
            cam = frame(mesh.vertices, max(1, rw), max(1, rh), settings.azimuth, settings.elevation, settings.fov,
                        settings.ortho, settings.zoom, used=used)
            ov.camera = into_region(cam, W, H, region)
    if settings.contours is not None:
        c = _contours(mesh, settings, used, data_box, scale, len(colors), font)
        if c is not None:
            pts, segs, code, wid, ccolors, candidates = c
            lines.append((pts, segs, code, wid))
            colors.extend(ccolors)
            ov.contour_labels = candidates
            ov.contour_font = 0.85 * font
    if lines:
        n = 0
        P, S, C, Wd = [], [], [], []
        for pts, segs, code, wid in lines:
            P.append(pts)
            S.append(segs + n)
            C.append(code)
            Wd.append(wid)
            n += len(pts)
        ov.points = np.ascontiguousarray(np.concatenate(P), dtype=np.float64)
        ov.segments = np.ascontiguousarray(np.concatenate(S), dtype=np.int32)
        ov.code = np.ascontiguousarray(np.concatenate(C), dtype=np.int32)
        ov.width = np.ascontiguousarray(np.concatenate(Wd), dtype=np.float64)
    ov.colors = np.asarray(colors, dtype=np.float32).reshape(-1, 3)
    return ov


def _warn_left_out(W: int, H: int, what: str) -> None:
    from .notices import warn
    warn(f"a {W}x{H} image has no room for the {what} beside the plot: it is left out")


def _value_range(mesh, settings, used) -> tuple[float, float]:
    import warnings
    from .render import _clim, color_values
    with warnings.catch_warnings():             # (the surface's own colouring warns about an undefined value)
        warnings.simplefilter("ignore")
        return _clim(color_values(mesh, settings), used, settings)


def _ink_width(text: str, size: float, angle: int = 0) -> int:
    """The width in pixels of a text's ink (surfcli.text.measure), measured once."""
    from . import text as T
    x0, _, x1, _ = T.measure(text, size, angle)
    return x1 - x0


def _plan_colorbar(settings, rng, font, region, W, m) -> Colorbar:
    from . import text as T
    from .colormaps import table
    from .ticks import format_ticks, locate, nonsingular
    lo, hi = rng
    tlo, thi = nonsingular(lo, hi) if lo == hi else (lo, hi)
    top, bottom = region[1], region[3]
    bar_h = max(8, int(round(0.7 * (bottom - top))))
    y0 = int(round(top + ((bottom - top) - bar_h) / 2.0))
    y1 = y0 + bar_h
    bar_w = max(6, int(round(bar_h / 20.0)))
    size = font
    ticks = []
    nbins = int(np.clip(bar_h // (2.5 * size), 1, 9))
    offset = ""
    while nbins >= 1:
        values, step = locate(tlo, thi, nbins)
        fmt = format_ticks(values, step)
        ys = y1 - (values - tlo) / (thi - tlo) * bar_h
        heights = [T.measure(s, size) for s in fmt.labels]
        ok = all(abs(ys[i] - ys[i - 1]) >= (heights[i][3] - heights[i][1] + heights[i - 1][3] - heights[i - 1][1]) / 2 + 2
                 for i in range(1, len(ys)))
        if ok or nbins == 1:
            ticks = list(zip(values, fmt.labels, ys))
            offset = fmt.offset
            break
        nbins -= 1
    label_w = max((_ink_width(s, size) for _, s, _ in ticks), default=0)
    clabel = T.fit(T.clean(settings.clabel, "the colour-bar label"), size, bar_h) if settings.clabel else ""
    clabel_h = _ink_width(clabel, size, 90) if clabel else 0
    width = bar_w + 1 + BAR_TICK + PAD + label_w + ((PAD + clabel_h) if clabel else 0)
    x1 = int(W - m - (width - bar_w))
    x0 = x1 - bar_w
    items = []
    tick_items = []
    for v, s, y in ticks:
        tick_items.append((float(v), s, TextItem(s, x1 + 1 + BAR_TICK + PAD, float(y), size, anchor="lm"), float(y)))
    if offset:
        items.append(TextItem(offset, x0, y0 - 1 - PAD, size, anchor="lb"))
    if clabel:
        items.append(TextItem(clabel, x1 + 1 + BAR_TICK + PAD + label_w + PAD + clabel_h / 2.0, (y0 + y1) / 2.0,
                              size, anchor="mm", angle=90))
    return Colorbar(table(settings.colormap), float(tlo), float(thi), (x0, y0, x1, y1), tick_items, items)


def _plan_legend(entries, font, region, W, m) -> Legend:
    from . import text as T
    size = font
    texts = [T.fit(T.clean(str(t), "a key entry"), size, 0.3 * W) for t, _ in entries]
    widths = [_ink_width(t, size) if t else 0 for t in texts]
    row = int(round(1.6 * size))
    sw = int(round(size))
    lw = int(PAD + sw + PAD + max(widths, default=0) + PAD)
    x0 = int(W - m - lw)
    y0 = int(region[1])
    items = []
    for i, (text, (_, rgb)) in enumerate(zip(texts, entries)):
        cy = y0 + PAD + row * i + row / 2.0
        sx0 = int(x0 + PAD)
        sy0 = int(round(cy - sw / 2.0))
        items.append((TextItem(text, sx0 + sw + PAD, cy, size, anchor="lm"), tuple(rgb), (sx0, sy0, sx0 + sw, sy0 + sw)))
    return Legend(items, (x0, y0, x0 + lw, int(y0 + 2 * PAD + row * len(entries))))


PANES_BYTES = 12 + 4 + 4 + 2        # per pixel: the float32 image, its 2 x 2 coverage mask and sums


def _check_panes_budget(settings, W: int, H: int) -> None:
    from .render import BudgetError, format_bytes, memory_budget
    need = PANES_BYTES * W * H
    if need > memory_budget(settings):
        raise BudgetError(f"--axes panes needs about {format_bytes(need)} for its background image "
                          f"({W}x{H} pixels), over the budget of {format_bytes(memory_budget(settings))}; "
                          "raise it with --max-memory or SURFCLI_MAX_MEMORY, or use --axes box")


def _panes(quads, W: int, H: int, background_rgb) -> np.ndarray:
    """(H, W, 3) float32: the background colour with the panes (pixel polygons) painted over it,
    anti-aliased at 2 x 2 coverage samples per pixel."""
    from PIL import Image, ImageDraw
    from .axes import PANE_COLOR
    bg = np.asarray(background_rgb, dtype=np.float32)[:3]
    S = 2
    mask = Image.new("L", (W * S, H * S), 0)
    draw = ImageDraw.Draw(mask)
    for quad in quads:
        if np.isfinite(quad).all():
            draw.polygon([(float(x) * S - 0.5, float(y) * S - 0.5) for x, y in quad], fill=255)
    cov = np.asarray(mask, dtype=np.uint16).reshape(H, S, W, S).sum(axis=(1, 3)).astype(np.float32) / (255.0 * S * S)
    pane = np.asarray(PANE_COLOR, dtype=np.float32)
    out = np.empty((H, W, 3), dtype=np.float32)
    out[:] = bg
    out += cov[..., None] * (pane - bg)
    return out


def contour_levels(spec, lo: float, hi: float) -> np.ndarray:
    """The levels of --contours: the given ones, or for a count N about N nice values inside (lo, hi)."""
    from .ticks import locate
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        if not hi > lo:
            return np.zeros(0)
        values, _ = locate(lo, hi, int(spec) + 1)
        inside = values[(values > lo) & (values < hi)]
        return inside
    return np.asarray(sorted(spec), dtype=np.float64)


def _contours(mesh, settings, used, data_box, scale, code0: int, font: float):
    """The contour lines of the colour-by value, in world space, with each level's label candidates."""
    from .contours import contour_segments, polylines
    from .render import color_values
    from .ticks import format_ticks, format_value, locate
    values = color_values(mesh, settings)
    finite = values[used.view(bool) & np.isfinite(values)]
    if len(finite) == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    levels = contour_levels(settings.contours, lo, hi)
    if len(levels) == 0:
        return None
    c = contour_segments(mesh.vertices, mesh.faces, values, levels)      # (before the floor is added)
    if len(c.segments) == 0:
        return None
    color = settings.contour_color[:3] if settings.contour_color is not None else DEFAULT_CONTOUR_COLOR
    pts = [c.points]
    segs = [c.segments]
    n = len(c.points)
    if settings.contour_base:
        base = c.points.copy()
        base[:, 2] = float(data_box[0][2]) * float(scale[2])
        pts.append(base)
        segs.append(c.segments + n)
    points = np.concatenate(pts)
    segments = np.concatenate(segs).astype(np.int32)
    code = np.full(len(segments), code0, dtype=np.int32)
    width = np.full(len(segments), 1.0)
    candidates = []
    if settings.contour_labels:
        if isinstance(settings.contours, (int, np.integer)):
            _, step = locate(lo, hi, int(settings.contours) + 1)
            texts = format_ticks(levels, step).labels
        else:
            span = float(np.max(levels) - np.min(levels)) if len(levels) > 1 else abs(float(levels[0])) or 1.0
            texts = [format_value(float(v), span / 10.0 if span > 0 else 1.0) for v in levels]
        for li, chain in polylines(c):
            candidates.append((float(levels[li]), texts[li], c.points[chain]))
    return points, segments, code, width, [tuple(color)], candidates
