"""A primal-dual interior-point method for small dense NLPs (few variables, many rows).

Used by the reduced path (``solver.backend = "reduced"``, and ``"auto"`` where it serves).

Solves::

    min f(x)  subject to  lbc <= c(x) <= ubc,  lbx <= x <= ubx

with exact first and second derivatives supplied by the caller, in the form IPOPT uses
(Wächter & Biegler 2006): every one-sided inequality row gets a slack, the barrier problem
``min f - mu sum log(slack)`` is solved by Newton steps on its primal-dual optimality conditions,
and the barrier parameter is chosen adaptively in every iteration (``mu_oracle``: LOQO's rule,
from the spread of the complementarities, or Mehrotra's probing, from how far an affine-scaling
step, the Newton step with no barrier, would reduce them), switching to the monotone
Fiacco-McCormick decrease when the optimality error stalls or a line search fails
(``mu_strategy = "monotone"``: monotone from the start). The Newton
system is condensed
onto the variables, so every iteration factorises one n x n matrix (n = number of free variables)
whatever the number of rows; that is what makes it fast for a design space of a handful of
parameters with hundreds of per-knot rows. Steps keep slacks and multipliers positive by the
fraction-to-the-boundary rule and are accepted by a backtracking filter line search on
(infeasibility, barrier objective) as IPOPT's; a step rejected at every length is retried with a
stronger regularisation; the Hessian is regularised until the condensed matrix is positive definite (with
equality rows: until the KKT matrix has the right inertia).

It has no restoration phase and no infeasibility detection: a step that no length makes
acceptable ends the solve (:data:`LINE_SEARCH_FAILED`), and so does a Newton matrix that no
regularisation makes right (:data:`SINGULAR_KKT`). Its outcomes have their own status names
(:data:`STATUSES`); only convergence is spelled as IPOPT spells it (:data:`~.run.SOLVED`,
:data:`~.run.ACCEPTABLE`), since it means the same.

Multipliers follow CasADi's sign convention (Lagrangian ``f + lam_c' c + lam_x' x``: negative at
an active lower bound, positive at an active upper bound).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.linalg import lapack

from .run import ACCEPTABLE, SOLVED, converged
from .run import IPM_ITERATION_LIMIT as ITERATION_LIMIT
from .run import IPM_LINE_SEARCH_FAILED as LINE_SEARCH_FAILED
from .run import IPM_SINGULAR_KKT as SINGULAR_KKT
from .run import IPM_UNDEFINED_START as UNDEFINED_START

__all__ = [
    "BatchNLP",
    "DenseNLP",
    "IPMOptions",
    "IPMResult",
    "ITERATION_LIMIT",
    "LINE_SEARCH_FAILED",
    "SINGULAR_KKT",
    "STATUSES",
    "UNDEFINED_START",
    "interior_point",
]

#: Every status :func:`interior_point` returns.
STATUSES = (SOLVED, ACCEPTABLE, ITERATION_LIMIT, LINE_SEARCH_FAILED, SINGULAR_KKT, UNDEFINED_START)


class DenseNLP(Protocol):
    """What :func:`interior_point` needs of a problem (all arrays dense, float)."""

    def point(self, x: np.ndarray) -> bool:
        """Move to ``x``; False where the functions are undefined there (the step is cut)."""

    def values(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """At the current point: f, its gradient [n], c [m] and its Jacobian [m x n]."""

    def hessian(self, lam_c: np.ndarray) -> np.ndarray:
        """Hessian of ``f + lam_c' c`` at the current point [n x n]."""

    # Optionally (``lazy_derivatives = True``): ``trial_values() -> (f, c)`` at the current
    # point, asked at trial points, and ``derivatives() -> bool``, asked at a point the line
    # search accepts (False: the derivatives are undefined there; the step is cut), before
    # ``values()``.


