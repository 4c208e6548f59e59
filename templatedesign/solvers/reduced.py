"""The design NLP in reduced space: the passive rows solved for the perturbation per design.

``solver.backend = "reduced"`` (``--backend reduced``), and what ``"auto"`` runs where it serves
(:func:`~templatedesign.solvers.backends.reduced_serves`); a reduced solve that fails falls back
to IPOPT from the same start (:class:`ReducedBackend`). Where Newton's method finds no periodic
passive motion at the start design, the design is first moved to one where it does
(:meth:`ReducedSpace.passive_start`).

The full-space NLP (:mod:`templatedesign.design.problem`) has the design p, the perturbation Delta of
the passive coordinates at every knot and the peak slack s as variables, and the underactuation
rows ``g_u(p, Delta) = 0`` as equality constraints. For a given design these rows are a periodic
banded system in Delta (knot k couples its neighbours through the central differences): solving
it by Newton's method (with a backtracking line search on the residual) gives Delta(p), and the
optimiser sees the design and the slack only (8 variables for the SDAB instead of 88). By the
implicit function theorem, with ``A = dg_u/dDelta`` and ``B = dg_u/d(p, s)``,
``dDelta/d(p, s) = Z = -A^-1 B``; the reduced gradient and row Jacobians are the full ones times
``[I; Z]``, and the exact reduced Hessian of the Lagrangian is ``[I; Z]' H [I; Z]`` with H the
full-space Hessian of the Lagrangian whose underactuation multipliers solve the adjoint system
``A' lam = -(df/dDelta + sum mu dc/dDelta)``.

Everything is evaluated by the full NLP's compiled functions (gradient, row Jacobian, Hessian of
the Lagrangian) through zero-copy buffers; A is cyclic block-tridiagonal and solved by a
compiled band LU with partial pivoting, the corners added by the Woodbury formula
(:class:`~templatedesign.solvers.banded.CyclicBanded`), so the work of an iteration grows
linearly with the knots. The perturbation bounds ``|Delta| <= dy_max`` become rows of the reduced
problem. The reduced problem is solved by the dense interior-point method of
:mod:`templatedesign.solvers.ipm`; its outcomes keep their own status names
(:data:`~templatedesign.solvers.ipm.STATUSES`), and a start design at which the passive rows
cannot be solved ends with :data:`PASSIVE_SINGULAR` or :data:`PASSIVE_UNSOLVED`.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sps

from ..errors import ConfigError
from ..lumped.cache import compiled_external
from ..lumped.knotwise import _nz, _scatter, _triplet
from .banded import CyclicBanded, SingularBandError
from .buffers import Buffered as _Buffered
from .ipm import STATUSES as IPM_STATUSES
from .ipm import UNDEFINED_START, IPMOptions, interior_point
from .ipopt import IpoptBackend
from .run import PASSIVE_SINGULAR, PASSIVE_UNSOLVED, SolverRun, WarmStart

__all__ = [
    "OPTIONS",
    "PASSIVE_SINGULAR",
    "PASSIVE_UNSOLVED",
    "STATUSES",
    "ReducedBackend",
    "ReducedSpace",
    "solve_reduced",
]

#: Every status :func:`solve_reduced` returns.
STATUSES = tuple(s for s in IPM_STATUSES if s != UNDEFINED_START) + (
    PASSIVE_SINGULAR,
    PASSIVE_UNSOLVED,
)


def _block(sp: ca.Sparsity, rows: np.ndarray, cols: np.ndarray):
    """Nonzero positions of ``sp`` inside the block (rows x cols), and their block coordinates."""
    colind, row = (np.asarray(v) for v in sp.get_ccs())
    col = np.repeat(np.arange(sp.size2()), np.diff(colind))
    rpos = np.full(sp.size1(), -1)
    rpos[rows] = np.arange(rows.size)
    cpos = np.full(sp.size2(), -1)
    cpos[cols] = np.arange(cols.size)
    keep = (rpos[row] >= 0) & (cpos[col] >= 0)
    return np.flatnonzero(keep), rpos[row[keep]], cpos[col[keep]]


class _Triplets:
    """A sparse block gathered from a CasADi function's nonzeros, as SciPy CSR matrices (the
    block and its transpose) whose values are refreshed in place."""

    def __init__(self, sp, rows, cols, symmetric_upper: bool = False):
        k, r, c = _block(sp, rows, cols)
        if symmetric_upper:  # an upper triangle: add the mirrored off-diagonal entries
            off = r != c
            k, r, c = (
                np.concatenate([k, k[off]]),
                np.concatenate([r, c[off]]),
                np.concatenate([c, r[off]]),
            )
        shape = (rows.size, cols.size)
        self.M, self._g = self._pattern(k, r, c, shape)
        self.MT, self._gt = self._pattern(k, c, r, shape[::-1])

    @staticmethod
    def _pattern(k, r, c, shape):
        pos = np.arange(1, k.size + 1, dtype=float)
        M = sps.csr_matrix((pos, (r, c)), shape=shape)
        M.sort_indices()
        gather = k[M.data.astype(int) - 1]
        M.data = np.zeros(k.size)
        return M, gather

    def fill(self, nz: np.ndarray) -> None:
        """Take the block's values from a function's nonzeros."""
        self.M.data[:] = nz[self._g]
        self.MT.data[:] = nz[self._gt]

    def matmat(self, Z: np.ndarray) -> np.ndarray:
        """This block (with the values last filled) times the dense ``Z``."""
        return self.M @ Z

    def rmatvec(self, v: np.ndarray) -> np.ndarray:
        """This block's transpose times ``v``."""
        return self.MT @ v


