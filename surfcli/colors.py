"""Colour parsing for the command line: names, hex codes and R,G,B triples.

This module owns the colour vocabulary of surfcli.  :func:`parse_color` turns
one user-written colour into an RGB triple, (3,) float64 in [0, 1], and
:func:`to_uint8` turns such floats into 8-bit channel values.

Accepted forms (case-insensitive; surrounding whitespace is ignored):

* a name from :data:`COLOR_NAMES` (CSS / X11 basic names, CSS values, so
  ``green`` is #008000 and ``lime`` is #00ff00); spaces, ``-`` and ``_``
  inside a name are ignored, so ``light gray`` = ``light-gray`` = ``lightgray``;
* ``#rgb`` (each digit doubled: ``#f80`` = ``#ff8800``) and ``#rrggbb``;
* ``R,G,B``: three finite floats in [0, 1], e.g. ``0.2,0.4,0.8``; spaces
  around the numbers are allowed.
"""

from __future__ import annotations

import math
import re
from types import MappingProxyType

import numpy as np

#: Colour name -> ``#rrggbb`` (read-only mapping).
COLOR_NAMES = MappingProxyType({
    "black": "#000000",
    "white": "#ffffff",
    "red": "#ff0000",
    "green": "#008000",
    "blue": "#0000ff",
    "yellow": "#ffff00",
    "cyan": "#00ffff",
    "aqua": "#00ffff",
    "magenta": "#ff00ff",
    "fuchsia": "#ff00ff",
    "gray": "#808080",
    "grey": "#808080",
    "orange": "#ffa500",
    "purple": "#800080",
    "brown": "#a52a2a",
    "pink": "#ffc0cb",
    "navy": "#000080",
    "teal": "#008080",
    "olive": "#808000",
    "maroon": "#800000",
    "lime": "#00ff00",
    "silver": "#c0c0c0",
    "gold": "#ffd700",
    "skyblue": "#87ceeb",
    "steelblue": "#4682b4",
    "lightgray": "#d3d3d3",
    "lightgrey": "#d3d3d3",
    "darkgray": "#a9a9a9",
    "darkgrey": "#a9a9a9",
    "dimgray": "#696969",
    "dimgrey": "#696969",
    "slategray": "#708090",
    "slategrey": "#708090",
    "whitesmoke": "#f5f5f5",
    "ivory": "#fffff0",
    "beige": "#f5f5dc",
    "wheat": "#f5deb3",
    "tan": "#d2b48c",
    "khaki": "#f0e68c",
    "chocolate": "#d2691e",
    "coral": "#ff7f50",
    "salmon": "#fa8072",
    "tomato": "#ff6347",
    "crimson": "#dc143c",
    "darkred": "#8b0000",
    "darkorange": "#ff8c00",
    "goldenrod": "#daa520",
    "lightgreen": "#90ee90",
    "forestgreen": "#228b22",
    "seagreen": "#2e8b57",
    "darkgreen": "#006400",
    "turquoise": "#40e0d0",
    "lightblue": "#add8e6",
    "cornflowerblue": "#6495ed",
    "dodgerblue": "#1e90ff",
    "royalblue": "#4169e1",
    "darkblue": "#00008b",
    "indigo": "#4b0082",
    "violet": "#ee82ee",
    "orchid": "#da70d6",
    "lavender": "#e6e6fa",
})

_HEX_RE = re.compile(r"#([0-9a-f]{3}|[0-9a-f]{6})")
_NAME_JUNK_RE = re.compile(r"[\s_\-]+")

_ACCEPTED = ("a colour name (e.g. red, skyblue, lightgray), #rgb, #rrggbb, "
             "or R,G,B with three numbers in [0,1] (e.g. 0.2,0.4,0.8)")


def _bad(text: str, why: str = "") -> ValueError:
    reason = f" ({why})" if why else ""
    return ValueError(f"invalid colour {text!r}{reason}; expected {_ACCEPTED}")


def _from_hex(digits: str) -> np.ndarray:
    if len(digits) == 3:
        digits = "".join(ch * 2 for ch in digits)
    return np.array([int(digits[i:i + 2], 16) for i in (0, 2, 4)], dtype=np.float64) / 255.0


def parse_color(text: str) -> np.ndarray:
    """Parse one colour written by a user.

    Parameters
    ----------
    text : str
        A colour name, ``#rgb``, ``#rrggbb`` or ``R,G,B`` (see the module
        docstring).

    Returns
    -------
    np.ndarray
        (3,) float64, each channel in [0, 1].

    Raises
    ------
    ValueError
        One-line message quoting ``text`` and listing the accepted forms.
    """
    if not isinstance(text, str):
        raise _bad(repr(text), "not a string")
    s = text.strip().lower()
    if not s:
        raise _bad(text, "empty")
    if s.startswith("#"):
        m = _HEX_RE.fullmatch(s)
        if m is None:
            raise _bad(text, "hex colours need 3 or 6 hex digits after '#'")
        return _from_hex(m.group(1))
    if "," in s:
        parts = [p.strip() for p in s.split(",")]
        if len(parts) != 3:
            raise _bad(text, f"R,G,B needs exactly 3 numbers, got {len(parts)}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise _bad(text, "R,G,B parts must be numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise _bad(text, "R,G,B parts must be finite")
        if not all(0.0 <= v <= 1.0 for v in values):
            raise _bad(text, "R,G,B parts must lie in [0,1]")
        return np.array(values, dtype=np.float64)
    key = _NAME_JUNK_RE.sub("", s)
    hex_code = COLOR_NAMES.get(key)
    if hex_code is None:
        raise _bad(text, "unknown colour name")
    return _from_hex(hex_code[1:])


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
