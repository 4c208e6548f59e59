"""Linear solves with periodic (cyclic) block-banded matrices in O(N).

The underactuation rows of knot k depend on the perturbation at knots k-1, k and k+1 (central
differences that wrap around the cycle), so their Jacobian with respect to the perturbation is
block tridiagonal with two corner blocks. Ordered knot-major it is a band matrix plus the
corners, ``A = A_band + U V'``: :class:`CyclicBanded` solves with it by a band LU with partial
pivoting and the Sherman-Morrison-Woodbury formula for the corners, one compiled function
(:mod:`~templatedesign.solvers.band_kernel`) per solve, so a factorisation and a solve cost O(N)
instead of a dense LU's O(N^3), and a batch of designs' solves is one mapped call
(:mod:`~templatedesign.solvers.banded_batch`) that gives each design exactly this module's
numbers.

A singular matrix is refused with :class:`SingularBandError` (a zero pivot of the band LU, or a
pivot of the band's or of the Woodbury capacitance matrix's LU so small that the reciprocal
condition number is certainly below :data:`RCOND_MIN`: :func:`pivots_regular`), never answered
with a solution made of round-off.
"""

from __future__ import annotations

import math

import numpy as np

from .band_kernel import band_solver
from .buffers import Buffered

__all__ = ["CyclicBanded", "RCOND_MIN", "SingularBandError", "pivots_regular"]

#: Smallest reciprocal condition number (1-norm) of a factorisation that is used, as certified
#: by its pivots (:func:`pivots_regular`).
RCOND_MIN = 1e-14


class SingularBandError(np.linalg.LinAlgError):
    """The cyclic banded matrix is singular (to working precision)."""


def pivots_regular(u_diag: np.ndarray, kl: int, anorm) -> np.ndarray:
    """Whether an LU with partial pivoting (diagonal of U ``u_diag`` [..., n], at most ``kl``
    multipliers per column) has a reciprocal condition number that can reach :data:`RCOND_MIN`.

    With partial pivoting the multipliers are at most 1 in magnitude, so ``||L||_1 <= kl + 1``
    and ``||A^-1||_1 >= ||U^-1||_1 / ||L||_1 >= 1 / ((kl + 1) min |u_ii|)``: the reciprocal
    condition number ``1 / (||A||_1 ||A^-1||_1)`` is at most ``(kl + 1) min |u_ii| / ||A||_1``.
    Where this bound is below :data:`RCOND_MIN` the matrix is certainly that ill-conditioned
    (a zero or round-off pivot); the bound costs one pass over the pivots where LAPACK's
    estimate (``dgbcon``) costs two solves. A matrix that passes may still be ill-conditioned
    (pivots of moderate size that cancel): Newton's line search and the interior point's
    checks of finite steps see its consequences.

    Parameters
    ----------
    u_diag : ndarray
        Diagonals of U (a leading batch axis allowed).
    kl : int
        Subdiagonals of L (the band's lower bandwidth; ``n - 1`` for a dense n x n matrix).
    anorm : float or ndarray
        1-norms of the matrices (one per leading index).

    Returns
    -------
    bool or ndarray of bool
        True where the bound reaches :data:`RCOND_MIN` (and everything is finite).
    """
    umin = np.abs(u_diag).min(axis=-1)
    return (kl + 1) * umin >= RCOND_MIN * np.asarray(anorm)


