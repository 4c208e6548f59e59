"""The factorisations of :mod:`~templatedesign.solvers.banded` for a batch of matrices of one
pattern (the passive rows' Jacobians of a batch of designs).

:class:`BandFactors` holds one factorisation per design (rows of its arrays) and factorises,
solves and copies them for any subset of the designs. The band LU, the band solves and the
Woodbury capacitance of each matrix are LAPACK's (``dgbtrf``, ``dgbtrs``, ``dgetrf``,
``dgetri``), called with the same arguments as
:class:`~templatedesign.solvers.banded.CyclicBanded` calls them, and the refusal of a singular
matrix is the same pivot test (:func:`~.banded.pivots_regular`), so every factorisation, every
refusal and every solve is the unbatched one's; what is vectorised over the batch is the
assembly of the band storage, the pivot tests and the corner (Woodbury) corrections.

Measured against a dense batched LU of the N x N matrices (``numpy.linalg.solve`` on the stack):
for the SDAB's 80 x 80 Jacobian the dense solve costs 65-120 us per design on this machine, the
band LAPACK calls 9-25 us per design (``benchmarks/batched.py`` prints the split).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from .banded import CyclicBanded, pivots_regular

__all__ = ["BandFactors"]


class BandFactors:
    """Factorisations of the matrices of ``B`` designs with one cyclic banded pattern.

    Parameters
    ----------
    pattern : CyclicBanded
        The sparsity pattern (and its variable order).
    B : int
        Designs.
    """

    def __init__(self, pattern: CyclicBanded, B: int) -> None:
        p = self.p = pattern
        n2 = 2 * p.n
        self.lub = np.zeros((B, *p._ab_shape))
        self.piv = np.zeros((B, p.size), np.int32)
        self.tr = np.zeros((B, p.n, p.n))
        self.bl = np.zeros((B, p.n, p.n))
        # A_band^-1 U (and A_band'^-1 U) and the inverse capacitances, stored transposed: each
        # design's matrix is then a Fortran-ordered view, as LAPACK gives it to the unbatched
        # factorisation, so that the products below are computed exactly as there
        self.Yt = np.zeros((2, B, n2, p.size))
        self.cap_inv_t = np.zeros((2, B, n2, n2))
        self.has = np.zeros((2, B), bool)  # the correction of each transpose is known
        self.ok = np.zeros(B, bool)

    def factor(self, rows: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Factorise the matrices with nonzeros ``values`` [k x nnz] into designs ``rows``.

        Returns
        -------
        ndarray of bool
            [k]: False where :class:`~.banded.CyclicBanded` would raise
            :class:`~.banded.SingularBandError` (that design's factorisation is then unusable).
        """
        p, k = self.p, rows.size
        ab = np.zeros((k, *p._ab_shape))
        ab.reshape(k, -1)[:, p._band_pos] = values[:, p._band_k]
        finite = np.isfinite(ab).all(axis=(1, 2))
        anorm = np.abs(ab).sum(axis=1).max(axis=1)
        good = finite & (anorm != 0.0)
        for j in np.flatnonzero(good):
            i = rows[j]
            self.lub[i], self.piv[i], info = lapack.dgbtrf(ab[j], p.kl, p.ku)
            good[j] = info == 0
        g = rows[good]
        good[good] = pivots_regular(self.lub[g, p.kl + p.ku], p.kl, anorm[good])
        for i in rows[good]:
            self.Yt[0, i] = lapack.dgbtrs(self.lub[i], p.kl, p.ku, p._U, self.piv[i], trans=0)[0].T
        n = p.n
        tr = np.zeros((k, n * n))
        tr[:, p._tr_pos] = values[:, p._tr_k]
        bl = np.zeros((k, n * n))
        bl[:, p._bl_pos] = values[:, p._bl_k]
        self.tr[rows], self.bl[rows] = tr.reshape(k, n, n), bl.reshape(k, n, n)
        self.has[:, rows] = False
        g = rows[good]
        good[good] = self._correction(0, g)
        self.ok[rows] = good
        return good

    def _vt(self, rows, y, t):
        """V' y (W' y for the transpose) per design: the corners on the first and last knots
        (``y`` [k x size] or [k x size x r])."""
        n = self.p.n
        tr, bl = self.tr[rows], self.bl[rows]
        vec = y.ndim == 2
        a, b = (y[:, -n:, None], y[:, :n, None]) if vec else (y[:, -n:], y[:, :n])
        if t == 0:
            out = np.concatenate([tr @ a, bl @ b], axis=1)
        else:
            out = np.concatenate([bl.transpose(0, 2, 1) @ a, tr.transpose(0, 2, 1) @ b], axis=1)
        return out[:, :, 0] if vec else out

    def _correction(self, t: int, rows: np.ndarray) -> np.ndarray:
        """The inverse capacitance (I + V' Y)^-1 of designs ``rows``; False where singular."""
        n2 = 2 * self.p.n
        cap = np.eye(n2) + self._vt(rows, self.Yt[t, rows].transpose(0, 2, 1), t)
        anorm = np.abs(cap).sum(axis=1).max(axis=1)
        lus = [lapack.dgetrf(c) for c in cap]
        diag = np.array([np.diagonal(lu) for lu, _, _ in lus]).reshape(rows.size, n2)
        good = np.array([info == 0 for _, _, info in lus], bool)
        good &= pivots_regular(diag, n2 - 1, anorm)
        for j in np.flatnonzero(good):
            lu, piv, _ = lus[j]
            self.cap_inv_t[t, rows[j]] = lapack.dgetri(lu, piv)[0].T
        self.has[t, rows[good]] = True
        return good

    def solve(
        self, rows: np.ndarray, b: np.ndarray, trans: str = "N"
    ) -> tuple[np.ndarray, np.ndarray]:
        """Solve ``A x = b`` (``trans="T"``: ``A' x = b``) for designs ``rows``; ``b`` [k x size]
        or [k x size x r] in the caller's variable order.

        Returns
        -------
        x : ndarray
            Like ``b``.
        ok : ndarray of bool
            [k]: False where the transpose's capacitance matrix is singular (its first solve).
        """
        p, t = self.p, 0 if trans == "N" else 1
        vec = b.ndim == 2
        bk = b if p.identity else b[:, p.inv_perm]
        ok = np.ones(rows.size, bool)
        new = ~self.has[t, rows]
        if vec:
            y = np.empty_like(bk)
        else:  # each design's solution as LAPACK returns it (Fortran order)
            yt = np.empty((bk.shape[0], bk.shape[2], bk.shape[1]))
            y = yt.transpose(0, 2, 1)
        for j, i in enumerate(rows):
            if new[j]:
                Yi = lapack.dgbtrs(self.lub[i], p.kl, p.ku, p._U, self.piv[i], trans=t)[0]
                self.Yt[t, i] = Yi.T
            y[j] = lapack.dgbtrs(self.lub[i], p.kl, p.ku, bk[j], self.piv[i], trans=t)[0]
        if new.any():
            ok[new] = self._correction(t, rows[new])
        Y = self.Yt[t, rows].transpose(0, 2, 1)
        ci = self.cap_inv_t[t, rows].transpose(0, 2, 1)
        v = self._vt(rows, y, t)
        if vec:
            xk = y - (Y @ (ci @ v[:, :, None]))[:, :, 0]
        else:
            xk = y - Y @ (ci @ v)
        x = xk if p.identity else xk[:, p.perm]
        return x, ok

    def copy(self, src: BandFactors, rows: np.ndarray, src_rows: np.ndarray | None = None) -> None:
        """Take the factorisations of ``src``'s designs ``src_rows`` (default ``rows``) as those of
        designs ``rows``."""
        s = rows if src_rows is None else src_rows
        for name in ("lub", "piv", "tr", "bl", "ok"):
            getattr(self, name)[rows] = getattr(src, name)[s]
        self.Yt[:, rows], self.cap_inv_t[:, rows], self.has[:, rows] = (
            src.Yt[:, s],
            src.cap_inv_t[:, s],
            src.has[:, s],
        )
