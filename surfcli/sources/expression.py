"""Safe maths expressions typed by the user, compiled once and evaluated with numpy.

This module owns the small expression language used for ``z = f(x, y)``
graphs, parametric surfaces and numeric command-line options (ranges such as
``0:2*pi``).  The language has

* names: the caller's variables, the constants ``pi`` (also written ``π``)
  and ``e``, and ``nan`` and ``inf`` (so that "undefined everywhere" can be
  written, and refused by the caller as nothing to draw);
* numbers: int and float literals (``2``, ``.5``, ``1e-3``), all turned into
  float64, so no Python big-int arithmetic ever runs (``9**9**9**9`` is inf);
* operators, from the lowest precedence to the highest:

  ===================================  =====================================
  ``c ? a : b``                        conditional (gnuplot's and C's),
                                       right-associative: ``a ? b : c ? d :
                                       e`` is ``a ? b : (c ? d : e)``
  ``or``, ``||``                       logical or
  ``and``, ``&&``                      logical and
  ``not``                              logical not, Python's (``not x > 1``
                                       is ``not (x > 1)``)
  ``<  <=  >  >=  ==  !=``             comparisons; a chain ``a < b < c``
                                       means ``a < b and b < c``
  ``+  -``                             addition, subtraction
  ``*  /  %``                          ``%`` is numpy's floored modulo
  ``-x  +x  !x``                       unary minus and plus, and C's logical
                                       not (``!x + 1`` is ``(!x) + 1``)
  ``**``, ``^``                        power, right-associative; it binds
                                       tighter than a unary minus on its
                                       left (``-x^2`` is ``-(x^2)``) and
                                       takes one on its right (``2^-1``)
  ===================================  =====================================

  and parentheses.  ``c ? a : b`` is ``where(c, a, b)`` and may be used
  anywhere an expression may, including inside parentheses and function
  arguments.  Both branches are evaluated everywhere, so gnuplot's idiom
  ``x > 0 ? sin(x) : 1/0`` gives inf (a hole in a plot) where ``x <= 0``.
* truth values: comparisons and logical operators give 1.0 (true) or 0.0
  (false), and take any nonzero number as true.  NaN rules: comparisons
  follow IEEE 754 (any comparison with NaN is false except ``!=``, which is
  true), so they never give NaN; ``and``, ``or``, ``not``, ``!`` give NaN
  when any operand is NaN, and ``c ? a : b`` gives NaN where ``c`` is NaN,
  so that an undefined point stays undefined.
* the functions listed in :data:`FUNCTION_NAMES`, with their arity checked:
  ``sin cos tan asin acos atan atan2(y, x) sinh cosh tanh asinh acosh
  atanh exp log log10 log2 sqrt cbrt abs sign sgn floor ceil int hypot(x,
  y) min(a, b, ...) max(a, b, ...) pow(a, b) mod(a, b) where(c, a, b) erf
  erfc gamma lgamma besj0 besj1 besy0 besy1``.  ``log`` is the natural
  logarithm; ``sgn`` is ``sign``; ``int`` truncates toward zero (gnuplot's
  ``int``); ``pow(a, b)`` is ``a^b`` and ``mod(a, b)`` is ``a % b``;
  ``lgamma`` is ``log|gamma(x)|``; the special functions and their domain
  conventions are described in :mod:`surfcli.sources.special`.

Python's ``a if c else b``, ``is``, ``in``, ``~``, bit operators, attribute
access, subscripts, lambdas, strings and the like are refused.

The text is never handed to ``eval``/``exec`` or compiled to code.  A text
rewrite that keeps a map back to the original columns turns ``^`` into
``**``, ``&&``/``||``/prefix ``!`` into ``and``/``or``/a marked ``~``, and
``c ? a : b`` into ``where(c , a , b)`` (without moving any of the user's
text); the result is parsed by :func:`ast.parse` and the tree is checked
against a whitelist of node types.  Anything else is refused with an
:class:`ExpressionError` that names the problem, with a hint for common
slips (``sin x``, a missing ``*``, ``ln``, ``|x|``, ``x²``, ``sin^2(x)``, a
decimal comma...), and the column of the original text where it is.  The
checked tree is turned into a postfix program (a flat tuple of
instructions) that a loop runs on a value stack, so neither checking nor
evaluation recurses in Python.

Evaluation runs under ``np.errstate(all="ignore")``: points where the
expression is undefined become NaN or inf silently, and the caller decides
what to do with them.
"""

from __future__ import annotations

import ast
import difflib
import functools
import keyword
import re
import unicodedata
import warnings
from types import MappingProxyType

import numpy as np


__all__ = [
    "MAX_DEPTH",
    "MAX_LENGTH",
    "FUNCTION_NAMES",
    "CONSTANT_NAMES",
    "Expression",
    "ExpressionError",
    "compile_expression",
    "constant",
    "parse_range",
]

MAX_LENGTH = 2000
"""Longest accepted expression text, in characters (as typed, before any
rewrite; the rewrite adds at most a few characters per operator)."""

MAX_DEPTH = 100
"""Deepest accepted nesting: of syntax-tree nodes, and of brackets
(counting the ``where(`` that each ``?`` stands for)."""


# --------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------

_CONTROL_WHITESPACE = "\t\n\r\f\v"


class ExpressionError(ValueError):
    """An expression that cannot be compiled (or a range that cannot be parsed).

    Attributes
    ----------
    message : str
        One line naming the problem.
    text : str
        The expression (or range) text as the user typed it.
    col : int or None
        0-based column of the problem in ``text``; ``len(text)`` means "at the
        end"; None when the problem has no single position.
    """

    def __init__(self, message: str, text: str = "", col: int | None = None):
        super().__init__(message, text, col)
        self.message = " ".join(str(message).split())
        self.text = text
        self.col = col

    def __str__(self) -> str:
        if self.col is None:
            return self.message
        return f"{self.message} at column {self.col + 1}"

    def caret(self) -> str:
        """The expression, then a line with '^' under the problem column.

        Returns an empty string when the error has no column.  Tabs and line
        breaks in the text are shown as spaces so the caret lines up.
        """
        if self.col is None:
            return ""
        shown = self.text
        for ch in _CONTROL_WHITESPACE:
            shown = shown.replace(ch, " ")
        return f"{shown}\n{' ' * self.col}^"


# --------------------------------------------------------------------------
# Operations that numpy has no single function for
# --------------------------------------------------------------------------
#
# Each writes its result into one new float64 array of the broadcast shape of
# its operands; "scratch" in the tables below counts the other arrays of (at
# most) that size it keeps alive meanwhile (here: boolean masks, counted as
# whole arrays to stay on the safe side), for Expression.peak_arrays.


def _shape(*args) -> tuple[int, ...]:
    return np.broadcast_shapes(*(np.shape(arg) for arg in args))


def _fold(ufunc, doc: str):
    """ufunc folded over two or more operands into one new float64 array of their broadcast shape."""
    def apply(*args) -> np.ndarray:
        out = np.empty(_shape(*args))
        ufunc(args[0], args[1], out=out)
        for arg in args[2:]:
            ufunc(out, arg, out=out)
        return out
    apply.__doc__ = doc
    return apply


_minimum = _fold(np.minimum, "Elementwise minimum of two or more float64 arrays (NaN propagates).")
_maximum = _fold(np.maximum, "Elementwise maximum of two or more float64 arrays (NaN propagates).")


def _compare(ufunc, left, right) -> np.ndarray:
    """One comparison as 1.0/0.0 (IEEE: false with NaN, except '!=')."""
    out = np.empty(_shape(left, right))
    ufunc(left, right, out=out)
    return out


