"""Text on images: anti-aliased TrueType labels through Pillow's FreeType.

This module owns the shipped font and everything between a user's string and
its pixels: :func:`clean` makes user text drawable (and bounds its length),
:func:`font` loads the font at a pixel size, :func:`render_mask` gives the
coverage of a text, :func:`measure` its ink box, :func:`fit` shortens it to
a width with "…", and :func:`draw` composites it onto an RGB image.

The font is DejaVu Sans 2.35 (``data/fonts/DejaVuSans.ttf``, matplotlib's
copy; licence in ``data/fonts/LICENSE-DejaVu.txt``), read from the package,
so no system font is needed.  It covers the characters the axes need: the
minus sign U+2212, ×, superscripts ⁰¹²³⁴⁵⁶⁷⁸⁹⁻, π, µ, Greek letters, ∞, ≤,
≥.  A character it lacks (CJK, emoji) draws as the font's missing-glyph box.
Layout is Pillow's BASIC engine (no shaping: left-to-right, one glyph per
character), which needs no libraqm.

Coordinates: pixels, x to the right and y down; pixel (i, j) of an image
(row j, column i) covers [i, i+1) × [j, j+1), so its centre is
(i + 0.5, j + 0.5).  A text's coverage is placed relative to its *anchor
point*, the pen origin on the baseline (Pillow's anchor "ls"): the ink of
"x" is at negative y.  Angle 90 is the text rotated counter-clockwise
(reading bottom to top), the point (x, y) of the upright text going to
(y, −x).  :func:`draw` positions the ink box itself, not the font's line
box, so that the box it returns is exactly where the ink went.

Pillow is imported on first use, not with this module.
"""

from __future__ import annotations

import functools
import importlib.resources
import io
import math
import re

import numpy as np

MAX_TEXT = 1000                 # characters of user text (after clean())
MAX_SIZE = 1000                 # font size in pixels
MAX_MASK_PIXELS = 1 << 26       # rendered coverage beyond this many pixels is refused
ELLIPSIS = "\u2026"
HALO_RADIUS = 2                 # pixels by which a halo extends the ink

_LINE_BREAKS = re.compile(r"\r\n|[\t\n\v\f\r\x1c-\x1f\x85\u2028\u2029]")
_SURROGATES = re.compile(r"[\ud800-\udfff]")
# Other control characters (category Cc) and the bidirectional formatting characters (Cf).
_CONTROLS = re.compile(r"[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")
# The halo's dilation: offsets within HALO_RADIUS pixels (a disk of radius 2: 13 offsets).
_HALO_OFFSETS = tuple((dy, dx) for dy in range(-HALO_RADIUS, HALO_RADIUS + 1)
                      for dx in range(-HALO_RADIUS, HALO_RADIUS + 1)
                      if dx * dx + dy * dy <= HALO_RADIUS * HALO_RADIUS)
_ANCHOR_X = "lmr"
_ANCHOR_Y = "tmb"


def clean(text: str, what: str = "text") -> str:
    """User text -> drawable text.

    Tabs, newlines and other line and field separators become spaces (CR LF
    one space); the remaining control characters (Unicode category Cc) and the
    bidirectional formatting characters (U+061C, U+200E, U+200F,
    U+202A..U+202E, U+2066..U+2069) are removed; lone surrogates (as
    ``os.fsdecode`` makes of undecodable argv bytes) become U+FFFD; the
    result is stripped of surrounding whitespace.  Raises ValueError
    ``"{what} is {n} characters long; at most 1000"`` when the cleaned text
    is longer than :data:`MAX_TEXT`, TypeError when ``text`` is no str.
    """
    if not isinstance(text, str):
        raise TypeError(f"{what} must be a str, not {type(text).__name__}")
    text = _SURROGATES.sub("\ufffd", text)
    text = _LINE_BREAKS.sub(" ", text)
    text = _CONTROLS.sub("", text).strip()
    if len(text) > MAX_TEXT:
        raise ValueError(f"{what} is {len(text)} characters long; at most {MAX_TEXT}")
    return text


def _pixels(size) -> int:
    """A font size in pixels: ``size`` rounded, at least 1; ValueError if not finite or too big."""
    try:
        size = float(size)
    except (TypeError, ValueError):
        raise ValueError(f"font size must be a number, not {size!r}") from None
    if not math.isfinite(size):
        raise ValueError(f"font size must be finite, not {size!r}")
    if size > MAX_SIZE:
        raise ValueError(f"font size is {size:g} pixels; at most {MAX_SIZE}")
    return max(1, int(math.floor(size + 0.5)))


