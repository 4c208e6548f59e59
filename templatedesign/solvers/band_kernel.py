"""Compiled solves with cyclic banded matrices: band LU with partial pivoting and the corners'
Woodbury correction as one CasADi function, evaluated for one design or mapped over a batch.

A matrix of :class:`~templatedesign.solvers.banded.CyclicBanded`'s pattern is ``A_band + U V'``
(band of ``kl`` sub- and ``ku`` superdiagonals, corners on the first and last knots). One call of
:func:`band_solver`'s function solves ``A X = B`` for ``r`` right-hand sides:

- the band LU with partial pivoting (the first of the largest entries of a column is its pivot,
  as LAPACK's ``dgbtf2`` chooses it), written for one column as a step on a window of ``kl + 1``
  rows and looped over the columns by ``Function.mapaccum``, so the C of the function has one
  copy of the step whatever the number of knots; the right-hand sides and the corners' columns
  ``U`` are eliminated along;
- back substitution, a second loop (in reverse order);
- the Woodbury correction: the capacitance ``I + V' A_band^-1 U`` (2n x 2n) factorised with
  partial pivoting, and ``X = Y - A_band^-1 U cap^-1 V' Y``.

It returns, besides X, the smallest pivot magnitude of the band LU and of the capacitance's LU
and the 1-norms of the band and of the capacitance, from which the caller certifies a singular matrix
(:func:`~templatedesign.solvers.banded.pivots_regular`) as from LAPACK's factors. The matrix is
factorised again in every call: the factorisation costs as much as a solve and is never stored,
which is what makes a batch of solves one call (``benchmarks/batched.py``).

The function's inputs are the band rows ``R`` (column i of a w x (M + kl) matrix, w = kl + ku + 1,
holds row i's entries in columns i - kl ... i + ku; the last kl columns are zero), the right-hand
sides (r x M, column i the i-th row of B), and the corners ``tr`` (rows of the first knot, columns
of the last) and ``bl`` (rows of the last knot, columns of the first), n x n each; a transpose
solve is a solve with the transposed matrix's band rows and corners.
"""

from __future__ import annotations

import functools

import casadi as ca

from ..lumped.cache import compiled_external

__all__ = ["band_solver"]


def _eliminate(rows: list, rhs: list):
    """One column of Gaussian elimination with partial pivoting on SX rows (1 x w) and their
    right-hand sides (1 x r): the pivot row (the first of largest |entry 0|), the other rows
    with column 0 eliminated (in their order, the pivot's place taken by the first row), and
    the pivot."""
    best = ca.fabs(rows[0][0, 0])
    take = []
    for row in rows[1:]:
        t = ca.fabs(row[0, 0]) > best
        best = ca.if_else(t, ca.fabs(row[0, 0]), best)
        take.append(t)
    chosen = [None] * len(rows)  # row i is the pivot row: it beat the earlier ones, no later one it
    later = ca.SX(0)
    for i in range(len(rows) - 1, 0, -1):
        chosen[i] = ca.logic_and(take[i - 1], ca.logic_not(later))
        later = ca.logic_or(later, take[i - 1])
    prow, prhs = rows[0], rhs[0]
    for i in range(1, len(rows)):
        prow = ca.if_else(chosen[i], rows[i], prow)
        prhs = ca.if_else(chosen[i], rhs[i], prhs)
    piv = prow[0, 0]
    out_rows, out_rhs = [], []
    for i in range(1, len(rows)):
        row = ca.if_else(chosen[i], rows[0], rows[i])
        r_ = ca.if_else(chosen[i], rhs[0], rhs[i])
        lam = row[0, 0] / piv
        out_rows.append(row[0, 1:] - lam * prow[0, 1:])
        out_rhs.append(r_ - lam * prhs)
    return prow, prhs, out_rows, out_rhs, piv


def _dense_solve(A: ca.SX, B: ca.SX):
    """X = A^-1 B for a small dense SX matrix by LU with partial pivoting; also the smallest
    pivot magnitude."""
    m = A.shape[0]
    rows = [A[i, :] for i in range(m)]
    rhs = [B[i, :] for i in range(m)]
    U, C, pivmin = [], [], None
    for _ in range(m):
        prow, prhs, rows, rhs, piv = _eliminate(rows, rhs)
        U.append(prow)
        C.append(prhs)
        pivmin = ca.fabs(piv) if pivmin is None else ca.fmin(pivmin, ca.fabs(piv))
    X = [None] * m
    for j in range(m - 1, -1, -1):  # U[j] holds columns j ... m - 1
        acc = C[j]
        for t in range(1, m - j):
            acc = acc - U[j][0, t] * X[j + t]
        X[j] = acc / U[j][0, 0]
    return ca.vertcat(*X), pivmin


