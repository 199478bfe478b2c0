"""Safe maths expressions typed by the user, compiled once and evaluated with numpy.

This module owns the small expression language used for ``z = f(x, y)``
graphs, parametric surfaces and numeric command-line options (ranges such as
``0:2*pi``).  The language has

* names: the caller's variables, the constants ``pi`` and ``e``, and ``nan``
  and ``inf`` (so that "undefined everywhere" can be written, and refused by
  the caller as nothing to draw);
* numbers: int and float literals (``2``, ``.5``, ``1e-3``), all turned into
  float64, so no Python big-int arithmetic ever runs (``9**9**9**9`` is inf);
* operators ``+ - * / % **`` and ``^`` as a synonym of ``**`` (same
  precedence and right-associativity), unary ``-`` and ``+``, parentheses;
  ``%`` is numpy's floored modulo;
* the functions listed in :data:`FUNCTION_NAMES`, with their arity checked.

The text is never handed to ``eval``/``exec`` or compiled to code.  It is
parsed by :func:`ast.parse` and the tree is checked against a whitelist of
node types; anything else is refused with an :class:`ExpressionError` that
names the problem and the column of the original text where it is.  The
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
"""Longest accepted expression text, in characters."""

MAX_DEPTH = 100
"""Deepest accepted nesting: of syntax-tree nodes, and of brackets."""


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
# Language tables (immutable)
# --------------------------------------------------------------------------


def _minimum(*args: np.ndarray) -> np.ndarray:
    """Elementwise minimum of two or more float64 arrays (NaN propagates)."""
    result = np.minimum(args[0], args[1])
    for arg in args[2:]:
        result = np.minimum(result, arg)
    return result


def _maximum(*args: np.ndarray) -> np.ndarray:
    """Elementwise maximum of two or more float64 arrays (NaN propagates)."""
    result = np.maximum(args[0], args[1])
    for arg in args[2:]:
        result = np.maximum(result, arg)
    return result


# name -> (implementation, minimum arity, maximum arity or None for "any")
_FUNCTIONS: MappingProxyType = MappingProxyType({
    "sin": (np.sin, 1, 1),
    "cos": (np.cos, 1, 1),
    "tan": (np.tan, 1, 1),
    "asin": (np.arcsin, 1, 1),
    "acos": (np.arccos, 1, 1),
    "atan": (np.arctan, 1, 1),
    "atan2": (np.arctan2, 2, 2),
    "sinh": (np.sinh, 1, 1),
    "cosh": (np.cosh, 1, 1),
    "tanh": (np.tanh, 1, 1),
    "exp": (np.exp, 1, 1),
    "log": (np.log, 1, 1),
    "log10": (np.log10, 1, 1),
    "log2": (np.log2, 1, 1),
    "sqrt": (np.sqrt, 1, 1),
    "abs": (np.abs, 1, 1),
    "floor": (np.floor, 1, 1),
    "ceil": (np.ceil, 1, 1),
    "min": (_minimum, 2, None),
    "max": (_maximum, 2, None),
    "hypot": (np.hypot, 2, 2),
    "sign": (np.sign, 1, 1),
})

FUNCTION_NAMES: frozenset[str] = frozenset(_FUNCTIONS)
"""Names of the functions the language knows."""

_CONSTANTS: MappingProxyType = MappingProxyType({
    "pi": np.float64(np.pi),
    "e": np.float64(np.e),
    "nan": np.float64(np.nan),
    "inf": np.float64(np.inf),
})

CONSTANT_NAMES: frozenset[str] = frozenset(_CONSTANTS)
"""Names of the built-in constants."""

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
    ast.BitOr: ("|", None),
    ast.BitAnd: ("&", None),
    ast.BitXor: ("^", None),  # cannot happen: '^' is rewritten to '**'
})

_REFUSED_UNARY_OPS: MappingProxyType = MappingProxyType({
    ast.Not: "'not'",
    ast.Invert: "'~'",
})

_COMPARE_OPS: MappingProxyType = MappingProxyType({
    ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">",
    ast.GtE: ">=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
    ast.NotIn: "not in",
})

_NUMBER_PREFIX = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")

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
        # (opcode, payload, n_args) instructions in postfix order.
        self.text = text
        self.variables = variables
        self.names = names
        self._program = program
        self._peak = None

    @property
    def peak_arrays(self) -> int:
        """Most arrays of the result's size alive at once while evaluating.

        Variables and constants are not copied; every operation makes a new
        array, and the operands on the value stack stay alive until used.
        Callers use it to estimate memory before evaluating on a big grid.
        """
        if self._peak is None:
            owned: list[int] = []          # 1 for an array the evaluation made
            live = peak = 0
            for opcode, _, n_args in self._program:
                if opcode != _APPLY:
                    owned.append(0)
                    continue
                peak = max(peak, live + 1)     # the operands and the new result
                for _ in range(n_args):
                    live -= owned.pop()
                owned.append(1)
                live += 1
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
    for opcode, payload, n_args in program:
        if opcode == _PUSH_CONST:
            push(payload)
        elif opcode == _PUSH_VAR:
            push(env[payload])
        elif n_args == 1:
            stack[-1] = payload(stack[-1])
        elif n_args == 2:
            right = stack.pop()
            stack[-1] = payload(stack[-1], right)
        else:
            args = stack[-n_args:]
            del stack[-n_args:]
            push(payload(*args))
    return stack[0]


# --------------------------------------------------------------------------
# Source text handling: the '^' rewrite and the column map
# --------------------------------------------------------------------------


class _Source:
    """The text handed to ast.parse, with the way back to original columns.

    ``parsed`` is the original text with '^' replaced by '**', tab/line-break
    characters replaced by spaces and leading blanks removed.  ``_to_orig``
    maps each character index of ``parsed`` (plus one past its end) to the
    original column; ``_byte_to_char`` maps UTF-8 byte offsets, which is what
    ast node offsets are, to character indices of ``parsed``.
    """

    def __init__(self, text: str):
        chars: list[str] = []
        to_orig: list[int] = []
        for col, ch in enumerate(text):
            if ch == "^":
                chars.append("**")
                to_orig.extend((col, col))
            elif ch in _CONTROL_WHITESPACE:
                chars.append(" ")
                to_orig.append(col)
            else:
                chars.append(ch)
                to_orig.append(col)
        rewritten = "".join(chars)
        lead = len(rewritten) - len(rewritten.lstrip(" "))
        self.text = text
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
        elif ch in _CONTROL_WHITESPACE or ch == " ":
            continue
        elif not ch.isprintable():
            raise ExpressionError(
                f"invalid character U+{ord(ch):04X}", text, col)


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
        if index >= len(parsed.rstrip(" ")):
            return ExpressionError("unexpected end of expression", text, col)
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
            if isinstance(node.op, (ast.USub, ast.UAdd)):
                return [node.operand]
            what = _REFUSED_UNARY_OPS.get(type(node.op), type(node.op).__name__)
            raise self.error(f"operator {what} is not allowed", src.node_col(node))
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
            # as itself; an allowed one, as in "2(x)", is a call of a value.
            self.check(func)
            raise self.error(
                "only named functions can be called (use '*' to multiply)",
                src.token_after(func))
        name = func.id
        if name not in _FUNCTIONS:
            if name in self.variables or name in _CONSTANTS:
                raise self.error(
                    f"'{name}' is not a function (use '*' to multiply)",
                    src.token_after(func))
            message = f"unknown function '{name}'"
            close = difflib.get_close_matches(name, sorted(_FUNCTIONS), n=1)
            if close:
                message += f"; did you mean '{close[0]}'?"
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
        _, low, high = _FUNCTIONS[name]
        count = len(node.args)
        if high is None:
            if count < low:
                raise self.error(
                    f"{name} takes at least {low} arguments, got {count}",
                    src.node_col(node))
        elif count != low:
            plural = "argument" if low == 1 else "arguments"
            raise self.error(f"{name} takes {low} {plural}, got {count}",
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
        if name in _CONSTANTS:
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
            return self.error(f"attribute access ('.{node.attr}') is not allowed",
                              src.token_after(node.value))
        if isinstance(node, ast.Subscript):
            return self.error("subscripts ('[...]') are not allowed",
                              src.token_after(node.value))
        if isinstance(node, ast.Lambda):
            return self.error("'lambda' is not allowed", col)
        if isinstance(node, (ast.ListComp, ast.SetComp, ast.DictComp,
                             ast.GeneratorExp)):
            return self.error("comprehensions are not allowed", col)
        if isinstance(node, ast.Constant):
            return self.refused_constant(node)
        if isinstance(node, ast.JoinedStr):
            return self.error("strings are not allowed", col)
        if isinstance(node, ast.Compare):
            symbol = _COMPARE_OPS.get(type(node.ops[0]), "?")
            return self.error(f"comparisons ('{symbol}') are not allowed",
                              src.token_after(node.left))
        if isinstance(node, ast.BoolOp):
            word = "and" if isinstance(node.op, ast.And) else "or"
            return self.error(f"'{word}' is not allowed",
                              src.token_after(node.values[0]))
        if isinstance(node, ast.IfExp):
            return self.error(
                "conditional expressions ('if ... else') are not allowed",
                src.token_after(node.body))
        if isinstance(node, ast.NamedExpr):
            return self.error("assignment ':=' is not allowed",
                              src.token_after(node.target))
        if isinstance(node, ast.Tuple):
            if not node.elts:
                return self.error("empty parentheses '()' are not allowed", col)
            return self.error(
                "',' is not allowed here: give a single expression",
                src.token_after(node.elts[0]))
        if isinstance(node, ast.List):
            return self.error("lists ('[...]') are not allowed", col)
        if isinstance(node, (ast.Dict, ast.Set)):
            return self.error("braces ('{...}') are not allowed", col)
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
            program.append((_APPLY, _BINARY_OPS[type(node.op)], 2))
        elif isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                program.append((_APPLY, np.negative, 1))
            # unary '+' is the identity: nothing to emit
        elif isinstance(node, ast.Call):
            program.append((_APPLY, _FUNCTIONS[node.func.id][0], len(node.args)))
        elif isinstance(node, ast.Name):
            if node.id in self.variables:
                program.append((_PUSH_VAR, node.id, 0))
            else:
                program.append((_PUSH_CONST, _CONSTANTS[node.id], 0))
        elif isinstance(node, ast.Constant):
            program.append((_PUSH_CONST, _literal(node.value), 0))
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
    source = _Source(text)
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


def parse_range(text: str) -> tuple[float, float]:
    """Parse ``"A:B"`` where A and B are constant expressions.

    Examples: ``"0:2*pi"``, ``"-pi/2:pi/2"``, ``"-5:5"``.  Raises
    ExpressionError when there is not exactly one ':' or a side is empty or
    bad; its ``col`` is a column of ``text`` itself.  Neither finiteness nor
    A < B is checked.
    """
    if not isinstance(text, str):
        raise TypeError(f"range must be a str, not {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(
            f"range is too long ({len(text)} characters; the limit is "
            f"{MAX_LENGTH})", text, None)
    colons = [col for col, ch in enumerate(text) if ch == ":"]
    if not colons:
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