class _Dense:
    """A dense block gathered from a CasADi function's nonzeros."""

    def __init__(self, sp, rows, cols):
        self.k, r, c = _block(sp, rows, cols)
        self.lin = r * cols.size + c
        self.shape = (rows.size, cols.size)

    def fill(self, nz: np.ndarray) -> np.ndarray:
        out = np.zeros(self.shape)
        out.flat[self.lin] = nz[self.k]
        return out


class ReducedSpace:
    """The reduced problem of a :class:`~templatedesign.design.problem.DesignNLP` at one theta.

    Implements :class:`templatedesign.solvers.ipm.DenseNLP` over the reduced variables (design and
    slacks, scaled as in the full NLP); its rows are the full NLP's rows other than the
    underactuation rows, followed by the perturbation at every knot (to carry its bounds).

    Parameters
    ----------
    nlp : DesignNLP
        A compiled design NLP whose perturbed coordinates are exactly the passive ones.
    newton_tol : float
        Largest scaled underactuation residual of a solved perturbation.
    newton_max_iter : int
        Newton iterations allowed per design.
    """

    def __init__(self, nlp, *, newton_tol: float = 1e-10, newton_max_iter: int = 60) -> None:
        self.nlp = nlp
        self.newton_tol, self.newton_max_iter = newton_tol, newton_max_iter
        self.step_tol = 1e-10  # Newton step [scaled perturbation] that ends the iteration
        self.ua, self.rest, self.i_dy, self.i_r = passive_layout(nlp)
        ua, n_dy, n_x = self.ua, nlp.n_dy, nlp.n_x
        d = nlp.derivatives
        self._grad = _Buffered(d["grad_f"])
        self._jac = _Buffered(d["jac_g"])
        self._fg = _Buffered(_values_function(nlp))  # f and g alone, at trial points
        self._hess = _Buffered(d["hess_lag"]) if "hess_lag" in d else None
        sj = d["jac_g"].sparsity_out(1)
        self._B = _Dense(sj, ua, self.i_r)
        self._Jr = _Dense(sj, self.rest, self.i_r)
        self._Jd = _Triplets(sj, self.rest, self.i_dy)
        if self._hess is not None:  # the symmetric Hessian from its upper triangle
            sh = d["hess_lag"].sparsity_out(0)
            all_x = np.arange(n_x)
            self._H = _Triplets(sh, all_x, all_x, symmetric_upper=True)
        self._Jua = _Dense(sj, ua, np.arange(n_x))  # the passive rows' full Jacobian
        #: IPOPT's relaxation of the inequality bounds (``bound_relax_factor``): the reduced
        #: problem's bounds are relaxed alike, so that both paths solve the same problem
        self.bound_relax = float(nlp.ipopt_options.get("ipopt.bound_relax_factor", 1e-8))
        self._Zf = np.zeros((n_x, self.i_r.size))
        self._Zf[self.i_r, np.arange(self.i_r.size)] = 1.0
        # the underactuation rows and their Jacobian in the perturbation, for Newton's method
        f_ua = _passive_function(nlp, ua)
        self._ua_sparsity = f_ua.sparsity_out(1)
        self._ua = _Buffered(f_ua)
        N, n = nlp.structure.knots, len(nlp.perturbed)
        rows, cols = (np.asarray(v) for v in self._ua_sparsity.get_triplet())
        # rows come knot-major (knot k, coordinate j at k n + j), columns coordinate-major
        self._km_to_cm = (np.arange(N * n) % n) * N + np.arange(N * n) // n
        self._ua_perm = np.argsort(self._km_to_cm)  # cm row order -> position in ua
        self._band = CyclicBanded(self._km_to_cm[rows], cols, N, n)
        self.n_r, self.n_c = self.i_r.size, self.rest.size + n_dy
        self.theta = np.zeros(nlp.n_theta)
        self.x = np.zeros(n_x)
        self.newton_iterations = 0
        self.lam_ua = np.zeros(n_dy)
        self._ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._fresh = False  # the derivatives are those of the current point
        #: why the last Newton solve failed: ``"singular"``, ``"unsolved"`` (or ``""``)
        self.failure = ""

    # ------------------------------------------------------------------ setup
    def start(self, x0: np.ndarray, theta: np.ndarray) -> None:
        """Set the solver parameters and the first guess of the perturbation."""
        self.theta = np.asarray(theta, float)
        self.x = np.asarray(x0, float).copy()
        self._ref = None
        self._fresh = False
        self.newton_iterations = 0
        self.failure = ""

    def bounds(self, lbx, ubx, lbg, ubg):
        """Bounds of the reduced variables and rows from the full NLP's bounds.

        Inequality bounds (lower below upper) are relaxed by :attr:`bound_relax` times
        max(1, |bound|), as IPOPT relaxes them (its ``bound_relax_factor``, default 1e-8):
        unrelaxed, an optimum on an active bound differs from IPOPT's by about 1e-8 relative
        (1.8e-8 in the SDAB's objective, 2.5e-8 in the BigBee's).
        """
        lbc = np.concatenate([np.asarray(lbg)[self.rest], np.asarray(lbx)[self.i_dy]])
        ubc = np.concatenate([np.asarray(ubg)[self.rest], np.asarray(ubx)[self.i_dy]])
        lo, hi = _relaxed(np.asarray(lbx)[self.i_r], np.asarray(ubx)[self.i_r], self.bound_relax)
        return (lo, hi, *_relaxed(lbc, ubc, self.bound_relax))

    def passive_start(self, x: np.ndarray, lbx, ubx, max_iter: int = 50) -> bool:
        """Move ``x`` (full space, in place) to a design at which the passive rows are solved.

        Where Newton's method finds no periodic passive motion at the start design (the SDAB
        with 40 knots: its residual stalls at 4.7 on a fold of the passive rows' solutions), the
        design moves too: Gauss-Newton steps of least norm in (design, perturbation) on the
        underactuation rows, ``-J' (J J')^-1 g_u`` with ``J = [dg_u/dp, dg_u/dDelta]``
        (full row rank where ``dg_u/dDelta`` alone is singular), the design kept strictly
        inside its bounds (a variable on a bound that the step would leave is held), with a
        backtracking line search on the residual's 2-norm.

        Parameters
        ----------
        x : ndarray
            Start (scaled, full space); changed in place.
        lbx, ubx : ndarray
            Variable bounds of the full NLP (scaled).
        max_iter : int
            Gauss-Newton iterations allowed.

        Returns
        -------
        bool
            The passive rows hold at ``x`` to :attr:`newton_tol`.
        """
        lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
        cols = np.concatenate([np.arange(self.nlp.n_p), self.i_dy])
        lo, hi = lbx[cols], ubx[cols]
        lo[self.nlp.n_p :], hi[self.nlp.n_p :] = -np.inf, np.inf  # Delta's bounds are rows
        movable = lo < hi
        res = self._ua(x, self.theta)[0].copy()
        for _ in range(max_iter):
            if np.abs(res).max() <= self.newton_tol:
                return True
            g, jnz = self._jac(x, self.theta)
            J = self._Jua.fill(jnz)[:, cols]
            xc = x[cols]
            free = movable.copy()
            step = np.zeros(cols.size)
            for _hold in range(3):  # hold the variables on a bound that the step would leave
                Jf = J[:, free]
                try:
                    step[:] = 0.0
                    step[free] = -Jf.T @ np.linalg.solve(Jf @ Jf.T, g[self.ua])
                except np.linalg.LinAlgError:
                    return False
                out = free & (((step < 0) & (xc <= lo)) | ((step > 0) & (xc >= hi)))
                if not out.any():
                    break
                free &= ~out
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.concatenate(
                    [((hi - xc) / step)[step > 0], ((lo - xc) / step)[step < 0], [np.inf]]
                )
            t = min(1.0, 0.99 * float(room.min()))
            merit = float(res @ res)
            while True:
                xt = x.copy()
                xt[cols] = xc + t * step
                rt = self._ua(xt, self.theta)[0]
                if float(rt @ rt) < merit:
                    break
                t /= 2
                if t < 1e-12:
                    return False
            x[:] = xt
            res = rt.copy()
        return bool(np.abs(res).max() <= self.newton_tol)

    # ------------------------------------------------------------------ DenseNLP
    def point(self, r: np.ndarray) -> bool:
        """Move to reduced point ``r``: solve the underactuation rows for the perturbation."""
        x = self.x.copy()
        x[self.i_r] = r
        if self._ref is not None:  # first-order prediction from the last point with derivatives
            r_ref, dy_ref, Z_ref = self._ref
            x[self.i_dy] = dy_ref + Z_ref @ (r - r_ref)
        if not self._newton(x):
            if self._ref is None:
                return False
            x[self.i_dy] = self._ref[1]  # retry from the last solved perturbation
            if not self._newton(x):
                return False
        f, g = self._fg(x, self.theta)
        if not np.abs(g[self.ua]).max() <= self.newton_tol:  # finish a step-converged Newton
            if not self._newton(x, step_tol=0.0):
                return False
            f, g = self._fg(x, self.theta)
        self.x = x
        self._f = float(f[0])
        self._g_rest = g[self.rest].copy()
        self._fresh = False
        return bool(np.isfinite(self._f))

    #: :func:`~.ipm.interior_point` asks :meth:`trial_values` at trial points and
    #: :meth:`derivatives` at the points it accepts
    lazy_derivatives = True

    def trial_values(self) -> tuple[float, np.ndarray]:
        """f and the rows at the current point (no derivatives)."""
        return self._f, np.concatenate([self._g_rest, self.x[self.i_dy]])

    def derivatives(self) -> bool:
        """Evaluate the reduced derivatives at the current point (once per point): Z, the
        gradient and the row Jacobian; the point then predicts the next one's perturbation.
        False where Z is not finite (the point is then unusable, as an undefined one)."""
        if self._fresh:
            return self._derivatives_ok
        x = self.x
        _g, jnz = self._jac(x, self.theta)
        _f, grad = self._grad(x, self.theta)
        self._gradx = grad.copy()
        self._Z = -self._lu.solve(self._B.fill(jnz)[self._ua_perm])
        self._Jd.fill(jnz)
        self._Jr_now = self._Jr.fill(jnz)
        self._ref = (x[self.i_r].copy(), x[self.i_dy].copy(), self._Z)
        self._fresh = True
        self._derivatives_ok = bool(np.all(np.isfinite(self._Z)))
        return self._derivatives_ok

    def values(self):
        """f, reduced gradient, rows and their reduced Jacobian at the current point."""
        self.derivatives()
        Z, gx = self._Z, self._gradx
        grad = gx[self.i_r] + Z.T @ gx[self.i_dy]
        c = np.concatenate([self._g_rest, self.x[self.i_dy]])
        jc = np.vstack([self._Jr_now + self._Jd.matmat(Z), Z])
        return self._f, grad, c, jc

    def multipliers(self, lam_c: np.ndarray) -> np.ndarray:
        """The full NLP's row multipliers at the current point for the reduced rows'
        multipliers ``lam_c``: the underactuation rows' (:attr:`lam_ua`) from the adjoint system
        ``A' lam = -(df/dDelta + sum mu dc/dDelta)``, the other rows' are ``lam_c``'s."""
        self.derivatives()
        n_rest = self.rest.size
        mu_rest, mu_box = lam_c[:n_rest], lam_c[n_rest:]
        rhs = self._gradx[self.i_dy] + self._Jd.rmatvec(mu_rest) + mu_box
        self.lam_ua = -self._lu.solve(rhs, trans="T")[self._km_to_cm]
        lam_g = np.zeros(self.rest.size + self.ua.size)
        lam_g[self.rest], lam_g[self.ua] = mu_rest, self.lam_ua
        return lam_g

    def hessian(self, lam_c: np.ndarray) -> np.ndarray:
        """Exact reduced Hessian of ``f + lam_c' c`` (second-order adjoint)."""
        lam_g = self.multipliers(lam_c)
        (tnz,) = self._hess(self.x, self.theta, 1.0, lam_g)
        Zf = self._Zf
        Zf[self.i_dy] = self._Z
        self._H.fill(tnz)
        HZ = self._H.matmat(Zf)
        return Zf.T @ HZ

    # ------------------------------------------------------------------ inner solve
    def _newton(self, x: np.ndarray, step_tol: float | None = None) -> bool:
        """Solve the underactuation rows for the perturbation in ``x`` (in place).

        Newton's method with a backtracking line search on the residual's 2-norm (a full step
        that does not lower it is halved, up to 30 times); converged when the largest residual
        is below ``newton_tol`` or a full step is below ``step_tol`` (default
        :attr:`step_tol`). On failure :attr:`failure` says why (a singular Jacobian or no
        convergence).
        """
        ok = self._newton_steps(x, self.step_tol if step_tol is None else step_tol)
        if not ok and not self.failure:
            self.failure = "unsolved"
        return ok

    def _newton_steps(self, x: np.ndarray, step_tol: float) -> bool:
        self.failure = ""
        merit_prev, step, t = np.inf, None, 1.0
        for _ in range(self.newton_max_iter):
            res, jnz = self._ua(x, self.theta)
            merit = float(res @ res)
            if not np.isfinite(merit):
                merit = np.inf
            if step is not None and merit >= merit_prev:  # backtrack along the last step
                if t < 1e-9:
                    return False
                t /= 2
                x[self.i_dy] += t * step  # from x_prev - 2t step to x_prev - t step
                continue
            try:  # the factorisation's check and the Newton step are one solve
                lu, step = self._band.factor_solve(jnz, res[self._ua_perm])
            except SingularBandError:
                self.failure = "singular"
                return False
            self.newton_iterations += 1
            if np.abs(res).max() <= self.newton_tol:
                self._lu = lu
                return True
            t = 1.0
            if not np.all(np.isfinite(step)):
                return False
            x[self.i_dy] -= step
            if np.abs(step).max() <= step_tol:
                # converged (quadratically: the residual left is of the order of the step
                # squared); the factorisation a step this small away serves the derivatives,
                # and point() checks the residual at the new x
                self._lu = lu
                return True
            merit_prev = merit
        return False