def _compare_chain(ufuncs, *args) -> np.ndarray:
    """``a < b <= c ...``: every adjacent comparison holds, as 1.0/0.0."""
    out = np.empty(_shape(*args))
    ufuncs[0](args[0], args[1], out=out)
    for index in range(1, len(ufuncs)):
        holds = ufuncs[index](args[index], args[index + 1])
        np.logical_and(out, holds, out=out)
        del holds
    return out


def _nan_where_nan(out: np.ndarray, args) -> np.ndarray:
    """Set ``out`` to NaN wherever any of ``args`` is NaN."""
    for arg in args:
        np.copyto(out, np.nan, where=np.isnan(arg))
    return out


def _logical(ufunc, what: str):
    """numpy's logical and / or over two or more operands as 1.0 / 0.0, NaN where any operand is NaN."""
    fold = _fold(ufunc, "")

    def apply(*args) -> np.ndarray:
        return _nan_where_nan(fold(*args), args)
    apply.__doc__ = f"1.0 where {what} operand is nonzero, else 0.0; NaN if any is NaN."
    return apply


_logical_and = _logical(np.logical_and, "every")
_logical_or = _logical(np.logical_or, "any")


def _logical_not(arg) -> np.ndarray:
    """1.0 where the operand is 0, else 0.0; NaN where it is NaN."""
    out = np.empty(np.shape(arg))
    np.equal(arg, 0.0, out=out)
    return _nan_where_nan(out, (arg,))


def _special(name: str):
    """surfcli.sources.special.<name>, imported on the first call (its tables cost start-up time)."""
    def call(x):
        from . import special
        return getattr(special, name)(x)
    call.__name__ = call.__qualname__ = name
    return call


def _where(condition, if_true, if_false) -> np.ndarray:
    """``if_true`` where ``condition`` is nonzero, else ``if_false``; NaN
    where ``condition`` is NaN."""
    out = np.empty(_shape(condition, if_true, if_false))
    np.copyto(out, if_false)
    np.copyto(out, if_true, where=np.not_equal(condition, 0.0))
    return _nan_where_nan(out, (condition,))


# --------------------------------------------------------------------------
# Language tables (immutable)
# --------------------------------------------------------------------------

# name -> (implementation, minimum arity, maximum arity or None for "any",
#          scratch arrays beyond the operands and the result)
_FUNCTIONS: MappingProxyType = MappingProxyType({
    "sin": (np.sin, 1, 1, 0),
    "cos": (np.cos, 1, 1, 0),
    "tan": (np.tan, 1, 1, 0),
    "asin": (np.arcsin, 1, 1, 0),
    "acos": (np.arccos, 1, 1, 0),
    "atan": (np.arctan, 1, 1, 0),
    "atan2": (np.arctan2, 2, 2, 0),
    "sinh": (np.sinh, 1, 1, 0),
    "cosh": (np.cosh, 1, 1, 0),
    "tanh": (np.tanh, 1, 1, 0),
    "asinh": (np.arcsinh, 1, 1, 0),
    "acosh": (np.arccosh, 1, 1, 0),
    "atanh": (np.arctanh, 1, 1, 0),
    "exp": (np.exp, 1, 1, 0),
    "log": (np.log, 1, 1, 0),
    "log10": (np.log10, 1, 1, 0),
    "log2": (np.log2, 1, 1, 0),
    "sqrt": (np.sqrt, 1, 1, 0),
    "cbrt": (np.cbrt, 1, 1, 0),
    "abs": (np.abs, 1, 1, 0),
    "floor": (np.floor, 1, 1, 0),
    "ceil": (np.ceil, 1, 1, 0),
    "int": (np.trunc, 1, 1, 0),
    "min": (_minimum, 2, None, 0),
    "max": (_maximum, 2, None, 0),
    "hypot": (np.hypot, 2, 2, 0),
    "pow": (np.power, 2, 2, 0),
    "mod": (np.mod, 2, 2, 0),
    "sign": (np.sign, 1, 1, 0),
    "sgn": (np.sign, 1, 1, 0),
    "where": (_where, 3, 3, 1),
    # special.py works block by block: its temporaries stay below one array
    # of the input's size (see its module docstring).
    "erf": (_special("erf"), 1, 1, 1),
    "erfc": (_special("erfc"), 1, 1, 1),
    "gamma": (_special("gamma"), 1, 1, 1),
    "lgamma": (_special("lgamma"), 1, 1, 1),
    "besj0": (_special("besj0"), 1, 1, 1),
    "besj1": (_special("besj1"), 1, 1, 1),
    "besy0": (_special("besy0"), 1, 1, 1),
    "besy1": (_special("besy1"), 1, 1, 1),
})

FUNCTION_NAMES: frozenset[str] = frozenset(_FUNCTIONS)
"""Names of the functions the language knows."""

# Names that people coming from other tools type, and what they are called
# here; these win over difflib's guess.
_FUNCTION_ALIASES: MappingProxyType = MappingProxyType({
    "ln": "log",
    "arcsin": "asin", "arccos": "acos", "arctan": "atan",
    "arctan2": "atan2", "atn": "atan",
    "arcsinh": "asinh", "arccosh": "acosh", "arctanh": "atanh",
    "asen": "asin", "sen": "sin", "tg": "tan", "arctg": "atan",
    "fabs": "abs", "absolute": "abs",
    "power": "pow", "signum": "sign",
    "ceiling": "ceil", "trunc": "int", "fix": "int",
    "amin": "min", "amax": "max", "minimum": "min", "maximum": "max",
    "fmin": "min", "fmax": "max",
    "tgamma": "gamma", "gammaln": "lgamma", "lngamma": "lgamma",
    "loggamma": "lgamma",
    "j0": "besj0", "j1": "besj1", "y0": "besy0", "y1": "besy1",
    "besselj0": "besj0", "besselj1": "besj1",
    "bessely0": "besy0", "bessely1": "besy1",
    "ifelse": "where",
})

_INVERSES: MappingProxyType = MappingProxyType({
    "sin": "asin", "cos": "acos", "tan": "atan",
    "sinh": "asinh", "cosh": "acosh", "tanh": "atanh",
})

_CONSTANTS: MappingProxyType = MappingProxyType({
    "pi": np.float64(np.pi),
    "e": np.float64(np.e),
    "nan": np.float64(np.nan),
    "inf": np.float64(np.inf),
})

CONSTANT_NAMES: frozenset[str] = frozenset(_CONSTANTS)
"""Names of the built-in constants."""

_CONSTANT_ALIASES: MappingProxyType = MappingProxyType({"\u03c0": "pi"})

_BINARY_OPS: MappingProxyType = MappingProxyType({
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.true_divide,
    ast.Mod: np.mod,
    ast.Pow: np.power,
})

_REFUSED_BINARY_OPS: MappingProxyType = MappingProxyType({
    ast.FloorDiv: ("//", "use floor(a/b)"),
    ast.MatMult: ("@", None),
    ast.LShift: ("<<", None),
    ast.RShift: (">>", None),
    ast.BitOr: ("|", "use 'or' or '||' for a logical or"),
    ast.BitAnd: ("&", "use 'and' or '&&' for a logical and"),
    ast.BitXor: ("^", None),  # cannot happen: '^' is rewritten to '**'
})

_COMPARE_UFUNCS: MappingProxyType = MappingProxyType({
    ast.Eq: np.equal, ast.NotEq: np.not_equal, ast.Lt: np.less,
    ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
})