class BatchNLP(Protocol):
    """What :func:`~templatedesign.solvers.ipm_batch.interior_point_batch` needs of a batch of B
    problems of one structure (all arrays dense, float, with a leading batch axis)."""

    def point(self, x: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Move the designs where ``active`` [B] is True to ``x`` [B x n] (the others keep their
        point and values); the returned [B] bool is False where the functions are undefined."""

    def values(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """At each design's current point: f [B], its gradient [B x n], c [B x m] and its
        Jacobian [B x m x n]."""

    def hessian(self, lam_c: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Hessians of ``f + lam_c' c`` [B x n x n] at the current points (rows where
        ``active`` is True)."""


@dataclass(frozen=True)
class IPMOptions:
    """Settings of :func:`interior_point` (IPOPT's names and defaults where it has one)."""

    tol: float = 1e-8
    acceptable_tol: float = 1e-6
    acceptable_iter: int = 15
    max_iter: int = 200
    mu_init: float = 0.1
    bound_push: float = 1e-2
    kappa_eps: float = 10.0
    kappa_mu: float = 0.2
    theta_mu: float = 1.5
    tau_min: float = 0.99
    armijo: float = 1e-4
    max_backtracks: int = 40
    step_retries: int = 3  # retries of a rejected step with a stronger regularisation
    mu_strategy: str = "adaptive"  # mu_oracle's rule, monotone after a stall; or "monotone"
    sigma_min: float = 1e-3  # smallest centring factor of the adaptive barrier
    #: the adaptive barrier's rule: ``"loqo"`` (LOQO's, from the spread of the
    #: complementarities) or ``"probing"`` (Mehrotra's: centring factor (mu_aff / mu)^3, mu_aff
    #: the mean complementarity after the affine-scaling step, clipped to [sigma_min, 100];
    #: one more solve with the iteration's factorisation, no evaluation)
    mu_oracle: str = "loqo"

    def __post_init__(self) -> None:
        if self.mu_strategy not in ("adaptive", "monotone"):
            raise ValueError(f"mu_strategy = {self.mu_strategy!r}: use 'adaptive' or 'monotone'")
        if self.mu_oracle not in ("loqo", "probing"):
            raise ValueError(f"mu_oracle = {self.mu_oracle!r}: use 'loqo' or 'probing'")

    adaptive_patience: int = 3  # iterations without a 1 % lower optimality error before monotone
    mult_push: float = 1e-5  # smallest starting multiplier of a warm start


@dataclass(frozen=True)
class IPMResult:
    """Outcome of :func:`interior_point`.

    ``status`` is one of :data:`STATUSES`.
    """

    x: np.ndarray
    f: float
    c: np.ndarray
    lam_c: np.ndarray
    lam_x: np.ndarray
    status: str
    iterations: int
    evaluations: int

    @property
    def success(self) -> bool:
        """Converged to the tolerance (or the acceptable one)."""
        return converged(self.status == SOLVED, self.status)


class _Rows:
    """The one-sided rows h(x) >= 0 and the equality rows e(x) = 0 built from the bounds.

    Every finite row bound gives a one-sided row ``h = sign (c_i - bound) >= 0``. Two one-sided
    rows whose gradients are opposite and whose sum is (to ``pin_tol``) zero at the start pin
    one quantity from both sides, e.g. a prescribed ratio written as ``r - ratio_min >= 0`` and
    ``ratio_max - r >= 0`` with equal limits: their slacks could not both stay positive, so the
    pair becomes one equality row (the midpoint of the two).
    """

    def __init__(self, lbc, ubc, lbx, ubx, free, c0, jc0, pin_tol=1e-9):
        lbc, ubc = np.asarray(lbc, float), np.asarray(ubc, float)
        c0, jf = np.asarray(c0, float), np.asarray(jc0, float)[:, free]
        eq = np.isfinite(lbc) & (lbc == ubc)
        lo = np.flatnonzero(np.isfinite(lbc) & ~eq)
        up = np.flatnonzero(np.isfinite(ubc) & ~eq)
        idx = np.concatenate([lo, up])
        sgn = np.concatenate([np.ones(lo.size), -np.ones(up.size)])
        bnd = np.concatenate([lbc[lo], ubc[up]])
        keep = np.ones(idx.size, bool)
        eqs = [(int(i), 1.0, float(lbc[i]), 0.0, -1, 1.0) for i in np.flatnonzero(eq)]
        h0 = sgn * (c0[idx] - bnd)
        tol = pin_tol * (1 + np.abs(bnd))
        # candidates: rows whose start value some other row's cancels (sorted search)
        order = np.argsort(h0)
        hs = h0[order]
        lo_pos = np.searchsorted(hs, -h0 - tol, side="left")
        hi_pos = np.searchsorted(hs, -h0 + tol, side="right")
        for a in np.flatnonzero(hi_pos > lo_pos):
            ga = sgn[a] * jf[idx[a]]
            if not keep[a] or not np.any(ga):
                continue
            for b in order[lo_pos[a] : hi_pos[a]]:
                if b == a or not keep[b]:
                    continue
                gb = sgn[b] * jf[idx[b]]
                scale = max(np.abs(ga).max(), np.abs(gb).max())
                if np.abs(ga + gb).max() <= 1e-12 * scale:  # opposite gradients
                    keep[a] = keep[b] = False
                    w = h0[a] + h0[b]
                    eqs.append((int(idx[a]), sgn[a], bnd[a], w / 2, int(idx[b]), sgn[b]))
                    break
        self.idx, self.sgn, self.bnd = idx[keep], sgn[keep], bnd[keep]
        self.eq = np.array([e[0] for e in eqs], int)
        self.eq_sgn = np.array([e[1] for e in eqs], float)
        self.eq_bnd = np.array([e[2] for e in eqs], float)
        self.eq_shift = np.array([e[3] for e in eqs], float)
        self.eq_twin = np.array([e[4] for e in eqs], int)  # the pair's other row, or -1
        self.eq_twin_sgn = np.array([e[5] for e in eqs], float)
        lbf, ubf = np.asarray(lbx, float)[free], np.asarray(ubx, float)[free]
        self.xlo = np.flatnonzero(np.isfinite(lbf))
        self.xup = np.flatnonzero(np.isfinite(ubf))
        self.lbf, self.ubf = lbf, ubf
        self.n = int(free.sum())
        self.n_rows = self.idx.size
        self.m = self.n_rows + self.xlo.size + self.xup.size
        eye = np.eye(self.n)
        self.jx = np.vstack([eye[self.xlo], -eye[self.xup]])

    def h(self, c, xf):
        return np.concatenate(
            [
                self.sgn * (c[self.idx] - self.bnd),
                xf[self.xlo] - self.lbf[self.xlo],
                self.ubf[self.xup] - xf[self.xup],
            ]
        )

    def jac(self, jc):
        return np.vstack([self.sgn[:, None] * jc[self.idx], self.jx])

    def e(self, c):
        return self.eq_sgn * (c[self.eq] - self.eq_bnd) - self.eq_shift

    def je(self, jc):
        return self.eq_sgn[:, None] * jc[self.eq]

    def multipliers(self, z, y, n_c):
        """CasADi-convention multipliers of c from the slacks' z and the equalities' y."""
        lam_c = np.bincount(self.idx, weights=-self.sgn * z[: self.n_rows], minlength=n_c)
        lam_c = lam_c.astype(float, copy=False)  # (an empty bincount is of integers)
        y = np.asarray(y, float)
        # an equality's y acts as the slack multiplier of its row (y > 0) or of its twin (y < 0)
        twin = (self.eq_twin >= 0) & (y < 0)
        np.add.at(lam_c, self.eq[~twin], -self.eq_sgn[~twin] * y[~twin])
        np.add.at(lam_c, self.eq_twin[twin], self.eq_twin_sgn[twin] * y[twin])
        return lam_c

    def equality_start(self, lam_c0):
        """Starting y of the equalities from CasADi-convention row multipliers."""
        y = -self.eq_sgn * lam_c0[self.eq]
        twin = self.eq_twin >= 0
        y[twin] += self.eq_twin_sgn[twin] * lam_c0[self.eq_twin[twin]]
        return y

    def slack_start(self, lam_c0, lam_x0_free):
        """Starting z of the one-sided rows from CasADi-convention multipliers."""
        return np.concatenate(
            [-self.sgn * lam_c0[self.idx], -lam_x0_free[self.xlo], lam_x0_free[self.xup]]
        )


def _pushed(x, lo, hi, push):
    """``x`` moved strictly inside its bounds (IPOPT's bound push)."""
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    d = np.minimum(push * np.maximum(1.0, np.abs(np.where(np.isfinite(lo), lo, 0.0))), span / 2)
    x = np.where(np.isfinite(lo), np.maximum(x, lo + d), x)
    d = np.minimum(push * np.maximum(1.0, np.abs(np.where(np.isfinite(hi), hi, 0.0))), span / 2)
    return np.where(np.isfinite(hi), np.minimum(x, hi - d), x)


def interior_point(
    nlp: DenseNLP,
    x0: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbc: np.ndarray,
    ubc: np.ndarray,
    options: IPMOptions | None = None,
    *,
    lam_c0: np.ndarray | None = None,
    lam_x0: np.ndarray | None = None,
) -> IPMResult:
    """Minimise ``nlp`` from ``x0`` (see the module docstring).

    Parameters
    ----------
    nlp : DenseNLP
        The problem.
    x0 : ndarray
        Start (moved inside the bounds).
    lbx, ubx : ndarray
        Variable bounds (equal bounds fix a variable).
    lbc, ubc : ndarray
        Row bounds (equal bounds make an equality row).
    options : IPMOptions, optional
        Settings.
    lam_c0, lam_x0 : ndarray, optional
        Starting multipliers of the rows and bounds (a warm start; CasADi's signs), e.g. of a
        neighbouring problem's solution; give a small ``mu_init`` and ``bound_push`` with them.

    Returns
    -------
    IPMResult
    """
    o = options or IPMOptions()
    lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
    free = lbx < ubx
    x = np.where(free, np.asarray(x0, float), lbx)
    x[free] = _pushed(x[free], lbx[free], ubx[free], o.bound_push)
    n_x, n_c = x.size, np.asarray(lbc).size
    evals = 1
    # an NLP with lazy derivatives gives f and c at trial points, its derivatives where asked
    lazy = bool(getattr(nlp, "lazy_derivatives", False))
    if not nlp.point(x) or (lazy and not nlp.derivatives()):
        return _fail(x, n_c, UNDEFINED_START, 0, evals)
    f, g, c, jc = nlp.values()
    rows = _Rows(lbc, ubc, lbx, ubx, free, c, jc)
    mu = o.mu_init
    h = rows.h(c, x[free])
    t = np.maximum(h, o.bound_push * np.maximum(1.0, np.abs(h)))
    if lam_c0 is None:
        z = mu / t
        y = np.zeros(rows.eq.size)
    else:
        lam_x0 = np.zeros(n_x) if lam_x0 is None else np.asarray(lam_x0, float)
        lam0 = np.asarray(lam_c0, float)
        z = np.maximum(rows.slack_start(lam0, lam_x0[free]), o.mult_push)
        y = rows.equality_start(lam0)
    all_free = bool(free.all())
    adaptive = o.mu_strategy == "adaptive"
    best_err, stall = np.inf, 0
    filt: list[tuple[float, float]] = []
    theta_max = theta_min = None
    delta_last = 0.0
    acceptable = 0
    status = ITERATION_LIMIT
    it = 0
    for it in range(o.max_iter + 1):
        gf, jcf = (g, jc) if all_free else (g[free], jc[:, free])
        jh = rows.jac(jcf)
        je = rows.je(jcf)
        e = rows.e(c)
        r_d = gf - jh.T @ z - je.T @ y
        r_p = h - t
        s_d = max(100.0, (np.abs(z).sum() + np.abs(y).sum()) / max(rows.m + y.size, 1)) / 100
        s_c = max(100.0, np.abs(z).sum() / max(rows.m, 1)) / 100

        base = max(
            np.abs(r_d).max(initial=0) / s_d,
            np.abs(r_p).max(initial=0),
            np.abs(e).max(initial=0),
        )
        tz = t * z

        def error(mu_, base=base, tz=tz, s_c=s_c):
            return max(base, np.abs(tz - mu_).max(initial=0) / s_c)

        err = error(0.0)
        if err <= o.tol:
            status = SOLVED
            break
        acceptable = acceptable + 1 if err <= o.acceptable_tol else 0
        if acceptable >= o.acceptable_iter:
            status = ACCEPTABLE
            break
        if it == o.max_iter:
            break
        lam_c = rows.multipliers(z, y, n_c)
        W = nlp.hessian(lam_c)
        W = W if all_free else W[np.ix_(free, free)]
        sigma = z / t
        K = W + (jh.T * sigma) @ jh
        if adaptive:  # no progress in the optimality error for a while: monotone from here
            stall = 0 if err < 0.99 * best_err else stall + 1
            best_err = min(best_err, err)
            if stall >= o.adaptive_patience:
                adaptive, filt = False, []
                mu = max(o.tol / 10, float(t @ z) / max(rows.m, 1))
        first = None  # the factorisation of the first attempt, when the oracle made it
        if adaptive:
            m_ = max(rows.m, 1)
            avg = float(t @ z) / m_
            sig = None
            if o.mu_oracle == "probing" and avg > 0:
                first = _factorise(K, je, delta_last, 0.0)
                if first is not None:
                    sig = _probing(first[0], t, z, sigma, r_d, r_p, e, jh, avg, m_, o.sigma_min)
            if sig is None:  # LOQO's rule: the barrier from the spread of the complementarities
                xi = float(np.min(t * z)) / avg if avg > 0 else 1.0
                sig = max(o.sigma_min, 0.1 * min(0.05 * (1 - xi) / max(xi, 1e-16), 2.0) ** 3)
                mu = max(o.tol / 10, min(sig * avg, 10 * mu if it else sig * avg))
            else:
                mu = max(o.tol / 10, sig * avg)
            filt = []
        else:
            while mu > o.tol / 10 and error(mu) <= o.kappa_eps * mu:
                mu = max(o.tol / 10, min(o.kappa_mu * mu, mu**o.theta_mu))
                filt = []
        # A step the line search rejects at every length is retried with a stronger
        # regularisation of the Hessian (a shorter step, closer to steepest descent).
        accepted, failure, delta_min, delta_used = False, LINE_SEARCH_FAILED, 0.0, 0.0
        for attempt in range(o.step_retries + 1):
            if attempt:
                nlp.point(x)
                delta_min = max(1e-2, 100 * max(delta_used, delta_min))
            factor = first if attempt == 0 and first is not None else None
            factor = factor or _factorise(K, je, delta_last, delta_min)
            if factor is None:
                failure = SINGULAR_KKT
                break
            solve, delta_used = factor
            w = mu / t - z
            dx, dy = solve(-r_d + jh.T @ (w - sigma * r_p), -e)
            dt = jh @ dx + r_p
            dz = w - sigma * dt
            tau = max(o.tau_min, 1.0 - mu)
            a_p = _max_step(t, dt, tau)
            a_z = _max_step(z, dz, tau)
            # filter line search on (infeasibility, barrier objective), as IPOPT's
            theta0 = np.abs(r_p).sum() + np.abs(e).sum()
            phi0 = f - mu * np.log(t).sum()
            d_phi = gf @ dx - mu * np.sum(dt / t)
            if theta_max is None:
                theta_max = 1e4 * max(1.0, theta0)
                theta_min = 1e-4 * max(1.0, theta0)
            alpha, augment = a_p, True
            tiny = np.abs(dx).max(initial=0) <= 10 * np.finfo(float).eps * (1 + np.abs(x).max())
            for _ in range(o.max_backtracks):
                xt = x.copy()
                xt[free] = x[free] + alpha * dx
                evals += 1
                if nlp.point(xt):
                    if lazy:
                        ft, ct = nlp.trial_values()
                    else:
                        ft, gt, ct, jct = nlp.values()
                    ht = rows.h(ct, xt[free])
                    et = rows.e(ct)
                    tt = np.maximum(t + alpha * dt, ht)  # slack reset: never more infeasible
                    theta = np.abs(ht - tt).sum() + np.abs(et).sum()
                    phi = ft - mu * np.log(tt).sum()
                    ok = np.isfinite(phi) and theta <= theta_max
                    ok = ok and not any(theta >= tf and phi >= pf for tf, pf in filt)
                    if ok:
                        switching = d_phi < 0 and alpha * (-d_phi) ** 2.3 > theta0**1.1
                        armijo = phi <= phi0 + o.armijo * alpha * d_phi
                        if switching and theta0 <= theta_min:
                            accepted, augment = armijo or tiny, False
                        else:
                            accepted = theta <= (1 - 1e-5) * theta0 or phi <= phi0 - 1e-8 * theta0
                            accepted = accepted or tiny
                            augment = not (switching and armijo)
                        if accepted and lazy:  # where the derivatives are undefined: shorter
                            accepted = nlp.derivatives()
                            if accepted:
                                ft, gt, ct, jct = nlp.values()
                        if accepted:
                            break
                alpha /= 2
            if accepted:
                break
        if not accepted:
            nlp.point(x)
            if adaptive:  # no progress with the adaptive barrier: monotone from here
                adaptive, filt = False, []
                mu = max(o.tol / 10, float(t @ z) / max(rows.m, 1))
                continue
            status = failure
            break
        if attempt == 0:
            delta_last = delta_used
        if augment:
            filt.append(((1 - 1e-5) * theta0, phi0 - 1e-8 * theta0))
        x, f, g, c, jc, h = xt, ft, gt, ct, jct, ht
        t = tt
        z = z + a_z * dz
        z = np.clip(z, mu / (1e10 * t), 1e10 * mu / t)  # IPOPT's multiplier safeguard
        y = y + alpha * dy
    lam_c = rows.multipliers(z, y, n_c)
    lam_x = _bound_multipliers(rows, z, n_x, free, g, jc, lam_c)
    return IPMResult(x, float(f), c, lam_c, lam_x, status, it, evals)


def _bound_multipliers(rows, z, n_x, free, g, jc, lam_c):
    """Multipliers of the variable bounds; for fixed variables, from stationarity."""
    b = rows.n_rows
    lf = np.zeros(rows.n)
    k = b + rows.xlo.size
    lf[rows.xlo] -= z[b:k]
    lf[rows.xup] += z[k:]
    lam_x = np.zeros(n_x)
    lam_x[free] = lf
    fixed = ~free
    lam_x[fixed] = -(g[fixed] + jc[:, fixed].T @ lam_c)
    return lam_x


def _probing(solve, t, z, sigma, r_d, r_p, e, jh, avg, m_, sigma_min):
    """Mehrotra's centring factor: (mu_aff / avg)^3 in [sigma_min, 100], mu_aff the mean
    complementarity after the affine-scaling step (the Newton step for mu = 0), each of slacks
    and multipliers moved to the boundary at most."""
    dx, _ = solve(-r_d + jh.T @ (-z - sigma * r_p), -e)
    dt = jh @ dx + r_p
    dz = -z - sigma * dt
    mu_aff = float((t + _max_step(t, dt, 1.0) * dt) @ (z + _max_step(z, dz, 1.0) * dz)) / m_
    return max(sigma_min, min((mu_aff / avg) ** 3, 100.0))


def _max_step(v, dv, tau):
    """Largest step in (0, 1] keeping ``v + a dv >= (1 - tau) v``."""
    neg = dv < 0
    if not neg.any():
        return 1.0
    return float(min(1.0, np.min(-tau * v[neg] / dv[neg])))


def _factorise(K, je, delta_last, delta_min=0.0):
    """Factorise the condensed Newton matrix, regularising the Hessian until its inertia is
    right; returns (solve(rhs, rhs_e) -> (dx, dy), the regularisation used)."""
    n, me = K.shape[0], je.shape[0]
    delta = delta_min
    for _ in range(30):
        Kd = K + delta * np.eye(n)
        # LAPACK's Cholesky and LU called directly: the calls SciPy's cho_factor / cho_solve
        # and lu_factor / lu_solve make, without their wrappers' cost (about 50 us a call)
        if me == 0:
            c, info = lapack.dpotrf(Kd, lower=0, clean=0)
            if info == 0 and np.all(np.isfinite(c)):

                def solve(r, _re, c=c):
                    return lapack.dpotrs(c, r, lower=0)[0], np.zeros(0)

                return solve, delta
        else:
            kkt = np.block([[Kd, je.T], [je, -1e-10 * np.eye(me)]])
            ev = np.linalg.eigvalsh(kkt)
            if np.sum(ev > 0) == n and np.sum(ev < 0) == me:
                lu, piv, _info = lapack.dgetrf(kkt)

                def solve(r, re, lu=lu, piv=piv):
                    sol = lapack.dgetrs(lu, piv, np.concatenate([r, re]))[0]
                    return sol[:n], -sol[n:]

                return solve, delta
        if delta == 0.0:
            delta = 1e-4 if delta_last == 0.0 else max(1e-20, delta_last / 3)
        else:
            delta *= 8.0 if delta_last else 100.0
        if delta > 1e40:
            return None
    return None


def _fail(x, n_c, status, it, evals):
    z = np.zeros(n_c)
    return IPMResult(x, float("nan"), z, z, np.zeros(x.size), status, it, evals)
