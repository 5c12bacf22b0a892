"""Trajectories from expressions ``x(t)``, ``y(t)``, ``psi(t)`` given as text.

The text is parsed with Python's ``ast`` module (never ``eval``) and only these nodes are
turned into sympy: numbers, the variable ``t``, the constants ``pi`` and ``E``, the operators
``+ - * / **`` (``^`` is accepted for power), and calls of the functions in ``FUNCTIONS``.
Anything else (attribute access, other names, keywords, strings, comparisons) is refused with
a message naming the expression and the offending part. Derivatives are symbolic
(``mecanum.model.reference.from_sympy``).
"""

from __future__ import annotations

import ast
import math

import numpy as np
import sympy as sp

from ..model.reference import Trajectory, from_sympy
from .errors import ExpressionError

__all__ = ["FUNCTIONS", "T_SYMBOL", "parse_expression", "from_expressions"]

T_SYMBOL = sp.Symbol("t", real=True)
FUNCTIONS = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "asin": sp.asin, "acos": sp.acos,
    "atan": sp.atan, "atan2": sp.atan2, "sinh": sp.sinh, "cosh": sp.cosh, "tanh": sp.tanh,
    "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt,
}
_CONSTANTS = {"pi": sp.pi, "E": sp.E}
_MAX_EXPONENT = 1000
_BINOPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b, ast.BitXor: lambda a, b: a ** b}


def _build(node: ast.AST, label: str, text: str):
    if isinstance(node, ast.Expression):
        return _build(node.body, label, text)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"{label} = {text!r}: {node.value!r} is not a number")
        if not math.isfinite(node.value):
            raise ExpressionError(f"{label} = {text!r}: {node.value!r} is not finite")
        return sp.nsimplify(node.value) if isinstance(node.value, int) else sp.Float(node.value)
    if isinstance(node, ast.Name):
        if node.id == "t":
            return T_SYMBOL
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        if node.id in FUNCTIONS:
            raise ExpressionError(f"{label} = {text!r}: function {node.id} is used without arguments")
        raise ExpressionError(f"{label} = {text!r}: unknown symbol {node.id!r} "
                              "(the variable is t; constants pi, E)")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left, right = _build(node.left, label, text), _build(node.right, label, text)
        # sympy evaluates integer powers exactly: 2**1000**10 would never finish
        if isinstance(node.op, (ast.Pow, ast.BitXor)) and right.is_number and \
                abs(complex(right)) > _MAX_EXPONENT:
            raise ExpressionError(f"{label} = {text!r}: exponent {ast.unparse(node.right)!r} "
                                  f"is larger than {_MAX_EXPONENT}")
        if isinstance(node.op, (ast.Pow, ast.BitXor)) and left.is_number and right.is_number \
                and left != 0 and abs(complex(right)) * math.log10(abs(complex(left))) > 300:
            raise ExpressionError(f"{label} = {text!r}: {ast.unparse(node)!r} is larger than 1e300")
        return _BINOPS[type(node.op)](left, right)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        v = _build(node.operand, label, text)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            raise ExpressionError(f"{label} = {text!r}: unknown function {what!r} "
                                  f"(known: {', '.join(sorted(FUNCTIONS))})")
        if node.keywords:
            raise ExpressionError(f"{label} = {text!r}: keyword arguments are not allowed")
        args = [_build(a, label, text) for a in node.args]
        try:
            return FUNCTIONS[node.func.id](*args)
        except TypeError:
            raise ExpressionError(f"{label} = {text!r}: wrong number of arguments to "
                                  f"{node.func.id}") from None
    raise ExpressionError(f"{label} = {text!r}: {ast.unparse(node)!r} is not allowed "
                          "(only numbers, t, pi, E, + - * / ** and the known functions)")


def parse_expression(text: str, label: str = "expression"):
    """The sympy expression of ``text`` (a function of ``T_SYMBOL``)."""
    if not isinstance(text, str) or not text.strip():
        raise ExpressionError(f"{label} is empty")
    try:
        tree = ast.parse(text.strip().replace("^", "**"), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"{label} = {text!r}: syntax error at column {exc.offset}") from None
    return _build(tree, label, text)


def from_expressions(x: str, y: str, psi: str, duration_s: float, samples: int = 401) -> Trajectory:
    """The trajectory of the three expressions over ``[0, duration_s]``; refuses one that is
    not finite (with its derivatives to the third) at ``samples`` times across that span."""
    exprs = [parse_expression(e, lab) for e, lab in ((x, "x(t)"), (y, "y(t)"), (psi, "psi(t)"))]
    try:
        T = float(duration_s)
    except (TypeError, ValueError):
        raise ExpressionError(f"duration_s = {duration_s!r} is not a number") from None
    if not math.isfinite(T) or T <= 0:
        raise ExpressionError(f"duration_s = {duration_s!r} must be finite and > 0")
    tr = from_sympy(*exprs, T_SYMBOL, duration_s=T, name=f"x(t)={x}, y(t)={y}, psi(t)={psi}")
    ts = np.linspace(0.0, T, samples)
    with np.errstate(all="ignore"):
        s = tr(ts)
    for k, arr in enumerate(s):
        bad = ~np.all(np.isfinite(arr), axis=0)
        if np.any(bad):
            j = int(np.argmax(bad))
            lab = ("x(t)", "y(t)", "psi(t)")[j]
            i = int(np.argmax(~np.isfinite(arr[:, j])))
            which = "value" if k == 0 else f"derivative {k}"
            raise ExpressionError(f"{lab}: {which} is not finite at t = {ts[i]:g} s")
    return tr
