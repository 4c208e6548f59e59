"""Linear solves with periodic (cyclic) block-banded matrices in O(N).

The underactuation rows of knot k depend on the perturbation at knots k-1, k and k+1 (central
differences that wrap around the cycle), so their Jacobian with respect to the perturbation is
block tridiagonal with two corner blocks. Ordered knot-major it is a band matrix plus the
corners, ``A = A_band + U V'``, and :class:`CyclicBanded` factorises the band with LAPACK's
banded LU (``dgbtrf``) and adds the corners by the Sherman-Morrison-Woodbury formula, so a
factorisation and a solve cost O(N) instead of a dense LU's O(N^3).

A singular matrix is refused with :class:`SingularBandError` (a zero pivot of the band LU, or a
reciprocal condition number of the band or of the Woodbury capacitance matrix below
:data:`RCOND_MIN`), never answered with a solution made of round-off.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

__all__ = ["CyclicBanded", "RCOND_MIN", "SingularBandError"]

#: Smallest reciprocal condition number (1-norm estimate) of a factorisation that is used.
RCOND_MIN = 1e-14


class SingularBandError(np.linalg.LinAlgError):
    """The cyclic banded matrix is singular (to working precision)."""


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
            If the matrix is singular to working precision (the band part has a zero pivot or a
            reciprocal condition number below :data:`RCOND_MIN`, or so has the capacitance
            matrix of the corners).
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
        rcond, _ = lapack.dgbcon(self.kl, self.ku, lub, piv, anorm)
        if not rcond >= RCOND_MIN:
            raise SingularBandError(
                f"the cyclic banded matrix ({self.size} x {self.size}) is singular to working "
                f"precision: reciprocal condition number of its band {rcond:.3g} < {RCOND_MIN:g}"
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
        rcond = lapack.dgecon(lu, float(np.abs(cap).sum(axis=0).max()))[0] if info == 0 else 0.0
        if not rcond >= RCOND_MIN:  # det A = det A_band det(cap): A is singular
            raise SingularBandError(
                f"the cyclic banded matrix ({self.p.size} x {self.p.size}) is singular to "
                f"working precision: its corners make it so (reciprocal condition number of "
                f"the capacitance matrix {rcond:.3g} < {RCOND_MIN:g})"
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
