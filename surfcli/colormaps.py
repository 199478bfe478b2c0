"""Colour maps for ``--colormap NAME``: the tables, matplotlib's lookup, and ``--clim A:B``.

This module owns the colour-map data and its rules; the kernels only index a
table.  :data:`NAMES` lists the maps; :func:`table` gives one as (256, 3)
float32 RGB in [0, 1]; :func:`lookup` is the plain-numpy statement of
matplotlib's lookup, ``cmap(Normalize(lo, hi)(values))``, that the kernels
are tested against; :func:`parse_clim` reads the value range.

The tables are matplotlib's own (float64, in ``data/colormaps.npz``, written
by ``scripts/make_colormaps.py``; provenance and licences in
``data/LICENSE-colormaps.txt``).  The file is read on first use and cached.
Names are case-insensitive, and every map also exists reversed as
``NAME_r``, as in matplotlib.
"""

from __future__ import annotations

import difflib
import functools
import importlib.resources
import math

import numpy as np

#: The maps, as matplotlib spells them, sorted case-insensitively (the data file's keys).
NAMES: tuple[str, ...] = (
    "cividis", "coolwarm", "cubehelix", "gnuplot", "gnuplot2", "gray", "hot", "inferno", "jet",
    "magma", "plasma", "RdBu", "Spectral", "terrain", "turbo", "viridis",
)
SIZE = 256                                    # entries per table
_BY_KEY = {name.lower(): name for name in NAMES}


@functools.lru_cache(maxsize=1)
def _data() -> dict[str, np.ndarray]:
    """name -> (256, 3) float64 read-only, exactly as stored (read once)."""
    path = importlib.resources.files(__package__).joinpath("data").joinpath("colormaps.npz")
    with path.open("rb") as f, np.load(f, allow_pickle=False) as archive:
        data = {name: archive[name] for name in archive.files}
    if sorted(data, key=str.lower) != list(NAMES):
        raise RuntimeError(f"{path} holds the maps {sorted(data, key=str.lower)}, not {list(NAMES)}")
    for name, rgb in data.items():
        if rgb.shape != (SIZE, 3) or rgb.dtype != np.float64 or not np.all((rgb >= 0) & (rgb <= 1)):
            raise RuntimeError(f"{path}: map {name!r} is not a ({SIZE}, 3) float64 table in [0, 1]")
        rgb.flags.writeable = False
    return data


def _resolve(name: str) -> tuple[str, bool]:
    """'Viridis_R' -> ('viridis', True); ValueError naming the maps if unknown."""
    if not isinstance(name, str):
        raise TypeError(f"a colour map name must be a str, not {type(name).__name__}")
    key = name.strip().lower()
    reverse = key.endswith("_r") and key[:-2] in _BY_KEY
    base = _BY_KEY.get(key[:-2] if reverse else key)
    if base is None:
        close = difflib.get_close_matches(key, list(_BY_KEY) + [k + "_r" for k in _BY_KEY], n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown colour map {name!r}{hint}; known maps: {', '.join(NAMES)} "
                         f"(add _r for the reversed map)")
    return base, reverse


def table(name: str) -> np.ndarray:
    """The map ``name`` as a fresh (256, 3) float32 C-contiguous RGB table in [0, 1].

    ``name`` is case-insensitive; ``NAME_r`` is the map reversed (entry i is
    entry 255 - i of NAME).  Raises ValueError listing :data:`NAMES` for an
    unknown name.  The array is writable and the caller's own.
    """
    base, reverse = _resolve(name)
    rgb = _data()[base]
    return np.ascontiguousarray(rgb[::-1] if reverse else rgb, dtype=np.float32)


def _check_limits(lo, hi, what: str) -> tuple[float, float]:
    """(lo, hi) as floats: finite, lo <= hi (matplotlib's rule), hi - lo finite."""
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{what} must be two numbers, got {lo!r}:{hi!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{what} must be finite, got {lo!r}:{hi!r}")
    if lo > hi:
        raise ValueError(f"{what} {lo!r}:{hi!r} is reversed: the minimum must be less than or "
                         f"equal to the maximum")
    if not math.isfinite(hi - lo):
        raise ValueError(f"{what} {lo!r}:{hi!r} is too wide (its length overflows double precision)")
    return lo, hi


def lookup(values, lo: float, hi: float, cmap: str | np.ndarray) -> np.ndarray:
    """Colours of ``values`` in the map ``cmap`` over the range [lo, hi]: matplotlib's lookup.

    Parameters
    ----------
    values : (...) array-like of floats, computed in float64
    lo, hi : float
        The value range, finite, lo <= hi.
    cmap : str or (N, 3) float array
        A name for :func:`table`, or a table of N >= 1 entries.

    Returns
    -------
    (..., 3) array of the table's dtype (float32 for a name), C-contiguous.

    With t = (v - lo) / (hi - lo), the entry is ⌊t·N⌋, where t = 1 gives
    entry N - 1, values below lo entry 0, and values above hi (+inf
    included) entry N - 1.  When lo == hi every value takes entry 0, as
    matplotlib's Normalize maps it to 0.  NaN gives a row of NaN (the caller
    draws its NaN colour); matplotlib would give its "bad" colour instead,
    and with lo == hi entry 0.
    """
    rgb = table(cmap) if isinstance(cmap, str) else np.asarray(cmap)
    if rgb.ndim != 2 or rgb.shape[1] != 3 or rgb.shape[0] < 1:
        raise ValueError(f"a colour table must be (N, 3) with N >= 1, got shape {rgb.shape}")
    if rgb.dtype not in (np.float32, np.float64):
        rgb = rgb.astype(np.float64)
    lo, hi = _check_limits(lo, hi, "the colour range")
    v = np.asarray(values, dtype=np.float64)
    shape, v = v.shape, v.ravel()
    n = rgb.shape[0]
    nan = np.isnan(v)
    with np.errstate(invalid="ignore", over="ignore"):
        if hi == lo:
            x = np.zeros(v.shape)
        else:
            x = (v - lo) / (hi - lo) * n      # matplotlib's order of operations
        index = np.floor(np.clip(x, 0, n - 1))  # t == 1 (x == n) and above: the last entry
    index[nan] = 0
    out = rgb[index.astype(np.intp)]
    out[nan] = np.nan
    return out.reshape(shape + (3,))


def parse_clim(text) -> tuple[float, float]:
    """``--clim A:B`` -> (A, B) floats, finite, A <= B (A == B colours everything with entry 0).

    ``text`` is ``"A:B"``, where A and B are constant expressions as in the
    other ranges (``"-1:1"``, ``"0:2*pi"``, ``"-1e3:1e3"``), or a pair of
    numbers (A, B) from the Python API.  Text that is not A:B raises
    surfcli.sources.expression.ExpressionError (a ValueError, with the
    column); any other problem a one-line ValueError.
    """
    if isinstance(text, str):
        from .sources.expression import parse_range
        lo, hi = parse_range(text)
    else:
        try:
            lo, hi = text
        except (TypeError, ValueError):
            raise ValueError(f"the colour range must be 'A:B' or a pair of numbers (A, B), got {text!r}") \
                from None
    return _check_limits(lo, hi, "the colour range")
