"""Axis ticks: where they go (:func:`locate`) and what they say (:func:`format_ticks`).

This module owns the choice of "nice" tick values and their label texts for
the axes and the colour bar of 3-D plots.  It states matplotlib's defaults
in plain Python, so that surfcli's axes read like matplotlib's:

* :func:`locate` follows ``MaxNLocator(nbins, steps=[1, 2, 2.5, 5, 10])``:
  the step is ``s × 10^k`` with ``s`` in {1, 2, 2.5, 5}, the smallest such
  step not below ``(hi - lo) / nbins``; the ticks are the multiples of the
  step inside the range.  Like matplotlib (``min_n_ticks=2``), a smaller
  step is taken when that one leaves fewer than two ticks inside the range;
  this can give more than ``nbins + 1`` ticks only for ``nbins == 1`` (at
  most 3).  The values are the correctly rounded decimals ``k·s·10^k``
  (``0.3``, never ``0.30000000000000004``).  A step within 1e-12 of
  ``(hi - lo) / nbins`` counts as covering the range in nbins intervals;
  matplotlib's float products decide such ties either way (-1e-5 .. 1e-5 in
  8 bins: step 2.5e-6 here, 5e-6 in matplotlib, whose 2.5 × 1e-6 falls
  just below 2e-5 / 8).
* :func:`nonsingular` widens an empty range like matplotlib's
  ``Locator.nonsingular`` (``transforms.nonsingular`` with expander 0.05).
* :func:`format_ticks` follows ``ScalarFormatter`` under the default
  rcParams (``axes.formatter.useoffset`` True, ``offset_threshold`` 4,
  ``limits`` (-5, 6), ``unicode_minus`` True, no mathtext): all labels get
  the same number of decimals, the fewest that show every value; a common
  offset is taken out when it saves at least 4 digits; and when the largest
  |value| (or, with an offset, the span of the ticks) has an order of
  magnitude ``n <= -5`` or ``n >= 6`` the labels are mantissas of
  ``10^n``.  Minus signs are U+2212 "−".  The offset text is matplotlib's
  (scale first, then the signed offset) with Unicode superscripts instead of
  "1e6": ``"×10⁶"``, ``"+1×10⁶"``, ``"×10⁻⁸+2.5"``, ``"−1.2345×10⁴"``, but
  the offset with all its digits (matplotlib shows 10 significant ones).  A
  value is ``label × 10^n + offset``.
* :func:`format_value` formats one value with the decimals of a step
  (contour labels, colour-bar ends), scientific values as ``"2.5×10⁻⁶"``.

One difference from matplotlib: with an offset, matplotlib takes the order of
magnitude of the scale from the axis' view interval; :func:`format_ticks`
only sees the ticks and takes it from their span (the same except when the
span and the view interval straddle a power of ten).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from decimal import Decimal

import numpy as np

EXPANDER = 0.05          # nonsingular(): fraction by which an empty range is widened
TINY = 1e-15             # nonsingular(): a range narrower than this × max|end| counts as empty
# Ends below this magnitude count as zero (matplotlib uses 1e6 / TINY × the smallest
# normal float, 2.2e-287, which would turn a 0 .. 1e-300 axis into -0.05 .. 0.05).
ZERO = 1e6 * np.finfo(np.float64).tiny
OFFSET_THRESHOLD = 4     # axes.formatter.offset_threshold
POWER_LIMITS = (-5, 6)   # axes.formatter.limits
MINUS = "\u2212"

# The step mantissas 1, 2, 2.5, 5 as (integer numerator, power-of-ten shift).
_MANTISSAS = ((1, 0), (2, 0), (25, -1), (5, 0))
_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_TOLERANCE = 1e-10       # ticks up to this × the range outside it still count (as matplotlib draws them)
_TIE = 1e-12             # a step this close to (hi - lo) / nbins counts as covering the range


def _finite(value, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, not {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, not {x!r}")
    return x


def _decimal(numerator: int, exponent: int) -> float:
    """The float nearest to ``numerator × 10^exponent`` (exact integer arithmetic)."""
    try:
        if exponent >= 0:
            return float(numerator * 10 ** exponent)
        return numerator / 10 ** (-exponent)       # int / int is correctly rounded
    except OverflowError:
        return math.copysign(math.inf, numerator)


def _pow10(n: int) -> float:
    return _decimal(1, n)


def _widen(lo: float, hi: float, expander: float, tiny: float, zero: float) -> tuple[float, float]:
    """Sorted (lo, hi), widened by ``expander`` when narrower than ``tiny`` × max|end|."""
    if hi < lo:
        lo, hi = hi, lo
    biggest = max(abs(lo), abs(hi))
    if biggest < zero:
        return -expander, expander
    if hi - lo <= biggest * tiny:
        top = np.finfo(np.float64).max
        lo = max(lo - expander * abs(lo), -top)
        hi = min(hi + expander * abs(hi), top)
    return lo, hi


def nonsingular(lo: float, hi: float) -> tuple[float, float]:
    """The range ``lo``..``hi`` sorted, and widened when it is empty.

    As matplotlib's ``Locator.nonsingular``: a range narrower than 1e-15 ×
    its largest |end| becomes ``lo - 0.05|lo|`` .. ``hi + 0.05|hi|``, and
    one at zero becomes -0.05 .. 0.05 (ends below :data:`ZERO`, 2.2e-302,
    count as zero; matplotlib's limit is 2.2e-287).  Non-finite ends raise
    ValueError (matplotlib returns -0.05 .. 0.05 for them).
    """
    lo = _finite(lo, "lo")
    hi = _finite(hi, "hi")
    return _widen(lo, hi, EXPANDER, TINY, ZERO)


def _candidate_steps(raw_half: float) -> list[tuple[int, int, float]]:
    """Nice steps (numerator, exponent, float value) around ``2 × raw_half``, ascending."""
    e0 = math.floor(math.log10(raw_half) + math.log10(2.0))
    steps = []
    for e in range(e0 - 4, e0 + 3):
        for numerator, shift in _MANTISSAS:
            value = _decimal(numerator, e + shift)
            if 0.0 < value < math.inf:
                steps.append((numerator, e + shift, value))
    return steps


def _multiples(lo: float, hi: float, numerator: int, exponent: int, step: float,
               tolerance: float) -> list[float]:
    """The multiples of the step inside [lo - tolerance, hi + tolerance], ascending."""
    first = math.floor(lo / step) - 1
    last = math.ceil(hi / step) + 1
    values = []
    for k in range(first, last + 1):
        v = _decimal(k * numerator, exponent)
        if lo - tolerance <= v <= hi + tolerance:
            values.append(v)
    return values


def locate(lo: float, hi: float, nbins: int) -> tuple[np.ndarray, float]:
    """Nice tick values inside the range ``lo``..``hi`` (either order).

    Returns ``(values, step)``: values (k,) float64 ascending, the multiples
    of ``step`` inside the range (ends kept within 1e-10 × the range), and
    ``step`` = s × 10^n with s in {1, 2, 2.5, 5}: the smallest one not below
    ``(hi - lo) / nbins``, or a smaller one when that leaves fewer than two
    ticks (matplotlib's ``min_n_ticks``).  An empty range is widened first
    (:func:`nonsingular`).  The step is never below 2 ulps of the larger
    |end|, so the values are distinct: a range only a few ulps wide (between
    1e-15 and ~1e-14 of its magnitude, where matplotlib's ``tick_values``
    widens the range by 1e-13 instead) may get a single tick.

    Raises ValueError for non-finite ends or ``nbins < 1``.
    """
    try:
        nbins = operator.index(nbins)
    except TypeError:
        raise ValueError(f"nbins must be an integer, not {nbins!r}") from None
    if nbins < 1:
        raise ValueError(f"nbins must be at least 1, not {nbins}")
    lo, hi = nonsingular(lo, hi)
    finest = 2.0 * math.ulp(max(abs(lo), abs(hi)))  # a finer step would repeat float values
    half = 0.5 * hi - 0.5 * lo                     # half the width: finite even for ±1.7e308
    raw_half = half / nbins
    tolerance = 2.0 * _TOLERANCE * half
    steps = [s for s in _candidate_steps(max(raw_half, 0.5 * finest)) if s[2] >= finest]
    # The smallest step that covers the range in nbins intervals (else the largest one there is).
    first = next((i for i, s in enumerate(steps) if 0.5 * s[2] >= raw_half * (1 - _TIE)), len(steps) - 1)
    for i in range(first, -1, -1):
        numerator, exponent, step = steps[i]
        values = _multiples(lo, hi, numerator, exponent, step, tolerance)
        if len(values) >= 2:
            break
    return np.array(values, dtype=np.float64), step


@dataclass
class TickLabels:
    """Label texts for tick values.

    ``labels``: one per value, as drawn.  ``offset``: "" or the text shown
    at the axis end, scale first then offset, e.g. "×10⁶", "+1×10⁶",
    "×10⁻⁸+2.5"; a value is ``label × scale + offset``.
    """
    labels: list[str]
    offset: str


def _superscript(n: int) -> str:
    return str(n).translate(_SUPERSCRIPT)


def _order(x: float) -> int:
    """floor(log10(|x|)) for x != 0, exact at powers of ten."""
    n = math.floor(math.log10(abs(x)))
    if abs(x) >= _pow10(n + 1):
        n += 1
    elif abs(x) < _pow10(n):
        n -= 1
    return n


def _scaled(values: np.ndarray, offset: float, exponent: int) -> np.ndarray:
    shifted = values - offset
    if exponent == 0:
        return shifted
    half = exponent // 2                           # two factors: 10^±600 would not fit a float
    return shifted / _pow10(half) / _pow10(exponent - half)


def _number(x: float, decimals: int) -> str:
    """``x`` with ``decimals`` decimals, U+2212 for minus, never a negative zero."""
    text = f"{x:.{decimals}f}"
    if text.startswith("-"):
        if text.strip("-0.") == "":
            return text[1:]
        return MINUS + text[1:]
    return text


def _offset_value(values: np.ndarray) -> float:
    """ScalarFormatter's offset: the leading digits the values share, if that saves 4 digits."""
    lmin, lmax = float(values.min()), float(values.max())
    if lmin == lmax or lmin <= 0.0 <= lmax:
        return 0.0
    small, big = sorted((abs(lmin), abs(lmax)))
    top = math.ceil(math.log10(big))

    def first_power(differs) -> int:
        # The largest power of ten 10^p (p from `top` down) at which `differs` holds.
        p = top
        while not differs(small // _pow10(p), big // _pow10(p)):
            p -= 1
        return p

    power = first_power(lambda a, b: a != b) + 1   # the finest power at which both agree
    if (big - small) / _pow10(power) <= 1e-2:
        # The values straddle a multiple of a large power of ten: allow them to differ by one there.
        power = first_power(lambda a, b: b - a > 1) + 1
    leading = big // _pow10(power)
    if leading < 10 ** (OFFSET_THRESHOLD - 1):
        return 0.0
    return math.copysign(_decimal(int(leading), power), lmin)


def _offset_text(offset: float) -> str:
    """"+1×10⁶", "−2.5", "+1.2345×10⁴": the signed offset, all its digits (shortest repr)."""
    digits, exponent = repr(abs(offset)).partition("e")[::2]
    mantissa = Decimal(digits).scaleb(int(exponent or 0)).normalize()
    sign, figures, power = mantissa.as_tuple()
    e = power + len(figures) - 1                   # the decade of the leading digit
    head, tail = str(figures[0]), "".join(map(str, figures[1:]))
    text = ("+" if offset > 0 else MINUS) + head + ("." + tail if tail else "")
    return text + ("×10" + _superscript(e) if e else "")


def _decimals(points: np.ndarray, spread: float) -> int:
    """ScalarFormatter's decimals: the fewest that show every point to 1e-3 of the spread's decade."""
    if spread == 0:
        spread = float(np.max(np.abs(points))) if points.size else 0.0
    if spread == 0:
        spread = 1.0
    decade = math.floor(math.log10(spread))
    threshold = 1e-3 * 10.0 ** decade
    most = max(0, 3 - decade)

    def shows(d: int) -> bool:
        return bool(np.max(np.abs(points - np.round(points, d))) < threshold)

    if not shows(most):
        return most + 1
    d = most
    while d > 0 and shows(d - 1):
        d -= 1
    return d


def _check_step(step) -> float:
    step = _finite(step, "step")
    if step <= 0:
        raise ValueError(f"step must be positive, not {step!r}")
    return step


def format_ticks(values: np.ndarray, step: float) -> TickLabels:
    """Labels for tick ``values`` (k,) float64 spaced by ``step``, as matplotlib's ScalarFormatter.

    See the module docstring for the rules.  Labels of distinct values are
    distinct (more decimals are added if the rules would merge two).  Raises
    ValueError for non-finite values or a step that is not positive.
    """
    step = _check_step(step)
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if values.size == 0:
        return TickLabels([], "")
    if not np.all(np.isfinite(values)):
        raise ValueError("tick values must be finite")
    offset = _offset_value(values)
    if offset:
        reference = float(values.max() - values.min())
    else:
        reference = float(np.max(np.abs(values)))
    order = _order(reference) if reference else 0
    exponent = order if (order <= POWER_LIMITS[0] or order >= POWER_LIMITS[1]) else 0
    scaled = _scaled(values, offset, exponent)
    scaled = np.where(np.abs(scaled) < 1e-8, 0.0, scaled)
    if values.size >= 2:
        spread = float(np.ptp(scaled))
    else:
        spread = float(_scaled(np.array([step]), 0.0, exponent)[0])
    decimals = _decimals(scaled, spread)
    distinct = np.unique(values).size
    while True:
        labels = [_number(float(x), decimals) for x in scaled]
        if len(set(labels)) >= distinct or decimals >= 40:
            break
        decimals += 1
    text = ""
    if exponent:
        text += "×10" + _superscript(exponent)
    if offset:
        text += _offset_text(offset)
    return TickLabels(labels, text)


def format_value(x: float, step: float) -> str:
    """One value ``x`` as a label at resolution ``step`` (e.g. "0.25", "−3", "2.5×10⁻⁶").

    The decimals are those of ``step`` (so the values of one series of
    multiples get the same number of decimals, as tick labels do); when
    max(|x|, step) has an order of magnitude ``n <= -5`` or ``n >= 6`` the
    text is a mantissa "×10ⁿ" (zero stays "0").  Non-finite ``x`` gives
    "∞", "−∞" or "NaN"; a step that is not positive raises ValueError.
    """
    step = _check_step(step)
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "∞" if x > 0 else MINUS + "∞"
    order = _order(max(abs(x), step))
    exponent = order if (order <= POWER_LIMITS[0] or order >= POWER_LIMITS[1]) else 0
    mantissa = float(_scaled(np.array([x]), 0.0, exponent)[0])
    resolution = float(_scaled(np.array([step]), 0.0, exponent)[0])
    if abs(mantissa) < 1e-8 * max(1.0, resolution):
        mantissa = 0.0
    decimals = 0
    while decimals < 17 and abs(round(resolution, decimals) - resolution) >= 1e-3 * resolution:
        decimals += 1
    if exponent and mantissa == 0.0:
        return "0"
    text = _number(mantissa, decimals)
    return text + ("×10" + _superscript(exponent) if exponent else "")