_COMPARE_FUNCTIONS: MappingProxyType = MappingProxyType({
    op: functools.partial(_compare, ufunc) for op, ufunc in _COMPARE_UFUNCS.items()})

_COMPARE_OPS: MappingProxyType = MappingProxyType({
    ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">",
    ast.GtE: ">=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
    ast.NotIn: "not in",
})

# Characters people paste from maths text, and what to type instead.
_UNICODE_HINTS: MappingProxyType = MappingProxyType({
    **{ch: f"write ^{digit} for a power, as in x^{digit}"
       for digit, ch in enumerate("\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")},
    "\u00d7": "write '*' to multiply", "\u00b7": "write '*' to multiply",
    "\u22c5": "write '*' to multiply", "\u2219": "write '*' to multiply",
    "\u2217": "write '*' to multiply",
    "\u00f7": "write '/' to divide", "\u2215": "write '/' to divide",
    "\u2212": "write '-' (the ASCII minus)", "\u2013": "write '-' (the ASCII minus)",
    "\u2014": "write '-' (the ASCII minus)",
    "\u2264": "write '<='", "\u2265": "write '>='", "\u2260": "write '!='",
    "\u221a": "write sqrt(x)", "\u221e": "write inf",
    "\u2227": "write 'and'", "\u2228": "write 'or'", "\u00ac": "write 'not'",
})

_NUMBER_PREFIX = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NUMBER_FULL = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")

# Opcodes of the postfix program.
_PUSH_CONST = 0
_PUSH_VAR = 1
_APPLY = 2


# --------------------------------------------------------------------------
# Compiled expressions
# --------------------------------------------------------------------------


class Expression:
    """A compiled expression; call it with float arrays for its variables.

    Attributes
    ----------
    text : str
        The expression as typed.
    variables : tuple of str
        The variable names the expression was allowed to use.
    names : frozenset of str
        The variables it actually uses (empty for a constant expression).
    """

    __slots__ = ("text", "variables", "names", "_program", "_peak")

    def __init__(self, text: str, variables: tuple[str, ...],
                 names: frozenset[str], program: tuple):
        # Built by compile_expression; ``program`` is a tuple of
        # (opcode, payload, n_args, scratch) instructions in postfix order.
        self.text = text
        self.variables = variables
        self.names = names
        self._program = program
        self._peak = None

    @property
    def peak_arrays(self) -> int:
        """Most arrays of the result's size alive at once while evaluating.

        Variables and constants are not copied; every operation makes a new
        array (a scalar when its operands are all constants), and the
        operands on the value stack stay alive until used.
        Some operations also hold scratch arrays while they run (at most one
        array of the result's size: boolean masks for the logical
        operators, comparison chains and ``where``; block temporaries for
        the special functions); those are counted too.  Callers use it to
        estimate memory before evaluating on a big grid.
        """
        if self._peak is None:
            # per stack entry: 1 for an array the evaluation made, 0 for a
            # variable (not copied) or a value computed from constants only
            # (a scalar, whatever the grid)
            owned: list[int] = []
            scalar: list[bool] = []
            live = peak = 0
            for opcode, _, n_args, scratch in self._program:
                if opcode != _APPLY:
                    owned.append(0)
                    scalar.append(opcode == _PUSH_CONST)
                    continue
                from_constants = all(scalar[-n_args:])
                if not from_constants:
                    # the operands, the new result and the operation's scratch
                    peak = max(peak, live + 1 + scratch)
                for _ in range(n_args):
                    live -= owned.pop()
                    scalar.pop()
                owned.append(0 if from_constants else 1)
                scalar.append(from_constants)
                live += owned[-1]
            self._peak = max(peak, 1)
        return self._peak

    def __repr__(self) -> str:
        return f"Expression({self.text!r}, variables={self.variables!r})"

    def __call__(self, **arrays) -> np.ndarray:
        """Evaluate elementwise.

        Parameters
        ----------
        **arrays : array_like
            One value per variable name (any broadcast-compatible shapes,
            converted to float64).  Every variable in ``names`` must be
            given; variables the expression does not use may be given and
            still take part in the result shape.

        Returns
        -------
        np.ndarray
            float64, C-contiguous, shape ``np.broadcast_shapes`` of all the
            given arrays (``()`` when none are given), a fresh array that
            never aliases an input.  Undefined points are NaN or +-inf.
        """
        unknown = sorted(set(arrays) - set(self.variables))
        if unknown:
            raise TypeError(
                f"unexpected variable(s) {', '.join(unknown)} for expression "
                f"{self.text!r}; its variables are {', '.join(self.variables)}")
        missing = sorted(self.names - set(arrays))
        if missing:
            raise TypeError(
                f"expression {self.text!r} needs a value for "
                f"{', '.join(missing)}")
        env = {name: np.asarray(value, dtype=np.float64)
               for name, value in arrays.items()}
        shape = np.broadcast_shapes(*(a.shape for a in env.values()))
        with np.errstate(all="ignore"):
            result = _run(self._program, env)
        result = np.asarray(result, dtype=np.float64)
        aliased = any(result is a for a in env.values())
        if (aliased or result.shape != shape or not result.flags.c_contiguous
                or not result.flags.writeable):
            result = np.array(np.broadcast_to(result, shape),
                              dtype=np.float64, order="C")
        return result


def _run(program: tuple, env: dict) -> np.ndarray | np.float64:
    """Run a postfix program on a value stack; returns the single result."""
    stack: list = []
    push = stack.append
    for opcode, payload, n_args, _ in program:
        if opcode == _PUSH_CONST:
            push(payload)
        elif opcode == _PUSH_VAR:
            push(env[payload])
        elif n_args == 1:
            stack[-1] = payload(stack[-1])
        elif n_args == 2:
            # No local name keeps an operand alive after the operation (as
            # peak_arrays assumes).
            stack[-2:] = [payload(stack[-2], stack[-1])]
        else:
            stack[-n_args:] = [payload(*stack[-n_args:])]
    return stack[0]


# --------------------------------------------------------------------------
# Source text handling: tokens, hints, the rewrite and the column map
# --------------------------------------------------------------------------

_LEXER = re.compile(r"""
      (?P<ws>[ \t\n\r\f\v]+)
    | (?P<str>(?:[rRbBuUfF]{1,2})?['"])
    | (?P<num>(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)(?:[eE][+-]?[0-9_]+)?\w*)
    | (?P<name>[^\W\d]\w*)
    | (?P<op>\*\*|//|<=|>=|==|!=|:=|&&|\|\||<<|>>|->|\.\.\.|[^\w\s])
    """, re.VERBOSE)

_LITERAL_NAMES = frozenset({"True", "False", "None"})

# Tokens that end a function's argument written without parentheses.
_TERM_BREAKS = frozenset({"+", "-", ",", ")", "]", "}", "?", ":", "<", "<=",
                          ">", ">=", "==", "!=", "&&", "||", "|", "=", ":=",
                          ";"})


class _Token:
    """One token of the original text: kind, [start, end) and its text.

    Kinds: ``num`` (a valid decimal literal), ``badnum`` (digits followed by
    letters: '2x', '1j', '0x1f'...), ``name``, ``kw`` (a Python keyword other
    than True/False/None), ``str`` (a quoted string, skipped whole) and
    ``op`` (any other character or operator).
    """

    __slots__ = ("kind", "start", "end", "value")

    def __init__(self, kind: str, start: int, end: int, value: str):
        self.kind, self.start, self.end, self.value = kind, start, end, value

    def ends_operand(self) -> bool:
        return self.kind in ("num", "name") or self.value == ")"

    def starts_operand(self) -> bool:
        return self.kind in ("num", "name")

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return f"_Token({self.kind}, {self.start}, {self.end}, {self.value!r})"


