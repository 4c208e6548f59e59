"""Linear solves with periodic (cyclic) block-banded matrices in O(N).

The underactuation rows of knot k depend on the perturbation at knots k-1, k and k+1 (central
differences that wrap around the cycle), so their Jacobian with respect to the perturbation is
block tridiagonal with two corner blocks. Ordered knot-major it is a band matrix plus the
corners, ``A = A_band + U V'``, and :class:`CyclicBanded` factorises the band with LAPACK's
banded LU (``dgbtrf``) and adds the corners by the Sherman-Morrison-Woodbury formula, so a
factorisation and a solve cost O(N) instead of a dense LU's O(N^3).

A singular matrix is refused with :class:`SingularBandError` (a zero pivot of the band LU, or a
pivot of the band's or of the Woodbury capacitance matrix's LU so small that the reciprocal
condition number is certainly below :data:`RCOND_MIN`: :func:`pivots_regular`), never answered
with a solution made of round-off.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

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
    """Factorisations of matrices with a fixed periodic block-tridiagonal sparsity pattern.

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
        band = ~corner
        self._band_k = np.flatnonzero(band)
        # LAPACK band storage for dgbtrf: ab[kl + ku + i - j, j] = A[i, j]
        self._band_pos = (self.kl + self.ku + r[band] - c[band]) * self.size + c[band]
        self._ab_shape = (2 * self.kl + self.ku + 1, self.size)
        # corners: top-right (first knot's rows, last knot's columns), bottom-left
        tr = corner & (kr == 0)
        bl = corner & (kr == N - 1)
        self._tr_k, self._tr_pos = np.flatnonzero(tr), (r[tr] % n) * n + c[tr] % n
        self._bl_k, self._bl_pos = np.flatnonzero(bl), (r[bl] % n) * n + c[bl] % n
        # U: selects the first and last knots' rows (2n columns)
        self._U = np.zeros((self.size, 2 * n))
        self._U[:n, :n] = np.eye(n)
        self._U[-n:, n:] = np.eye(n)

    def factor(self, values: np.ndarray) -> _Factor:
        """Factorise the matrix with these nonzero values.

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
        ab = np.zeros(self._ab_shape)
        ab.flat[self._band_pos] = values[self._band_k]
        if not np.all(np.isfinite(ab)):
            raise SingularBandError("the cyclic banded matrix has non-finite entries")
        anorm = float(np.abs(ab).sum(axis=0).max())
        lub, piv, info = lapack.dgbtrf(ab, self.kl, self.ku)
        if info != 0 or anorm == 0.0:
            raise SingularBandError(
                f"the cyclic banded matrix ({self.size} x {self.size}) is singular: zero pivot "
                f"in column {info} of its band LU"
            )
        if not pivots_regular(lub[self.kl + self.ku], self.kl, anorm):
            raise SingularBandError(
                f"the cyclic banded matrix ({self.size} x {self.size}) is singular to working "
                f"precision: a pivot of its band LU is below {RCOND_MIN:g} of its norm"
            )
        n = self.n
        tr = np.zeros(n * n)
        tr[self._tr_pos] = values[self._tr_k]
        bl = np.zeros(n * n)
        bl[self._bl_pos] = values[self._bl_k]
        fac = _Factor(self, lub, piv, tr.reshape(n, n), bl.reshape(n, n))
        fac.check()
        return fac


class _Factor:
    """One factorisation: band LU plus the Woodbury correction for the corners."""

    def __init__(self, pattern: CyclicBanded, lub, piv, tr, bl) -> None:
        self.p, self.lub, self.piv, self.tr, self.bl = pattern, lub, piv, tr, bl
        self._corr: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _vt(self, y: np.ndarray, trans: int) -> np.ndarray:
        """V' y (W' y for the transpose): the corners applied to the first and last knots."""
        n = self.p.n
        if trans == 0:  # corners: A[first, last] = tr, A[last, first] = bl
            return np.concatenate([self.tr @ y[-n:], self.bl @ y[:n]])
        return np.concatenate([self.bl.T @ y[-n:], self.tr.T @ y[:n]])

    def _correction(self, trans: int, Y: np.ndarray):
        """Store Y = A_band^-1 U and the inverse capacitance (I + V' Y)^-1 (Woodbury)."""
        cap = np.eye(2 * self.p.n) + self._vt(Y, trans)
        lu, piv, info = lapack.dgetrf(cap)
        anorm = float(np.abs(cap).sum(axis=0).max())
        if info != 0 or not pivots_regular(np.diagonal(lu), cap.shape[0] - 1, anorm):
            # det A = det A_band det(cap): A is singular
            raise SingularBandError(
                f"the cyclic banded matrix ({self.p.size} x {self.p.size}) is singular to "
                f"working precision: its corners make it so (a pivot of the capacitance "
                f"matrix's LU is below {RCOND_MIN:g} of its norm)"
            )
        self._corr[trans] = (Y, lapack.dgetri(lu, piv)[0])

    def check(self) -> None:
        """Raise :class:`SingularBandError` if the corners make the matrix singular."""
        if 0 not in self._corr:
            p = self.p
            Y = lapack.dgbtrs(self.lub, p.kl, p.ku, p._U, self.piv, trans=0)[0]
            self._correction(0, Y)

    def solve(self, b: np.ndarray, trans: str = "N") -> np.ndarray:
        """Solve ``A x = b`` (``trans="T"``: ``A' x = b``); b in the caller's variable order."""
        t = 0 if trans == "N" else 1
        p = self.p
        bk = b if p.identity else b[p.inv_perm]
        if t not in self._corr:  # the first solve also gives A_band^-1 U
            cols = bk.reshape(bk.shape[0], -1)
            sol = lapack.dgbtrs(self.lub, p.kl, p.ku, np.hstack([cols, p._U]), self.piv, trans=t)[0]
            k = cols.shape[1]
            self._correction(t, sol[:, k:])
            y = sol[:, :k].reshape(bk.shape)
        else:
            y = lapack.dgbtrs(self.lub, p.kl, p.ku, bk, self.piv, trans=t)[0]
        Y, cap_inv = self._corr[t]
        xk = y - Y @ (cap_inv @ self._vt(y, t))
        return xk if p.identity else xk[p.perm]