def passive_layout(nlp) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the reduced problem's pieces sit in a design NLP: the underactuation rows, the other
    rows, the perturbation's variables and the reduced variables (design and slacks).

    Raises
    ------
    ConfigError
        If the NLP's perturbed coordinates are not exactly the model's passive ones.
    """
    ua = np.asarray(nlp.underactuation_rows, int)
    passive = tuple(nlp.model.passive_indices)
    if tuple(nlp.perturbed) != passive or ua.size != nlp.n_dy or not ua.size:
        raise ConfigError(
            "the reduced-space solver needs a model with passive coordinates, perturbed "
            "alone (structure.perturb = 'passive')",
            where="solver.backend",
            fix='use solver.backend = "ipopt" for this problem',
        )
    n_p, n_dy, n_x = nlp.n_p, nlp.n_dy, nlp.n_x
    rest = np.setdiff1d(np.arange(len(nlp.g_names)), ua)
    i_dy = np.arange(n_p, n_p + n_dy)
    i_r = np.concatenate([np.arange(n_p), np.arange(n_p + n_dy, n_x)])
    return ua, rest, i_dy, i_r


def _relaxed(lo: np.ndarray, hi: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """Inequality bounds (``lo < hi``) moved apart by ``factor`` max(1, |bound|) (IPOPT's
    ``bound_relax_factor``); equalities and infinite bounds are kept."""
    lo, hi = np.array(lo, float), np.array(hi, float)
    ineq = lo < hi
    lo = np.where(ineq & np.isfinite(lo), lo - factor * np.maximum(1.0, np.abs(lo)), lo)
    hi = np.where(ineq & np.isfinite(hi), hi + factor * np.maximum(1.0, np.abs(hi)), hi)
    return lo, hi


def _values_function(nlp) -> ca.Function:
    """The objective and the rows (no derivatives) of a design NLP, mapped over its knots
    (:meth:`~templatedesign.lumped.knotwise.KnotSeparable.expressions`), compiled where
    possible."""
    x, p = ca.MX.sym("x", nlp.n_x), ca.MX.sym("p", nlp.n_theta)
    f, g, _extra = nlp.knotwise.expressions(x, p)
    fn = ca.Function("nlp_values", [x, p], [f, g], ["x", "p"], ["f", "g"])
    compiled = compiled_external(f"values-{nlp.model.name}", [fn])
    return fn if compiled is None else compiled[fn.name()]


def _passive_function(nlp, ua: np.ndarray) -> ca.Function:
    """The underactuation rows and their Jacobian in the perturbation, compiled where possible.

    Derived for one knot and mapped over the knots (:func:`_passive_knotwise`) where the rows
    sit at the same place in every knot, as in every design NLP; else from the whole cycle's
    expression graph (:func:`_passive_whole`). Both give the same sparsity
    and the same values to rounding (``tests/test_reduced.py``); the knot-wise function's C is
    about 20 kB instead of 500 kB, so it compiles at ``-O2`` in 0.2 s and evaluates in half
    the time (13.6 against 29.3 us for the SDAB's 80 knots).
    """
    f = _passive_knotwise(nlp, ua)
    if f is None:
        f = _passive_whole(nlp, ua)
    compiled = compiled_external(f"passive-{nlp.model.name}", [f])  # the name made file-safe
    return f if compiled is None else compiled[f.name()]


def _passive_whole(nlp, ua: np.ndarray) -> ca.Function:
    """The passive rows and their Jacobian from the whole cycle's expressions (SX)."""
    x, th = nlp.nlp_sx["x"], nlp.nlp_sx["p"]
    g = nlp.nlp_sx["g"][ua.tolist()]
    jac = ca.jacobian(g, x[nlp.n_p : nlp.n_p + nlp.n_dy])
    return ca.Function("passive_rows", [x, th], [g, jac])


def _passive_knotwise(nlp, ua: np.ndarray) -> ca.Function | None:
    """The passive rows and their Jacobian derived for one knot of ``nlp.knotwise`` and mapped
    over the knots (MX), the Jacobian scattered into the cycle's by a constant sparse matrix
    (as :mod:`templatedesign.lumped.knotwise` assembles the NLP's); None where the rows or the
    perturbation do not sit at the same place in every knot."""
    kw = getattr(nlp, "knotwise", None)
    if kw is None or kw.r == 0:
        return None
    N, r = kw.N, kw.r
    local = np.unique(ua % r)
    if ua.size != N * local.size or not np.array_equal(
        ua, (np.arange(N)[:, None] * r + local[None, :]).ravel()
    ):
        return None
    lo, hi = nlp.n_p, nlp.n_p + nlp.n_dy
    inside = (kw.I >= lo) & (kw.I < hi)
    pos = np.flatnonzero(inside[0])
    if not (inside == inside[0]).all():
        return None
    xk = ca.SX.sym("xk", kw.d)
    tk, th = ca.SX.sym("tk", kw.T.shape[1]), ca.SX.sym("theta", kw.n_theta)
    gu = kw.knot(xk, tk, th)[1][local.tolist()]
    jac = ca.jacobian(gu, xk[pos.tolist()])
    one = ca.Function("knot_passive_rows", [xk, tk, th], [gu, _nz(jac)])
    ri, cj = _triplet(jac.sparsity())
    rows = (np.arange(N)[:, None] * local.size + ri[None, :]).ravel()
    cols = (kw.I[:, pos][:, cj] - lo).ravel()
    sp, A = _scatter(rows, cols, (N * local.size, nlp.n_dy))
    x, p = ca.MX.sym("x", nlp.n_x), ca.MX.sym("p", nlp.n_theta)
    Xk, Tk, _xg = kw.gather(x, p)
    g_all, j_all = one.map(N)(Xk, Tk, p)
    return ca.Function(
        "passive_rows", [x, p], [ca.vec(g_all), ca.MX(sp, ca.mtimes(A, ca.vec(j_all)))]
    )


def solve_reduced(
    nlp,
    x0: np.ndarray,
    theta: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbg: np.ndarray,
    ubg: np.ndarray,
    *,
    options: IPMOptions | None = None,
    space: ReducedSpace | None = None,
    lam_g0: np.ndarray | None = None,
    lam_x0: np.ndarray | None = None,
) -> SolverRun:
    """Solve the design NLP in reduced space from a full-space start.

    Parameters
    ----------
    nlp : DesignNLP
        The compiled design NLP.
    x0, theta, lbx, ubx, lbg, ubg : ndarray
        Start, solver parameters and bounds of the full-space NLP.
    options : IPMOptions, optional
        Interior-point settings (default :data:`OPTIONS`).
    space : ReducedSpace, optional
        A reduced space of ``nlp`` to reuse.
    lam_g0, lam_x0 : ndarray, optional
        Multipliers of a neighbouring solution (full space): a warm start.

    Returns
    -------
    SolverRun
        ``x``, ``lam_g``, ``lam_x`` in the full space; ``status`` one of :data:`STATUSES`;
        ``details``: ``newton_iterations``, ``evaluations`` (designs at which the reduced
        functions were evaluated).
    """
    t0 = time.perf_counter()
    options = options or OPTIONS
    space = space or ReducedSpace(nlp)
    space.start(x0, theta)
    lo, hi, lbc, ubc = space.bounds(lbx, ubx, lbg, ubg)
    lam_c0 = lam_r0 = None
    if lam_g0 is not None:
        lam_c0 = np.concatenate([np.asarray(lam_g0)[space.rest], np.asarray(lam_x0)[space.i_dy]])
        lam_r0 = np.asarray(lam_x0)[space.i_r]
    r0 = np.asarray(x0, float)[space.i_r]
    res = interior_point(space, r0, lo, hi, lbc, ubc, options, lam_c0=lam_c0, lam_x0=lam_r0)
    moved = False
    if res.status == UNDEFINED_START and lam_g0 is None:
        # no periodic passive motion found at the start design: start at a design nearby
        # where the passive rows solve (ReducedSpace.passive_start)
        x1, failure = np.asarray(x0, float).copy(), space.failure
        space.start(x1, theta)
        if space.passive_start(x1, lbx, ubx):
            n_newton = space.newton_iterations
            space.start(x1, theta)
            space.newton_iterations = n_newton
            res = interior_point(space, x1[space.i_r], lo, hi, lbc, ubc, options)
            moved = True
        else:
            space.failure = failure or "unsolved"
    if res.success:
        space.multipliers(res.lam_c)  # the underactuation multipliers at the solution
    n_rest = space.rest.size
    lam_g = np.zeros(len(nlp.g_names))
    lam_g[space.rest], lam_g[space.ua] = res.lam_c[:n_rest], space.lam_ua
    lam_x = np.zeros(nlp.n_x)
    lam_x[space.i_r] = res.lam_x
    lam_x[space.i_dy] = res.lam_c[n_rest:]
    status = res.status
    if status == UNDEFINED_START:  # the passive rows could not be solved at the start design
        status = PASSIVE_SINGULAR if space.failure == "singular" else PASSIVE_UNSOLVED
    return SolverRun(
        x=space.x.copy(),
        lam_g=lam_g,
        lam_x=lam_x,
        objective=res.f,
        status=status,
        success=res.success,
        iterations=res.iterations,
        time_s=time.perf_counter() - t0,
        backend="reduced",
        details={
            "newton_iterations": space.newton_iterations,
            "evaluations": res.evaluations,
            "passive_start": moved,
        },
    )


#: The interior point's settings on the reduced path: tolerance 1e-9 (IPOPT's default 1e-8 on
#: the full NLP ends within 1e-10 of the optimum, the reduced interior point at 1e-8 within
#: 0.5-1e-8, at 1e-9 within 2e-9, in the same iterations on the presets and examples:
#: ``benchmarks/same_optima.py``), and Mehrotra's probing for the adaptive barrier (LOQO's rule
#: took 29.3 iterations on average over 128 Fig. 4C designs, probing 21.9, every optimum within
#: 2e-9 of the other: ``benchmarks/batched.py``).
OPTIONS = IPMOptions(tol=1e-9, mu_oracle="probing")


class ReducedBackend:
    """The reduced-space interior point; a start it does not solve is solved by IPOPT from the
    same start, and the run says so (``backend = "ipopt"``, ``fallback`` the reduced solve's
    status).

    Keeps one :class:`ReducedSpace` per NLP structure it has solved (built on first use).

    Parameters
    ----------
    warm_options : IPMOptions, optional
        Interior-point settings of a warm start (default: those of a cold start, the same pushes
        off the bounds; over a sequence of 20 neighbouring SDAB designs the IPOPT path's warm
        pushes, 1e-5, cost 75 % more iterations: ``python benchmarks/candidates.py``, key
        ``warm``).
    options : IPMOptions, optional
        Interior-point settings of a cold start (default :data:`OPTIONS`).
    """

    name = "reduced"

    def __init__(
        self, warm_options: IPMOptions | None = None, options: IPMOptions | None = None
    ) -> None:
        self.options = options or OPTIONS
        self.warm_options = warm_options or self.options
        self._spaces: dict[Any, ReducedSpace] = {}
        self._fallback = IpoptBackend()

    def space(self, nlp) -> ReducedSpace:
        """The reduced space of ``nlp`` (built once per structure)."""
        space = self._spaces.get(nlp.structure)
        if space is None or space.nlp is not nlp:
            space = self._spaces[nlp.structure] = ReducedSpace(nlp)
        return space

    def solve(self, problem, start: np.ndarray | WarmStart) -> SolverRun:
        """Solve ``problem`` (:class:`~.run.Prepared`) from ``start``."""
        nlp = problem.nlp
        space = self.space(nlp)
        bounds = (problem.lbx, problem.ubx, problem.lbg, problem.ubg)
        warm = isinstance(start, WarmStart) and start.fits(nlp.structure, nlp.n_x, len(nlp.g_names))
        x0 = start.x if isinstance(start, WarmStart) else start
        kw = {}
        if warm:
            kw = {"lam_g0": start.lam_g, "lam_x0": start.lam_x, "options": self.warm_options}
        kw.setdefault("options", self.options)
        run = solve_reduced(nlp, x0, problem.theta, *bounds, space=space, **kw)
        if not run.success and warm:  # a warm start that fails: the cold one from x0
            run = solve_reduced(nlp, x0, problem.theta, *bounds, space=space, options=self.options)
        if run.success:
            return run
        fallback = self._fallback.solve(problem, start)
        return replace(
            fallback,
            time_s=fallback.time_s + run.time_s,
            backend="ipopt",
            fallback=run.status,
            details={**fallback.details, **run.details},
        )