def _tokenize(text: str) -> list[_Token]:
    """The tokens of ``text`` (blanks dropped); never fails, linear time."""
    tokens: list[_Token] = []
    pos, n = 0, len(text)
    while pos < n:
        match = _LEXER.match(text, pos)
        kind = match.lastgroup
        end = match.end()
        if kind == "str":
            quote = text[end - 1]
            if text.startswith(quote * 2, end):      # a triple quote
                close = text.find(quote * 3, end + 2)
                end = n if close < 0 else close + 3
            else:
                close = text.find(quote, end)
                end = n if close < 0 else close + 1
        value = text[pos:end]
        if kind == "num" and not _NUMBER_FULL.match(value):
            kind = "badnum"
        elif kind == "name" and keyword.iskeyword(value) \
                and value not in _LITERAL_NAMES:
            kind = "kw"
        if kind != "ws":
            tokens.append(_Token(kind, pos, end, value))
        pos = end
    return tokens


def _bracket_pairs(tokens: list[_Token]) -> dict[int, int]:
    """Token index of each matched bracket -> index of its partner."""
    pairs: dict[int, int] = {}
    stack: list[int] = []
    closing = {")": "(", "]": "[", "}": "{"}
    for index, token in enumerate(tokens):
        if token.kind != "op":
            continue
        if token.value in "([{":
            stack.append(index)
        elif token.value in closing:
            if stack and tokens[stack[-1]].value == closing[token.value]:
                opened = stack.pop()
                pairs[opened] = index
                pairs[index] = opened
            else:
                stack.clear()          # mismatched: Python will say where
    return pairs


def _shown(snippet: str) -> str:
    """A snippet of the user's text for a message, quoted and kept short."""
    snippet = " ".join(snippet.split())
    if len(snippet) > 24:
        snippet = snippet[:21] + "..."
    return f"'{snippet}'"


def _operand_before(text: str, tokens, pairs, index: int) -> str:
    """The operand that ends with token ``index``: 'x', '2', 'sin(x)', '(x+1)'."""
    token = tokens[index]
    start = token.start
    if token.value == ")" and index in pairs:
        opened = pairs[index]
        start = tokens[opened].start
        if opened > 0 and tokens[opened - 1].kind == "name":
            start = tokens[opened - 1].start   # a call: include the name
    return _shown(text[start:token.end])


def _operand_after(text: str, tokens, pairs, index: int) -> str:
    """The operand that starts with token ``index``: 'y', 'cos(y)', '(x-1)'."""
    token = tokens[index]
    end = token.end
    if token.value == "(" and index in pairs:
        end = tokens[pairs[index]].end
    elif (token.kind == "name" and index + 1 < len(tokens)
          and tokens[index + 1].value == "(" and index + 1 in pairs):
        end = tokens[pairs[index + 1]].end
    return _shown(text[token.start:end])


def _too_deep(text: str, col: int | None) -> ExpressionError:
    """The error for nesting beyond MAX_DEPTH."""
    return ExpressionError(
        f"expression is nested too deeply (the limit is {MAX_DEPTH} levels)",
        text, col)


def _prescan(text: str) -> None:
    """Refuse characters and bracket nesting the parser should never see."""
    depth = 0
    for col, ch in enumerate(text):
        if ch in "([{":
            depth += 1
            if depth > MAX_DEPTH:
                raise _too_deep(text, col)
        elif ch in ")]}":
            depth = max(depth - 1, 0)
        elif ch == ";":
            raise ExpressionError(
                "';' is not allowed: give a single expression", text, col)
        elif ch == "#":
            raise ExpressionError("comments ('#') are not allowed", text, col)
        elif ch in _CONTROL_WHITESPACE or " " <= ch < "\x7f":
            continue
        elif ch in _UNICODE_HINTS:
            raise ExpressionError(
                f"'{ch}' is not allowed: {_UNICODE_HINTS[ch]}", text, col)
        elif not ch.isprintable():
            raise ExpressionError(
                f"invalid character U+{ord(ch):04X}", text, col)


def _is_function_name(name: str, variables: tuple[str, ...]) -> bool:
    return name in _FUNCTIONS or (name in _FUNCTION_ALIASES
                                  and name not in variables)


def _term_end(tokens: list[_Token], first: int) -> int:
    """Index past the last token of the term that starts at ``first``
    (what ``sin x*y + 1`` would mean as the argument of sin)."""
    depth = 0
    index = first
    while index < len(tokens):
        token = tokens[index]
        if token.kind == "kw":
            break
        if token.kind == "op":
            if token.value in "([{":
                depth += 1
            elif token.value in ")]}":
                if depth == 0:
                    break
                depth -= 1
            elif depth == 0 and token.value in _TERM_BREAKS:
                break
        index += 1
    return index


def _hint_scan(text: str, tokens: list[_Token], pairs: dict[int, int],
               variables: tuple[str, ...]) -> None:
    """Refuse, with a hint, slips that are never valid: 'sin x', 'x y',
    'sin(x)cos(y)', '|x|', 'n!', 'sin^2(x)'.

    Operands juxtaposed with '(' ('2(x)', '(x+1)(x-1)') parse as calls and
    are reported by the compiler, after what the callee itself may be.
    """
    prev: _Token | None = None
    for index, token in enumerate(tokens):
        after_operand = prev is not None and prev.ends_operand()
        if token.kind == "badnum":
            # '2x' and the like are Python's to report, but it does not
            # call '2π' a number at all.
            head = _NUMBER_PREFIX.match(token.value)
            tail = token.value[head.end():] if head else ""
            if tail and not tail.isascii():
                raise ExpressionError(
                    f"invalid number '{token.value}': write '*' between a "
                    f"number and a name, as in '{head.group()}*{tail}'",
                    text, token.start)
        elif token.kind == "op":
            if token.value == "|" and not after_operand:
                raise ExpressionError(
                    "'|' is not allowed: write abs(x) for |x|", text,
                    token.start)
            if token.value == "!" and after_operand:
                raise ExpressionError(
                    "'!' after a value (a factorial) is not supported: write "
                    "gamma(n+1) for n!", text, token.start)
            if (token.value in ("^", "**") and prev is not None
                    and prev.kind == "name"
                    and _is_function_name(prev.value, variables)):
                raise ExpressionError(
                    _power_hint(text, tokens, pairs, index), text, token.start)
        elif token.starts_operand() and after_operand:
            if prev.kind == "num" and token.kind == "num" \
                    and prev.end == token.start:
                raise ExpressionError(
                    f"invalid number '{text[prev.start:token.end]}'", text,
                    prev.start)
            if prev.kind == "name" and _is_function_name(prev.value, variables):
                end = _term_end(tokens, index)
                argument = text[token.start:tokens[end - 1].end]
                argument = " ".join(argument.split())
                if len(argument) > 20:
                    argument = "..."
                name = prev.value
                if name in _FUNCTION_ALIASES:
                    alias = _FUNCTION_ALIASES[name]
                    raise ExpressionError(
                        f"unknown function '{name}'; did you mean {alias}? "
                        f"(write {alias}({argument}))", text, prev.start)
                raise ExpressionError(
                    f"write {name}({argument}): a function's argument goes "
                    f"in parentheses", text, token.start)
            raise ExpressionError(
                f"missing '*' between "
                f"{_operand_before(text, tokens, pairs, index - 1)} and "
                f"{_operand_after(text, tokens, pairs, index)}",
                text, token.start)
        prev = token