@functools.lru_cache(maxsize=64)
def band_solver(M: int, n: int, kl: int, ku: int, r: int) -> ca.Function:
    """The compiled solve (see the module docstring) for M unknowns (N knots of n coordinates),
    bandwidths kl, ku and r right-hand sides: ``(R, Bt, tr, bl) -> (Xt, checks)`` with R
    [w x (M + kl)], Bt and Xt [r x M], tr and bl [n x n], checks [4] = (smallest band pivot,
    smallest capacitance pivot, capacitance 1-norm, band 1-norm).

    Compiled to C where a compiler is available (once per sizes, cached on disk), else
    CasADi's virtual machine evaluates it.
    """
    w = kl + ku + 1
    q = r + 2 * n  # right-hand sides and the corners' columns U
    # the elimination step: window rows j ... j + kl - 1 (columns j ... j + w - 1) and row
    # j + kl coming in; out: U's row j and the window for column j + 1
    S, Sr = ca.SX.sym("S", w, kl), ca.SX.sym("Sr", q, kl)
    a, ar = ca.SX.sym("a", w), ca.SX.sym("ar", q)
    rows = [S[:, i].T for i in range(kl)] + [a.T]
    rhs = [Sr[:, i].T for i in range(kl)] + [ar.T]
    prow, prhs, rest, rest_rhs, piv = _eliminate(rows, rhs)
    S_next = ca.horzcat(*[ca.vertcat(row.T, 0) for row in rest]) if kl else ca.SX(w, 0)
    Sr_next = ca.horzcat(*[row.T for row in rest_rhs]) if kl else ca.SX(q, 0)
    step = ca.Function(
        "band_lu_step", [S, Sr, a, ar], [S_next, Sr_next, prow.T, prhs.T, ca.fabs(piv)]
    )
    # back substitution: x_j = (c_j - sum_t u_{j, j+t} x_{j+t}) / u_jj, state x_{j+1 ...}
    Xn, u, c = ca.SX.sym("Xn", q, w - 1), ca.SX.sym("u", w), ca.SX.sym("c", q)
    xj = (c - ca.mtimes(Xn, u[1:])) / u[0]
    back = ca.Function("band_back_step", [Xn, u, c], [ca.horzcat(xj, Xn[:, : w - 2]), xj])

    R, Bt = ca.MX.sym("R", w, M + kl), ca.MX.sym("Bt", r, M)
    tr, bl = ca.MX.sym("tr", n, n), ca.MX.sym("bl", n, n)
    # the corners' columns U (first and last knot) as right-hand sides
    Ut = ca.DM.zeros(2 * n, M)
    for i in range(n):
        Ut[i, i] = 1.0
        Ut[n + i, M - n + i] = 1.0
    rhs_all = ca.horzcat(ca.vertcat(Bt, ca.MX(Ut)), ca.MX(q, kl))
    # the first window: rows 0 ... kl - 1, row i's columns shifted to start at column 0
    S0 = ca.horzcat(*[ca.vertcat(R[kl - i :, i], ca.MX(kl - i, 1)) for i in range(kl)])
    S0r = rhs_all[:, :kl]
    fwd = step.mapaccum("band_lu", M, 2)
    _S, _Sr, U_rows, C_rows, pivs = fwd(S0, S0r, R[:, kl:], rhs_all[:, kl:])
    rev = list(range(M - 1, -1, -1))
    bwd = back.mapaccum("band_back", M, 1)
    _x, Yt_rev = bwd(ca.MX(q, w - 1), U_rows[:, rev], C_rows[:, rev])
    Yt = Yt_rev[:, rev]  # [q x M]: A_band^-1 [B, U], transposed
    y, Yu = Yt[:r, :], Yt[r:, :]
    # Woodbury: V' Z = [tr Z_last; bl Z_first] for Z = A_band^-1 U and for y
    first, last = list(range(n)), list(range(M - n, M))

    def vt(Zt):
        return ca.vertcat(ca.mtimes(tr, Zt[:, last].T), ca.mtimes(bl, Zt[:, first].T))

    capacitance = ca.MX.eye(2 * n) + vt(Yu)
    Cs, Vs = ca.SX.sym("C", 2 * n, 2 * n), ca.SX.sym("V", 2 * n, r)
    Zs, cap_min = _dense_solve(Cs, Vs)
    cap_norm = ca.mmax(ca.sum1(ca.fabs(Cs)))
    cap_solve = ca.Function("band_capacitance", [Cs, Vs], [Zs, cap_min, cap_norm])
    z, c_min, c_norm = cap_solve(capacitance, vt(y))
    Xt = y - ca.mtimes(z.T, Yu)
    # the band's 1-norm: column c holds R[t, c + kl - t] of rows c + kl - t, t = 0 ... w - 1
    absR = ca.fabs(R)
    col_sums = 0
    for t in range(w):
        s0 = kl - t  # rows c + s0 for columns c = 0 ... M - 1 (none above the first row)
        col_sums = col_sums + (
            absR[t, s0 : s0 + M] if s0 >= 0 else ca.horzcat(ca.MX(1, -s0), absR[t, : M + s0])
        )
    checks = ca.vertcat(ca.mmin(pivs), c_min, c_norm, ca.mmax(col_sums))
    name = f"band_solve_{M}_{n}_{kl}_{ku}_{r}"
    f = ca.Function(name, [R, Bt, tr, bl], [Xt, checks], ["R", "Bt", "tr", "bl"], ["Xt", "checks"])
    compiled = compiled_external(f"band-{M}-{n}-{kl}-{ku}-{r}", [f])
    return f if compiled is None else compiled[name]
