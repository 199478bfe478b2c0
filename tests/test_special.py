"""Tests for surfcli.sources.special: erf, erfc, gamma, lgamma and Bessel.

References are scipy.special and the standard library's math module, never
the code under test.  The accuracy asked of every function: relative error
at most 1e-12 away from its zeros, absolute error at most 1e-12 (of the
function's scale) next to them; we check tighter than that where the
references allow.
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
import scipy.special as sc

from surfcli.sources import special

RTOL = 1e-12
RNG = np.random.default_rng(20240611)

FUNCTIONS = {
    "erf": (special.erf, sc.erf),
    "erfc": (special.erfc, sc.erfc),
    "gamma": (special.gamma, sc.gamma),
    "lgamma": (special.lgamma, sc.gammaln),
    "besj0": (special.besj0, sc.j0),
    "besj1": (special.besj1, sc.j1),
    "besy0": (special.besy0, sc.y0),
    "besy1": (special.besy1, sc.y1),
}


def _close(actual, expected, x, rtol=RTOL, atol=0.0, tiny=0.0) -> None:
    """|actual - expected| <= rtol |expected| + atol where expected is finite
    and at least ``tiny`` in size (below that: atol + tiny); identical
    non-finite values elsewhere (NaN matches NaN, inf its sign)."""
    actual = np.asarray(actual)
    expected = np.asarray(expected, dtype=np.float64)
    assert actual.dtype == np.float64 and actual.shape == expected.shape
    finite = np.isfinite(expected)
    inf_or_nan = ~finite
    if actual.size == 0:
        return
    same = (actual == expected) | (np.isnan(actual) & np.isnan(expected))
    bad = inf_or_nan & ~same
    assert not bad.any(), (x[bad][:5], actual[bad][:5], expected[bad][:5])
    err = np.abs(actual[finite] - expected[finite])
    size = np.abs(expected[finite])
    allowed = np.where(size >= tiny, rtol * size + atol, atol + tiny)
    if err.size == 0:
        return
    worst = np.argmax(err - allowed)
    assert (err <= allowed).all(), (
        f"x={x[finite][worst]!r}: got {actual[finite][worst]!r}, expected "
        f"{expected[finite][worst]!r} (error {err[worst]:.3g})")


def _with_math(function, reference, xs, rtol=RTOL, atol=0.0) -> None:
    """Compare pointwise with a math function (ValueError -> NaN or inf)."""
    expected = []
    for v in xs:
        try:
            expected.append(reference(float(v)))
        except (ValueError, OverflowError):
            expected.append(np.nan)
    expected = np.array(expected)
    actual = function(xs)
    keep = np.isfinite(expected)
    _close(actual[keep], expected[keep], xs[keep], rtol=rtol, atol=atol)


# --------------------------------------------------------------------------
# erf, erfc
# --------------------------------------------------------------------------


def test_erf_dense_and_random_against_scipy():
    x = np.concatenate([np.linspace(-8.0, 8.0, 200_001),
                        RNG.uniform(-40.0, 40.0, 50_000),
                        RNG.uniform(-1e-3, 1e-3, 10_000),
                        np.geomspace(1e-300, 1.0, 2_000),
                        -np.geomspace(1e-300, 1.0, 2_000)])
    _close(special.erf(x), sc.erf(x), x)


def test_erf_against_math():
    x = np.concatenate([RNG.uniform(-6.0, 6.0, 5_000), [1.5, -1.5, 1.4999999999999998]])
    _with_math(special.erf, math.erf, x)


def test_erfc_dense_out_to_underflow_against_scipy():
    x = np.concatenate([np.linspace(-10.0, 26.5, 300_001),
                        RNG.uniform(-30.0, 26.5, 50_000)])
    _close(special.erfc(x), sc.erfc(x), x)
    assert special.erfc(27.3) == 0.0 and special.erfc(1e300) == 0.0


def test_erfc_subnormal_tail_against_math():
    # scipy flushes erfc to 0 from about 26.64 on; math.erfc, like ours,
    # goes on through the subnormals (absolute accuracy only, there).
    tail = np.linspace(26.5, 27.5, 2_001)
    expected = np.array([math.erfc(v) for v in tail])
    _close(special.erfc(tail), expected, tail, atol=2 * 5e-324,
           tiny=np.finfo(np.float64).tiny)
    assert (special.erfc(tail[tail > 27.23]) == 0.0).all()


def test_erfc_against_math():
    x = np.concatenate([RNG.uniform(-6.0, 27.0, 5_000), [1.5, -1.5, 2.5, 4.0, 7.0]])
    _with_math(special.erfc, math.erfc, x)


def test_erf_erfc_edges():
    assert special.erf(np.inf) == 1.0 and special.erf(-np.inf) == -1.0
    assert special.erfc(np.inf) == 0.0 and special.erfc(-np.inf) == 2.0
    assert np.isnan(special.erf(np.nan)) and np.isnan(special.erfc(np.nan))
    assert special.erf(0.0) == 0.0 and np.signbit(special.erf(-0.0))
    assert special.erfc(0.0) == 1.0
    assert special.erf(6.0) == 1.0 and special.erfc(-6.0) == 2.0
    assert special.erf(5e-324) == sc.erf(5e-324)


def test_erf_is_odd_and_erfc_complements():
    x = RNG.uniform(0.0, 10.0, 20_000)
    np.testing.assert_array_equal(special.erf(-x), -special.erf(x))
    np.testing.assert_allclose(special.erfc(x) + special.erfc(-x), 2.0,
                               rtol=0, atol=4e-16)


# --------------------------------------------------------------------------
# gamma, lgamma
# --------------------------------------------------------------------------


def test_gamma_dense_against_scipy():
    x = np.concatenate([np.linspace(-170.0, 171.6, 400_001),
                        RNG.uniform(-10.0, 10.0, 50_000),
                        RNG.uniform(-1e-3, 1e-3, 5_000)])
    normal = np.abs(sc.gamma(x)) >= np.finfo(np.float64).tiny
    _close(special.gamma(x[normal]), sc.gamma(x[normal]), x[normal])


def test_gamma_against_math_and_factorials():
    x = np.concatenate([RNG.uniform(-170.0, 171.6, 5_000),
                        RNG.uniform(-5.0, 5.0, 5_000)])
    _with_math(special.gamma, math.gamma, x)
    n = np.arange(1.0, 171.0)
    factorials = np.array([float(math.factorial(k - 1)) for k in range(1, 171)])
    _close(special.gamma(n), factorials, n, rtol=1e-14)
    assert list(special.gamma(np.arange(1.0, 11.0))) == [
        1.0, 1.0, 2.0, 6.0, 24.0, 120.0, 720.0, 5040.0, 40320.0, 362880.0]
    half = np.arange(0.5, 60.0)
    _close(special.gamma(half), sc.gamma(half), half, rtol=1e-14)


def test_gamma_poles_and_edges():
    # Documented: +inf at +0, -inf at -0, NaN at negative integers and -inf.
    assert special.gamma(0.0) == np.inf and special.gamma(-0.0) == -np.inf
    assert np.isnan(special.gamma(np.array([-1.0, -2.0, -170.0, -1e300, -np.inf]))).all()
    assert np.isnan(special.gamma(np.nan))
    assert special.gamma(np.inf) == np.inf
    assert special.gamma(171.7) == np.inf and special.gamma(1e300) == np.inf
    assert special.gamma(171.6) == pytest.approx(sc.gamma(171.6), rel=1e-13)
    # next to the poles: tiny offsets, both sides
    for pole in (0.0, -1.0, -2.0, -7.0, -100.0):
        for eps in (1e-15, 1e-10, 1e-6, -1e-6, -1e-10):
            x = np.array([pole + eps]) if pole else np.array([eps])
            _close(special.gamma(x), sc.gamma(x), x)
    tiny = np.array([1e-300, -1e-300, 1e-20, -1e-20, 2.0 ** -60, -(2.0 ** -61)])
    _close(special.gamma(tiny), sc.gamma(tiny), tiny)
    # far left it underflows, keeping the sign of gamma there
    assert special.gamma(-190.5) == 0.0
    assert abs(special.gamma(-171.5)) < 1e-300


def test_lgamma_dense_against_scipy():
    x = np.concatenate([np.linspace(-170.0, 400.0, 400_001),
                        RNG.uniform(-20.0, 20.0, 50_000),
                        np.geomspace(1e-300, 1e300, 20_000),
                        -np.geomspace(1e-300, 1e15, 5_000),
                        1.0 + RNG.uniform(-1e-3, 1e-3, 5_000),
                        2.0 + RNG.uniform(-1e-3, 1e-3, 5_000)])
    x = x[x != np.floor(x)]              # the poles are checked separately
    # absolute 1e-14 next to the zeros of log|gamma| (1, 2, -2.457..., ...)
    _close(special.lgamma(x), sc.gammaln(x), x, atol=1e-14)


def test_lgamma_keeps_relative_accuracy_next_to_one_and_two():
    # log gamma(1 + w) ~ -euler w and log gamma(2 + w) ~ (1 - euler) w;
    # the Taylor series with zeta coefficients (here: its first terms).
    euler = 0.57721566490153286061
    zeta2 = math.pi ** 2 / 6
    w = np.array([1e-9, -1e-9, 1e-12, -3e-8, 1e-15, -4e-16])
    w1 = (1.0 + w) - 1.0                 # the offsets floats can represent
    w2 = (2.0 + w) - 2.0
    one = -euler * w1 + (zeta2 / 2) * w1 * w1
    two = (1 - euler) * w2 + ((zeta2 - 1) / 2) * w2 * w2
    _close(special.lgamma(1.0 + w1), one, w1, rtol=1e-12)
    _close(special.lgamma(2.0 + w2), two, w2, rtol=1e-12)
    assert special.lgamma(1.0) == 0.0 and special.lgamma(2.0) == 0.0


def test_lgamma_against_math():
    x = np.concatenate([RNG.uniform(-100.0, 300.0, 5_000),
                        RNG.uniform(0.0, 5.0, 5_000)])
    x = x[x != np.floor(x)]
    _with_math(special.lgamma, math.lgamma, x, atol=1e-14)


def test_lgamma_poles_and_edges():
    poles = np.array([0.0, -0.0, -1.0, -2.0, -50.0, -1e300, np.inf, -np.inf])
    assert (special.lgamma(poles) == np.inf).all()
    assert np.isnan(special.lgamma(np.nan))
    x = np.array([1e-310, 5e-324, -1e-310, 1e-300, -1e-20, 1e305])
    _close(special.lgamma(x), [math.lgamma(v) for v in x], x)
    assert special.lgamma(1.7e308) == np.inf      # overflows, as scipy's


# --------------------------------------------------------------------------
# Bessel functions
# --------------------------------------------------------------------------

BESSEL_ZEROS = {  # first zeros (scipy.special.jn_zeros / yn_zeros)
    "besj0": sc.jn_zeros(0, 30), "besj1": sc.jn_zeros(1, 30),
    "besy0": sc.yn_zeros(0, 30), "besy1": sc.yn_zeros(1, 30),
}

# scipy's own error grows with x (about 5e-15 absolute at 1e4, where the
# functions are about 8e-3 in size), hence the absolute part of the bound.
BESSEL_ATOL = 1e-13


@pytest.mark.parametrize("name", ["besj0", "besj1", "besy0", "besy1"])
def test_bessel_dense_and_random_against_scipy(name):
    ours, reference = FUNCTIONS[name]
    low = -40.0 if name.startswith("besj") else 1e-6
    x = np.concatenate([np.linspace(low, 40.0, 200_001),
                        RNG.uniform(0.0, 1e4, 100_000),
                        np.linspace(9_990.0, 10_000.0, 10_001),
                        RNG.uniform(0.0, 1.0, 10_000)])
    _close(ours(x), reference(x), x, atol=BESSEL_ATOL)
    # where the tables, the series and Hankel's expansion meet
    joins = np.array([0.5, 1.5, 4.5, 5.5, 24.5, 25.5, 26.0])
    joins = np.concatenate([joins + d for d in (-1e-12, 0.0, 1e-12)])
    _close(ours(joins), reference(joins), joins, atol=1e-15)


@pytest.mark.parametrize("name", ["besj0", "besj1", "besy0", "besy1"])
def test_bessel_absolute_accuracy_next_to_zeros(name):
    ours, reference = FUNCTIONS[name]
    zeros = BESSEL_ZEROS[name]
    x = np.concatenate([zeros + d for d in (-1e-3, -1e-8, 0.0, 1e-8, 1e-3)])
    actual = ours(x)
    assert np.abs(actual - reference(x)).max() <= 1e-15
    assert np.abs(ours(zeros)).max() <= 1e-15


def test_bessel_small_arguments():
    x = np.array([5e-324, 1e-300, 1e-100, 1e-20, 1e-8, 1e-3])
    _close(special.besj0(x), sc.j0(x), x)
    _close(special.besj1(x), sc.j1(x), x)
    _close(special.besy0(x), sc.y0(x), x)
    _close(special.besy1(x[1:]), sc.y1(x[1:]), x[1:])
    assert special.besj0(0.0) == 1.0 and special.besj1(0.0) == 0.0
    assert np.signbit(special.besj1(-0.0))
    assert special.besy1(5e-324) == -np.inf      # -2/(pi x) overflows


def test_bessel_large_arguments():
    x = np.array([1e5, 1e6 + 0.3, 1e10, 1e15, 1e300])
    envelope = np.sqrt(2.0 / (np.pi * x))
    for name in ("besj0", "besj1", "besy0", "besy1"):
        ours, reference = FUNCTIONS[name]
        assert (np.abs(ours(x)) <= envelope * (1 + 1e-12)).all()
    # scipy's accuracy decays with x; up to 1e6 it is still a fair check
    _close(special.besj0(x[:2]), sc.j0(x[:2]), x[:2], atol=1e-13)
    _close(special.besy1(x[:2]), sc.y1(x[:2]), x[:2], atol=1e-13)


def test_bessel_symmetry_and_edges():
    x = RNG.uniform(0.0, 100.0, 10_000)
    np.testing.assert_array_equal(special.besj0(-x), special.besj0(x))
    np.testing.assert_array_equal(special.besj1(-x), -special.besj1(x))
    for name in ("besj0", "besj1"):
        ours = FUNCTIONS[name][0]
        assert ours(np.inf) == 0.0 and ours(-np.inf) == 0.0
        assert np.isnan(ours(np.nan))
    for name in ("besy0", "besy1"):
        ours = FUNCTIONS[name][0]
        assert ours(0.0) == -np.inf and ours(-0.0) == -np.inf
        assert np.isnan(ours(np.array([-1e-300, -1.0, -1e300, -np.inf]))).all()
        assert ours(np.inf) == 0.0
        assert np.isnan(ours(np.nan))


# --------------------------------------------------------------------------
# Shapes, dtypes, blocks, memory
# --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_nan_in_nan_out(name):
    ours, _ = FUNCTIONS[name]
    x = np.full(1000, np.nan)
    assert np.isnan(ours(x)).all()


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_shapes_dtypes_and_fresh_output(name):
    ours, reference = FUNCTIONS[name]
    scalar = ours(2.5)
    assert isinstance(scalar, np.ndarray) and scalar.shape == () and scalar.dtype == np.float64
    assert scalar == pytest.approx(reference(2.5), rel=1e-13)
    assert ours([1.5, 2.5]).shape == (2,)
    assert ours(np.arange(1, 4, dtype=np.int32)).dtype == np.float64
    assert ours(np.float32(0.5)).dtype == np.float64
    assert ours(np.zeros((0, 3))).shape == (0, 3)
    column = np.linspace(0.5, 30.0, 7).reshape(7, 1)
    grid = column + np.zeros((1, 5))
    out = ours(grid)
    assert out.shape == (7, 5) and out.flags.c_contiguous and out.flags.writeable
    np.testing.assert_array_equal(out, np.broadcast_to(ours(column), (7, 5)))
    # a non-contiguous view in, a fresh array out, the input untouched
    base = np.linspace(0.25, 50.0, 3000).reshape(60, 50)
    view = base[::2, ::3]
    keep = base.copy()
    result = ours(view)
    assert result.flags.c_contiguous and not np.shares_memory(result, base)
    np.testing.assert_array_equal(result, ours(np.ascontiguousarray(view)))
    np.testing.assert_array_equal(base, keep)


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_blocks_give_elementwise_results(name):
    # a long input mixing every region in every block (and crossing block
    # boundaries) gives exactly what each element gives alone
    ours, _ = FUNCTIONS[name]
    x = np.concatenate([RNG.uniform(-200.0, 200.0, 30_000), RNG.uniform(-5.0, 5.0, 30_000),
                        [0.0, -0.0, np.inf, -np.inf, np.nan, 1e300, -1e300]])
    RNG.shuffle(x)
    whole = ours(x)
    singles = np.array([ours(v) for v in x[::97]])
    np.testing.assert_array_equal(whole[::97], singles)


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@pytest.mark.parametrize("n", [special.SCRATCH_BLOCKS * special.MIN_BLOCK, 100_000, 1_000_000])
def test_temporaries_stay_below_one_input_size(name, n):
    # What the expression compiler counts on (peak_arrays: result + one).
    ours, _ = FUNCTIONS[name]
    x = RNG.uniform(-50.0, 200.0, n)
    x[::5] = RNG.uniform(-3.0, 3.0, x[::5].size)
    x[::13] = np.nan
    ours(x[:100])                          # build any tables first
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        before = tracemalloc.get_traced_memory()[0]
        result = ours(x)
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    assert result.nbytes == 8 * n
    assert peak <= 2 * 8 * n + 16_384, peak / (8 * n)