@functools.cache
def _font_bytes() -> bytes:
    return importlib.resources.files("surfcli").joinpath("data", "fonts", "DejaVuSans.ttf").read_bytes()


@functools.lru_cache(maxsize=64)
def _font(pixels: int):
    from PIL import ImageFont
    return ImageFont.truetype(io.BytesIO(_font_bytes()), pixels, layout_engine=ImageFont.Layout.BASIC)


def font(size: float):
    """The shipped font as a PIL ``FreeTypeFont`` at ``size`` pixels (rounded, >= 1), cached.

    BASIC layout.  Raises ValueError for a size that is not finite or above
    :data:`MAX_SIZE`.
    """
    return _font(_pixels(size))


def _check_angle(angle) -> int:
    if angle not in (0, 90):
        raise ValueError(f"text angle must be 0 or 90, not {angle!r}")
    return int(angle)


_EMPTY = np.zeros((0, 0), dtype=np.uint8)
_EMPTY.flags.writeable = False


@functools.lru_cache(maxsize=4096)
def _mask(text: str, pixels: int, angle: int) -> tuple[np.ndarray, int, int]:
    if angle == 90:
        mask, x0, y0 = _mask(text, pixels, 0)
        if mask.size == 0:
            return mask, 0, 0
        rotated = np.ascontiguousarray(np.rot90(mask))
        rotated.flags.writeable = False
        return rotated, y0, -(x0 + mask.shape[1])
    from PIL import Image, ImageDraw
    text = text.replace("\n", " ").replace("\r", " ")    # else ImageDraw lays out several lines
    face = _font(pixels)
    left, top, right, bottom = face.getbbox(text, anchor="ls")
    width, height = right - left, bottom - top
    if width <= 0 or height <= 0:
        return _EMPTY, 0, 0
    if width * height > MAX_MASK_PIXELS:
        raise ValueError(f"text too large to render: {width} × {height} pixels")
    canvas = Image.new("L", (width, height), 0)
    ImageDraw.Draw(canvas).text((-left, -top), text, font=face, fill=255, anchor="ls")
    coverage = np.asarray(canvas, dtype=np.uint8)
    rows = np.flatnonzero(coverage.any(axis=1))
    if rows.size == 0:
        return _EMPTY, 0, 0
    cols = np.flatnonzero(coverage.any(axis=0))
    ink = np.array(coverage[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1])
    ink.flags.writeable = False
    return ink, left + int(cols[0]), top + int(rows[0])


