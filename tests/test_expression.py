"""Tests for surfcli.sources.expression: the safe expression compiler.

Every numeric expectation is computed here with numpy directly, never taken
from the code under test.
"""

from __future__ import annotations

import builtins
import functools
import math
import pickle
import time
import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from surfcli.sources import special
from surfcli.sources.expression import (
    FUNCTION_NAMES,
    MAX_DEPTH,
    MAX_LENGTH,
    Expression,
    ExpressionError,
    compile_expression,
    constant,
    parse_range,
)

XY = ("x", "y")


def _arrays(seed: int = 1234) -> tuple[np.ndarray, np.ndarray]:
    """(6, 5) float64 test arrays with negatives, zeros and an inf."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-4.0, 4.0, size=(6, 5))
    y = rng.uniform(-4.0, 4.0, size=(6, 5))
    x[0, 0] = 0.0
    y[0, 1] = 0.0
    x[1, 1] = -1.0
    y[2, 2] = np.inf
    return x, y


def _evaluate(text: str, **arrays) -> np.ndarray:
    return compile_expression(text, XY)(**arrays)


def _assert_same(actual: np.ndarray, expected) -> None:
    expected = np.asarray(expected, dtype=np.float64)
    assert actual.dtype == np.float64
    assert actual.shape == expected.shape
    np.testing.assert_array_equal(actual, expected)  # NaNs compare equal


def _error(text: str, variables=XY) -> ExpressionError:
    with pytest.raises(ExpressionError) as info:
        compile_expression(text, variables)
    return info.value


# --------------------------------------------------------------------------
# Operators, functions, constants
# --------------------------------------------------------------------------

BINARY = [
    ("+", np.add),
    ("-", np.subtract),
    ("*", np.multiply),
    ("/", np.true_divide),
    ("%", np.mod),
    ("**", np.power),
    ("^", np.power),
]


@pytest.mark.parametrize("symbol,ufunc", BINARY)
def test_binary_operator_matches_numpy(symbol, ufunc):
    x, y = _arrays()
    with np.errstate(all="ignore"):
        expected = ufunc(x, y)
    _assert_same(_evaluate(f"x {symbol} y", x=x, y=y), expected)


def test_unary_minus_and_plus():
    x, y = _arrays()
    _assert_same(_evaluate("-x", x=x, y=y), np.negative(x))
    _assert_same(_evaluate("+x", x=x, y=y), x)
    _assert_same(_evaluate("- -x", x=x, y=y), x)
    _assert_same(_evaluate("-(x + y)", x=x, y=y), -(x + y))


UNARY_FUNCTIONS = [
    ("sin", np.sin), ("cos", np.cos), ("tan", np.tan),
    ("asin", np.arcsin), ("acos", np.arccos), ("atan", np.arctan),
    ("sinh", np.sinh), ("cosh", np.cosh), ("tanh", np.tanh),
    ("exp", np.exp), ("log", np.log), ("log10", np.log10),
    ("log2", np.log2), ("sqrt", np.sqrt), ("abs", np.abs),
    ("floor", np.floor), ("ceil", np.ceil), ("sign", np.sign),
]


@pytest.mark.parametrize("name,ufunc", UNARY_FUNCTIONS)
def test_unary_function_matches_numpy(name, ufunc):
    x, y = _arrays()
    x = x / 3.0  # so asin/acos see some values inside [-1, 1]
    with np.errstate(all="ignore"):
        expected = ufunc(x)
    _assert_same(_evaluate(f"{name}(x)", x=x, y=y), expected)


@pytest.mark.parametrize("name,ufunc", [("atan2", np.arctan2),
                                        ("hypot", np.hypot)])
def test_binary_function_matches_numpy(name, ufunc):
    x, y = _arrays()
    _assert_same(_evaluate(f"{name}(y, x)", x=x, y=y), ufunc(y, x))


def test_min_max_elementwise_with_several_arguments():
    x, y = _arrays()
    _assert_same(_evaluate("min(x, y)", x=x, y=y), np.minimum(x, y))
    _assert_same(_evaluate("max(x, y)", x=x, y=y), np.maximum(x, y))
    _assert_same(_evaluate("min(x, y, 0.5, -x)", x=x, y=y),
                 np.minimum(np.minimum(np.minimum(x, y), 0.5), -x))
    _assert_same(_evaluate("max(x, 1, y)", x=x, y=y),
                 np.maximum(np.maximum(x, 1.0), y))


def test_modulo_is_floored_like_numpy():
    x = np.array([-7.0, -1.5, 0.0, 1.5, 7.0])
    _assert_same(_evaluate("x % 3", x=x), np.mod(x, 3.0))
    _assert_same(_evaluate("x % -3", x=x), np.mod(x, -3.0))
    assert _evaluate("x % 3", x=x)[0] == np.mod(-7.0, 3.0)  # not math.fmod


@pytest.mark.parametrize("text,expected", [
    ("x^2+1", lambda x: np.power(x, 2.0) + 1.0),
    ("x**2+1", lambda x: np.power(x, 2.0) + 1.0),
    ("-x^2", lambda x: -np.power(x, 2.0)),
    ("-x**2", lambda x: -np.power(x, 2.0)),
    ("2*x^2", lambda x: 2.0 * np.power(x, 2.0)),
    ("x^-1", lambda x: np.power(x, -1.0)),
    ("(-x)^2", lambda x: np.power(-x, 2.0)),
    ("x^2^0.5", lambda x: np.power(x, np.power(2.0, 0.5))),
    ("x ^ 3 % 2", lambda x: np.mod(np.power(x, 3.0), 2.0)),
])
def test_caret_power_precedence(text, expected):
    x, _ = _arrays()
    with np.errstate(all="ignore"):
        want = expected(x)
    _assert_same(_evaluate(text, x=x), want)


def test_caret_is_right_associative():
    right = np.power(2.0, np.power(3.0, 2.0))
    left = np.power(np.power(2.0, 3.0), 2.0)
    assert constant("2^3^2") == right
    assert constant("2**3**2") == right
    assert constant("(2^3)^2") == left
    assert constant("-2^2") == -np.power(2.0, 2.0)


def test_constants_pi_and_e():
    x, y = _arrays()
    assert constant("pi") == np.pi
    assert constant("e") == np.e
    _assert_same(_evaluate("2*pi*x + e", x=x, y=y), 2.0 * np.pi * x + np.e)


@pytest.mark.parametrize("text,value", [
    ("2", 2.0), (".5", 0.5), ("1e-3", 1e-3), ("1.5e2", 150.0), ("7.", 7.0),
])
def test_numeric_literals_are_float64(text, value):
    result = compile_expression(text, XY)(x=np.zeros(3))
    assert result.dtype == np.float64
    _assert_same(result, np.full(3, value))


def test_integer_literals_use_float_arithmetic():
    # Python ints would give 7 // 2-style surprises or exact huge ints.
    assert constant("7/2") == 3.5
    assert constant("2**0.5") == np.sqrt(2.0)
    assert constant("10**400") == np.inf
    assert constant("1" * 400) == np.inf  # literal too large for a float


def test_power_tower_is_inf_and_fast():
    start = time.perf_counter()
    value = constant("9**9**9**9")
    assert time.perf_counter() - start < 1.0
    assert value == np.inf
    assert constant("9^9^9^9") == np.inf


def test_undefined_points_are_silent_nan_and_inf():
    x = np.array([-1.0, 0.0, 1.0])
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        logs = _evaluate("log(x)", x=x)
        inverse = _evaluate("1/x", x=x)
        zero_over_zero = constant("0/0")
        sqrt = _evaluate("sqrt(x)", x=x)
    with np.errstate(all="ignore"):
        _assert_same(logs, np.log(x))
        _assert_same(inverse, 1.0 / x)
        _assert_same(sqrt, np.sqrt(x))
    assert np.isnan(logs[0]) and logs[1] == -np.inf
    assert inverse[1] == np.inf
    assert np.isnan(constant("log(-1)"))
    assert constant("1/0") == np.inf
    assert np.isnan(zero_over_zero)


# --------------------------------------------------------------------------
# New functions
# --------------------------------------------------------------------------

NEW_UNARY = [
    ("cbrt", np.cbrt), ("asinh", np.arcsinh), ("acosh", np.arccosh),
    ("atanh", np.arctanh), ("sgn", np.sign), ("int", np.trunc),
]


@pytest.mark.parametrize("name,ufunc", NEW_UNARY)
def test_new_unary_functions_match_numpy(name, ufunc):
    x, y = _arrays()
    x = np.concatenate([x.ravel(), [1.5, -1.5, 2.5, -0.5, 0.999, -0.999,
                                    np.nan, np.inf, -np.inf, -0.0]])
    with np.errstate(all="ignore"):
        expected = ufunc(x)
    _assert_same(compile_expression(f"{name}(x)", ("x",))(x=x), expected)


def test_int_truncates_toward_zero_like_gnuplot():
    x = np.array([-2.7, -2.0, -0.5, 0.5, 2.0, 2.7])
    _assert_same(_evaluate("int(x)", x=x), [-2.0, -2.0, -0.0, 0.0, 2.0, 2.0])


def test_pow_and_mod_are_the_operators():
    x, y = _arrays()
    with np.errstate(all="ignore"):
        _assert_same(_evaluate("pow(x, y)", x=x, y=y), np.power(x, y))
        _assert_same(_evaluate("pow(x, y)", x=x, y=y), _evaluate("x^y", x=x, y=y))
        _assert_same(_evaluate("mod(x, y)", x=x, y=y), np.mod(x, y))
        _assert_same(_evaluate("mod(x, y)", x=x, y=y), _evaluate("x % y", x=x, y=y))
    assert constant("mod(-7, 3)") == 2.0          # floored, as '%'
    assert constant("pow(2, -1)") == 0.5


SPECIAL = ["erf", "erfc", "gamma", "lgamma", "besj0", "besj1", "besy0", "besy1"]


@pytest.mark.parametrize("name", SPECIAL)
def test_special_functions_are_wired(name):
    x = np.linspace(-6.0, 30.0, 37).reshape(37, 1)
    y = np.linspace(0.5, 1.5, 3).reshape(1, 3)
    result = compile_expression(f"{name}(x*y)", XY)(x=x, y=y)
    _assert_same(result, getattr(special, name)(x * y))
    assert name in FUNCTION_NAMES
    # against the standard library where it has the function
    if name in ("erf", "erfc", "gamma", "lgamma"):
        assert constant(f"{name}(0.75)") == pytest.approx(
            getattr(math, name)(0.75), rel=1e-13)


def test_function_names_is_the_public_set():
    assert FUNCTION_NAMES >= {
        "pow", "mod", "cbrt", "erf", "erfc", "gamma", "lgamma", "besj0",
        "besj1", "besy0", "besy1", "asinh", "acosh", "atanh", "sgn", "int",
        "where", "sin", "min", "max", "hypot", "sign"}
    assert "ln" not in FUNCTION_NAMES       # an alias, with a hint only
    assert isinstance(FUNCTION_NAMES, frozenset)


@pytest.mark.parametrize("name", sorted(FUNCTION_NAMES))
def test_function_names_are_not_variable_names(name):
    with pytest.raises(ValueError):
        compile_expression("1", (name,))


def test_pi_letter_is_pi():
    assert constant("\u03c0") == np.pi
    assert constant("2*\u03c0") == 2.0 * np.pi
    assert compile_expression("\u03c0*x", XY).names == frozenset({"x"})


# --------------------------------------------------------------------------
# Comparisons, logic, conditionals
# --------------------------------------------------------------------------

COMPARISONS = [("<", np.less), ("<=", np.less_equal), (">", np.greater),
               (">=", np.greater_equal), ("==", np.equal), ("!=", np.not_equal)]


def _with_nan() -> tuple[np.ndarray, np.ndarray]:
    x, y = _arrays()
    x[3, 3] = np.nan
    y[4, 0] = np.nan
    x[5, :] = y[5, :]               # some equal pairs
    return x, y


@pytest.mark.parametrize("symbol,ufunc", COMPARISONS)
def test_comparison_gives_one_or_zero_ieee(symbol, ufunc):
    x, y = _with_nan()
    result = _evaluate(f"x {symbol} y", x=x, y=y)
    _assert_same(result, ufunc(x, y).astype(np.float64))
    assert set(np.unique(result)) <= {0.0, 1.0}
    # IEEE: NaN compares false, except '!='
    assert constant(f"nan {symbol} nan") == (1.0 if symbol == "!=" else 0.0)
    assert constant(f"1 {symbol} nan") == (1.0 if symbol == "!=" else 0.0)


def test_comparison_chains_mean_and():
    x, y = _with_nan()
    expected = (np.less(-1.0, x) & np.less_equal(x, y) & np.less(y, 3.0)).astype(float)
    _assert_same(_evaluate("-1 < x <= y < 3", x=x, y=y), expected)
    _assert_same(_evaluate("x < y > 0", x=x, y=y),
                 (np.less(x, y) & np.greater(y, 0.0)).astype(float))
    assert constant("1 < 2 < 3") == 1.0
    assert constant("1 < 3 < 2") == 0.0
    assert constant("3 > 2 == 2") == 1.0            # (3 > 2) and (2 == 2)


def test_comparisons_bind_looser_than_arithmetic():
    assert constant("1 + 2 < 4") == 1.0
    assert constant("2 * 3 == 6") == 1.0
    assert constant("-2^2 < 0") == 1.0
    assert constant("(1 < 2) + (3 < 4)") == 2.0


def _truth(a):
    return np.where(np.isnan(a), np.nan, (a != 0).astype(float))


def test_and_or_not_with_nan_propagation():
    a = np.array([0.0, 0.0, 1.0, 1.0, np.nan, np.nan, 0.0, -0.0, np.inf, 2.5])
    b = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0, np.nan, 1.0, 1.0, -3.0])
    both = np.where(np.isnan(a) | np.isnan(b), np.nan,
                    ((a != 0) & (b != 0)).astype(float))
    either = np.where(np.isnan(a) | np.isnan(b), np.nan,
                      ((a != 0) | (b != 0)).astype(float))
    negation = np.where(np.isnan(a), np.nan, (a == 0).astype(float))
    for text in ("x and y", "x && y", "x&&y"):
        _assert_same(_evaluate(text, x=a, y=b), both)
    for text in ("x or y", "x || y", "x||y"):
        _assert_same(_evaluate(text, x=a, y=b), either)
    for text in ("not x", "!x", "! x", "not(x)"):
        _assert_same(_evaluate(text, x=a, y=b), negation)
    _assert_same(_evaluate("!!x", x=a), _truth(a))
    _assert_same(_evaluate("x and y and x", x=a, y=b), both)


def test_and_binds_tighter_than_or():
    assert constant("1 or 0 and 0") == 1.0
    assert constant("(1 or 0) and 0") == 0.0
    assert constant("1 || 0 && 0") == 1.0
    assert constant("0 && 1 || 1") == 1.0


def test_bang_is_a_unary_operator_but_not_is_pythons():
    # gnuplot/C: !x == 0 is (!x) == 0; Python: not x == 0 is not (x == 0)
    x = np.array([0.0, 2.0])
    _assert_same(_evaluate("!x == 0", x=x), [0.0, 1.0])
    _assert_same(_evaluate("not x == 0", x=x), [0.0, 1.0])
    _assert_same(_evaluate("!x + 1", x=x), [2.0, 1.0])
    _assert_same(_evaluate("not x + 1", x=x), [0.0, 0.0])
    _assert_same(_evaluate("x != 0", x=x), [0.0, 1.0])
    _assert_same(_evaluate("x!=!x", x=x), [1.0, 1.0])
    _assert_same(_evaluate("!x^2", x=x), [1.0, 0.0])


def test_where_function():
    x, y = _with_nan()
    expected = np.where(np.isnan(x), np.nan, np.where(x != 0, y, -y))
    _assert_same(_evaluate("where(x, y, -y)", x=x, y=y), expected)
    _assert_same(_evaluate("where(x > 0, x, 0)", x=x, y=y),
                 np.where(x > 0, x, 0.0))            # NaN > 0 is false: 0
    assert constant("where(inf, 1, 2)") == 1.0
    assert constant("where(-0.0, 1, 2)") == 2.0
    assert np.isnan(constant("where(nan, 1, 2)"))
    col = np.arange(3.0).reshape(3, 1)
    row = np.arange(4.0).reshape(1, 4)
    _assert_same(_evaluate("where(x - 1, y, 7)", x=col, y=row),
                 np.where(col - 1 != 0, row, 7.0) + np.zeros((3, 4)))


def test_conditional_operator_is_where():
    x, y = _with_nan()
    _assert_same(_evaluate("x ? y : -y", x=x, y=y), _evaluate("where(x, y, -y)", x=x, y=y))
    _assert_same(_evaluate("x > 0 ? x : y", x=x, y=y),
                 np.where(np.greater(x, 0.0), x, y))


def test_gnuplot_one_over_zero_leaves_holes():
    x = np.array([-2.0, -0.0, 0.0, 0.5, 3.0])
    result = _evaluate("x > 0 ? sin(x) : 1/0", x=x)
    assert result.dtype == np.float64
    assert not np.isfinite(result[:3]).any()           # holes where x <= 0
    np.testing.assert_array_equal(result[3:], np.sin(x[3:]))
    assert (result[:3] == np.inf).all()


def test_conditional_is_right_associative_and_nests_in_the_middle():
    x = np.array([-2.0, 0.0, 0.5, 2.0])
    # a ? b : c ? d : e is a ? b : (c ? d : e)
    _assert_same(_evaluate("x < 0 ? -1 : x < 1 ? 0 : 1", x=x), [-1.0, 0.0, 0.0, 1.0])
    _assert_same(_evaluate("x < 0 ? -1 : (x < 1 ? 0 : 1)", x=x), [-1.0, 0.0, 0.0, 1.0])
    # a ? b ? c : d : e is a ? (b ? c : d) : e
    _assert_same(_evaluate("x > 0 ? x > 1 ? 2 : 1 : 0", x=x), [0.0, 0.0, 1.0, 2.0])
    _assert_same(_evaluate("x > 0 ? (x > 1 ? 2 : 1) : 0", x=x), [0.0, 0.0, 1.0, 2.0])
    assert constant("1 ? 0 ? 5 : 6 : 7 ? 8 : 9") == 6.0
    assert constant("0 ? 0 ? 5 : 6 : 0 ? 8 : 9") == 9.0


def test_conditional_has_the_lowest_precedence():
    assert constant("1 ? 2 : 3 + 10") == 2.0            # else part is 3 + 10
    assert constant("0 ? 2 : 3 + 10") == 13.0
    assert constant("(0 ? 2 : 3) + 10") == 13.0
    assert constant("0 || 1 ? 5 : 6") == 5.0            # (0 || 1) ? 5 : 6
    assert constant("1 + 1 == 2 ? 5 : 6") == 5.0
    assert constant("2 * (1 ? 3 : 4)") == 6.0


def test_conditional_inside_parentheses_and_arguments():
    x = np.array([-1.0, 2.0])
    _assert_same(_evaluate("max(x > 0 ? x : -x, 1.5)", x=x), [1.5, 2.0])
    _assert_same(_evaluate("atan2(x ? 1 : 2, x < 0 ? 3 : 4)", x=x),
                 [np.arctan2(1.0, 3.0), np.arctan2(1.0, 4.0)])
    _assert_same(_evaluate("sin((x > 0 ? x : 0))", x=x), [0.0, np.sin(2.0)])
    _assert_same(_evaluate("min(1, x ? 2 : 3, x < 0 ? -5 : 5)", x=x), [-5.0, 1.0])
    _assert_same(_evaluate("(x>0?x:0)^2", x=x), [0.0, 4.0])
    assert constant("\t1\n?\n2\t:\t3") == 2.0


def test_conditional_with_nan_condition_is_nan():
    x = np.array([np.nan, 1.0, 0.0])
    result = _evaluate("x ? 10 : 20", x=x)
    assert np.isnan(result[0]) and list(result[1:]) == [10.0, 20.0]
    # a comparison with NaN is false, so this one picks the else branch
    _assert_same(_evaluate("x > 0 ? 10 : 20", x=x), [20.0, 10.0, 20.0])


CONDITIONAL_ERRORS = [
    # text, column, fragment
    ("x ? 1", 2, "'?' without a matching ':'"),
    ("x ? y ? 1 : 2", 2, "'?' without a matching ':'"),
    ("x : 1", 2, "':' without a matching '?'"),
    ("x ? 1 : 2 : 3", 10, "':' without a matching '?'"),
    ("(x ? 1) : 2", 3, "'?' without a matching ':'"),
    ("max(x ? 1, 2 : 3)", 6, "'?' without a matching ':'"),
    ("x ? (1 : 2)", 7, "':' without a matching '?'"),
    ("? 1 : 2", 0, "missing condition before '?'"),
    ("x ? : 1", 4, "missing value between '?' and ':'"),
    ("x ? 1 :", 6, "missing value after ':'"),
    ("x ? 1 : ", 6, "missing value after ':'"),
    ("sin(x ? 1 :)", 10, "missing value after ':'"),
    ("x ?? 1 : 2", 3, "missing condition before '?'"),
    ("x ? 1 : (2", 8, "'(' was never closed"),
    ("x > 0 ? foo(x) : 1", 8, "unknown function 'foo'"),
    ("x ? 1 : zz", 8, "unknown name 'zz'"),
    ("x^2 ? 1 : zz", 10, "unknown name 'zz'"),
    ("x ? 1 : 2 ? zz : 3", 12, "unknown name 'zz'"),
    ("  x ?\t1 : zz", 10, "unknown name 'zz'"),
    ("x ? 1 : 2 +", 11, "end of expression"),
    ("x ? 1 + : 2", 8, "invalid syntax"),
    ("x ? max(1, 2) : min()", 16, "min takes at least 2 arguments"),
    ("sin(x ? 1 : 2, 3)", 0, "sin takes 1 argument, got 2"),
    ("x && !y || zz", 11, "unknown name 'zz'"),
    ("!!zz", 2, "unknown name 'zz'"),
    ("x &&", 4, "end of expression"),
    ("x ||", 4, "end of expression"),
    ("x && && y", 5, "invalid syntax"),
    ("x if y else 1", 2, "write c ? a : b or where(c, a, b)"),
    ("where(x, 1)", 0, "where takes 3 arguments, got 2"),
    ("x < 1 is y", 6, "'is'"),
]


@pytest.mark.parametrize("text,col,fragment", CONDITIONAL_ERRORS)
def test_conditional_and_logic_errors(text, col, fragment):
    err = _error(text)
    assert fragment in err.message, err.message
    assert err.col == col, (err.message, err.col)
    assert "\n" not in str(err)


def test_lambda_dict_and_slice_colons_keep_their_messages():
    assert "lambda" in _error("lambda: 1").message
    assert "lambda" in _error("(lambda: 0)()").message
    assert "braces" in _error("{x: 1}").message
    assert "subscript" in _error("x[1:2]").message
    assert "':='" in _error("(y := 2)").message


def test_ternary_depth_counts_toward_the_limit():
    x, _ = _arrays()
    ok = "x ? " * (MAX_DEPTH - 1) + "1" + " : 0" * (MAX_DEPTH - 1)
    assert len(ok) <= MAX_LENGTH
    _assert_same(_evaluate(ok, x=x), np.where(x != 0, 1.0, 0.0))
    chain = "x ? 1 : " * (MAX_DEPTH - 1) + "2"
    _assert_same(_evaluate(chain, x=x), np.where(x != 0, 1.0, 2.0))
    for text in ("x ? 1 : " * MAX_DEPTH + "2",
                 "x ? " * MAX_DEPTH + "1" + " : 0" * MAX_DEPTH,
                 "(" * 60 + "x ? 1 : " * 41 + "2" + ")" * 60,
                 "x?1:" * (MAX_LENGTH // 4)):
        assert len(text) <= MAX_LENGTH
        err = _error(text)
        assert str(MAX_DEPTH) in err.message, err.message


def test_depth_error_for_ternary_points_into_the_text():
    # the rewrite stops at the first '?' past the bracket limit ...
    text = "x ? 1 : " * (MAX_DEPTH + 20) + "2"
    err = _error(text)
    assert text[err.col] == "?" and err.col == 8 * MAX_DEPTH + 2
    # ... the tree check at the first node past the node limit (the
    # condition of the innermost conditional)
    text = "x ? 1 : " * MAX_DEPTH + "2"
    assert _error(text).col == 8 * (MAX_DEPTH - 1)


def test_long_logic_chains_within_the_length_limit():
    x, y = _arrays()
    text = "x" + " && y" * ((MAX_LENGTH - 1) // 5)
    assert len(text) <= MAX_LENGTH
    expected = np.where(np.isnan(x) | np.isnan(y), np.nan,
                        ((x != 0) & (y != 0)).astype(float))
    _assert_same(_evaluate(text, x=x, y=y), expected)
    text = "!" * (MAX_DEPTH - 1) + "x"
    compile_expression(text, XY)
    assert str(MAX_DEPTH) in _error("!" * MAX_DEPTH + "x").message


# --------------------------------------------------------------------------
# Hints for common mistakes
# --------------------------------------------------------------------------

HINTS = [
    # text, column, exact message
    ("sin x", 4, "write sin(x): a function's argument goes in parentheses"),
    ("cos 2*x", 4, "write cos(2*x): a function's argument goes in parentheses"),
    ("1 + cos 2*x + 1", 8, "write cos(2*x): a function's argument goes in parentheses"),
    ("log 2", 4, "write log(2): a function's argument goes in parentheses"),
    ("sin cos(x)", 4, "write sin(cos(x)): a function's argument goes in parentheses"),
    ("sin(x)cos(y)", 6, "missing '*' between 'sin(x)' and 'cos(y)'"),
    ("sin(x) cos(y)", 7, "missing '*' between 'sin(x)' and 'cos(y)'"),
    ("(x+1)(x-1)", 5, "missing '*' between '(x+1)' and '(x-1)'"),
    ("2(x)", 1, "missing '*' between '2' and '(x)'"),
    ("2 (x+1)", 2, "missing '*' between '2' and '(x+1)'"),
    ("sin(x)(y)", 6, "missing '*' between 'sin(x)' and '(y)'"),
    ("(x ? 1 : 2)(3)", 11, "missing '*' between '(x ? 1 : 2)' and '(3)'"),
    ("x y", 2, "missing '*' between 'x' and 'y'"),
    ("2 x", 2, "missing '*' between '2' and 'x'"),
    ("x sin(y)", 2, "missing '*' between 'x' and 'sin(y)'"),
    ("(x+1) y", 6, "missing '*' between '(x+1)' and 'y'"),
    ("x^2 y", 4, "missing '*' between '2' and 'y'"),
    ("ln(x)", 0, "unknown function 'ln'; did you mean log?"),
    ("x + ln(y)", 4, "unknown function 'ln'; did you mean log?"),
    ("ln x", 0, "unknown function 'ln'; did you mean log? (write log(x))"),
    ("arcsin(x)", 0, "unknown function 'arcsin'; did you mean asin?"),
    ("arccos(x)", 0, "unknown function 'arccos'; did you mean acos?"),
    ("arctan(x)", 0, "unknown function 'arctan'; did you mean atan?"),
    ("arctan2(y, x)", 0, "unknown function 'arctan2'; did you mean atan2?"),
    ("fabs(x)", 0, "unknown function 'fabs'; did you mean abs?"),
    ("power(x, 2)", 0, "unknown function 'power'; did you mean pow?"),
    ("trunc(x)", 0, "unknown function 'trunc'; did you mean int?"),
    ("j0(x)", 0, "unknown function 'j0'; did you mean besj0?"),
    ("gammaln(x)", 0, "unknown function 'gammaln'; did you mean lgamma?"),
    ("sqr(x)", 0, "unknown function 'sqr'; did you mean sqrt?"),   # difflib
    ("|x|", 0, "'|' is not allowed: write abs(x) for |x|"),
    ("x * |y - 1|", 4, "'|' is not allowed: write abs(x) for |x|"),
    ("x\u00b2", 1, "'\u00b2' is not allowed: write ^2 for a power, as in x^2"),
    ("x\u00b3 + 1", 1, "'\u00b3' is not allowed: write ^3 for a power, as in x^3"),
    ("x \u00d7 y", 2, "'\u00d7' is not allowed: write '*' to multiply"),
    ("x \u00b7 y", 2, "'\u00b7' is not allowed: write '*' to multiply"),
    ("x \u00f7 y", 2, "'\u00f7' is not allowed: write '/' to divide"),
    ("x \u2212 1", 2, "'\u2212' is not allowed: write '-' (the ASCII minus)"),
    ("x \u2264 1", 2, "'\u2264' is not allowed: write '<='"),
    ("\u221ax", 0, "'\u221a' is not allowed: write sqrt(x)"),
    ("2\u03c0", 0, "invalid number '2\u03c0': write '*' between a number and a name, as in '2*\u03c0'"),
    ("sin^2(x)", 3, "write sin(x)^2 instead of sin^2(x): the power goes after the call"),
    ("sin**2(x)", 3, "write sin(x)^2 instead of sin^2(x): the power goes after the call"),
    ("1 + cos^3(2*x)", 7, "write cos(2*x)^3 instead of cos^3(2*x): the power goes after the call"),
    ("sin^2 x", 3, "'sin' is a function: write sin(x)^2, not sin^2(x); the power goes after the call"),
    ("sin^-1(x)", 3, "write asin(x) for the inverse of sin, or sin(x)^-1 for 1/sin(x)"),
    ("1.5.2", 0, "invalid number '1.5.2'"),
    ("1,5", 1, "',' is not allowed here: give a single expression (for a decimal number write 1.5, with a point)"),
    ("3,14*x", 1, "',' is not allowed here: give a single expression (for a decimal number write 3.14, with a point)"),
    ("sin(0,5*x)", 0, "sin takes 1 argument, got 2 (for a decimal number write 0.5, with a point)"),
    ("1, 5", 1, "',' is not allowed here: give a single expression"),
    ("[x+1]*2", 0, "lists ('[...]') are not allowed: use '(' and ')' for grouping"),
    ("sin[x]", 3, "subscripts ('[...]') are not allowed: call a function with parentheses, as in sin(x)"),
    ("{x+1}*2", 0, "braces ('{...}') are not allowed: use '(' and ')' for grouping"),
    ("x!", 1, "'!' after a value (a factorial) is not supported: write gamma(n+1) for n!"),
    ("np.sin(x)", 2, "attribute access ('.sin') is not allowed: write sin(...) without 'np.'"),
    ("math.pi * x", 4, "attribute access ('.pi') is not allowed: write pi without 'math.'"),
    ("PI * x", 0, "unknown name 'PI'; the variables are x, y; did you mean pi?"),
    ("X + 1", 0, "unknown name 'X'; the variables are x, y; did you mean x?"),
    ("~x", 0, "operator '~' is not allowed (use 'not' or '!' for a logical not)"),
    ("x | y", 2, "operator '|' is not allowed (use 'or' or '||' for a logical or)"),
    ("x & y", 2, "operator '&' is not allowed (use 'and' or '&&' for a logical and)"),
]


@pytest.mark.parametrize("text,col,message", HINTS)
def test_hint_for_common_mistake(text, col, message):
    err = _error(text)
    assert err.message == message
    assert err.col == col, (err.message, err.col)
    assert str(err) == f"{message} at column {col + 1}"


def test_hints_do_not_refuse_valid_text():
    x, y = _arrays()
    for text in ("sin (x)", "sin(x)*cos(y)", "x*y", "atan2(1,5)", "max(1,5)",
                 "(x+1)*(x-1)", "2*(x)", "abs(x)", "x^2", "sin(x)^2",
                 "x != y", "x!=y", "\u03c0 * x"):
        compile_expression(text, XY)(x=x, y=y)


def test_alias_hints_yield_to_variables_of_that_name():
    assert compile_expression("j0 * 2", ("j0",))(j0=np.array([1.5]))[0] == 3.0
    with pytest.raises(ExpressionError) as info:
        compile_expression("j0 x", ("j0", "x"))
    assert info.value.message == "missing '*' between 'j0' and 'x'"
    with pytest.raises(ExpressionError) as info:
        compile_expression("j0(x)", ("j0", "x"))
    assert "'j0' is not a function" in info.value.message


def test_hints_in_ranges_point_into_the_range_text():
    with pytest.raises(ExpressionError) as info:
        parse_range("0 : 2 pi")
    assert info.value.col == 6 and "missing '*'" in info.value.message
    with pytest.raises(ExpressionError) as info:
        parse_range("-sqrt 2 : 1")
    assert info.value.col == 6 and "write sqrt(2)" in info.value.message


# --------------------------------------------------------------------------
# peak_arrays: an upper bound on what evaluation really allocates
# --------------------------------------------------------------------------

PEAK_CASES = [
    "x*y", "sin(x)+(sin(x)+(sin(x)+sin(y)))", "min(x, y, x*y, 1)", "max(x, 0, y)",
    "x > 0 ? sin(x) : 1/0", "x < y < 1 < x*y", "x and y or not x", "!x && y",
    "where(x, y, x*y)", "erf(x) + gamma(y)", "besj0(x*y) * besy1(x)",
    "lgamma(x) - erfc(y*x)", "x ? y ? 1 : 2 : x*y", "(x > 0) + (y > 0)",
    "pow(x, y) + mod(x, y)", "int(x) + sgn(y) + cbrt(x)", "gamma(besj0(erf(x)))",
    "(x*y + x*y) * sin(sin(x))", "x == y", "-(x*y)", "2*pi",
]


@pytest.mark.parametrize("text", PEAK_CASES)
def test_peak_arrays_bounds_the_real_peak(text):
    n = 1 << 17
    rng = np.random.default_rng(3)
    x = rng.uniform(-5.0, 5.0, n)
    y = rng.uniform(-5.0, 5.0, n)
    x[::17] = 0.0
    expr = compile_expression(text, XY)
    expr(x=x[:10], y=y[:10])                 # build any tables first
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        before = tracemalloc.get_traced_memory()[0]
        expr(x=x, y=y)
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    assert peak <= expr.peak_arrays * 8 * n + 65_536, (peak / (8 * n), expr.peak_arrays)


def test_peak_arrays_of_new_operations():
    def peak(text):
        return compile_expression(text, XY).peak_arrays
    assert peak("x < y") == 1 and peak("x + y") == 1
    assert peak("erf(x)") == 2                  # result + block scratch
    assert peak("where(x, y, 0)") == 2          # result + mask
    assert peak("x ? y : 0") == peak("where(x, y, 0)")
    assert peak("2*pi + gamma(3)") == 1         # constants only: scalars
    assert peak("x > 0 ? sin(x) : 1/0") == 4    # cond, sin, result, mask



# --------------------------------------------------------------------------
# Shapes, aliasing, the Expression object
# --------------------------------------------------------------------------


def test_constant_expression_broadcasts_to_full_shape():
    x = np.zeros((4, 1))
    y = np.zeros((1, 3))
    result = compile_expression("2", XY)(x=x, y=y)
    assert result.shape == (4, 3)
    assert result.flags.c_contiguous and result.flags.writeable
    _assert_same(result, np.full((4, 3), 2.0))
    result[0, 0] = 5.0  # must be a real array, not a broadcast view
    assert result[1, 1] == 2.0


def test_result_uses_broadcast_shape_of_all_arrays():
    x = np.arange(4.0).reshape(4, 1)
    y = np.arange(3.0).reshape(1, 3)
    _assert_same(_evaluate("x", x=x, y=y), np.broadcast_to(x, (4, 3)))
    _assert_same(_evaluate("x + y", x=x, y=y), x + y)
    assert _evaluate("pi", x=x, y=y).shape == np.broadcast(x, y).shape


def test_result_never_aliases_input_and_is_contiguous():
    base = np.arange(12.0).reshape(3, 4)
    x = base[:, ::2]  # non-contiguous view
    keep = x.copy()
    for text in ("x", "+x", "(x)"):
        result = compile_expression(text, ("x",))(x=x)
        assert result.flags.c_contiguous
        assert not np.shares_memory(result, base)
        result[...] = -1.0
        np.testing.assert_array_equal(x, keep)


def test_inputs_of_other_dtypes_are_converted():
    x = np.arange(5, dtype=np.int32)
    _assert_same(_evaluate("x / 2", x=x), x.astype(np.float64) / 2.0)
    _assert_same(_evaluate("x * 2", x=[1, 2]), np.array([2.0, 4.0]))


def test_names_variables_and_text():
    expr = compile_expression("sin(x) + pi", XY)
    assert isinstance(expr, Expression)
    assert expr.text == "sin(x) + pi"
    assert expr.variables == XY
    assert expr.names == frozenset({"x"})
    assert compile_expression("2*e", XY).names == frozenset()
    assert compile_expression("u*v", ("u", "v")).names == frozenset({"u", "v"})


def test_call_with_wrong_variables_is_a_type_error():
    expr = compile_expression("x + y", XY)
    with pytest.raises(TypeError):
        expr(x=np.zeros(2))
    with pytest.raises(TypeError):
        expr(x=np.zeros(2), y=np.zeros(2), z=np.zeros(2))


def test_repeated_calls_give_the_same_result():
    x, y = _arrays()
    expr = compile_expression("sin(x)*cos(y) + x^2", XY)
    first = expr(x=x, y=y)
    second = expr(x=x, y=y)
    np.testing.assert_array_equal(first, second)
    assert first is not second


def test_no_eval_or_exec(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("eval/exec must not be used")

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    x, y = _arrays()
    _assert_same(_evaluate("hypot(x, y) - 1", x=x, y=y), np.hypot(x, y) - 1.0)
    assert constant("2*pi") == 2.0 * np.pi


def test_whitespace_tabs_and_newlines():
    x, _ = _arrays()
    _assert_same(_evaluate("   x +\t1", x=x), x + 1.0)
    _assert_same(_evaluate("x\n+ 1", x=x), x + 1.0)


# --------------------------------------------------------------------------
# constant() and parse_range()
# --------------------------------------------------------------------------


@pytest.mark.parametrize("text,expected", [
    ("2*pi", 2.0 * np.pi),
    ("-pi/2", -np.pi / 2.0),
    ("1e-3", 1e-3),
    ("sqrt(2)/2", np.sqrt(2.0) / 2.0),
    ("e^2", np.power(np.e, 2.0)),
])
def test_constant_values(text, expected):
    value = constant(text)
    assert type(value) is float
    assert value == expected


def test_constant_refuses_variables():
    with pytest.raises(ExpressionError) as info:
        constant("2*x")
    assert "unknown name 'x'" in info.value.message
    assert info.value.col == 2


@pytest.mark.parametrize("text,expected", [
    ("0:2*pi", (0.0, 2.0 * np.pi)),
    ("-pi/2:pi/2", (-np.pi / 2.0, np.pi / 2.0)),
    ("-5:5", (-5.0, 5.0)),
    (" 1 : 2 ", (1.0, 2.0)),
    ("3:1", (3.0, 1.0)),  # ordering is the caller's business
])
def test_parse_range_values(text, expected):
    low, high = parse_range(text)
    assert (low, high) == expected
    assert type(low) is float and type(high) is float


@pytest.mark.parametrize("text,expected", [
    ("0 : 1 > 0 ? 2*pi : pi", (0.0, 2.0 * np.pi)),
    ("1 ? 2 : 3 : 4", (2.0, 4.0)),
    ("0 ? 2 : 3:1 ? 5 : 6", (3.0, 5.0)),
    ("(1 ? 2 : 3):4", (2.0, 4.0)),
    ("1 ? 0 ? 1 : 2 : 3 : 0 ? 1 : 7", (2.0, 7.0)),
    ("-1 : max(1 < 2 ? 5 : 6, 3)", (-1.0, 5.0)),
    ("0 : pi > 3 && pi < 4 ? 1 : 2", (0.0, 1.0)),
])
def test_parse_range_with_conditional_bounds(text, expected):
    assert parse_range(text) == expected


@pytest.mark.parametrize("text,col,fragment", [
    ("1 ? 2 : 3", None, "every ':' here belongs to a '?'"),
    ("1 ? 2 : 3 : 4 : 5", 14, "exactly one ':' (found 2)"),
    ("0 : 1 ? 2", 6, "upper bound: '?' without a matching ':'"),
    ("0 : 1 ? zz : 2", 8, "upper bound: unknown name 'zz'"),
    ("1 ? : 2 : 3", 4, "lower bound: missing value between '?' and ':'"),
    ("0 : 1 ? 2 :", 10, "upper bound: missing value after ':'"),
])
def test_parse_range_conditional_errors(text, col, fragment):
    with pytest.raises(ExpressionError) as info:
        parse_range(text)
    assert fragment in info.value.message, info.value.message
    assert info.value.col == col
    assert info.value.text == text


def test_parse_range_does_not_check_finiteness():
    low, high = parse_range("0:1/0")
    assert low == 0.0 and high == np.inf


@pytest.mark.parametrize("text,col,fragment", [
    ("1", None, "A:B"),
    ("1:2:3", 3, "exactly one ':'"),
    (":2", 0, "lower bound"),
    ("2:", 2, "upper bound"),
    ("a:b", 0, "unknown name 'a'"),
    ("1:b", 2, "unknown name 'b'"),
    ("0:2pi", 2, "invalid number"),
    ("0 : sin(", 7, "never closed"),
    ("0:x^2", 2, "unknown name 'x'"),
])
def test_parse_range_errors(text, col, fragment):
    with pytest.raises(ExpressionError) as info:
        parse_range(text)
    err = info.value
    assert err.text == text
    assert err.col == col
    assert fragment in err.message


# --------------------------------------------------------------------------
# Refused constructs
# --------------------------------------------------------------------------

REFUSED = [
    # text, expected 0-based column, fragment of the message
    ("x.real", 1, "attribute"),
    ("(x) . real", 4, "attribute"),
    ("__import__('os')", 0, "unknown function '__import__'"),
    ("__import__('os').system('ls')", 16, "attribute"),
    ("x[0]", 1, "subscript"),
    ("lambda: 1", 0, "lambda"),
    ("[x for x in y]", 0, "comprehension"),
    ("sin(t for t in x)", 3, "comprehension"),  # the shared parenthesis
    ("'abc'", 0, "string"),
    ("x + 'a'", 4, "string"),
    ("f'{x}'", 0, "string"),
    ("b'x'", 0, "string"),
    ("x is y", 2, "operator 'is' is not allowed"),
    ("x is not y", 2, "'is not'"),
    ("x in y", 2, "operator 'in' is not allowed"),
    ("x < 1 not in y", 6, "'not in'"),
    ("~x", 0, "'~'"),
    ("x if y else 1", 2, "conditional"),
    ("(y := 2)", 3, "':='"),
    ("y := 2", 2, "':='"),
    ("x = 1", 2, "'='"),
    ("x; y", 1, "';'"),
    ("sin(x=1)", 4, "keyword"),
    ("sin(**x)", 4, "'**'"),
    ("sin(*x)", 4, "'*'"),
    ("foo(x)", 0, "unknown function 'foo'"),
    ("x + sqr(x)", 4, "unknown function 'sqr'"),
    ("sin(x, y)", 0, "sin takes 1 argument, got 2"),
    ("atan2(x)", 0, "atan2 takes 2 arguments, got 1"),
    ("hypot(x, y, x)", 0, "hypot takes 2 arguments, got 3"),
    ("min(x)", 0, "min takes at least 2 arguments, got 1"),
    ("max()", 0, "max takes at least 2 arguments, got 0"),
    ("z", 0, "unknown name 'z'; the variables are x, y"),
    ("x + 2*zz", 6, "unknown name 'zz'"),
    ("sin", 0, "'sin' is a function"),
    ("x + log", 4, "'log' is a function"),
    ("x(2)", 1, "'x' is not a function"),
    ("2(x)", 1, "missing '*' between '2' and '(x)'"),
    ("1j", 0, "complex"),
    ("x + 2j", 4, "complex"),
    ("True", 0, "'True'"),
    ("None", 0, "'None'"),
    ("...", 0, "'...'"),
    ("1, 2", 1, "','"),
    ("()", 0, "empty parentheses"),
    ("[x]", 0, "list"),
    ("{x}", 0, "braces"),
    ("x // 2", 2, "'//'"),
    ("x @ y", 2, "'@'"),
    ("x | y", 2, "'|'"),
    ("x & y", 2, "'&'"),
    ("x << 1", 2, "'<<'"),
    ("x # comment", 2, "comment"),
    ("x +", 3, "end of expression"),
    ("(x + 1", 0, "never closed"),
    ("x)", 1, "unmatched ')'"),
    ("2x", 0, "invalid number '2x'"),
    ("x y", 2, "missing '*' between 'x' and 'y'"),
    ("a\x01", 1, "U+0001"),
    ("x\x00", 1, "U+0000"),
]


@pytest.mark.parametrize("text,col,fragment", REFUSED)
def test_refused_construct(text, col, fragment):
    err = _error(text)
    assert err.text == text
    assert fragment in err.message, err.message
    assert err.col == col, (err.message, err.col)
    assert "\n" not in str(err)
    assert str(err) == f"{err.message} at column {col + 1}"


def test_empty_expression():
    for text in ("", "   ", "\t\n"):
        err = _error(text)
        assert err.message == "empty expression"
        assert err.col is None
        assert str(err) == "empty expression"
        assert err.caret() == ""


def test_syntax_warnings_are_not_leaked():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ExpressionError):
            compile_expression("2(x)", XY)
        with pytest.raises(ExpressionError):
            compile_expression("'\\d'", XY)


@pytest.mark.parametrize("text,col", [
    ("x^2 + z", 6),       # '^' became '**': one character more before z
    ("x^y^x^q", 6),
    ("x ^ ^ 2", 4),       # the second '^' is the syntax error
    ("x^^2", 2),
    ("x^2 +", 5),
    ("x^2 .real", 4),
    ("2^3 is x", 4),
    ("2^3 == z", 7),
    ("x^2 + 3y", 6),
])
def test_error_columns_after_caret_rewrite_are_in_original_text(text, col):
    assert _error(text).col == col


def test_error_columns_with_non_ascii_text():
    # ast offsets are UTF-8 bytes; the error column is in characters.
    assert _error("\u00e9 + q").col == 0
    assert _error("x + \u00e9\u00e9 ").col == 4
    assert _error("\u03b8 + )").col == 4
    err = compile_expression("x", XY)  # sanity: still compiles plain text
    assert err.names == {"x"}


def test_caret_points_under_problem():
    err = _error("x^2 + foo(y)")
    lines = err.caret().split("\n")
    assert len(lines) == 2
    assert lines[0] == "x^2 + foo(y)"
    assert lines[1] == " " * 6 + "^"
    assert lines[0][lines[1].index("^"):].startswith("foo")


def test_caret_with_tabs_lines_up():
    err = _error("x\t+ z")
    line, marker = err.caret().split("\n")
    assert line == "x + z"
    assert marker.index("^") == 4 == err.col


def test_error_pickles_and_is_a_value_error():
    err = _error("sin(x, y)")
    assert isinstance(err, ValueError)
    copy = pickle.loads(pickle.dumps(err))
    assert (copy.message, copy.text, copy.col) == (err.message, err.text,
                                                   err.col)
    assert str(copy) == str(err)


# --------------------------------------------------------------------------
# Limits
# --------------------------------------------------------------------------


def test_length_limit():
    ok = "x" + " " * (MAX_LENGTH - 1)
    assert len(ok) == MAX_LENGTH
    compile_expression(ok, XY)
    err = _error("x" + " " * MAX_LENGTH)
    assert str(MAX_LENGTH) in err.message
    assert "long" in err.message
    with pytest.raises(ExpressionError):
        parse_range("0:" + "1" * MAX_LENGTH)


def test_depth_limit_unary_chain():
    x, _ = _arrays()
    # MAX_DEPTH - 1 minus signs around a name: exactly MAX_DEPTH nodes.
    odd = (MAX_DEPTH - 1) % 2 == 1
    result = _evaluate("-" * (MAX_DEPTH - 1) + "x", x=x)
    _assert_same(result, -x if odd else x)
    err = _error("-" * MAX_DEPTH + "x")
    assert str(MAX_DEPTH) in err.message


@pytest.mark.parametrize("text", [
    "(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1),
    "sin(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1),
    "x^" * (MAX_DEPTH + 1) + "x",
    "x" + "+x" * (MAX_DEPTH + 1),
    "-" * (MAX_LENGTH - 1) + "x",
    "(" * (MAX_LENGTH // 2) + ")" * (MAX_LENGTH // 2),
    "[" * 300,
    "(-" * 600,
])
def test_depth_limit_refuses_deep_input(text):
    assert len(text) <= MAX_LENGTH
    err = _error(text)
    assert str(MAX_DEPTH) in err.message, err.message


def test_parentheses_up_to_limit_are_fine():
    x, _ = _arrays()
    text = "(" * MAX_DEPTH + "x" + ")" * MAX_DEPTH
    _assert_same(_evaluate(text, x=x), x)


def test_depth_error_col_points_at_bracket():
    text = "(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1)
    assert _error(text).col == MAX_DEPTH


# --------------------------------------------------------------------------
# Hypothesis: random text never raises anything but ExpressionError
# --------------------------------------------------------------------------

ALPHABET = ("0123456789.xyzepi" + "sincoqrtablgfm" + "+-*/%^(),_ " + "[]'=<:;.j#"
            + "?!&|>{}\u03c0\u00b2")
TOKENS = ["x", "y", "z", "pi", "e", "1", "2.5", ".5", "1e-3", "9", "0",
          "+", "-", "*", "/", "%", "^", "**", "(", ")", ",", " ",
          "sin", "cos", "atan2", "min", "max", "log", "sqrt", "hypot",
          "sign", "foo", ".", "[", "]", "=", "<", "j", "lambda", "if",
          "and", "'", ":", "?", "!", "&&", "||", "&", "|", "<=", ">", ">=",
          "==", "!=", "or", "not", "else", "where", "pow", "mod", "erf",
          "gamma", "lgamma", "besj0", "besy1", "int", "sgn", "cbrt", "ln",
          ":=", "\u03c0", "1,5", "sin x", "|x|", "x!", "{", "}"]


def _check_text(text: str) -> None:
    x = np.linspace(-2.0, 2.0, 4).reshape(4, 1)
    y = np.linspace(-3.0, 3.0, 3).reshape(1, 3)
    try:
        expr = compile_expression(text, XY)
    except ExpressionError as err:
        assert isinstance(err.message, str) and "\n" not in str(err)
        assert err.col is None or 0 <= err.col <= len(text)
        return
    result = expr(x=x, y=y)
    assert isinstance(result, np.ndarray)
    assert result.dtype == np.float64
    assert result.shape == (4, 3)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=ALPHABET, max_size=40))
def test_random_text_compiles_or_raises_expression_error(text):
    _check_text(text)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(TOKENS), max_size=25).map("".join))
def test_random_token_soup_compiles_or_raises_expression_error(text):
    _check_text(text)


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=30))
def test_random_unicode_text_compiles_or_raises_expression_error(text):
    _check_text(text)


# --------------------------------------------------------------------------
# Hypothesis: random grammar trees agree with a direct numpy evaluation
# --------------------------------------------------------------------------

REF_UNARY = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin,
    "acos": np.arccos, "atan": np.arctan, "sinh": np.sinh, "cosh": np.cosh,
    "tanh": np.tanh, "exp": np.exp, "log": np.log, "log10": np.log10,
    "log2": np.log2, "sqrt": np.sqrt, "abs": np.abs, "floor": np.floor,
    "ceil": np.ceil, "sign": np.sign, "sgn": np.sign, "int": np.trunc,
    "cbrt": np.cbrt, "asinh": np.arcsinh, "acosh": np.arccosh,
    "atanh": np.arctanh,
}
REF_BINARY_FUNCTIONS = {"atan2": np.arctan2, "hypot": np.hypot,
                        "pow": np.power, "mod": np.mod}
REF_COMPARISONS = dict(COMPARISONS)
REF_OPERATORS = {"+": np.add, "-": np.subtract, "*": np.multiply,
                 "/": np.true_divide, "%": np.mod, "**": np.power,
                 "^": np.power}
REF_NAMES = {"pi": np.pi, "e": np.e}

_numbers = st.one_of(
    st.integers(min_value=0, max_value=1000).map(lambda v: ("num", str(v), float(v))),
    st.floats(min_value=0.0, max_value=1e6, allow_nan=False,
              allow_infinity=False).map(abs).map(
        lambda v: ("num", repr(v), v)),
)
_leaves = st.one_of(_numbers, st.sampled_from(["x", "y", "pi", "e"]).map(
    lambda name: ("name", name)))


def _extend(children):
    return st.one_of(
        st.tuples(st.just("bin"), st.sampled_from(sorted(REF_OPERATORS)),
                  children, children),
        st.tuples(st.just("unary"), st.sampled_from(["-", "+"]), children),
        st.tuples(st.just("call1"), st.sampled_from(sorted(REF_UNARY)),
                  children),
        st.tuples(st.just("call2"), st.sampled_from(sorted(REF_BINARY_FUNCTIONS)),
                  children, children),
        st.tuples(st.just("minmax"), st.sampled_from(["min", "max"]),
                  st.lists(children, min_size=2, max_size=4)),
        st.tuples(st.just("cmp"), st.sampled_from(sorted(REF_COMPARISONS)),
                  children, children),
        st.tuples(st.just("logic"), st.sampled_from(["and", "or", "&&", "||"]),
                  children, children),
        st.tuples(st.just("not"), st.sampled_from(["not ", "!"]), children),
        st.tuples(st.just("cond"), st.sampled_from(["?:", "where"]),
                  children, children, children),
    )


_trees = st.recursive(_leaves, _extend, max_leaves=12)


def _is_atom(tree) -> bool:
    return tree[0] in ("num", "name", "call1", "call2", "minmax")


def _render(tree) -> str:
    """Expression text for a tree; compound operands get parentheses."""
    kind = tree[0]
    if kind == "num":
        return tree[1]
    if kind == "name":
        return tree[1]
    if kind == "bin":
        _, op, left, right = tree
        left_text = _render(left)
        right_text = _render(right)
        if not _is_atom(left):
            left_text = f"({left_text})"
        if not _is_atom(right):
            right_text = f"({right_text})"
        return f"{left_text} {op} {right_text}"
    if kind == "unary":
        _, op, operand = tree
        text = _render(operand)
        return f"{op}({text})" if not _is_atom(operand) else f"{op}{text}"
    if kind in ("call1", "call2"):
        return f"{tree[1]}({', '.join(_render(arg) for arg in tree[2:])})"
    if kind in ("cmp", "logic"):
        _, op, left, right = tree
        return f"({_render(left)}) {op} ({_render(right)})"
    if kind == "not":
        return f"{tree[1]}({_render(tree[2])})"
    if kind == "cond":
        c, a, b = (_render(part) for part in tree[2:])
        if tree[1] == "where":
            return f"where({c}, {a}, {b})"
        return f"({c}) ? ({a}) : ({b})"
    return f"{tree[1]}({', '.join(_render(arg) for arg in tree[2])})"


def _reference(tree, x: np.ndarray, y: np.ndarray):
    """Direct numpy evaluation of a tree (the oracle)."""
    kind = tree[0]
    if kind == "num":
        return np.float64(tree[2])
    if kind == "name":
        return {"x": x, "y": y}.get(tree[1], REF_NAMES.get(tree[1]))
    if kind == "bin":
        return REF_OPERATORS[tree[1]](_reference(tree[2], x, y),
                                      _reference(tree[3], x, y))
    if kind == "unary":
        value = _reference(tree[2], x, y)
        return np.negative(value) if tree[1] == "-" else value
    if kind == "call1":
        return REF_UNARY[tree[1]](_reference(tree[2], x, y))
    if kind == "call2":
        return REF_BINARY_FUNCTIONS[tree[1]](_reference(tree[2], x, y),
                                             _reference(tree[3], x, y))
    if kind == "cmp":
        return np.asarray(REF_COMPARISONS[tree[1]](
            _reference(tree[2], x, y), _reference(tree[3], x, y)), dtype=float)
    if kind == "logic":
        a, b = _reference(tree[2], x, y), _reference(tree[3], x, y)
        combine = np.logical_and if tree[1] in ("and", "&&") else np.logical_or
        return np.where(np.isnan(a) | np.isnan(b), np.nan,
                        np.asarray(combine(a != 0, b != 0), dtype=float))
    if kind == "not":
        a = _reference(tree[2], x, y)
        return np.where(np.isnan(a), np.nan, np.asarray(a == 0, dtype=float))
    if kind == "cond":
        c, a, b = (_reference(part, x, y) for part in tree[2:])
        return np.where(np.isnan(c), np.nan, np.where(c != 0, a, b))
    ufunc = np.minimum if tree[1] == "min" else np.maximum
    return functools.reduce(ufunc, [_reference(arg, x, y) for arg in tree[2]])


@settings(max_examples=200, deadline=None)
@given(_trees)
def test_random_grammar_trees_match_numpy_reference(tree):
    x = np.array([-2.5, -1.0, -0.25, 0.0, 0.5, 1.0, 3.0]).reshape(7, 1)
    y = np.array([-1.5, 0.0, 0.75, 2.0]).reshape(1, 4)
    text = _render(tree)
    result = compile_expression(text, XY)(x=x, y=y)
    with np.errstate(all="ignore"):
        expected = np.broadcast_to(_reference(tree, x, y), (7, 4))
    assert result.dtype == np.float64 and result.shape == (7, 4)
    np.testing.assert_allclose(result, expected, rtol=0, atol=0,
                               equal_nan=True, err_msg=text)