def _power_hint(text: str, tokens, pairs, index: int) -> str:
    """The message for 'sin^2(x)' (token ``index`` is the '^')."""
    name = tokens[index - 1].value
    shown = _FUNCTION_ALIASES.get(name, name)
    after = [t.value for t in tokens[index + 1:index + 4]]
    if after[:3] == ["-", "1", "("] and shown in _INVERSES:
        return (f"write {_INVERSES[shown]}(x) for the inverse of {shown}, "
                f"or {shown}(x)^-1 for 1/{shown}(x)")
    power = tokens[index + 1] if index + 1 < len(tokens) else None
    opened = index + 2
    if (power is not None and power.kind in ("num", "name")
            and opened < len(tokens) and tokens[opened].value == "("
            and opened in pairs):
        inner = text[tokens[opened].end:tokens[pairs[opened]].start]
        inner = " ".join(inner.split())
        if len(inner) > 20:
            inner = "..."
        return (f"write {shown}({inner})^{power.value} instead of "
                f"{name}^{power.value}({inner}): the power goes after the "
                f"call")
    return (f"'{name}' is a function: write {shown}(x)^2, not {name}^2(x); "
            f"the power goes after the call")


class _Frame:
    """One bracket level while pairing '?' with ':'.

    ``items`` is a stack of ('?', token index) for a '?' waiting for its ':'
    and (':', token index) for an else part that is still open (it ends with
    the group, or at a ':' that belongs to an enclosing '?').
    """

    __slots__ = ("bracket", "col", "first", "items", "ternary")

    def __init__(self, bracket: str, col: int, first: int):
        self.bracket = bracket      # '', '(', '[' or '{'
        self.col = col              # column of the bracket
        self.first = first          # index of the current segment's first token
        self.items: list[tuple[str, int]] = []
        self.ternary = False        # a '?' was seen at this level


class _Rewrite:
    """Plans the text rewrite: insertions and token replacements.

    ``inserts[pos]`` are strings put before original position ``pos`` (they
    map to column ``pos``); ``replace[pos] = (end, new)`` replaces
    ``text[pos:end]``, mapping the new characters to column ``pos``, except
    that a trailing blank maps to ``end`` (so 'x &&' ends at its end).
    """

    def __init__(self, text: str, tokens: list[_Token]):
        self.text = text
        self.tokens = tokens
        self.inserts: dict[int, list[str]] = {}
        self.replace: dict[int, tuple[int, str]] = {}
        self.bangs: set[int] = set()
        self.open_items = 0
        self.lambdas = any(t.kind == "kw" and t.value == "lambda"
                           for t in tokens)
        self._plan()

    def error(self, message: str, col: int | None) -> ExpressionError:
        return ExpressionError(message, self.text, col)

    def _insert(self, pos: int, piece: str) -> None:
        self.inserts.setdefault(pos, []).append(piece)

    def _close(self, frame: _Frame, stop: int) -> None:
        """End the group of ``frame`` before token ``stop``."""
        tokens = self.tokens
        while frame.items:
            kind, where = frame.items.pop()
            self.open_items -= 1
            if kind == "?":
                raise self.error(
                    "'?' without a matching ':' (write c ? a : b)",
                    tokens[where].start)
            self._end_else(where, stop)

    def _end_else(self, colon: int, stop: int) -> None:
        tokens = self.tokens
        if stop == colon + 1:
            raise self.error("missing value after ':' (write c ? a : b)",
                             tokens[colon].start)
        self._insert(tokens[stop - 1].end, ")")

    def _plan(self) -> None:
        tokens = self.tokens
        frames = [_Frame("", 0, 0)]
        for index, token in enumerate(tokens):
            value = token.value if token.kind == "op" else None
            frame = frames[-1]
            if value is None:
                continue
            if value in ("(", "[", "{"):
                frames.append(_Frame(value, token.start, index + 1))
            elif value in (")", "]", "}"):
                if len(frames) > 1:
                    self._close(frame, index)
                    frames.pop()
            elif value == ",":
                self._close(frame, index)
                frame.first = index + 1
            elif value == "?":
                self._question(frame, index, len(frames) - 1)
            elif value == ":":
                self._colon(frame, index)
            elif value == "&&":
                self.replace[token.start] = (token.end, " and ")
            elif value == "||":
                self.replace[token.start] = (token.end, " or ")
            elif value == "!":
                self.replace[token.start] = (token.end, "~")
                self.bangs.add(token.start)
        for frame in reversed(frames):
            self._close(frame, len(tokens))
        if len(frames) > 1 and self.inserts:
            # Python would blame a 'where(' of ours: name the user's bracket
            # (the innermost one, as Python does).
            raise self.error(f"'{frames[-1].bracket}' was never closed",
                             frames[-1].col)

    def _question(self, frame: _Frame, index: int, brackets: int) -> None:
        token = self.tokens[index]
        if index == frame.first:
            raise self.error("missing condition before '?' (write c ? a : b)",
                             token.start)
        frame.ternary = True
        self._insert(self.tokens[frame.first].start, "where(")
        self.replace[token.start] = (token.end, ",")
        frame.items.append(("?", index))
        self.open_items += 1
        if brackets + self.open_items > MAX_DEPTH:
            raise _too_deep(self.text, token.start)
        frame.first = index + 1

    def _colon(self, frame: _Frame, index: int) -> None:
        tokens = self.tokens
        token = tokens[index]
        while frame.items and frame.items[-1][0] == ":":
            _, colon = frame.items.pop()
            self.open_items -= 1
            self._end_else(colon, index)
        if not frame.items:
            if frame.ternary or not (self.lambdas or frame.bracket in ("[", "{")):
                raise self.error(
                    "':' without a matching '?' (write c ? a : b)",
                    token.start)
            return          # a lambda, slice or dict: refused later
        _, question = frame.items.pop()
        if index == question + 1:
            raise self.error(
                "missing value between '?' and ':' (write c ? a : b)",
                token.start)
        self.replace[token.start] = (token.end, ",")
        frame.items.append((":", index))
        frame.first = index + 1


