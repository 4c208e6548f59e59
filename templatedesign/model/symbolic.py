"""Translation of SymPy expressions into CasADi SX graphs.

The model is written in SymPy (readable physics, exact algebra for the lumped-parameter
factorisation); everything numerical runs on CasADi graphs (automatic differentiation, exact
Hessians, code generation). :func:`to_casadi` walks a SymPy expression tree and rebuilds it from
CasADi operations, sharing common sub-expressions. An applied SymPy function whose class has a
``_casadi_`` class method (called with the translated arguments) translates through it: a model
may keep a function of its parameters opaque to SymPy (one design factor of the lumped
factorisation) and still give CasADi its exact graph (the wing planform's strip sums,
:mod:`templatedesign.models.robobee.planform`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import casadi as ca
import sympy as sp

__all__ = ["to_casadi", "to_casadi_matrix"]

_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.atan: ca.atan,
    sp.sinh: ca.sinh,
    sp.cosh: ca.cosh,
    sp.tanh: ca.tanh,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
}


def to_casadi(expr: sp.Expr, symbols: Mapping[sp.Symbol, Any], _memo: dict | None = None) -> Any:
    """Convert one SymPy expression into a CasADi expression.

    Parameters
    ----------
    expr : sympy.Expr
        Expression built from the symbols in ``symbols``, numbers and elementary functions.
    symbols : mapping
        SymPy symbol -> CasADi ``SX``/``MX`` scalar that replaces it.

    Returns
    -------
    casadi.SX or float
        The equivalent CasADi expression (a float when ``expr`` is a number).
    """
    memo: dict = {} if _memo is None else _memo
    return _convert(sp.sympify(expr), symbols, memo)


def to_casadi_matrix(
    exprs: Iterable[Iterable[sp.Expr]] | sp.Matrix, symbols: Mapping[sp.Symbol, Any]
) -> ca.SX:
    """Convert a 2-D array of SymPy expressions into one dense CasADi ``SX`` matrix."""
    rows = [list(r) for r in (exprs.tolist() if isinstance(exprs, sp.MatrixBase) else exprs)]
    memo: dict = {}
    n_rows = len(rows)
    n_cols = len(rows[0]) if rows else 0
    out = ca.SX.zeros(n_rows, n_cols)
    for i, row in enumerate(rows):
        for j, e in enumerate(row):
            out[i, j] = _convert(sp.sympify(e), symbols, memo)
    return out


def _convert(e: sp.Basic, symbols: Mapping[sp.Symbol, Any], memo: dict) -> Any:
    if e in memo:
        return memo[e]
    if e.is_Symbol:
        if e not in symbols:
            raise KeyError(f"symbol {e} has no CasADi counterpart")
        out = symbols[e]
    elif e.is_Number or e is sp.pi or e is sp.E:
        out = float(e)
    elif e.is_Add:
        out = 0
        for a in e.args:
            out = out + _convert(a, symbols, memo)
    elif e.is_Mul:
        out = 1
        for a in e.args:
            out = out * _convert(a, symbols, memo)
    elif e.is_Pow:
        base, expo = e.args
        b = _convert(base, symbols, memo)
        if expo.is_Integer:
            n = int(expo)
            out = _int_power(b, n)
        elif expo == sp.Rational(1, 2):
            out = ca.sqrt(b)
        elif expo == sp.Rational(-1, 2):
            out = 1 / ca.sqrt(b)
        else:
            out = b ** _convert(expo, symbols, memo)
    elif e.func in _UNARY:
        out = _UNARY[e.func](_convert(e.args[0], symbols, memo))
    elif isinstance(e, sp.atan2):
        out = ca.atan2(_convert(e.args[0], symbols, memo), _convert(e.args[1], symbols, memo))
    elif isinstance(e, (sp.Max, sp.Min)):
        f = ca.fmax if isinstance(e, sp.Max) else ca.fmin
        vals = [_convert(a, symbols, memo) for a in e.args]
        out = vals[0]
        for v in vals[1:]:
            out = f(out, v)
    elif callable(getattr(e.func, "_casadi_", None)):
        out = e.func._casadi_(*[_convert(a, symbols, memo) for a in e.args])
    else:
        raise TypeError(f"cannot translate {e.func.__name__} in {e} to CasADi")
    memo[e] = out
    return out


def _int_power(b: Any, n: int) -> Any:
    if n == 0:
        return 1.0
    if n < 0:
        return 1 / _int_power(b, -n)
    if n == 1:
        return b
    if n == 2:
        return b * b
    return b**n
