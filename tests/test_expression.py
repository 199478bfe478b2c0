"""Tests for surfcli.sources.expression: the safe expression compiler.

Every numeric expectation is computed here with numpy directly, never taken
from the code under test.
"""

from __future__ import annotations

import builtins
import functools
import pickle
import time
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from surfcli.sources.expression import (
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
    ("x < 1", 2, "comparison"),
    ("x == y", 2, "comparison"),
    ("x and y", 2, "'and'"),
    ("x or y", 2, "'or'"),
    ("not x", 0, "'not'"),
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
    ("2(x)", 1, "only named functions"),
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
    ("x y", 2, "invalid syntax"),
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
    ("2^3 == x", 4),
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

ALPHABET = "0123456789.xyzepi" + "sincoqrtablgfm" + "+-*/%^(),_ " + "[]'=<:;.j#"
TOKENS = ["x", "y", "z", "pi", "e", "1", "2.5", ".5", "1e-3", "9", "0",
          "+", "-", "*", "/", "%", "^", "**", "(", ")", ",", " ",
          "sin", "cos", "atan2", "min", "max", "log", "sqrt", "hypot",
          "sign", "foo", ".", "[", "]", "=", "<", "j", "lambda", "if",
          "and", "'", ":"]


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
    "ceil": np.ceil, "sign": np.sign,
}
REF_BINARY_FUNCTIONS = {"atan2": np.arctan2, "hypot": np.hypot}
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