class _Source:
    """The text handed to ast.parse, with the way back to original columns.

    ``parsed`` is the original text rewritten (see :class:`_Rewrite`; also
    '^' becomes '**' and tab/line-break characters become spaces) with
    leading blanks removed.  ``_to_orig`` maps each character index of
    ``parsed`` (plus one past its end) to the original column;
    ``_byte_to_char`` maps UTF-8 byte offsets, which is what ast node offsets
    are, to character indices of ``parsed``.  ``tokens`` are the original
    text's tokens, ``bangs`` the columns of the '!' rewritten to '~'.
    """

    def __init__(self, text: str, variables: tuple[str, ...] = ()):
        tokens = _tokenize(text)
        pairs = _bracket_pairs(tokens)
        _hint_scan(text, tokens, pairs, variables)
        plan = _Rewrite(text, tokens)
        chars: list[str] = []
        to_orig: list[int] = []
        col = 0
        n = len(text)
        inserts, replace = plan.inserts, plan.replace
        while True:
            for piece in inserts.get(col, ()):
                chars.append(piece)
                to_orig.extend([col] * len(piece))
            if col >= n:
                break
            if col in replace:
                end, piece = replace[col]
                chars.append(piece)
                to_orig.extend([col] * len(piece))
                if len(piece) > 1 and piece.endswith(" "):
                    to_orig[-1] = end
                col = end
                continue
            ch = text[col]
            if ch == "^":
                chars.append("**")
                to_orig.extend((col, col))
            elif ch in _CONTROL_WHITESPACE:
                chars.append(" ")
                to_orig.append(col)
            else:
                chars.append(ch)
                to_orig.append(col)
            col += 1
        rewritten = "".join(chars)
        lead = len(rewritten) - len(rewritten.lstrip(" "))
        self.text = text
        self.tokens = tokens
        self.pairs = pairs
        self.bangs = frozenset(plan.bangs)
        self._token_at = {token.start: index for index, token in enumerate(tokens)}
        self.parsed = rewritten[lead:]
        self._to_orig = to_orig[lead:] + [len(text)]
        if self.parsed.isascii():
            self._byte_to_char = None
        else:
            byte_to_char: list[int] = []
            for index, ch in enumerate(self.parsed):
                byte_to_char.extend([index] * len(ch.encode("utf-8")))
            byte_to_char.append(len(self.parsed))
            self._byte_to_char = byte_to_char

    def orig(self, index: int) -> int:
        """Original column of character ``index`` of ``parsed`` (clamped)."""
        index = min(max(index, 0), len(self._to_orig) - 1)
        return self._to_orig[index]

    def char(self, byte_offset: int) -> int:
        """Character index in ``parsed`` of an ast UTF-8 byte offset."""
        if self._byte_to_char is None:
            return byte_offset
        byte_offset = min(max(byte_offset, 0), len(self._byte_to_char) - 1)
        return self._byte_to_char[byte_offset]

    def node_col(self, node: ast.AST) -> int | None:
        """Original column where ``node`` starts."""
        offset = getattr(node, "col_offset", None)
        if offset is None:
            return None
        return self.orig(self.char(offset))

    def token_after(self, node: ast.AST) -> int | None:
        """Original column of the first token after ``node``.

        Skips blanks and closing parentheses, so for ``(a) // b`` and the
        node ``a`` this finds the ``//``.
        """
        end = getattr(node, "end_col_offset", None)
        if end is None:
            return self.node_col(node)
        index = self.char(end)
        while index < len(self.parsed) and self.parsed[index] in " )":
            index += 1
        return self.orig(index)

    def end_col(self) -> int:
        """Original column just after the last non-blank character."""
        stripped = self.parsed.rstrip(" ")
        return self.orig(len(stripped))

    def token_index(self, col: int | None) -> int | None:
        """Index of the original token that starts at ``col``, if any."""
        return self._token_at.get(col)

    def is_bang(self, node: ast.AST) -> bool:
        """Whether a '~' operator node was written as '!'."""
        return self.node_col(node) in self.bangs

    def decimal_comma(self, col: int | None) -> str:
        """' (... write 1.5 ...)' when the ',' at ``col`` sits between digits."""
        text = self.text
        if (col is None or not 0 < col < len(text) - 1 or text[col] != ","
                or not text[col - 1].isdigit() or not text[col + 1].isdigit()):
            return ""
        first = col - 1
        while first > 0 and text[first - 1].isdigit():
            first -= 1
        last = col + 1
        while last < len(text) and text[last].isdigit():
            last += 1
        return (f" (for a decimal number write {text[first:col]}."
                f"{text[col + 1:last]}, with a point)")


def _parse(source: _Source) -> ast.Expression:
    """ast.parse in eval mode, every failure turned into ExpressionError."""
    text = source.text
    try:
        with warnings.catch_warnings():
            # e.g. "2(x)" gives a SyntaxWarning; never print or raise it.
            warnings.simplefilter("ignore")
            return ast.parse(source.parsed, mode="eval")
    except SyntaxError as exc:
        raise _syntax_error(source, exc) from None
    except (RecursionError, MemoryError):
        raise _too_deep(text, None) from None
    except ValueError as exc:  # e.g. null bytes on some Python versions
        raise ExpressionError(f"invalid expression: {exc}", text, None) from None


def _syntax_error(source: _Source, exc: SyntaxError) -> ExpressionError:
    """Turn a SyntaxError from ast.parse into an ExpressionError."""
    text = source.text
    parsed = source.parsed
    msg = " ".join(str(exc.msg or "invalid syntax").split())
    if "too many nested" in msg:
        return _too_deep(text, None)
    # SyntaxError offsets are 1-based characters; 0/None means end of input.
    offset = exc.offset
    if not offset or (exc.lineno or 1) > 1:
        if msg.startswith("invalid syntax"):
            return ExpressionError("unexpected end of expression", text,
                                   source.end_col())
        return ExpressionError(msg, text, source.end_col())
    index = min(offset - 1, len(parsed))
    col = source.orig(index)
    here = parsed[index:index + 2]
    if msg.startswith("invalid syntax"):
        if here == ":=":
            return ExpressionError("assignment ':=' is not allowed", text, col)
        if here[:1] == "=":
            return ExpressionError("assignment '=' is not allowed", text, col)
        if (index >= len(parsed.rstrip(" "))
                or col >= len(text.rstrip())):   # e.g. at an inserted ')'
            return ExpressionError("unexpected end of expression", text,
                                   source.end_col())
        msg = "invalid syntax"
    elif msg == "invalid decimal literal":
        # Python points into the literal; widen to the whole token.
        first = index
        while first > 0 and (parsed[first - 1].isalnum()
                             or parsed[first - 1] in "._"):
            first -= 1
        last = index
        while last < len(parsed) and (parsed[last].isalnum()
                                      or parsed[last] in "._"):
            last += 1
        token = parsed[first:last]
        col = source.orig(first)
        number = _NUMBER_PREFIX.match(token)
        if number and 0 < number.end() < len(token):
            head, tail = token[:number.end()], token[number.end():]
            return ExpressionError(
                f"invalid number '{token}': write '*' between a number and a "
                f"name, as in '{head}*{tail}'", text, col)
        return ExpressionError(f"invalid number '{token}'", text, col)
    return ExpressionError(msg, text, col)


# --------------------------------------------------------------------------
# Checking the tree and building the postfix program
# --------------------------------------------------------------------------

_MODULE_PREFIXES = frozenset({"np", "numpy", "math", "Math", "cmath", "scipy",
                              "special", "sp", "torch", "jnp", "mp", "mpmath"})


