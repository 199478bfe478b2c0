"""Colour parsing for the command line and the API: names, hex codes, R,G,B triples, CSS functions.

This module owns the colour vocabulary of surfcli.  :func:`parse_rgba` turns
one user-written colour into (4,) float64 RGBA in [0, 1], :func:`parse_color`
into its (3,) RGB part, and :func:`to_uint8` turns such floats into 8-bit
channel values.

Accepted forms (case-insensitive; surrounding whitespace is ignored):

* every CSS colour name (the 148 of CSS Color Module Level 4, ``green`` is
  #008000 and ``lime`` #00ff00, ``rebeccapurple`` included), from Pillow's
  :data:`PIL.ImageColor.colormap` (Pillow comes with imageio), not a table of
  our own; spaces, ``-`` and ``_`` inside a name are ignored, so
  ``light gray`` = ``light-gray`` = ``lightgray``;
* ``#rgb``, ``#rgba`` (each digit doubled: ``#f80`` = ``#ff8800``),
  ``#rrggbb`` and ``#rrggbbaa``;
* ``R,G,B`` or ``R,G,B,A``: finite floats in [0, 1], e.g. ``0.2,0.4,0.8``;
* the CSS functions Pillow reads: ``rgb(255, 128, 0)``, ``rgb(100%, 50%, 0%)``,
  ``rgba(255, 128, 0, 128)``, ``hsl(120, 100%, 50%)``, ``hsv(...)``.

An alpha below 1 is kept (``parse_rgba``) for the opacity it stands for.
"""

from __future__ import annotations

import functools
import math
import re
from types import MappingProxyType

import numpy as np

_HEX_RE = re.compile(r"#([0-9a-f]{3,4}|[0-9a-f]{6}|[0-9a-f]{8})")
_NAME_JUNK_RE = re.compile(r"[\s_\-]+")
_FUNCTION_RE = re.compile(r"(rgba?|hsla?|hsv|hsb)\s*\(.*\)")

_ACCEPTED = ("a CSS colour name (e.g. red, skyblue, rebeccapurple), #rgb, #rgba, #rrggbb, #rrggbbaa, "
             "R,G,B[,A] with numbers in [0,1] (e.g. 0.2,0.4,0.8), or rgb(255,128,0) / hsl(120,100%,50%)")


def __getattr__(name):
    if name == "COLOR_NAMES":      # read from Pillow on first use: importing this module stays light
        return _names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@functools.cache
def _names() -> MappingProxyType:
    """Colour name -> ``#rrggbb`` (read-only), every CSS name Pillow knows."""
    from PIL import ImageColor
    return MappingProxyType({name.lower(): code.lower() for name, code in ImageColor.colormap.items()
                             if isinstance(code, str) and _HEX_RE.fullmatch(code.lower())})


def _bad(text: str, why: str = "") -> ValueError:
    reason = f" ({why})" if why else ""
    return ValueError(f"invalid colour {text!r}{reason}; expected {_ACCEPTED}")


def _from_hex(digits: str) -> np.ndarray:
    if len(digits) in (3, 4):
        digits = "".join(ch * 2 for ch in digits)
    if len(digits) == 6:
        digits += "ff"
    return np.array([int(digits[i:i + 2], 16) for i in (0, 2, 4, 6)], dtype=np.float64) / 255.0


def _close_names(key: str) -> str:
    import difflib
    close = difflib.get_close_matches(key, sorted(_names()), n=2, cutoff=0.75)
    return f"; did you mean {' or '.join(close)}?" if close else ""


def parse_rgba(text: str) -> np.ndarray:
    """Parse one colour written by a user into (4,) float64 RGBA, each channel in [0, 1].

    Raises ValueError with a one-line message quoting ``text`` and listing
    the accepted forms (see the module docstring).
    """
    if not isinstance(text, str):
        raise _bad(repr(text), "not a string")
    s = text.strip().lower()
    if not s:
        raise _bad(text, "empty")
    if s.startswith("#"):
        m = _HEX_RE.fullmatch(s)
        if m is None:
            raise _bad(text, "hex colours need 3, 4, 6 or 8 hex digits after '#'")
        return _from_hex(m.group(1))
    if _FUNCTION_RE.fullmatch(s):
        from PIL import ImageColor
        try:
            values = ImageColor.getrgb(s)
        except ValueError:
            raise _bad(text, "not a colour function Pillow reads") from None
        rgba = np.array(list(values) + [255] * (4 - len(values)), dtype=np.float64) / 255.0
        return np.clip(rgba, 0.0, 1.0)
    if "," in s:
        parts = [p.strip() for p in s.split(",")]
        if len(parts) not in (3, 4):
            raise _bad(text, f"R,G,B needs 3 numbers (4 with alpha), got {len(parts)}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise _bad(text, "R,G,B parts must be numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise _bad(text, "R,G,B parts must be finite")
        if not all(0.0 <= v <= 1.0 for v in values):
            raise _bad(text, "R,G,B parts must lie in [0,1] (write 255,128,0 as rgb(255,128,0))")
        return np.array(values + [1.0] * (4 - len(values)), dtype=np.float64)
    key = _NAME_JUNK_RE.sub("", s)
    hex_code = _names().get(key)
    if hex_code is None:
        raise _bad(text, "unknown colour name" + _close_names(key))
    return _from_hex(hex_code[1:])


def parse_color(text: str) -> np.ndarray:
    """Parse one colour written by a user: (3,) float64 RGB in [0, 1] (any alpha is dropped).

    Raises ValueError like :func:`parse_rgba`.
    """
    return parse_rgba(text)[:3]


def coerce_rgba(value, what: str = "colour") -> tuple[float, float, float, float]:
    """A colour as text or as 3 or 4 numbers in [0, 1] -> an RGBA tuple of floats; ValueError naming ``what``."""
    if isinstance(value, str):
        try:
            return tuple(float(c) for c in parse_rgba(value))
        except ValueError as exc:
            raise ValueError(f"{what}: {exc}") from None
    try:
        values = [float(c) for c in value]
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be colour text (e.g. 'steelblue', '#4682b4') or 3 or 4 numbers "
                         f"in [0, 1], got {value!r}") from None
    if len(values) not in (3, 4) or not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in values):
        raise ValueError(f"{what} must be 3 or 4 numbers in [0, 1] (R, G, B[, A]), got {value!r}")
    return tuple(values + [1.0] * (4 - len(values)))


def to_uint8(rgb) -> np.ndarray:
    """Convert [0, 1] colour floats to 8-bit channel values.

    Parameters
    ----------
    rgb : array_like
        Any shape (e.g. (3,), (k, 3), (h, w, 3)), float; values outside
        [0, 1] are clipped, NaN becomes 0.

    Returns
    -------
    np.ndarray
        Same shape, uint8: ``round(255 * clip(rgb, 0, 1))``.
    """
    a = np.asarray(rgb, dtype=np.float64)
    a = np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=0.0)
    return np.rint(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)