class CyclicBanded:
    """Solves with matrices of a fixed periodic block-tridiagonal sparsity pattern.

    Parameters
    ----------
    rows, cols : ndarray of int
        Row and column of each nonzero, in the variable order of the caller (coordinate-major:
        index ``j * N + k`` for coordinate j at knot k).
    n_knots : int
        Knots N.
    n_coords : int
        Coordinates per knot.

    Raises
    ------
    ValueError
        If a nonzero couples knots that are not neighbours on the cycle.
    """

    def __init__(self, rows: np.ndarray, cols: np.ndarray, n_knots: int, n_coords: int) -> None:
        N, n = n_knots, n_coords
        self.N, self.n, self.size = N, n, N * n
        # knot-major position of each coordinate-major index
        idx = np.arange(N * n)
        self.perm = (idx % N) * n + idx // N  # perm[coordinate-major] = knot-major
        self.inv_perm = np.argsort(self.perm)
        self.identity = n == 1
        r, c = self.perm[np.asarray(rows)], self.perm[np.asarray(cols)]
        kr, kc = r // n, c // n
        gap = (kc - kr) % N
        if np.any((gap > 1) & (gap < N - 1)):
            raise ValueError("the matrix couples knots that are not neighbours on the cycle")
        corner = np.abs(kc - kr) > 1
        self.kl = self.ku = 2 * n - 1
        self.nnz = r.size
        M, kl, w = self.size, self.kl, 2 * self.kl + 1
        #: shape of the band rows a solve reads: row i's entries in columns i - kl ... i + ku
        self.rows_shape = (M + kl, w)
        band = np.flatnonzero(~corner)
        self._band_k = band
        # where each nonzero goes, for A (0) and for its transpose (1): band rows, corners
        self._pos = []
        for rr, cc in ((r, c), (c, r)):
            rb, cb = rr[band], cc[band]
            t_k = np.flatnonzero(corner & (rr // n == 0))  # first knot's rows, last knot's columns
            b_k = np.flatnonzero(corner & (rr // n == N - 1))
            t_pos = (rr[t_k] % n) * n + cc[t_k] % n
            b_pos = (rr[b_k] % n) * n + cc[b_k] % n
            # Fortran order for CasADi: entry (i, j) of a corner at j * n + i
            self._pos.append(
                (rb * w + (cb - rb + kl), t_k, (t_pos % n) * n + t_pos // n, b_k,
                 (b_pos % n) * n + b_pos // n)
            )  # fmt: skip
        self._solvers: dict[int, Buffered] = {}
        self._lead = float(self.kl + 1)  # the bound's factors (pivots_regular) of the band
        self._lead_c = float(2 * n)  # and of the n x n capacitance matrix

    def operands(self, values: np.ndarray, trans: int = 0):
        """The band rows [k x (M + kl) * w] and the corners [k x n * n] (each Fortran-ordered
        n x n) of matrices with nonzeros ``values`` [k x nnz] (of their transposes: ``trans``)."""
        values = np.atleast_2d(values)
        k, n = values.shape[0], self.n
        pos, t_k, t_at, b_k, b_at = self._pos[trans]
        R = np.zeros((k, self.rows_shape[0] * self.rows_shape[1]))
        R[:, pos] = values[:, self._band_k]
        tr = np.zeros((k, n * n))
        bl = np.zeros((k, n * n))
        tr[:, t_at] = values[:, t_k]
        bl[:, b_at] = values[:, b_k]
        return R, tr, bl

    def _operands_one(self, values: np.ndarray, trans: int):
        """:meth:`operands` of one matrix (1-D operands; the same numbers)."""
        pos, t_k, t_at, b_k, b_at = self._pos[trans]
        R = np.zeros(self.rows_shape[0] * self.rows_shape[1])
        R[pos] = values[self._band_k]
        tr = np.zeros(self.n * self.n)
        bl = np.zeros(self.n * self.n)
        tr[t_at] = values[t_k]
        bl[b_at] = values[b_k]
        return R, tr, bl

    def regular(self, checks: np.ndarray) -> np.ndarray:
        """Whether solves' ``checks`` [k x 4] (of :func:`~.band_kernel.band_solver`) certify
        regular matrices of finite values (:func:`pivots_regular`)."""
        anorm = checks[:, 3]
        ok = np.isfinite(checks).all(axis=1) & (anorm != 0.0)
        ok &= pivots_regular(checks[:, 0:1], self.kl, anorm)
        return ok & pivots_regular(checks[:, 1:2], 2 * self.n - 1, checks[:, 2])

    def _regular_one(self, checks: np.ndarray) -> bool:
        """:meth:`regular` of one solve's ``checks`` [4], in scalar arithmetic (the same
        floating-point operations, so the same answer; a tenth of the array calls' cost)."""
        u, u_c, norm_c, anorm = (float(v) for v in checks)
        if not (math.isfinite(u) and math.isfinite(u_c) and math.isfinite(norm_c)):
            return False
        if not math.isfinite(anorm) or anorm == 0.0:
            return False
        return self._lead * abs(u) >= RCOND_MIN * anorm and (
            self._lead_c * abs(u_c) >= RCOND_MIN * norm_c
        )

    def solver(self, r: int):
        """The compiled solve for ``r`` right-hand sides (one design)."""
        s = self._solvers.get(r)
        if s is None:
            s = self._solvers[r] = Buffered(band_solver(self.size, self.n, self.kl, self.ku, r))
        return s

    def factor(self, values: np.ndarray) -> _Factor:
        """The matrix with these nonzero values, checked regular.

        Parameters
        ----------
        values : ndarray
            The nonzeros, in the order of ``rows`` and ``cols``.

        Returns
        -------
        _Factor
            With ``solve(b, trans="N")``.

        Raises
        ------
        SingularBandError
            If the matrix is singular to working precision (the band part has a zero pivot or
            pivots that put its reciprocal condition number below :data:`RCOND_MIN`, or so has
            the capacitance matrix of the corners: :func:`pivots_regular`).
        """
        return self.factor_solve(values, np.zeros(self.size))[0]

    def factor_solve(self, values: np.ndarray, b: np.ndarray) -> tuple[_Factor, np.ndarray]:
        """:meth:`factor` and the solve of ``A x = b`` in one call: (the factor, x).

        Raises
        ------
        SingularBandError
            As :meth:`factor`.
        """
        values = np.asarray(values, float)
        if not np.all(np.isfinite(values)):
            raise SingularBandError("the cyclic banded matrix has non-finite entries")
        fac = _Factor(self, values)
        return fac, fac.solve(b)  # the solve checks: raises where singular


class _Factor:
    """A matrix of a :class:`CyclicBanded` pattern, solved by the compiled band LU and the
    Woodbury correction in every solve (their cost is a solve's)."""

    def __init__(self, pattern: CyclicBanded, values: np.ndarray) -> None:
        self.p, self.values = pattern, values
        self._ops = [None, None]

    def solve(self, b: np.ndarray, trans: str = "N") -> np.ndarray:
        """Solve ``A x = b`` (``trans="T"``: ``A' x = b``); b in the caller's variable order.

        Raises
        ------
        SingularBandError
            If the solve's pivots certify a singular matrix.
        """
        t = 0 if trans == "N" else 1
        p = self.p
        if self._ops[t] is None:
            self._ops[t] = p._operands_one(self.values, t)
        R, tr, bl = self._ops[t]
        bk = b if p.identity else b[p.inv_perm]
        vec = bk.ndim == 1
        r = 1 if vec else bk.shape[1]
        xt, checks = p.solver(r)(R, bk.reshape(-1), tr, bl)
        if not p._regular_one(checks):
            raise SingularBandError(
                f"the cyclic banded matrix ({p.size} x {p.size}) is singular to working "
                f"precision: a pivot of its band LU or of the capacitance matrix of its corners "
                f"is below {RCOND_MIN:g} of its norm"
            )
        xk = xt.copy() if vec else xt.reshape(bk.shape).copy()
        return xk if p.identity else xk[p.perm]