def render_mask(text: str, size: float, angle: int = 0) -> tuple[np.ndarray, int, int]:
    """The coverage of ``text`` at ``size`` pixels, cropped to its ink.

    Returns ``(mask, x0, y0)``: mask (h, w) uint8 coverage 0..255 (read-only,
    cached; every edge row and column has ink), whose top-left pixel is at
    (x0, y0) relative to the anchor point (the pen origin on the baseline;
    see the module docstring; angle 90 rotates it counter-clockwise, exactly).
    Text without ink (empty, spaces) gives a (0, 0) mask and (0, 0).  Newlines
    draw as spaces; pass user text through :func:`clean` first.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, not {type(text).__name__}")
    return _mask(_SURROGATES.sub("\ufffd", text), _pixels(size), _check_angle(angle))


def measure(text: str, size: float, angle: int = 0) -> tuple[int, int, int, int]:
    """The ink box ``(x0, y0, x1, y1)`` of ``text`` relative to its anchor point, x1 and y1 exclusive.

    In pixels, y down; for angle 0 or 90 (see :func:`render_mask`).  Text
    without ink gives (0, 0, 0, 0).  Cached: a repeated label costs a dict
    look-up.
    """
    mask, x0, y0 = render_mask(text, size, angle)
    if mask.size == 0:
        return 0, 0, 0, 0
    h, w = mask.shape
    return x0, y0, x0 + w, y0 + h


def _width(text: str, size: float) -> int:
    x0, _, x1, _ = measure(text, size)
    return x1 - x0


def fit(text: str, size: float, max_width: float) -> str:
    """``text``, or its longest prefix + "…" whose ink is at most ``max_width`` pixels wide.

    Trailing spaces of the prefix are dropped before the "…".  Returns ""
    when not even "…" fits (or ``max_width`` is NaN).  A binary search over
    the prefix length: about log2(len(text)) renderings.
    """
    if _width(text, size) <= max_width:
        return text
    if not _width(ELLIPSIS, size) <= max_width:
        return ""
    fits, too_long = 0, len(text)      # text[:fits] + "…" fits; text[:too_long] (+ "…") does not
    while too_long - fits > 1:
        middle = (fits + too_long) // 2
        if _width(text[:middle].rstrip() + ELLIPSIS, size) <= max_width:
            fits = middle
        else:
            too_long = middle
    return text[:fits].rstrip() + ELLIPSIS


def _rgb(color, name: str) -> np.ndarray:
    try:
        rgb = np.asarray(color, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers (RGB, 0..1), not {color!r}") from None
    if rgb.shape != (3,) or not np.all(np.isfinite(rgb)):
        raise ValueError(f"{name} must be three finite numbers (RGB, 0..1), not {color!r}")
    return np.clip(rgb, 0.0, 1.0)


@functools.lru_cache(maxsize=1024)
def _halo(text: str, pixels: int, angle: int) -> np.ndarray:
    """The coverage dilated by HALO_RADIUS: (h + 4, w + 4) uint8, read-only."""
    mask, _, _ = _mask(text, pixels, angle)
    r = HALO_RADIUS
    h, w = mask.shape
    grown = np.zeros((h + 2 * r, w + 2 * r), dtype=np.uint8)
    for dy, dx in _HALO_OFFSETS:
        window = grown[r + dy:r + dy + h, r + dx:r + dx + w]
        np.maximum(window, mask, out=window)
    grown.flags.writeable = False
    return grown


def _composite(image: np.ndarray, coverage: np.ndarray, left: int, top: int, rgb: np.ndarray) -> None:
    """out = round(out·(1−a) + 255·rgb·a), a = coverage/255, over the part inside the image."""
    height, width = image.shape[:2]
    h, w = coverage.shape
    x0, y0 = max(left, 0), max(top, 0)
    x1, y1 = min(left + w, width), min(top + h, height)
    if x0 >= x1 or y0 >= y1:
        return
    a = coverage[y0 - top:y1 - top, x0 - left:x1 - left, None] / 255.0
    region = image[y0:y1, x0:x1]
    blended = region * (1.0 - a) + (255.0 * rgb) * a
    region[...] = np.clip(np.floor(blended + 0.5), 0, 255).astype(np.uint8)


def _round(v: float) -> int:
    return int(math.floor(v + 0.5))


def draw(image: np.ndarray, text: str, x: float, y: float, size: float, color, anchor: str = "mm",
         angle: int = 0, halo=None) -> tuple[int, int, int, int] | None:
    """Composite anti-aliased ``text`` onto ``image`` (H, W, 3) uint8, in place.

    ``color`` and ``halo``: RGB, three floats 0..1 (clipped).  ``anchor``:
    two letters as Pillow's, horizontal l/m/r then vertical t/m/b, applied to
    the *ink box* of the (rotated) text: "lt" puts its top-left corner at
    (x, y), "mm" centres it on (x, y), "rb" puts its bottom-right corner
    there; the box lands on whole pixels (edges at round(x), or the centre
    within half a pixel).  ``angle``: 0, or 90 for text reading bottom to
    top.  ``halo``: if given, the ink dilated by 2 pixels is drawn first in
    that colour (for labels over lines).

    Returns the box ``(x0, y0, x1, y1)`` in image pixels (x1, y1 exclusive)
    of everything drawn, the halo included, even where it falls outside the
    image (such parts are clipped); None for text without ink (nothing is
    drawn).  Raises ValueError for a bad image, colour, anchor, angle or size.
    """
    if not (isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[2] == 3
            and image.dtype == np.uint8):
        raise ValueError("image must be an (H, W, 3) uint8 array")
    rgb = _rgb(color, "color")
    halo_rgb = None if halo is None else _rgb(halo, "halo")
    if not (isinstance(anchor, str) and len(anchor) == 2
            and anchor[0] in _ANCHOR_X and anchor[1] in _ANCHOR_Y):
        raise ValueError(f"anchor must be l/m/r then t/m/b, e.g. 'mm', not {anchor!r}")
    x, y = float(x), float(y)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"text position must be finite, not ({x!r}, {y!r})")
    mask, _, _ = render_mask(text, size, angle)
    if mask.size == 0:
        return None
    h, w = mask.shape
    left = {"l": _round(x), "m": _round(x - w / 2), "r": _round(x) - w}[anchor[0]]
    top = {"t": _round(y), "m": _round(y - h / 2), "b": _round(y) - h}[anchor[1]]
    if halo_rgb is not None:
        key = _SURROGATES.sub("\ufffd", text), _pixels(size), int(angle)
        _composite(image, _halo(*key), left - HALO_RADIUS, top - HALO_RADIUS, halo_rgb)
        r = HALO_RADIUS
        box = (left - r, top - r, left + w + r, top + h + r)
    else:
        box = (left, top, left + w, top + h)
    _composite(image, mask, left, top, rgb)
    return box
