"""Special functions for the expression language, in vectorised numpy.

numpy has no error function, gamma function or Bessel functions, and scipy is
not a run-time dependency, so this module computes

* :func:`erf`, :func:`erfc` -- the error function and its complement;
* :func:`gamma`, :func:`lgamma` -- the gamma function and ``log|gamma(x)|``;
* :func:`besj0`, :func:`besj1`, :func:`besy0`, :func:`besy1` -- Bessel
  functions of the first and second kind of orders 0 and 1 (gnuplot's names);

from textbook formulas only, in float64 numpy without a Python loop per
element:

* erf: its Maclaurin series for ``|x| < 1.5``; erfc: the even contraction of
  Laplace's continued fraction for ``x >= 1.5`` (evaluated bottom-up to a
  fixed depth per interval), with ``exp(-x*x)`` computed from an exact split
  of ``x*x`` and in two halves so that it loses no accuracy before the result
  itself underflows (``erfc(x)`` is 0 beyond ``x ~ 27.2``).
* gamma: Stirling's series (Bernoulli-number coefficients) for ``x >= 10``,
  the recurrence ``gamma(x) = gamma(x + n) / (x (x+1) ... (x+n-1))`` below
  that, and the reflection formula ``gamma(x) gamma(1-x) = pi / sin(pi x)``
  for ``x < 0.5``; lgamma adds the Taylor series of ``log gamma(2 + w)``
  (zeta-function coefficients) for ``0.5 <= x < 2.5`` and ``0 < x < 0.5``, so
  that it keeps its relative accuracy next to its zeros at 1 and 2.
* Bessel functions: Taylor polynomials about each integer point of
  ``[0, 25]`` (``[5, 25]`` for Y), whose coefficients are derived once, on
  first use, from Miller's backward recurrence and Neumann's series through
  ``f'_n = (f_{n-1} - f_{n+1}) / 2``; the ascending series for Y when
  ``x < 4.5``; Hankel's asymptotic expansion when ``x >= 25.5``.

Accuracy (measured against 30-digit references on dense and random points;
tests/test_special.py checks it against scipy.special and math): relative
error below about 1e-14 away from the zeros of a function (erfc is the worst
just below 1.5, where it is 1 - erf; most are within a few ulps), absolute
error below about 1e-15 times the size of the function's envelope next to
its zeros (for the Bessel functions, out to any x: the phase is never
rounded); results in the subnormal range carry absolute error only.

Domain conventions (NaN and +-inf both become holes in a plot):

* NaN in gives NaN out, everywhere.
* ``erf(+-inf) = +-1``, ``erfc(+inf) = 0``, ``erfc(-inf) = 2``.
* ``gamma(+0) = +inf``, ``gamma(-0) = -inf``; gamma of a negative integer and
  of ``-inf`` is NaN; ``gamma(x) = +inf`` for ``x > 171.62`` (overflow), and
  it underflows to +-0 for large negative non-integers.
* ``lgamma`` is ``log|gamma(x)|``: +inf at 0, at the negative integers and at
  ``+-inf``.
* ``besj0`` is even and ``besj1`` odd, both 0 at ``+-inf``; ``besy0`` and
  ``besy1`` are NaN for ``x < 0``, ``-inf`` at 0 and 0 at ``+inf``.

Every function takes array_like input (converted to float64) and returns a
new C-contiguous float64 array of the same shape (0-d for a scalar).  The
work is done in blocks of at most :data:`BLOCK` elements, and each block's
temporaries are at most :data:`SCRATCH_BLOCKS` blocks, the block size being
chosen so that they never add up to more than one array of the input's size
(once the input has at least ``SCRATCH_BLOCKS * MIN_BLOCK`` elements; below
that they are at most ``SCRATCH_BLOCKS * MIN_BLOCK * 8`` bytes).  This is
what lets the expression compiler bound its memory use with
``Expression.peak_arrays``.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction

import numpy as np

__all__ = [
    "BLOCK",
    "MIN_BLOCK",
    "SCRATCH_BLOCKS",
    "besj0",
    "besj1",
    "besy0",
    "besy1",
    "erf",
    "erfc",
    "gamma",
    "lgamma",
]

BLOCK = 8192
"""Most elements computed at once."""

MIN_BLOCK = 512
"""Fewest elements computed at once (unless the input is smaller)."""

SCRATCH_BLOCKS = 32
"""Upper bound on the block-sized temporaries alive at once in a kernel."""

_EULER = 0.57721566490153286061          # Euler-Mascheroni constant
_SQRT_PI = 1.7724538509055160273
_TWO_OVER_SQRT_PI = 1.1283791670955125739
_LOG_SQRT_2PI = 0.91893853320467274178   # log(sqrt(2 pi))
_SQRT_2PI = 2.5066282746310005024
_LOG_PI = 1.1447298858494001741
_TWO_OVER_PI = 0.63661977236758134308
_INV_PI = 0.31830988618379067154
_LOG_2 = 0.69314718055994530942


# --------------------------------------------------------------------------
# Block-wise application
# --------------------------------------------------------------------------


def _blockwise(kernel, x) -> np.ndarray:
    """Run ``kernel(block, out_block)`` over ``x`` in blocks; a new array.

    ``kernel`` gets a 1-D float64 block of the input and the matching 1-D
    slice of the output, and must fill every element of the latter.
    """
    x = np.asarray(x, dtype=np.float64)
    out = np.empty(x.shape, dtype=np.float64)
    n = x.size
    if n == 0:
        return out
    block = min(BLOCK, max(MIN_BLOCK, -(-n // SCRATCH_BLOCKS)))
    flat_out = out.reshape(-1)
    flat_in = x.reshape(-1) if x.flags.c_contiguous else None
    with np.errstate(all="ignore"):
        for start in range(0, n, block):
            stop = min(start + block, n)
            if flat_in is not None:
                chunk = flat_in[start:stop]
            else:
                chunk = x.flat[start:stop]   # a copy of one block
            kernel(chunk, flat_out[start:stop])
    return out


def _pick(mask: np.ndarray, x: np.ndarray):
    """(index, values) of the elements of ``x`` where ``mask`` holds.

    The index is a slice when every element is picked, so that the common
    case of a block lying in a single region costs no gather or scatter.
    """
    if mask.all():
        return slice(None), x
    index = np.flatnonzero(mask)
    return index, x[index]


def _horner(coefs, z: np.ndarray) -> np.ndarray:
    """``sum(coefs[k] * z**k)`` (coefs lowest order first), as a new array."""
    result = np.full(z.shape, coefs[-1])
    for c in coefs[-2::-1]:
        result *= z
        result += c
    return result


# --------------------------------------------------------------------------
# Error function
# --------------------------------------------------------------------------

# erf(x) = 2/sqrt(pi) * sum_n (-1)^n x^(2n+1) / (n! (2n+1)); 25 terms reach
# 1e-17 of the first for |x| < 1.5.
_ERF_SERIES = tuple(
    _TWO_OVER_SQRT_PI * float(Fraction((-1) ** n, math.factorial(n) * (2 * n + 1)))
    for n in range(25))
_ERF_SMALL = 1.5

# Depth of the continued fraction on each interval [low, high) of x, chosen
# (with margin) so that its truncation error is below 1e-17.
_ERFC_DEPTHS = ((1.5, 2.5, 48), (2.5, 4.0, 24), (4.0, 7.0, 14),
                (7.0, 27.5, 8))
_ERFC_ZERO = 27.5       # erfc(x) < 2^-1075 beyond: it is 0 in float64


def _erf_small(x: np.ndarray) -> np.ndarray:
    """erf for |x| < 1.5 (Maclaurin series in x^2)."""
    result = _horner(_ERF_SERIES, x * x)
    result *= x
    return result


def _erfc_large(x: np.ndarray, out: np.ndarray) -> None:
    """erfc for x >= 1.5 (and +inf) into ``out``.

    erfc(x) = 2x/sqrt(pi) exp(-x^2) / (2x^2 + 1 - 1*2/(2x^2 + 5 - 3*4/(2x^2
    + 9 - ...))), the even part of Laplace's continued fraction.
    """
    out[...] = 0.0
    for low, high, depth in _ERFC_DEPTHS:
        index, a = _pick((x >= low) & (x < high), x)
        if a.size == 0:
            continue
        z = a * a
        z *= 2.0
        t = z + (4 * depth + 1)
        for k in range(depth, 0, -1):
            q = (2.0 * k - 1.0) * (2.0 * k)
            np.divide(q, t, out=t)
            np.subtract(z, t, out=t)
            t += 4.0 * k - 3.0
        # exp(-a^2) without the rounding of a^2: a = hi + lo with hi on a
        # 2^-12 grid, so hi^2 is exact and a^2 = hi^2 + lo (a + hi); and in
        # two halves so nothing underflows before the final product.
        hi = np.rint(a * 4096.0)
        hi /= 4096.0
        lo = a - hi
        lo *= a + hi
        np.negative(lo, out=lo)
        np.exp(lo, out=lo)
        lo *= a
        lo *= _TWO_OVER_SQRT_PI
        lo /= t
        half = hi * hi
        half *= -0.5
        np.exp(half, out=half)
        lo *= half
        lo *= half
        out[index] = lo


def _erf_kernel(x: np.ndarray, out: np.ndarray) -> None:
    out[...] = np.nan
    a = np.abs(x)
    index, v = _pick(a < _ERF_SMALL, x)
    if v.size:
        out[index] = _erf_small(v)
    index, v = _pick(a >= _ERF_SMALL, a)
    if v.size:
        tail = np.empty_like(v)
        _erfc_large(v, tail)
        result = 1.0 - tail
        out[index] = np.copysign(result, x[index])


def _erfc_kernel(x: np.ndarray, out: np.ndarray) -> None:
    out[...] = np.nan
    index, v = _pick(np.abs(x) < _ERF_SMALL, x)
    if v.size:
        out[index] = 1.0 - _erf_small(v)
    index, v = _pick(x >= _ERF_SMALL, x)
    if v.size:
        tail = np.empty_like(v)
        _erfc_large(v, tail)
        out[index] = tail
    index, v = _pick(x <= -_ERF_SMALL, x)
    if v.size:
        tail = np.empty_like(v)
        _erfc_large(-v, tail)
        out[index] = 2.0 - tail


def erf(x) -> np.ndarray:
    """The error function ``2/sqrt(pi) * integral_0^x exp(-t^2) dt``."""
    return _blockwise(_erf_kernel, x)


def erfc(x) -> np.ndarray:
    """The complementary error function ``1 - erf(x)``, accurate for large x."""
    return _blockwise(_erfc_kernel, x)


# --------------------------------------------------------------------------
# Gamma function
# --------------------------------------------------------------------------


def _bernoulli(count: int) -> list[Fraction]:
    """B_0 .. B_{count-1} from sum_{k<=m} C(m+1, k) B_k = 0."""
    numbers = [Fraction(1)]
    for m in range(1, count):
        total = sum(math.comb(m + 1, k) * numbers[k] for k in range(m))
        numbers.append(-total / (m + 1))
    return numbers


_B = _bernoulli(40)

# Stirling: log gamma(x) = (x - 1/2) log x - x + log sqrt(2 pi)
#                          + sum_k B_2k / (2k (2k-1) x^(2k-1));
# eight terms leave less than 2e-18 for x >= 10.
_STIRLING = tuple(float(_B[2 * k] / (2 * k * (2 * k - 1))) for k in range(1, 9))
_STIRLING_MIN = 10.0
_FACTORIALS = np.array([float(math.factorial(k)) for k in range(171)])
_GAMMA_MAX = 171.62437695630271   # gamma overflows float64 beyond


def _zeta_minus_one(s: int) -> float:
    """zeta(s) - 1 for an integer s >= 2 (direct sum and Euler-Maclaurin)."""
    n = 12
    total = sum(k ** -float(s) for k in range(2, n))
    tail = n ** (1.0 - s) / (s - 1) + 0.5 * n ** -float(s)
    rising = float(s)              # s (s+1) ... (s+2j-2)
    for j in range(1, 8):
        tail += float(_B[2 * j]) / math.factorial(2 * j) * rising * n ** (-s - 2 * j + 1.0)
        rising *= (s + 2 * j - 1) * (s + 2 * j)
    return total + tail


# log gamma(2 + w) = (1 - euler) w + sum_{k>=2} (-1)^k (zeta(k) - 1) / k w^k;
# 30 terms reach 1e-18 for |w| <= 1/2.
_LGAMMA2_SERIES = (0.0, 1.0 - _EULER) + tuple(
    (-1) ** k * _zeta_minus_one(k) / k for k in range(2, 31))


def _stirling_sum(x: np.ndarray) -> np.ndarray:
    """sum_k B_2k / (2k (2k-1) x^(2k-1)) for x >= 10."""
    r = 1.0 / x
    result = _horner(_STIRLING, r * r)
    result *= r
    return result


def _gamma_stirling_parts(x: np.ndarray):
    """(f, p) with gamma(x) = f * p, for 10 <= x < 184, neither overflowing.

    gamma(x) = sqrt(2 pi) x^(x - 1/2) e^-x exp(series): p = x^((x - 1/2)/2)
    (exact exponent) and f = p sqrt(2 pi) exp(series) e^-x.
    """
    p = np.power(x, (x - 0.5) * 0.5)
    f = np.exp(_stirling_sum(x))
    f *= _SQRT_2PI
    f *= p
    f *= np.exp(-x)
    return f, p


def _gamma_shifted(x: np.ndarray) -> np.ndarray:
    """gamma for 0 < x < 10 by the recurrence up to [10, 11)."""
    product = np.ones_like(x)
    y = x.copy()
    for _ in range(10):
        below = y < _STIRLING_MIN
        product *= np.where(below, y, 1.0)
        y += below
    f, p = _gamma_stirling_parts(y)
    f *= p
    f /= product
    return f


def _gamma_positive(x: np.ndarray) -> np.ndarray:
    """gamma for x > 0 (+inf beyond the overflow point)."""
    result = np.full(x.shape, np.inf)
    index, v = _pick(x < _STIRLING_MIN, x)
    if v.size:
        result[index] = _gamma_shifted(v)
    index, v = _pick((x >= _STIRLING_MIN) & (x <= _GAMMA_MAX), x)
    if v.size:
        f, p = _gamma_stirling_parts(v)
        f *= p
        result[index] = f
    return result


def _sinpi(x: np.ndarray) -> np.ndarray:
    """sin(pi x), accurate near the integers (x finite)."""
    n = np.rint(x)
    result = x - n                      # exact, in [-1/2, 1/2]
    result *= np.pi
    np.sin(result, out=result)
    odd = np.fmod(n, 2.0) != 0.0
    np.negative(result, out=result, where=odd)
    return result


def _gamma_kernel(x: np.ndarray, out: np.ndarray) -> None:
    out[...] = np.nan                   # NaN, -inf and the negative integers
    tiny = np.abs(x) < 2.0 ** -60
    index, v = _pick(tiny, x)
    if v.size:                          # gamma(x) = 1/x - euler + O(x)
        out[index] = 1.0 / v - _EULER
    index, v = _pick((x > 0.0) & ~tiny, x)
    if v.size:
        out[index] = _gamma_positive(v)  # +inf for +inf and beyond 171.62
        whole = (v <= 171.0) & (v == np.floor(v))
        if whole.any():                 # (n-1)!, correctly rounded
            i = np.flatnonzero(whole)
            exact = _FACTORIALS[v[i].astype(np.intp) - 1]
            if isinstance(index, slice):
                out[i] = exact
            else:
                out[index[i]] = exact
    index, v = _pick((x < 0.0) & ~tiny & (x != np.floor(x)), x)
    if v.size:
        # Reflection: gamma(x) gamma(-x) = -pi / (x sin(pi x)); -x is exact
        # (1 - x would be rounded).  gamma(-x) = f p is split so that a
        # result in the subnormal range is rounded once.
        y = -v
        result = np.zeros_like(v)       # -x >= 183: |gamma(x)| < 1e-330
        scale = _sinpi(v)
        scale *= v
        mid = y < _STIRLING_MIN
        i, w = _pick(mid, y)
        if w.size:
            r = _gamma_shifted(w)
            r *= scale[i]
            result[i] = -np.pi / r
        i, w = _pick(~mid & (y < 183.0), y)
        if w.size:
            f, p = _gamma_stirling_parts(w)
            f *= scale[i]
            r = -np.pi / f
            r /= p
            result[i] = r
        out[index] = result


def gamma(x) -> np.ndarray:
    """The gamma function.

    ``gamma(+0) = +inf`` and ``gamma(-0) = -inf``; at the negative integers
    and at ``-inf`` it is NaN; it is +inf beyond ``x = 171.62`` (overflow).
    """
    return _blockwise(_gamma_kernel, x)


def _lgamma_two(w: np.ndarray) -> np.ndarray:
    """log gamma(2 + w) for |w| <= 1/2."""
    return _horner(_LGAMMA2_SERIES, w)


def _lgamma_positive(x: np.ndarray) -> np.ndarray:
    """log gamma(x) for x > 0 (+inf at +inf)."""
    result = np.full(x.shape, np.inf)
    index, v = _pick(x < 0.5, x)        # log gamma(x) = log gamma(1+x) - log x
    if v.size:
        r = _lgamma_two(v)
        r -= np.log1p(v)
        r -= np.log(v)
        result[index] = r
    index, v = _pick((x >= 0.5) & (x < 1.5), x)
    if v.size:                          # log gamma(1 + w) = .. - log(1 + w)
        w = v - 1.0
        result[index] = _lgamma_two(w) - np.log1p(w)
    index, v = _pick((x >= 1.5) & (x < 2.5), x)
    if v.size:
        result[index] = _lgamma_two(v - 2.0)
    index, v = _pick((x >= 2.5) & (x < _STIRLING_MIN), x)
    if v.size:
        result[index] = np.log(_gamma_shifted(v))
    index, v = _pick((x >= _STIRLING_MIN) & (x < np.inf), x)
    if v.size:
        r = np.log(v)
        r -= 1.0
        r *= v - 0.5
        r += _LOG_SQRT_2PI - 0.5
        r += _stirling_sum(v)
        result[index] = r
    return result


def _lgamma_kernel(x: np.ndarray, out: np.ndarray) -> None:
    out[...] = np.nan
    index, v = _pick(x > 0.0, x)
    if v.size:
        out[index] = _lgamma_positive(v)
    index, v = _pick((x < 0.0) & (x > -2.0 ** -60), x)
    if v.size:                          # log|gamma(x)| = -log|x| - euler x + ..
        out[index] = -np.log(-v)
    index, v = _pick(x <= -2.0 ** -60, x)
    out[x == 0.0] = np.inf
    if v.size:                          # poles (-1, -2, ..., -inf): +inf
        r = np.full(v.shape, np.inf)
        i, w = _pick(v != np.floor(v), v)
        if w.size:
            # log|gamma(x)| = log pi - log|x sin(pi x)| - log gamma(-x)
            s = _sinpi(w)
            s *= w
            np.abs(s, out=s)
            np.log(s, out=s)
            np.subtract(_LOG_PI, s, out=s)
            s -= _lgamma_positive(-w)
            r[i] = s
        out[index] = r


def lgamma(x) -> np.ndarray:
    """``log|gamma(x)|``; +inf at the poles (0 and the negative integers) and
    at +-inf."""
    return _blockwise(_lgamma_kernel, x)


# --------------------------------------------------------------------------
# Bessel functions
# --------------------------------------------------------------------------

_TAYLOR_DEGREE = 17     # |t| <= 1/2: remainder below 1e-18 of the envelope
_TABLE_TOP = 25         # Taylor polynomials about 0, 1, ..., 25
_Y_TABLE_LOW = 5        # ... and about 5, ..., 25 for Y
_HANKEL_MIN = _TABLE_TOP + 0.5
_Y_SERIES_MAX = _Y_TABLE_LOW - 0.5


def _miller(c: np.ndarray, start: int = 120) -> np.ndarray:
    """J_0(c) .. J_{start}(c) for c > 0 (rows: order), by Miller's method.

    Backward recurrence f_{n-1} = (2n / c) f_n - f_{n+1} from f_start = tiny,
    normalised with J_0 + 2 (J_2 + J_4 + ...) = 1.
    """
    f = np.zeros((start + 2, c.size))
    f[start] = 1e-280
    for n in range(start, 0, -1):
        f[n - 1] = (2.0 * n / c) * f[n] - f[n + 1]
        big = np.abs(f[n - 1]) > 1e250
        if big.any():                   # rescale to stay in range
            f[:, big] *= 1e-250
    norm = f[0] + 2.0 * f[2:start + 1:2].sum(axis=0)
    return f[:start + 1] / norm


@functools.lru_cache(maxsize=None)
def _bessel_tables():
    """Taylor coefficients of J0, J1 about 0..25 and Y0, Y1 about 5..25.

    Returns four arrays of shape (degree + 1, centres): row k holds
    f^(k)(c) / k!, with f^(k) from f_n^(k) = 2^-k sum_j (-1)^j C(k, j)
    f_{n-k+2j} and f_{-m} = (-1)^m f_m (true of J and of Y).
    """
    degree = _TAYLOR_DEGREE
    orders = degree + 2                 # J_0 .. J_{degree+1} are needed
    centres = np.arange(1.0, _TABLE_TOP + 1.0)
    jm = _miller(centres)
    j_values = np.zeros((orders, _TABLE_TOP + 1))
    j_values[0, 0] = 1.0                # J_m(0) = delta_m0
    j_values[:, 1:] = jm[:orders]
    # Neumann's series for Y0 and (its derivative) Y1.
    c = centres
    log_term = np.log(c / 2.0) + _EULER
    even = np.arange(2, jm.shape[0], 2)
    k = even // 2
    y0 = _TWO_OVER_PI * log_term * jm[0] - 2.0 * _TWO_OVER_PI * (
        ((-1.0) ** k / k)[:, None] * jm[even]).sum(axis=0)
    odd = np.arange(3, jm.shape[0], 2)
    m = (odd - 1) // 2
    y1 = (-_TWO_OVER_PI / c * jm[0] + _TWO_OVER_PI * (log_term - 1.0) * jm[1]
          + _TWO_OVER_PI * (((-1.0) ** (m + 1) * (2 * m + 1) / (m * (m + 1)))[:, None]
                            * jm[odd]).sum(axis=0))
    y_values = np.zeros((orders, centres.size))
    y_values[0], y_values[1] = y0, y1
    for n in range(1, orders - 1):      # forward recurrence: stable for Y
        y_values[n + 1] = (2.0 * n / c) * y_values[n] - y_values[n - 1]
    y_values = y_values[:, _Y_TABLE_LOW - 1:]

    def taylor(values: np.ndarray, order: int) -> np.ndarray:
        def value(m):
            return values[abs(m)] * (-1.0 if m < 0 and m % 2 else 1.0)
        rows = []
        for kk in range(degree + 1):
            total = np.zeros(values.shape[1])
            for j in range(kk + 1):
                total += (-1) ** j * math.comb(kk, j) * value(order - kk + 2 * j)
            rows.append(total / (2.0 ** kk * math.factorial(kk)))
        return np.ascontiguousarray(np.array(rows))

    return (taylor(j_values, 0), taylor(j_values, 1),
            taylor(y_values, 0), taylor(y_values, 1))


def _table_eval(table: np.ndarray, x: np.ndarray, first: int) -> np.ndarray:
    """The Taylor polynomial about the integer nearest ``x`` (>= first)."""
    centre = np.rint(x)                 # ties go to even: keep in the table
    np.clip(centre, first, first + table.shape[1] - 1, out=centre)
    t = x - centre
    index = centre.astype(np.intp)
    index -= first
    result = np.take(table[-1], index)
    for row in table[-2::-1]:
        result *= t
        result += np.take(row, index)
    return result


def _hankel_coefficients(nu: int, count: int = 20) -> tuple[tuple, tuple]:
    """Coefficients of P and Q in Hankel's expansion, as polynomials in 1/x^2.

    a_k = prod_{j<=k} (4 nu^2 - (2j-1)^2) / (k! 8^k);
    P = sum (-1)^k a_2k / x^2k, Q = sum (-1)^k a_2k+1 / x^(2k+1).
    """
    a = [Fraction(1)]
    for k in range(1, count):
        a.append(a[-1] * Fraction(4 * nu * nu - (2 * k - 1) ** 2, 8 * k))
    p = tuple(float((-1) ** k * a[2 * k]) for k in range(count // 2))
    q = tuple(float((-1) ** k * a[2 * k + 1]) for k in range((count - 1) // 2 + 1)
              if 2 * k + 1 < count)
    return p, q


_HANKEL = (_hankel_coefficients(0), _hankel_coefficients(1))


def _hankel(x: np.ndarray, nu: int, kind: str) -> np.ndarray:
    """J_nu or Y_nu (nu = 0, 1) for finite x >= 25.5 by Hankel's expansion.

    With chi = x - (nu/2 + 1/4) pi, J = sqrt(2/(pi x)) (P cos chi - Q sin chi)
    and Y = sqrt(2/(pi x)) (P sin chi + Q cos chi); cos chi and sin chi are
    expanded in cos x and sin x so that the phase is not rounded.
    """
    p_coefs, q_coefs = _HANKEL[nu]
    r = 1.0 / x
    z = r * r
    p = _horner(p_coefs, z)
    q = _horner(q_coefs, z)
    q *= r
    s = np.sin(x)
    c = np.cos(x)
    plus = s + c
    minus = s - c
    # sqrt(2) cos chi, sqrt(2) sin chi
    if nu == 0:
        cos_chi, sin_chi = plus, minus
    else:
        cos_chi, sin_chi = minus, -plus
    if kind == "j":
        result = p * cos_chi
        result -= q * sin_chi
    else:
        result = p * sin_chi
        result += q * cos_chi
    result /= _SQRT_PI * np.sqrt(x)
    return result


# Y_0(x) = 2/pi (log(x/2) + euler) J_0(x) + 2/pi sum_{k>=1} (-1)^(k+1) H_k q^k / k!^2
# Y_1(x) = -2/(pi x) + 2/pi (log(x/2) + euler) J_1(x)
#          - (x/2)/pi sum_{k>=0} (-1)^k (H_k + H_{k+1}) q^k / (k! (k+1)!)
# with q = x^2 / 4; 22 terms reach 1e-18 for x < 4.5.
def _harmonic(k: int) -> Fraction:
    return sum((Fraction(1, i) for i in range(1, k + 1)), Fraction(0))


_Y0_SERIES = (0.0,) + tuple(
    float((-1) ** (k + 1) * _harmonic(k) / math.factorial(k) ** 2) for k in range(1, 23))
_Y1_SERIES = tuple(
    float((-1) ** k * (_harmonic(k) + _harmonic(k + 1))
          / (math.factorial(k) * math.factorial(k + 1))) for k in range(23))


def _y_small(x: np.ndarray, nu: int, j: np.ndarray) -> np.ndarray:
    """Y_nu for 0 < x < 4.5, given J_nu(x), by the ascending series."""
    q = x * x
    q *= 0.25
    log_term = np.log(x)                # not log(x/2): x/2 may underflow
    log_term += _EULER - _LOG_2
    log_term *= j
    log_term *= _TWO_OVER_PI
    if nu == 0:
        result = _horner(_Y0_SERIES, q)
        result *= _TWO_OVER_PI
    else:
        result = _horner(_Y1_SERIES, q)
        result *= x * (-0.5 * _INV_PI)
        result -= _TWO_OVER_PI / x
    result += log_term
    return result


def _bessel_j(x: np.ndarray, out: np.ndarray, nu: int) -> None:
    out[...] = np.nan
    a = np.abs(x)
    table = _bessel_tables()[nu]
    index, v = _pick(a < _HANKEL_MIN, a)
    if v.size:
        r = _table_eval(table, v, 0)
        if nu == 1:                     # J1 is odd (and J1(-0) = -0)
            np.negative(r, out=r, where=np.signbit(x[index]))
        out[index] = r
    index, v = _pick((a >= _HANKEL_MIN) & (a < np.inf), a)
    if v.size:
        r = _hankel(v, nu, "j")
        if nu == 1:
            np.negative(r, out=r, where=np.signbit(x[index]))
        out[index] = r
    out[a == np.inf] = 0.0


def _bessel_y(x: np.ndarray, out: np.ndarray, nu: int) -> None:
    out[...] = np.nan                     # x < 0 and NaN
    out[x == 0.0] = -np.inf
    out[x == np.inf] = 0.0
    index, v = _pick((x > 0.0) & (x < _Y_SERIES_MAX), x)
    if v.size:
        j = _table_eval(_bessel_tables()[nu], v, 0)
        out[index] = _y_small(v, nu, j)
    index, v = _pick((x >= _Y_SERIES_MAX) & (x < _HANKEL_MIN), x)
    if v.size:
        out[index] = _table_eval(_bessel_tables()[2 + nu], v, _Y_TABLE_LOW)
    index, v = _pick((x >= _HANKEL_MIN) & (x < np.inf), x)
    if v.size:
        out[index] = _hankel(v, nu, "y")


def besj0(x) -> np.ndarray:
    """Bessel function of the first kind of order 0 (even)."""
    return _blockwise(functools.partial(_bessel_j, nu=0), x)


def besj1(x) -> np.ndarray:
    """Bessel function of the first kind of order 1 (odd)."""
    return _blockwise(functools.partial(_bessel_j, nu=1), x)


def besy0(x) -> np.ndarray:
    """Bessel function of the second kind of order 0: NaN for x < 0,
    -inf at 0."""
    return _blockwise(functools.partial(_bessel_y, nu=0), x)


def besy1(x) -> np.ndarray:
    """Bessel function of the second kind of order 1: NaN for x < 0,
    -inf at 0."""
    return _blockwise(functools.partial(_bessel_y, nu=1), x)