class _Compiler:
    """Walks a parsed tree iteratively: checks it, emits postfix code."""

    def __init__(self, source: _Source, variables: tuple[str, ...]):
        self.source = source
        self.variables = variables
        self.program: list[tuple] = []
        self.names: set[str] = set()

    def error(self, message: str, col: int | None) -> ExpressionError:
        return ExpressionError(message, self.source.text, col)

    def compile(self, tree: ast.Expression) -> None:
        # Each stack entry: (node, depth, children_done).  Children are
        # pushed in reverse so they are checked left to right, and the
        # node's own instruction is emitted after all of them (postfix).
        stack: list[tuple[ast.AST, int, bool]] = [(tree.body, 1, False)]
        while stack:
            node, depth, done = stack.pop()
            if done:
                self.emit(node)
                continue
            if depth > MAX_DEPTH:
                raise _too_deep(self.source.text, self.source.node_col(node))
            children = self.check(node)
            stack.append((node, depth, True))
            for child in reversed(children):
                stack.append((child, depth + 1, False))

    # -- checking ----------------------------------------------------------

    def check(self, node: ast.AST) -> list[ast.AST]:
        """Refuse ``node`` unless whitelisted; return its operand nodes."""
        src = self.source
        if isinstance(node, ast.BinOp):
            if type(node.op) in _BINARY_OPS:
                return [node.left, node.right]
            symbol, hint = _REFUSED_BINARY_OPS.get(
                type(node.op), (type(node.op).__name__, None))
            message = f"operator '{symbol}' is not allowed"
            if hint:
                message += f" ({hint})"
            raise self.error(message, src.token_after(node.left))
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, (ast.USub, ast.UAdd, ast.Not)):
                return [node.operand]
            if isinstance(node.op, ast.Invert) and src.is_bang(node):
                return [node.operand]
            what = "'~'" if isinstance(node.op, ast.Invert) else type(node.op).__name__
            hint = " (use 'not' or '!' for a logical not)" if what == "'~'" else ""
            raise self.error(f"operator {what} is not allowed{hint}",
                             src.node_col(node))
        if isinstance(node, ast.BoolOp):
            return list(node.values)
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            for op, left in zip(node.ops, operands):
                if type(op) not in _COMPARE_UFUNCS:
                    raise self.error(
                        f"operator '{_COMPARE_OPS.get(type(op), '?')}' is not "
                        f"allowed", src.token_after(left))
            return operands
        if isinstance(node, ast.Call):
            return self.check_call(node)
        if isinstance(node, ast.Name):
            self.check_name(node)
            return []
        if isinstance(node, ast.Constant):
            self.check_constant(node)
            return []
        raise self.refused(node)

    def check_call(self, node: ast.Call) -> list[ast.AST]:
        src = self.source
        func = node.func
        if not isinstance(func, ast.Name):
            # A refused callee (attribute access, a string...) is reported
            # as itself; an allowed one, as in "2(x)" or "(x+1)(x-1)", is a
            # value followed by parentheses: a missing '*'.
            self.check(func)
            col = src.token_after(func)
            index = src.token_index(col)
            if index is not None and index > 0:
                tokens, pairs = src.tokens, src.pairs
                raise self.error(
                    f"missing '*' between "
                    f"{_operand_before(src.text, tokens, pairs, index - 1)} and "
                    f"{_operand_after(src.text, tokens, pairs, index)}", col)
            raise self.error(
                "only named functions can be called (use '*' to multiply)", col)
        name = func.id
        if name not in _FUNCTIONS:
            if name in self.variables or name in _CONSTANTS \
                    or name in _CONSTANT_ALIASES:
                raise self.error(
                    f"'{name}' is not a function (use '*' to multiply)",
                    src.token_after(func))
            message = f"unknown function '{name}'"
            if name in _FUNCTION_ALIASES:
                message += f"; did you mean {_FUNCTION_ALIASES[name]}?"
            else:
                close = difflib.get_close_matches(name, sorted(_FUNCTIONS), n=1)
                if close:
                    message += f"; did you mean {close[0]}?"
            raise self.error(message, src.node_col(func))
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                raise self.error(f"'*' arguments are not allowed in {name}()",
                                 src.node_col(arg))
        for kw in node.keywords:
            if kw.arg is None:
                raise self.error(f"'**' arguments are not allowed in {name}()",
                                 src.node_col(kw))
            raise self.error(
                f"keyword arguments are not allowed ('{kw.arg}=' in "
                f"{name}())", src.node_col(kw))
        _, low, high, _ = _FUNCTIONS[name]
        count = len(node.args)
        if high is None:
            if count < low:
                raise self.error(
                    f"{name} takes at least {low} arguments, got {count}",
                    src.node_col(node))
        elif count != low:
            plural = "argument" if low == 1 else "arguments"
            hint = ""
            if count > low:
                for arg in node.args[:-1]:
                    hint = src.decimal_comma(src.token_after(arg))
                    if hint:
                        break
            raise self.error(f"{name} takes {low} {plural}, got {count}{hint}",
                             src.node_col(node))
        return list(node.args)

    def check_name(self, node: ast.Name) -> None:
        col = self.source.node_col(node)
        name = node.id
        if not isinstance(node.ctx, ast.Load):
            raise self.error(f"assignment to '{name}' is not allowed", col)
        if name in self.variables:
            self.names.add(name)
            return
        if name in _CONSTANTS or name in _CONSTANT_ALIASES:
            return
        if name in _FUNCTIONS:
            raise self.error(
                f"'{name}' is a function; call it as {name}(...)", col)
        if self.variables:
            message = (f"unknown name '{name}'; the variables are "
                       f"{', '.join(self.variables)}")
        else:
            message = (f"unknown name '{name}'; no variables are allowed here "
                       f"(the constants are {', '.join(sorted(_CONSTANTS))})")
        for known in (*self.variables, *sorted(_CONSTANTS)):
            if known.lower() == name.lower():
                message += f"; did you mean {known}?"
                break
        raise self.error(message, col)

    def check_constant(self, node: ast.Constant) -> None:
        if type(node.value) not in (int, float):
            raise self.refused_constant(node)

    def refused_constant(self, node: ast.Constant) -> ExpressionError:
        col = self.source.node_col(node)
        value = node.value
        if isinstance(value, bool) or value is None:
            return self.error(f"'{value}' is not allowed", col)
        if isinstance(value, str):
            return self.error("strings are not allowed", col)
        if isinstance(value, bytes):
            return self.error("byte strings are not allowed", col)
        if isinstance(value, complex):
            return self.error("complex numbers are not allowed", col)
        if value is Ellipsis:
            return self.error("'...' is not allowed", col)
        return self.error(f"constant {value!r} is not allowed", col)

    def refused(self, node: ast.AST) -> ExpressionError:
        """The error for a node type outside the whitelist."""
        src = self.source
        col = src.node_col(node)
        if isinstance(node, ast.Attribute):
            message = f"attribute access ('.{node.attr}') is not allowed"
            value = node.value
            if isinstance(value, ast.Name) and value.id in _MODULE_PREFIXES:
                if node.attr in _FUNCTIONS:
                    message += (f": write {node.attr}(...) without "
                                f"'{value.id}.'")
                elif node.attr in _CONSTANTS:
                    message += f": write {node.attr} without '{value.id}.'"
            return self.error(message, src.token_after(node.value))
        if isinstance(node, ast.Subscript):
            message = "subscripts ('[...]') are not allowed"
            if isinstance(node.value, ast.Name) and node.value.id in _FUNCTIONS:
                message += (f": call a function with parentheses, as in "
                            f"{node.value.id}(x)")
            return self.error(message, src.token_after(node.value))
        if isinstance(node, ast.Lambda):
            return self.error("'lambda' is not allowed", col)
        if isinstance(node, (ast.ListComp, ast.SetComp, ast.DictComp,
                             ast.GeneratorExp)):
            return self.error("comprehensions are not allowed", col)
        if isinstance(node, ast.Constant):
            return self.refused_constant(node)
        if isinstance(node, ast.JoinedStr):
            return self.error("strings are not allowed", col)
        if isinstance(node, ast.IfExp):
            return self.error(
                "conditional expressions ('if ... else') are not allowed: "
                "write c ? a : b or where(c, a, b)",
                src.token_after(node.body))
        if isinstance(node, ast.NamedExpr):
            return self.error("assignment ':=' is not allowed",
                              src.token_after(node.target))
        if isinstance(node, ast.Tuple):
            if not node.elts:
                return self.error("empty parentheses '()' are not allowed", col)
            comma = src.token_after(node.elts[0])
            return self.error(
                "',' is not allowed here: give a single expression"
                + src.decimal_comma(comma), comma)
        if isinstance(node, ast.List):
            return self.error(
                "lists ('[...]') are not allowed: use '(' and ')' for "
                "grouping", col)
        if isinstance(node, (ast.Dict, ast.Set)):
            return self.error(
                "braces ('{...}') are not allowed: use '(' and ')' for "
                "grouping", col)
        if isinstance(node, ast.Starred):
            return self.error("'*' unpacking is not allowed", col)
        if isinstance(node, ast.Await):
            return self.error("'await' is not allowed", col)
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            return self.error("'yield' is not allowed", col)
        return self.error(f"{type(node).__name__} is not allowed", col)

    # -- code generation ---------------------------------------------------

    def emit(self, node: ast.AST) -> None:
        """Append the instruction for an already-checked node."""
        program = self.program
        if isinstance(node, ast.BinOp):
            program.append((_APPLY, _BINARY_OPS[type(node.op)], 2, 0))
        elif isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                program.append((_APPLY, np.negative, 1, 0))
            elif isinstance(node.op, (ast.Not, ast.Invert)):
                program.append((_APPLY, _logical_not, 1, 1))
            # unary '+' is the identity: nothing to emit
        elif isinstance(node, ast.BoolOp):
            function = _logical_and if isinstance(node.op, ast.And) else _logical_or
            program.append((_APPLY, function, len(node.values), 1))
        elif isinstance(node, ast.Compare):
            if len(node.ops) == 1:
                program.append(
                    (_APPLY, _COMPARE_FUNCTIONS[type(node.ops[0])], 2, 0))
            else:
                ufuncs = tuple(_COMPARE_UFUNCS[type(op)] for op in node.ops)
                program.append((_APPLY, functools.partial(_compare_chain, ufuncs),
                                len(ufuncs) + 1, 1))
        elif isinstance(node, ast.Call):
            function, _, _, scratch = _FUNCTIONS[node.func.id]
            program.append((_APPLY, function, len(node.args), scratch))
        elif isinstance(node, ast.Name):
            if node.id in self.variables:
                program.append((_PUSH_VAR, node.id, 0, 0))
            else:
                name = _CONSTANT_ALIASES.get(node.id, node.id)
                program.append((_PUSH_CONST, _CONSTANTS[name], 0, 0))
        elif isinstance(node, ast.Constant):
            program.append((_PUSH_CONST, _literal(node.value), 0, 0))
        else:  # pragma: no cover - check() lets nothing else through
            raise self.error(f"{type(node).__name__} is not allowed",
                             self.source.node_col(node))


