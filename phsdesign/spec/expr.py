"""A small safe evaluator for parameter expressions of the coordinate ``z``.

Configs may come from others, so no Python ``eval``: the expression is parsed with
:mod:`ast` and only numbers, the name ``z`` (and the constants ``pi``, ``e``), the
operators + - * / ** and unary -, and calls of a whitelist of numpy functions are
accepted. Anything else raises :class:`ExpressionError` naming what was found.
"""

from __future__ import annotations

import ast
import operator

import numpy as np

FUNCTIONS = {
    name: getattr(np, name)
    for name in ("sin", "cos", "tan", "exp", "log", "log10", "sqrt", "abs", "tanh", "sinh",
                 "cosh", "arctan", "arcsin", "arccos", "minimum", "maximum")
}
BINARY_FUNCTIONS = ("minimum", "maximum")  # all others take one argument
CONSTANTS = {"pi": np.pi, "e": np.e}
_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNOPS = {ast.USub: operator.neg, ast.UAdd: operator.pos}


#: Limits: a parameter is a formula, not a program (issue 14: 100000 terms, or 990
#: unary minuses, ran the parser out of stack).
MAX_EXPRESSION_CHARS = 1000
MAX_EXPRESSION_DEPTH = 50


class ExpressionError(ValueError):
    pass


def _check(node, depth=0):
    if depth > MAX_EXPRESSION_DEPTH:
        raise ExpressionError(f"nesting deeper than {MAX_EXPRESSION_DEPTH} levels")
    depth += 1
    if isinstance(node, ast.Expression):
        return _check(node.body, depth)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"constant {node.value!r} is not a number")
        try:
            float(node.value)
        except OverflowError:
            raise ExpressionError("constant too large for a float") from None
        return
    if isinstance(node, ast.Name):
        if node.id != "z" and node.id not in CONSTANTS:
            raise ExpressionError(f"unknown name {node.id!r} (only z, pi, e)")
        return
    if isinstance(node, ast.BinOp):
        if type(node.op) not in _BINOPS:
            raise ExpressionError(f"operator {type(node.op).__name__} not allowed")
        _check(node.left, depth)
        _check(node.right, depth)
        return
    if isinstance(node, ast.UnaryOp):
        if type(node.op) not in _UNOPS:
            raise ExpressionError(f"operator {type(node.op).__name__} not allowed")
        _check(node.operand, depth)
        return
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else ast.dump(node.func)
            raise ExpressionError(f"function {what!r} not allowed (allowed: "
                                  f"{', '.join(sorted(FUNCTIONS))})")
        if node.keywords:
            raise ExpressionError("keyword arguments not allowed")
        # exact arity: a numpy ufunc takes an extra positional argument as its output
        # array, so sin(z, z) would overwrite the caller's z
        nargs = 2 if node.func.id in BINARY_FUNCTIONS else 1
        if len(node.args) != nargs:
            raise ExpressionError(f"function {node.func.id!r} takes {nargs} argument"
                                  f"{'s' if nargs > 1 else ''}, found {len(node.args)}")
        for a in node.args:
            _check(a, depth)
        return
    raise ExpressionError(f"{type(node).__name__} not allowed")


def _eval(node, z):
    if isinstance(node, ast.Expression):
        return _eval(node.body, z)
    if isinstance(node, ast.Constant):
        # numpy scalars, not Python floats: 10**400 and 1/0 give inf (reported by the
        # caller's finiteness check) instead of raising OverflowError/ZeroDivisionError
        return np.float64(node.value)
    if isinstance(node, ast.Name):
        return z if node.id == "z" else np.float64(CONSTANTS[node.id])
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](_eval(node.left, z), _eval(node.right, z))
    if isinstance(node, ast.UnaryOp):
        return _UNOPS[type(node.op)](_eval(node.operand, z))
    return FUNCTIONS[node.func.id](*(_eval(a, z) for a in node.args))


def compile_expression(text: str):
    """Compile ``text`` into a function of an array ``z``. Raises ExpressionError."""
    text = str(text).strip()
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ExpressionError(f"an expression of {len(text)} characters (at most "
                              f"{MAX_EXPRESSION_CHARS})")
    if "\x00" in text:
        # ast.parse raises ValueError for it on Python 3.11.2 (Debian's), SyntaxError from
        # 3.11.7 on: refused here on every version alike
        raise ExpressionError(f"a NUL character in {text[:40]!r}")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"syntax error in {text!r}: {exc.msg}") from None
    except ValueError as exc:  # other source the parser refuses before tokenizing
        raise ExpressionError(f"not an expression: {text[:40]!r} ({exc})") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"nesting too deep for the parser in {text[:40]!r}...") from None
    _check(tree)

    def f(z):
        z = np.asarray(z, dtype=float)
        with np.errstate(all="ignore"):
            return np.broadcast_to(np.asarray(_eval(tree, z), dtype=float), z.shape).copy()

    f.expression = str(text)
    return f
