"""The reduced space of :mod:`~templatedesign.solvers.reduced` for a batch of designs at once.

A batch is a set of designs of one compiled design NLP (one structure) with their own solver
parameters theta, bounds and starts (a sweep's cases). :class:`ReducedSpaceBatch` is
:class:`~templatedesign.solvers.reduced.ReducedSpace` with a leading batch axis: it implements
:class:`~templatedesign.solvers.ipm.BatchNLP`, so :func:`~.ipm_batch.interior_point_batch`
solves the batch's reduced problems together.

What is batched, and how (``benchmarks/batched.py`` measures each part):

- the compiled functions (the underactuation rows with their Jacobian in the perturbation, the
  row Jacobian, the gradient, the Hessian of the Lagrangian) are evaluated for all the designs
  that move in one call of CasADi's ``Function.map`` (zero-copy buffers, one map per batch size:
  above 8 designs a multiple of 8 and the rest, two calls, so that few maps are made);
  the mapped functions give each design exactly the numbers of the unmapped ones;
- Newton's method on the passive rows runs for all the designs at once, each with its own line
  search, convergence and failure (masks); its linear solves are the cyclic band solves of
  :mod:`~.banded_batch` (one mapped call of the compiled band solve for all the designs, the
  factorisation's check and the Newton step in one);
- the reduced gradient, row Jacobian and Hessian are stacked products, the sparse blocks as one
  block-diagonal sparse matrix of the batch (each design's products summed in the order of the
  unbatched ones).

Every decision is the unbatched space's, per design, so a design's reduced functions are those
of :class:`~.reduced.ReducedSpace` at the same points, and :func:`solve_reduced_batch` gives per
design what :func:`~.reduced.solve_reduced` gives (to round-off); a design the batch does not
solve is solved again on its own by :class:`~.reduced.ReducedBackend` (the unbatched reduced
solve, then IPOPT).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import scipy.sparse as sps

from .banded import CyclicBanded
from .banded_batch import BandFactors
from .buffers import Mapped as _Mapped
from .ipm import UNDEFINED_START, IPMOptions
from .ipm_batch import interior_point_batch
from .ipopt import IpoptBackend
from .reduced import (
    OPTIONS,
    ReducedBackend,
    _Dense,
    _passive_function,
    _relaxed,
    _Triplets,
    _values_function,
    passive_layout,
)
from .run import PASSIVE_SINGULAR, PASSIVE_UNSOLVED, Prepared, SolverRun

__all__ = ["ReducedSpaceBatch", "solve_reduced_batch", "batch_key"]


class _BlockSparse:
    """A sparse block (:class:`~.reduced._Triplets`) of k designs as one block-diagonal matrix."""

    def __init__(self, block: _Triplets) -> None:
        self.t = block
        self._mats: dict[int, tuple[Any, Any]] = {}

    @staticmethod
    def _kron(M, k):
        nnz = M.data.size
        indptr = np.concatenate([M.indptr[:-1] + j * nnz for j in range(k)] + [[k * nnz]])
        indices = np.tile(M.indices, k) + np.repeat(np.arange(k) * M.shape[1], nnz)
        shape = (k * M.shape[0], k * M.shape[1])
        out = sps.csr_matrix((np.zeros(k * nnz), indices, indptr), shape=shape)
        out.has_sorted_indices = True
        return out

    def _get(self, nz: np.ndarray):
        k = nz.shape[0]
        mats = self._mats.get(k)
        if mats is None:
            mats = self._mats[k] = (self._kron(self.t.M, k), self._kron(self.t.MT, k))
        M, MT = mats
        M.data[:] = nz[:, self.t._g].ravel()
        MT.data[:] = nz[:, self.t._gt].ravel()
        return M, MT

    def matmat(self, nz: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """Each design's block (values from its nonzeros ``nz`` [k x nnz]) times ``Z[i]``."""
        M, _ = self._get(nz)
        k, r = Z.shape[0], Z.shape[2]
        return (M @ Z.reshape(-1, r)).reshape(k, -1, r)

    def rmatvec(self, nz: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Each design's block transposed times ``v[i]``."""
        _, MT = self._get(nz)
        return (MT @ v.ravel()).reshape(v.shape[0], -1)


def _dense(block: _Dense, nz: np.ndarray) -> np.ndarray:
    out = np.zeros((nz.shape[0], *block.shape))
    out.reshape(nz.shape[0], -1)[:, block.lin] = nz[:, block.k]
    return out


def _bmv(M, v):
    return np.matmul(M, v[:, :, None])[:, :, 0]


def _bmtv(M, v):
    return np.matmul(v[:, None, :], M)[:, 0, :]


def batch_key(lo, hi, lbc, ubc) -> bytes:
    """What the designs of one batch share: the free variables and the pattern of finite and
    equal bounds of the reduced problem."""
    parts = (lo < hi, np.isfinite(lo), np.isfinite(hi), np.isfinite(lbc), np.isfinite(ubc))
    return b"|".join(np.packbits(p).tobytes() for p in (*parts, np.isfinite(lbc) & (lbc == ubc)))


class ReducedSpaceBatch:
    """The reduced problems of a batch of designs of one :class:`~..design.problem.DesignNLP`.

    Implements :class:`templatedesign.solvers.ipm.BatchNLP` over the reduced variables of each
    design (as :class:`~.reduced.ReducedSpace` does for one); :meth:`start` sets the batch.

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
        self.step_tol = 1e-10
        #: IPOPT's relaxation of the inequality bounds, as ``ReducedSpace.bound_relax``
        self.bound_relax = float(nlp.ipopt_options.get("ipopt.bound_relax_factor", 1e-8))
        self.ua, self.rest, self.i_dy, self.i_r = passive_layout(nlp)
        ua, n_dy, n_x = self.ua, nlp.n_dy, nlp.n_x
        d = nlp.derivatives
        self._grad = _Mapped(d["grad_f"])
        self._jac = _Mapped(d["jac_g"])
        self._fg = _Mapped(_values_function(nlp))  # f and g alone, at trial points
        self._hess = _Mapped(d["hess_lag"]) if "hess_lag" in d else None
        sj = d["jac_g"].sparsity_out(1)
        self._B = _Dense(sj, ua, self.i_r)
        self._Jr = _Dense(sj, self.rest, self.i_r)
        self._Jd = _BlockSparse(_Triplets(sj, self.rest, self.i_dy))
        if self._hess is not None:
            all_x = np.arange(n_x)
            sh = d["hess_lag"].sparsity_out(0)
            self._H = _BlockSparse(_Triplets(sh, all_x, all_x, symmetric_upper=True))
        f_ua = _passive_function(nlp, ua)
        self._ua = _Mapped(f_ua)
        N, n = nlp.structure.knots, len(nlp.perturbed)
        rows, cols = (np.asarray(v) for v in f_ua.sparsity_out(1).get_triplet())
        self._km_to_cm = (np.arange(N * n) % n) * N + np.arange(N * n) // n
        self._ua_perm = np.argsort(self._km_to_cm)
        self._band = CyclicBanded(self._km_to_cm[rows], cols, N, n)
        self.n_r, self.n_c = self.i_r.size, self.rest.size + n_dy
        self.start(np.zeros((0, n_x)), np.zeros((0, nlp.n_theta)))

    # ------------------------------------------------------------------ setup
    def start(self, x0: np.ndarray, theta: np.ndarray) -> None:
        """Set the batch: the solver parameters [B x n_theta] and first guesses [B x n_x]."""
        self.theta = np.array(theta, float, ndmin=2)
        self.x = np.array(x0, float, ndmin=2)
        B, n_dy, n_r = self.x.shape[0], self.i_dy.size, self.n_r
        self.B = B
        self.has_ref = np.zeros(B, bool)
        self.r_ref = np.zeros((B, n_r))
        self.dy_ref = np.zeros((B, n_dy))
        self.Z = np.zeros((B, n_dy, n_r))
        self.gradx = np.zeros((B, self.x.shape[1]))
        self.jnz = np.zeros((B, self.nlp.derivatives["jac_g"].nnz_out(1)))
        self.newton_iterations = np.zeros(B, int)
        self.failure = np.array([""] * B, dtype=object)
        self.lam_ua = np.zeros((B, n_dy))
        self.broken = np.zeros(B, bool)  # a transpose solve the unbatched space would raise on
        self.fresh = np.zeros(B, bool)  # the derivatives are those of the current point
        self.derivatives_ok = np.zeros(B, bool)
        self.lu = BandFactors(self._band, B)
        self._work = BandFactors(self._band, B)
        self._f = np.zeros(B)
        self._g = np.zeros((B, n_r))
        self._c = np.zeros((B, self.n_c))
        self._jc = np.zeros((B, self.n_c, n_r))

    def bounds(self, lbx, ubx, lbg, ubg):
        """Bounds of the reduced variables and rows [B x ...] from the full NLP's [B x ...],
        the inequality bounds relaxed as IPOPT relaxes them (as ``ReducedSpace.bounds``)."""
        lbx, ubx, lbg, ubg = (np.array(a, float, ndmin=2) for a in (lbx, ubx, lbg, ubg))
        lbc = np.concatenate([lbg[:, self.rest], lbx[:, self.i_dy]], axis=1)
        ubc = np.concatenate([ubg[:, self.rest], ubx[:, self.i_dy]], axis=1)
        lo, hi = _relaxed(lbx[:, self.i_r], ubx[:, self.i_r], self.bound_relax)
        return (lo, hi, *_relaxed(lbc, ubc, self.bound_relax))

    # ------------------------------------------------------------------ BatchNLP
    def point(self, r: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Move the active designs to reduced points ``r`` [B x n_r] (Newton on the passive
        rows, as ``ReducedSpace.point``); False where a design's passive rows are not solved."""
        out = np.zeros(self.B, bool)
        a = np.flatnonzero(active)
        if not a.size:
            return out
        dy = self.i_dy
        X = self.x[a].copy()
        X[:, self.i_r] = r[a]
        hr = self.has_ref[a]
        if hr.any():  # first-order prediction from the last point with derivatives
            j = a[hr]
            X[np.ix_(np.flatnonzero(hr), dy)] = self.dy_ref[j] + _bmv(
                self.Z[j], r[j] - self.r_ref[j]
            )
        ok = self._newton(a, X)
        retry = ~ok & hr
        if retry.any():  # from the last solved perturbation
            q = np.flatnonzero(retry)
            Xq = X[q]
            Xq[:, dy] = self.dy_ref[a[q]]
            ok[q] = self._newton(a[q], Xq)
            X[q] = Xq
        q = np.flatnonzero(ok)
        if not q.size:
            return out
        S, Xs = a[q], X[q]
        f, g = self._fg(Xs, self.theta[S])
        need = ~(np.abs(g[:, self.ua]).max(axis=1) <= self.newton_tol)
        if need.any():  # finish a step-converged Newton
            w = np.flatnonzero(need)
            Xw = Xs[w]
            okw = self._newton(S[w], Xw, step_tol=0.0)
            Xs[w] = Xw
            if okw.any():
                f[w[okw]], g[w[okw]] = self._fg(Xw[okw], self.theta[S[w[okw]]])
            keep = np.ones(S.size, bool)
            keep[w[~okw]] = False
            S, Xs, f, g = S[keep], Xs[keep], f[keep], g[keep]
        if not S.size:
            return out
        self.x[S] = Xs
        f = f[:, 0]
        self._f[S] = f
        self._c[S] = np.concatenate([g[:, self.rest], Xs[:, dy]], axis=1)
        self.fresh[S] = False
        out[S] = np.isfinite(f)
        return out

    #: :func:`~.ipm_batch.interior_point_batch` asks :meth:`trial_values` at trial points and
    #: :meth:`derivatives` at the points it accepts (as ``ReducedSpace``)
    lazy_derivatives = True

    def trial_values(self) -> tuple[np.ndarray, np.ndarray]:
        """f [B] and the rows [B x m] at each design's current point (no derivatives)."""
        return self._f, self._c

    def derivatives(self, active: np.ndarray) -> np.ndarray:
        """Evaluate the reduced derivatives of the active designs at their current points
        (``ReducedSpace.derivatives``, once per point); [B] bool, False where Z is not finite."""
        out = np.zeros(self.B, bool)
        a = np.flatnonzero(active)
        new = a[~self.fresh[a]]
        if new.size:
            Xs, th = self.x[new], self.theta[new]
            _g, jnz = self._jac(Xs, th)
            _f, grad = self._grad(Xs, th)
            Bm = _dense(self._B, jnz)[:, self._ua_perm]
            Z, _ = self.lu.solve(new, Bm)
            Z = -Z
            dy = self.i_dy
            self.gradx[new], self.jnz[new], self.Z[new] = grad, jnz, Z
            self.r_ref[new], self.dy_ref[new], self.has_ref[new] = Xs[:, self.i_r], Xs[:, dy], True
            # the reduced values (``ReducedSpace.values``)
            self._g[new] = grad[:, self.i_r] + _bmtv(Z, grad[:, dy])
            jr = _dense(self._Jr, jnz) + self._Jd.matmat(jnz, Z)
            self._jc[new] = np.concatenate([jr, Z], axis=1)
            self.derivatives_ok[new] = np.isfinite(Z).all(axis=(1, 2))
            self.fresh[new] = True
        out[a] = self.derivatives_ok[a]
        return out

    def values(self):
        """f [B], reduced gradient [B x n_r], rows [B x m] and their reduced Jacobian
        [B x m x n_r] at each design's current point (the derivatives where
        :meth:`derivatives` evaluated them)."""
        return self._f, self._g, self._c, self._jc

    def hessian(self, lam_c: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Exact reduced Hessians of ``f + lam_c' c`` [B x n_r x n_r] of the active designs: the
        full Hessian of the Lagrangian projected on ``[I; Z]`` (as ``ReducedSpace.hessian``
        did; the one method to change for another Hessian)."""
        out = np.zeros((self.B, self.n_r, self.n_r))
        a = np.flatnonzero(active)
        if not a.size:
            return out
        self.derivatives(active)
        lam_g, ok = self._multipliers(lam_c, a)
        (tnz,) = self._hess(self.x[a], self.theta[a], 1.0, lam_g)
        Zf = np.zeros((a.size, self.x.shape[1], self.n_r))
        Zf[:, self.i_r, np.arange(self.n_r)] = 1.0
        Zf[:, self.i_dy] = self.Z[a]
        HZ = self._H.matmat(tnz, Zf)
        out[a] = np.matmul(Zf.transpose(0, 2, 1), HZ)
        out[a[~ok]] = np.nan
        return out

    def multipliers(self, lam_c: np.ndarray, active: np.ndarray) -> None:
        """Set :attr:`lam_ua` of the active designs (``ReducedSpace.multipliers``: the adjoint
        system, no Hessian evaluated); a design whose transpose solve fails is ``broken``."""
        a = np.flatnonzero(active)
        if a.size:
            self.derivatives(active)
            self._multipliers(lam_c, a)

    def _multipliers(self, lam_c: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The full row multipliers [k x m] of designs ``a`` and where the adjoint solved."""
        n_rest = self.rest.size
        lam_c = np.asarray(lam_c, float)[a]
        mu_rest, mu_box = lam_c[:, :n_rest], lam_c[:, n_rest:]
        jnz = self.jnz[a]
        rhs = self.gradx[a][:, self.i_dy] + self._Jd.rmatvec(jnz, mu_rest) + mu_box
        sol, ok = self.lu.solve(a, rhs, trans="T")
        self.broken[a[~ok]] = True
        lam_ua = -sol[:, self._km_to_cm]
        self.lam_ua[a] = lam_ua
        lam_g = np.zeros((a.size, self.rest.size + self.ua.size))
        lam_g[:, self.rest], lam_g[:, self.ua] = mu_rest, lam_ua
        return lam_g, ok

    # ------------------------------------------------------------------ inner solve
    def _newton(self, idx: np.ndarray, X: np.ndarray, step_tol: float | None = None) -> np.ndarray:
        """``ReducedSpace._newton`` for designs ``idx`` at once: solve their underactuation rows
        for the perturbation in ``X`` [k x n_x] (in place); True where solved."""
        step_tol = self.step_tol if step_tol is None else step_tol
        dy = self.i_dy
        k = idx.size
        ok = np.zeros(k, bool)
        singular = np.zeros(k, bool)
        running = np.ones(k, bool)
        merit_prev = np.full(k, np.inf)
        t = np.ones(k)
        has_step = np.zeros(k, bool)
        step = np.zeros((k, dy.size))
        th = self.theta[idx]
        for _ in range(self.newton_max_iter):
            r = np.flatnonzero(running)
            if not r.size:
                break
            res, jnz = self._ua(X[r], th[r])
            merit = np.matmul(res[:, None, :], res[:, :, None])[:, 0, 0]
            merit[~np.isfinite(merit)] = np.inf
            bt = has_step[r] & (merit >= merit_prev[r])
            rb = r[bt]
            if rb.size:  # backtrack along the last step
                lost = t[rb] < 1e-9
                running[rb[lost]] = False
                rb = rb[~lost]
                t[rb] /= 2
                X[np.ix_(rb, dy)] += t[rb, None] * step[rb]
            rn = r[~bt]
            if not rn.size:
                continue
            res, jnz, merit = res[~bt], jnz[~bt], merit[~bt]
            # the factorisations' checks and the Newton steps are one solve
            st, good = self._work.factor_solve(idx[rn], jnz, res[:, self._ua_perm])
            singular[rn[~good]] = True
            running[rn[~good]] = False
            rn, res, merit, st = rn[good], res[good], merit[good], st[good]
            self.newton_iterations[idx[rn]] += 1
            conv = np.abs(res).max(axis=1) <= self.newton_tol
            ok[rn[conv]] = True
            running[rn[conv]] = False
            self.lu.copy(self._work, idx[rn[conv]])
            rs = rn[~conv]
            if not rs.size:
                continue
            st = st[~conv]
            t[rs] = 1.0
            fin = np.isfinite(st).all(axis=1)
            running[rs[~fin]] = False
            rs, st, merit = rs[fin], st[fin], merit[~conv][fin]
            X[np.ix_(rs, dy)] -= st
            step[rs], has_step[rs] = st, True
            small = np.abs(st).max(axis=1) <= step_tol
            ok[rs[small]] = True
            running[rs[small]] = False
            self.lu.copy(self._work, idx[rs[small]])
            merit_prev[rs[~small]] = merit[~small]
        self.failure[idx] = np.where(ok, "", np.where(singular, "singular", "unsolved"))
        return ok


def solve_reduced_batch(
    problems: Sequence[Prepared],
    x0: Sequence[np.ndarray],
    *,
    options: IPMOptions | None = None,
    space: ReducedSpaceBatch | None = None,
    fallback: ReducedBackend | None = None,
    batch_size: int = 128,
) -> list[SolverRun]:
    """Solve the design NLPs of a batch in reduced space, batched; one run per design.

    Parameters
    ----------
    problems : sequence of Prepared
        The prepared solves (one compiled NLP for all, their own theta and bounds).
    x0 : sequence of ndarray
        Their full-space starts.
    options : IPMOptions, optional
        Interior-point settings (default :data:`~.reduced.OPTIONS`, the unbatched path's).
    space : ReducedSpaceBatch, optional
        A batch space of the NLP to reuse (its compiled maps are kept).
    fallback : ReducedBackend, optional
        Solves (unbatched: the reduced solve, then IPOPT) each design the batch does not.
    batch_size : int
        Largest number of designs solved together.

    Returns
    -------
    list of SolverRun
        In the order of ``problems``: a batched run has ``backend = "reduced"``, ``details``
        ``batched = True``, ``batch_size`` and the per-design ``newton_iterations`` and
        ``evaluations``, ``time_s`` its share of the batch's time; a design solved again on its
        own has its :class:`~.reduced.ReducedBackend` run (``details["batched"] = False``).

    Raises
    ------
    ValueError
        If the problems do not share one compiled NLP.
    """
    if not problems:
        return []
    nlp = problems[0].nlp
    if any(p.nlp is not nlp for p in problems):
        raise ValueError("the designs of one batched solve must share one compiled NLP")
    space = space or ReducedSpaceBatch(nlp)
    fallback = fallback or ReducedBackend()
    options = options or OPTIONS
    X0 = np.array([np.asarray(x, float) for x in x0])
    TH = np.array([p.theta for p in problems], float)
    bnds = space.bounds(
        *(np.array([getattr(p, a) for p in problems]) for a in ("lbx", "ubx", "lbg", "ubg"))
    )
    groups: dict[bytes, list[int]] = {}
    for i in range(len(problems)):
        groups.setdefault(batch_key(*(b[i] for b in bnds)), []).append(i)
    runs: list[SolverRun | None] = [None] * len(problems)
    for members in groups.values():
        for c0 in range(0, len(members), max(1, batch_size)):
            sel = np.asarray(members[c0 : c0 + batch_size])
            for i, run in zip(
                sel,
                _solve_chunk(space, X0[sel], TH[sel], [b[sel] for b in bnds], options),
                strict=True,
            ):
                runs[i] = run
    for i, run in enumerate(runs):
        if not run.success:  # on its own: the unbatched reduced solve, then IPOPT
            t = run.time_s
            try:
                own = fallback.solve(problems[i], X0[i])
            except np.linalg.LinAlgError as exc:  # (SingularBandError) the reduced solve raised
                own = IpoptBackend().solve(problems[i], X0[i])
                own = replace(own, backend="ipopt", fallback=f"raised {type(exc).__name__}")
            details = {**dict(own.details), "batched": False, "batched_status": run.status}
            runs[i] = replace(own, time_s=own.time_s + t, details=details)
    return runs  # type: ignore[return-value]


def _solve_chunk(space: ReducedSpaceBatch, X0, TH, bnds, options) -> list[SolverRun]:
    """One batch (one pattern): the batched interior point, then the full-space multipliers."""
    t0 = time.perf_counter()
    nlp = space.nlp
    space.start(X0, TH)
    lo, hi, lbc, ubc = bnds
    res = interior_point_batch(space, X0[:, space.i_r], lo, hi, lbc, ubc, options)
    success = np.array([r.success for r in res])
    if success.any():  # the underactuation multipliers at the solutions
        space.multipliers(np.array([r.lam_c for r in res]), success)
    n_rest = space.rest.size
    k = len(res)
    share = (time.perf_counter() - t0) / k
    out = []
    for i, r in enumerate(res):
        lam_g = np.zeros(len(nlp.g_names))
        lam_g[space.rest], lam_g[space.ua] = r.lam_c[:n_rest], space.lam_ua[i]
        lam_x = np.zeros(nlp.n_x)
        lam_x[space.i_r] = r.lam_x
        lam_x[space.i_dy] = r.lam_c[n_rest:]
        status = r.status
        if status == UNDEFINED_START:
            status = PASSIVE_SINGULAR if space.failure[i] == "singular" else PASSIVE_UNSOLVED
        ok = r.success and not space.broken[i]
        out.append(
            SolverRun(
                x=space.x[i].copy(),
                lam_g=lam_g,
                lam_x=lam_x,
                objective=r.f,
                status=status,
                success=bool(ok),
                iterations=r.iterations,
                time_s=share,
                backend="reduced",
                details={
                    "newton_iterations": int(space.newton_iterations[i]),
                    "evaluations": r.evaluations,
                    "batched": True,
                    "batch_size": k,
                },
            )
        )
    return out
