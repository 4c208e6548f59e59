"""The solves of :mod:`~templatedesign.solvers.banded` for a batch of matrices of one pattern
(the passive rows' Jacobians of a batch of designs).

:class:`BandFactors` holds one matrix per design (rows of its arrays) and checks, solves and
copies them for any subset of the designs. A solve of k designs is one call of the compiled band
solve (:func:`~.band_kernel.band_solver`) mapped over them (:class:`~.buffers.Mapped`), the same
function :class:`~.banded.CyclicBanded` calls for one design, so every solve and every refusal
(the same pivot certificate, :func:`~.banded.pivots_regular`) is the unbatched one's to the bit.

Measured against the per-design LAPACK calls it replaces (``dgbtrf``, ``dgbtrs``, the Woodbury
capacitance's ``dgetrf`` and ``dgetri``, about 44 us per factorisation and 20 us per solve of
the SDAB's 80 x 80 Jacobian in a batch of 64, mostly the calls' own cost): 7 us per design
for a check or a one-column solve, 13 us for the reduced space's 8 columns
(``benchmarks/batched.py`` prints the split).
"""

from __future__ import annotations

import numpy as np

from .band_kernel import band_solver
from .banded import CyclicBanded
from .buffers import Mapped

__all__ = ["BandFactors"]


class BandFactors:
    """The matrices of ``B`` designs with one cyclic banded pattern.

    Parameters
    ----------
    pattern : CyclicBanded
        The sparsity pattern (and its variable order).
    B : int
        Designs.
    """

    def __init__(self, pattern: CyclicBanded, B: int) -> None:
        self.p = pattern
        self.ok = np.zeros(B, bool)
        # the solves' operands (band rows, corners) of each design's matrix and of its transpose
        shapes = (pattern.rows_shape[0] * pattern.rows_shape[1], pattern.n**2, pattern.n**2)
        self.ops = [[np.zeros((B, size)) for size in shapes] for _ in range(2)]
        self.has_t = np.zeros(B, bool)  # the transpose's operands are made
        self.values = np.zeros((B, pattern.nnz))
        self._solvers: dict[int, Mapped] = {}

    def _solver(self, r: int) -> Mapped:
        s = self._solvers.get(r)
        if s is None:
            p = self.p
            s = self._solvers[r] = Mapped(band_solver(p.size, p.n, p.kl, p.ku, r))
        return s

    def factor(self, rows: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Take the matrices with nonzeros ``values`` [k x nnz] as designs ``rows`` and check them.

        Returns
        -------
        ndarray of bool
            [k]: False where :class:`~.banded.CyclicBanded` would raise
            :class:`~.banded.SingularBandError` (that design's matrix is then unusable).
        """
        return self.factor_solve(rows, values, np.zeros((rows.size, self.p.size)))[1]

    def factor_solve(
        self, rows: np.ndarray, values: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`factor` and :meth:`solve` of ``A x = b`` in one call: (x, ok)."""
        values = np.asarray(values, float)
        self.values[rows] = values
        for dst, src in zip(self.ops[0], self.p.operands(values, 0), strict=True):
            dst[rows] = src
        self.has_t[rows] = False
        good = np.isfinite(values).all(axis=1)
        x = np.full(b.shape, np.nan)
        if good.any():
            x[good], ok = self.solve(rows[good], b[good])
            good[good] = ok
        self.ok[rows] = good
        return x, good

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
            [k]: False where the solve's pivots certify a singular matrix (where
            :class:`~.banded._Factor` would raise).
        """
        p, t = self.p, 0 if trans == "N" else 1
        k = rows.size
        if not k:
            return np.zeros(b.shape), np.zeros(0, bool)
        if t and not self.has_t[rows].all():
            new = rows[~self.has_t[rows]]
            for dst, src in zip(self.ops[1], p.operands(self.values[new], 1), strict=True):
                dst[new] = src
            self.has_t[new] = True
        bk = b if p.identity else b[:, p.inv_perm]
        r = 1 if bk.ndim == 2 else bk.shape[2]
        R, tr, bl = (a[rows] for a in self.ops[t])
        xt, checks = self._solver(r)(R, bk.reshape(k, -1), tr, bl)
        xk = xt.reshape(bk.shape)
        return (xk if p.identity else xk[:, p.perm]), p.regular(checks)

    def copy(self, src: BandFactors, rows: np.ndarray, src_rows: np.ndarray | None = None) -> None:
        """Take the matrices of ``src``'s designs ``src_rows`` (default ``rows``) as those of
        designs ``rows``."""
        s = rows if src_rows is None else src_rows
        for t in range(2):
            for dst, a in zip(self.ops[t], src.ops[t], strict=True):
                dst[rows] = a[s]
        self.values[rows], self.ok[rows], self.has_t[rows] = src.values[s], src.ok[s], src.has_t[s]