def _literal(value: int | float) -> np.float64:
    """A numeric literal as float64 (ints too large for a float become inf)."""
    try:
        return np.float64(float(value))
    except OverflowError:
        return np.float64(np.inf)


def _check_variables(variables: tuple[str, ...]) -> tuple[str, ...]:
    """Validate the caller's variable names (a programming error if bad)."""
    if isinstance(variables, str):
        raise TypeError("variables must be a tuple of names, not a string")
    variables = tuple(variables)
    for name in variables:
        if (not isinstance(name, str) or not name.isidentifier()
                or unicodedata.normalize("NFKC", name) != name
                or name in _FUNCTIONS or name in _CONSTANTS
                or name in _CONSTANT_ALIASES
                or keyword.iskeyword(name)):
            raise ValueError(f"invalid variable name {name!r}")
    if len(set(variables)) != len(variables):
        raise ValueError(f"duplicate variable names in {variables!r}")
    return variables


# --------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------


def compile_expression(text: str, variables: tuple[str, ...]) -> Expression:
    """Check and compile ``text`` into an :class:`Expression`.

    Parameters
    ----------
    text : str
        The expression, at most :data:`MAX_LENGTH` characters.
    variables : tuple of str
        The names the expression may use besides ``pi`` and ``e``.  They must
        be identifiers that are neither functions nor constants (else
        ValueError: that is the caller's mistake, not the user's).

    Raises
    ------
    ExpressionError
        For anything wrong with ``text``; no other exception escapes for a
        str ``text``.
    """
    variables = _check_variables(variables)
    if not isinstance(text, str):
        raise TypeError(f"expression must be a str, not {type(text).__name__}")
    try:
        return _compile(text, variables)
    except ExpressionError:
        raise
    except (RecursionError, MemoryError):
        raise _too_deep(text, None) from None
    except Exception as exc:  # defensive: never leak another type
        raise ExpressionError(f"invalid expression ({type(exc).__name__}: "
                              f"{exc})", text, None) from None


def _compile(text: str, variables: tuple[str, ...]) -> Expression:
    if len(text) > MAX_LENGTH:
        raise ExpressionError(
            f"expression is too long ({len(text)} characters; the limit is "
            f"{MAX_LENGTH})", text, None)
    if not text.strip():
        raise ExpressionError("empty expression", text, None)
    _prescan(text)
    source = _Source(text, variables)
    tree = _parse(source)
    compiler = _Compiler(source, variables)
    compiler.compile(tree)
    return Expression(text, variables, frozenset(compiler.names),
                      tuple(compiler.program))


def constant(text: str) -> float:
    """Value of a constant expression such as ``"2*pi"`` or ``"-pi/2"``.

    Raises ExpressionError for bad text, including any variable name.  The
    result may be inf or NaN (``"1/0"``); checking finiteness is the
    caller's job.
    """
    expression = compile_expression(text, ())
    return float(expression())


def _range_colons(text: str) -> tuple[list[int], int]:
    """Columns of the ':' in a range that no '?' claims, and how many are
    claimed.  A ':' belongs to the nearest unclaimed '?' before it at its
    bracket level, as in an expression."""
    free: list[int] = []
    claimed = 0
    levels: list[int] = [0]            # open '?' per bracket level
    for token in _tokenize(text):
        if token.kind != "op":
            continue
        value = token.value
        if value in "([{":
            levels.append(0)
        elif value in ")]}":
            if len(levels) > 1:
                levels.pop()
        elif value == "?":
            levels[-1] += 1
        elif value in (":", ":="):
            if value == ":" and levels[-1]:
                levels[-1] -= 1
                claimed += 1
            else:
                free.append(token.start)
    return free, claimed


def parse_range(text: str) -> tuple[float, float]:
    """Parse ``"A:B"`` where A and B are constant expressions.

    Examples: ``"0:2*pi"``, ``"-pi/2:pi/2"``, ``"-5:5"``; a bound may be a
    conditional, as in ``"0 : 1 > 0 ? 2*pi : pi"`` (the range is split at
    the ':' that no '?' claims).  Raises ExpressionError when there is not
    exactly one such ':' or a side is empty or bad; its ``col`` is a column
    of ``text`` itself.  Neither finiteness nor A < B is checked.
    """
    if not isinstance(text, str):
        raise TypeError(f"range must be a str, not {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(
            f"range is too long ({len(text)} characters; the limit is "
            f"{MAX_LENGTH})", text, None)
    colons, claimed = _range_colons(text)
    if not colons:
        if claimed:
            raise ExpressionError(
                "a range needs the form A:B (every ':' here belongs to a "
                "'?')", text, None)
        raise ExpressionError(
            "a range needs the form A:B (no ':' found)", text, None)
    if len(colons) > 1:
        raise ExpressionError(
            f"a range needs exactly one ':' (found {len(colons)})",
            text, colons[1])
    split = colons[0]
    low = _range_side(text, 0, split, "lower bound")
    high = _range_side(text, split + 1, len(text), "upper bound")
    return low, high


def _range_side(text: str, start: int, stop: int, which: str) -> float:
    """The value of ``text[start:stop]``, errors placed in ``text``."""
    side = text[start:stop]
    if not side.strip():
        raise ExpressionError(
            f"the {which} is empty; a range needs the form A:B", text, start)
    try:
        return constant(side)
    except ExpressionError as exc:
        col = None if exc.col is None else start + exc.col
        raise ExpressionError(f"{which}: {exc.message}", text, col) from None
