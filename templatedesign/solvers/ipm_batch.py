"""The interior-point method of :mod:`~templatedesign.solvers.ipm` for a batch of problems at once.

:func:`interior_point_batch` runs :func:`~templatedesign.solvers.ipm.interior_point`'s algorithm
(the same options, statuses, adaptive and monotone barrier, filter line search, fraction to the
boundary, regularisation retries) on B problems of one structure with a leading batch axis on
every array: one iteration does the arithmetic of all the designs still running in a few
vectorised NumPy operations (the n x n condensed systems factorised as one stack), and every
decision (convergence, barrier update, step acceptance, backtracking, retries) is taken per design
with masks. A design that converged or failed stops changing while the others go on, and asks the
problem for nothing more, so each design's sequence of evaluations is the one
:func:`~templatedesign.solvers.ipm.interior_point` would make on it alone: its result equals that
solve's up to round-off (the order of a few sums differs).

The problem implements :class:`~templatedesign.solvers.ipm.BatchNLP`. The designs of one call
must share the free variables (``lbx < ubx``) and the row pattern (which variable and row bounds
are finite, which rows are equalities); the caller groups designs that do not. Designs whose
one-sided rows pair into different equalities at the start (see ``ipm._Rows``) are solved as
separate groups inside one call.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from .ipm import (
    ACCEPTABLE,
    ITERATION_LIMIT,
    LINE_SEARCH_FAILED,
    SINGULAR_KKT,
    SOLVED,
    UNDEFINED_START,
    BatchNLP,
    IPMOptions,
    IPMResult,
    _bound_multipliers,
    _fail,
    _pushed,
    _Rows,
)

__all__ = ["BatchNLP", "check_batch_pattern", "interior_point_batch"]


def check_batch_pattern(lbx, ubx, lbc, ubc) -> None:
    """Raise ``ValueError`` unless the designs (rows of the arrays) share the free variables and
    the pattern of finite and equal bounds (what one batch must share).

    Parameters
    ----------
    lbx, ubx : ndarray
        Variable bounds [B x n].
    lbc, ubc : ndarray
        Row bounds [B x m].
    """
    keys = {
        "free variables (lbx < ubx)": lbx < ubx,
        "finite lower variable bounds": np.isfinite(lbx),
        "finite upper variable bounds": np.isfinite(ubx),
        "finite lower row bounds": np.isfinite(lbc),
        "finite upper row bounds": np.isfinite(ubc),
        "equality rows (lbc == ubc)": np.isfinite(lbc) & (lbc == ubc),
    }
    for what, a in keys.items():
        if a.shape[0] and not (a == a[0]).all():
            bad = int(np.flatnonzero((a != a[0]).any(axis=1))[0])
            raise ValueError(
                f"the designs of one batch must share their {what}: design {bad} differs from "
                "design 0 (group the designs by pattern and solve each group as a batch)"
            )


class _RowsBatch:
    """:class:`ipm._Rows` of several designs of one row structure, stacked (values per design)."""

    def __init__(self, rows: list[_Rows]) -> None:
        r0 = rows[0]
        self.idx, self.sgn = r0.idx, r0.sgn
        self.eq, self.eq_sgn = r0.eq, r0.eq_sgn
        self.eq_twin, self.eq_twin_sgn = r0.eq_twin, r0.eq_twin_sgn
        self.xlo, self.xup, self.jx = r0.xlo, r0.xup, r0.jx
        self.n, self.n_rows, self.m = r0.n, r0.n_rows, r0.m
        self.bnd = np.stack([r.bnd for r in rows]).reshape(len(rows), -1)
        self.eq_bnd = np.stack([r.eq_bnd for r in rows]).reshape(len(rows), -1)
        self.eq_shift = np.stack([r.eq_shift for r in rows]).reshape(len(rows), -1)
        self.lbf = np.stack([r.lbf for r in rows])
        self.ubf = np.stack([r.ubf for r in rows])
        self.has_twin = self.eq_twin >= 0

    @staticmethod
    def key(r: _Rows) -> bytes:
        parts = (r.idx, r.sgn, r.eq, r.eq_sgn, r.eq_twin, r.eq_twin_sgn, r.xlo, r.xup)
        return b"|".join(np.ascontiguousarray(a).tobytes() for a in parts)

    def h(self, c, xf, s):
        return np.concatenate(
            [
                self.sgn * (c[:, self.idx] - self.bnd[s]),
                xf[:, self.xlo] - self.lbf[s][:, self.xlo],
                self.ubf[s][:, self.xup] - xf[:, self.xup],
            ],
            axis=1,
        )

    def jac(self, jc):
        n = self.idx.size
        out = np.empty((jc.shape[0], n + self.jx.shape[0], jc.shape[2]))
        np.multiply(self.sgn[:, None], jc[:, self.idx], out=out[:, :n])
        out[:, n:] = self.jx
        return out

    def e(self, c, s):
        return self.eq_sgn * (c[:, self.eq] - self.eq_bnd[s]) - self.eq_shift[s]

    def je(self, jc):
        return self.eq_sgn[:, None] * jc[:, self.eq]

    def multipliers(self, z, y, n_c):
        """CasADi-convention multipliers of c (as ``_Rows.multipliers``, per design)."""
        lam = np.zeros((z.shape[0], n_c))
        np.add.at(lam.T, self.idx, (-self.sgn * z[:, : self.n_rows]).T)
        if self.eq.size:
            twin = self.has_twin & (y < 0)
            main = np.where(twin, 0.0, -self.eq_sgn * y)
            np.add.at(lam.T, self.eq, main.T)
            if self.has_twin.any():
                other = np.where(twin, self.eq_twin_sgn * y, 0.0)[:, self.has_twin]
                np.add.at(lam.T, self.eq_twin[self.has_twin], other.T)
        return lam

    def equality_start(self, lam_c0):
        y = -self.eq_sgn * lam_c0[:, self.eq]
        tw = self.has_twin
        y[:, tw] += self.eq_twin_sgn[tw] * lam_c0[:, self.eq_twin[tw]]
        return y

    def slack_start(self, lam_c0, lam_x0_free):
        return np.concatenate(
            [-self.sgn * lam_c0[:, self.idx], -lam_x0_free[:, self.xlo], lam_x0_free[:, self.xup]],
            axis=1,
        )


def interior_point_batch(
    nlp: BatchNLP,
    x0: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbc: np.ndarray,
    ubc: np.ndarray,
    options: IPMOptions | None = None,
    *,
    lam_c0: np.ndarray | None = None,
    lam_x0: np.ndarray | None = None,
) -> list[IPMResult]:
    """Minimise each problem of the batch ``nlp`` from its row of ``x0`` (see the module docstring).

    Parameters
    ----------
    nlp : BatchNLP
        The problems.
    x0 : ndarray
        Starts [B x n] (moved inside the bounds).
    lbx, ubx : ndarray
        Variable bounds [B x n] (equal bounds fix a variable).
    lbc, ubc : ndarray
        Row bounds [B x m] (equal bounds make an equality row).
    options : IPMOptions, optional
        Settings (shared by the batch).
    lam_c0, lam_x0 : ndarray, optional
        Starting multipliers [B x m], [B x n] (a warm start, as for ``interior_point``).

    Returns
    -------
    list of IPMResult
        One per design, in the order of the batch.

    Raises
    ------
    ValueError
        If the designs do not share the free variables and the row pattern
        (:func:`check_batch_pattern`).
    """
    o = options or IPMOptions()
    x0 = np.atleast_2d(np.asarray(x0, float))
    B, n_x = x0.shape
    lbx = np.array(np.broadcast_to(np.asarray(lbx, float), (B, n_x)))
    ubx = np.array(np.broadcast_to(np.asarray(ubx, float), (B, n_x)))
    lbc = np.atleast_2d(np.asarray(lbc, float))
    ubc = np.atleast_2d(np.asarray(ubc, float))
    n_c = lbc.shape[1]
    if lbc.shape[0] != B or ubc.shape != lbc.shape:
        raise ValueError(f"row bounds of {lbc.shape[0]} designs for a batch of {B}")
    check_batch_pattern(lbx, ubx, lbc, ubc)
    free = lbx[0] < ubx[0] if B else np.zeros(n_x, bool)
    x = np.where(free, x0, lbx)
    x[:, free] = _pushed(x[:, free], lbx[:, free], ubx[:, free], o.bound_push)
    evals = np.ones(B, int)
    results: list[IPMResult | None] = [None] * B
    if not B:
        return []
    ok = np.asarray(nlp.point(x, np.ones(B, bool)), bool)
    if getattr(nlp, "lazy_derivatives", False):  # as ``ipm.interior_point``
        ok &= np.asarray(nlp.derivatives(ok), bool)
    f, g, c, jc = (np.array(v, dtype=float) for v in nlp.values())
    groups: dict[bytes, list[int]] = {}
    rows: dict[int, _Rows] = {}
    for b in range(B):
        if not ok[b]:
            results[b] = _fail(x[b], n_c, UNDEFINED_START, 0, 1)
            continue
        rows[b] = _Rows(lbc[b], ubc[b], lbx[b], ubx[b], free, c[b], jc[b])
        groups.setdefault(_RowsBatch.key(rows[b]), []).append(b)
    for members in groups.values():
        sel = np.asarray(members)
        run = _Group(nlp, o, sel, B, free, n_c, [rows[b] for b in members], evals)
        lc0 = None if lam_c0 is None else np.atleast_2d(np.asarray(lam_c0, float))[sel]
        lx0 = None
        if lam_c0 is not None:
            lx0 = np.zeros((sel.size, n_x)) if lam_x0 is None else np.atleast_2d(lam_x0)[sel]
        out = run.solve(x[sel], f[sel], g[sel], c[sel], jc[sel], lc0, lx0)
        for b, r in zip(members, out, strict=True):
            results[b] = r
    return results  # type: ignore[return-value]


def _max_step(v, dv, tau):
    """Per design: the largest step in (0, 1] keeping ``v + a dv >= (1 - tau) v``."""
    neg = dv < 0
    ratio = np.where(neg, -tau[:, None] * v / np.where(neg, dv, -1.0), np.inf)
    return np.minimum(1.0, ratio.min(axis=1, initial=np.inf))


def _rowsum(a):
    return a.sum(axis=1) if a.shape[1] else np.zeros(a.shape[0])


def _rowmax(a):
    return a.max(axis=1, initial=0.0) if a.shape[1] else np.zeros(a.shape[0])


def _bmv(M, v):
    """Stacked matrix-vector products M[i] @ v[i]."""
    return np.matmul(M, v[:, :, None])[:, :, 0]


def _bmtv(M, v):
    """Stacked M[i]' @ v[i]."""
    return np.matmul(v[:, None, :], M)[:, 0, :]


def _bdot(a, b):
    """Stacked dot products a[i] @ b[i] (BLAS's, as the unbatched ``a @ b``; not einsum's)."""
    return np.matmul(a[:, None, :], b[:, :, None])[:, 0, 0]


class _Group:
    """The iterations of the designs ``sel`` of a batch (one row structure)."""

    def __init__(self, nlp, o: IPMOptions, sel, B, free, n_c, rows: list[_Rows], evals):
        self.nlp, self.o, self.sel, self.B = nlp, o, sel, B
        self.free, self.n_c, self.evals = free, n_c, evals
        self.rows_each = rows
        self.rows = _RowsBatch(rows)
        self.lazy = bool(getattr(nlp, "lazy_derivatives", False))

    # ------------------------------------------------------------------ problem calls
    def _point(self, x_loc, s):
        """Move designs ``s`` (local indices) to ``x_loc``; True where defined."""
        X = np.zeros((self.B, x_loc.shape[1]))
        active = np.zeros(self.B, bool)
        X[self.sel[s]] = x_loc
        active[self.sel[s]] = True
        return np.asarray(self.nlp.point(X, active), bool)[self.sel[s]]

    def _trial_values(self, s):
        """f and c of designs ``s`` (all the values, where the NLP's derivatives are not lazy)."""
        if not self.lazy:
            return self._values(s)
        f, c = self.nlp.trial_values()
        i = self.sel[s]
        return np.array(f[i], float), None, np.array(c[i], float), None

    def _derivatives(self, s):
        """Evaluate the derivatives of designs ``s`` (lazy NLPs); True where defined."""
        active = np.zeros(self.B, bool)
        active[self.sel[s]] = True
        return np.asarray(self.nlp.derivatives(active), bool)[self.sel[s]]

    def _values(self, s):
        f, g, c, jc = self.nlp.values()
        i = self.sel[s]
        return (np.array(f[i], float), np.array(g[i], float), np.array(c[i], float),
                np.array(jc[i], float))  # fmt: skip

    def _hessian(self, lam_c, s):
        L = np.zeros((self.B, lam_c.shape[1]))
        active = np.zeros(self.B, bool)
        L[self.sel[s]] = lam_c
        active[self.sel[s]] = True
        return np.asarray(self.nlp.hessian(L, active))[self.sel[s]]

    # ------------------------------------------------------------------ the iterations
    def solve(self, x, f, g, c, jc, lam_c0, lam_x0) -> list[IPMResult]:
        o, rows, free = self.o, self.rows, self.free
        k, n_x = x.shape
        n_f = int(free.sum())
        all_s = np.arange(k)
        h = rows.h(c, x[:, free], all_s)
        mu = np.full(k, o.mu_init)
        t = np.maximum(h, o.bound_push * np.maximum(1.0, np.abs(h)))
        me = rows.eq.size
        if lam_c0 is None:
            z = mu[:, None] / t
            y = np.zeros((k, me))
        else:
            z = np.maximum(rows.slack_start(lam_c0, lam_x0[:, free]), o.mult_push)
            y = rows.equality_start(lam_c0)
        all_free = bool(free.all())
        adaptive = np.full(k, o.mu_strategy == "adaptive")
        best_err, stall = np.full(k, np.inf), np.zeros(k, int)
        self.filt = np.full((k, 4, 2), np.inf)  # per design: (theta, phi) pairs, inf when unused
        n_filt = np.zeros(k, int)
        theta_max = np.full(k, np.nan)
        theta_min = np.full(k, np.nan)
        delta_last = np.zeros(k)
        acceptable = np.zeros(k, int)
        status = [ITERATION_LIMIT] * k
        iters = np.zeros(k, int)
        done = np.zeros(k, bool)
        m_ = max(rows.m, 1)
        eye = np.eye(n_f)
        for it in range(o.max_iter + 1):
            s = np.flatnonzero(~done)
            if not s.size:
                break
            iters[s] = it
            gf, jcf = (g[s], jc[s]) if all_free else (g[s][:, free], jc[s][:, :, free])
            jh = rows.jac(jcf)
            je = rows.je(jcf)
            e = rows.e(c[s], s)
            zs, ys, ts = z[s], y[s], t[s]
            r_d = gf - _bmtv(jh, zs) - _bmtv(je, ys)
            r_p = h[s] - ts
            az = _rowsum(np.abs(zs))
            s_d = np.maximum(100.0, (az + _rowsum(np.abs(ys))) / max(rows.m + me, 1)) / 100
            s_c = np.maximum(100.0, az / m_) / 100
            base = np.maximum.reduce(
                [_rowmax(np.abs(r_d)) / s_d, _rowmax(np.abs(r_p)), _rowmax(np.abs(e))]
            )
            tz = ts * zs

            def error(mu_, base=base, tz=tz, s_c=s_c):
                return np.maximum(base, _rowmax(np.abs(tz - mu_[:, None])) / s_c)

            err = error(np.zeros(s.size))
            conv = err <= o.tol
            acceptable[s] = np.where(err <= o.acceptable_tol, acceptable[s] + 1, 0)
            acc = ~conv & (acceptable[s] >= o.acceptable_iter)
            for i in s[conv]:
                status[i] = SOLVED
            for i in s[acc]:
                status[i] = ACCEPTABLE
            stop = conv | acc | (it == o.max_iter)
            done[s[stop]] = True
            keep = ~stop
            if not keep.any():
                continue
            s, gf, jh, je, e, r_d, r_p, base, tz, s_c, err = (
                a[keep] for a in (s, gf, jh, je, e, r_d, r_p, base, tz, s_c, err)
            )
            zs, ys, ts = z[s], y[s], t[s]

            def error(mu_, base=base, tz=tz, s_c=s_c):  # noqa: F811 (the kept designs)
                return np.maximum(base, _rowmax(np.abs(tz - mu_[:, None])) / s_c)

            lam_c = rows.multipliers(zs, ys, self.n_c)
            W = self._hessian(lam_c, s)
            W = W if all_free else W[:, free][:, :, free]
            sigma = zs / ts
            K = W + np.matmul(jh.transpose(0, 2, 1) * sigma[:, None, :], jh)
            mus = mu[s]
            tz_dot = _bdot(ts, zs)
            ad = adaptive[s]
            stall[s] = np.where(ad, np.where(err < 0.99 * best_err[s], 0, stall[s] + 1), stall[s])
            best_err[s] = np.where(ad, np.minimum(best_err[s], err), best_err[s])
            sw = ad & (stall[s] >= o.adaptive_patience)
            if sw.any():
                adaptive[s[sw]] = False
                n_filt[s[sw]] = 0
                self.filt[s[sw]] = np.inf
                mus[sw] = np.maximum(o.tol / 10, tz_dot[sw] / m_)
            ad = adaptive[s]
            first = None  # the first attempt's factorisations, where the oracle made them
            if ad.any():
                avg = tz_dot[ad] / m_
                loqo = np.ones(ad.sum(), bool)
                if o.mu_oracle == "probing":
                    first, probed = self._probing(
                        np.flatnonzero(ad),
                        s,
                        avg,
                        K,
                        je,
                        jh,
                        sigma,
                        r_d,
                        r_p,
                        e,
                        ts,
                        zs,
                        delta_last,
                        eye,
                    )
                    got = np.isfinite(probed)
                    mus[np.flatnonzero(ad)[got]] = np.maximum(o.tol / 10, probed[got] * avg[got])
                    loqo = ~got
                if loqo.any():  # LOQO's rule
                    sel, avg_l = np.flatnonzero(ad)[loqo], avg[loqo]
                    mins = (
                        tz[sel].min(axis=1, initial=np.inf) if tz.shape[1] else np.zeros(sel.size)
                    )
                    xi = np.where(avg_l > 0, mins / np.where(avg_l > 0, avg_l, 1.0), 1.0)
                    sig = np.maximum(
                        o.sigma_min,
                        0.1 * np.minimum(0.05 * (1 - xi) / np.maximum(xi, 1e-16), 2.0) ** 3,
                    )
                    cap = 10 * mus[sel] if it else sig * avg_l
                    mus[sel] = np.maximum(o.tol / 10, np.minimum(sig * avg_l, cap))
                n_filt[s[ad]] = 0
                self.filt[s[ad]] = np.inf
            mono = ~ad
            while mono.any():
                dec = mono & (mus > o.tol / 10)
                if dec.any():
                    dec[dec] = error(mus)[dec] <= o.kappa_eps * mus[dec]
                if not dec.any():
                    break
                mus[dec] = np.maximum(
                    o.tol / 10, np.minimum(o.kappa_mu * mus[dec], mus[dec] ** o.theta_mu)
                )
                n_filt[s[dec]] = 0
                self.filt[s[dec]] = np.inf
                mono = dec
            mu[s] = mus
            self._step(it, s, x, f, g, c, jc, h, t, z, y, mu, gf, jh, je, e, r_d, r_p, K, sigma,
                       adaptive, n_filt, theta_max, theta_min, delta_last, status, done, eye,
                       first)  # fmt: skip
        out = []
        for i in range(k):
            r = self.rows_each[i]
            lam = r.multipliers(z[i], y[i], self.n_c)
            lam_x = _bound_multipliers(r, z[i], n_x, free, g[i], jc[i], lam)
            b = int(self.sel[i])
            out.append(IPMResult(x[i], float(f[i]), c[i], lam, lam_x, status[i], int(iters[i]),
                                 int(self.evals[b])))  # fmt: skip
        return out

    def _probing(self, q, s, avg, K, je, jh, sigma, r_d, r_p, e, ts, zs, delta_last, eye):
        """Mehrotra's centring factors (``ipm._probing``) of the designs ``q`` (indices into
        ``s``): NaN where ``avg`` is not positive or the matrix does not factorise (LOQO's rule
        then). Returns the factorisations made ((ok, delta used, factors) over ``s``, for the
        step's first attempt) and the factors [q.size]."""
        o = self.o
        ns = s.size
        have = np.zeros(ns, bool)
        used = np.zeros(ns)
        mats: list = [None] * ns
        out = np.full(q.size, np.nan)
        pos = avg > 0
        qp = q[pos]
        if not qp.size:
            return (have, used, mats), out
        fok, fused, fmats = _factorise(K[qp], je[qp], delta_last[s[qp]], np.zeros(qp.size), eye)
        for j, i in enumerate(qp):
            have[i], used[i], mats[i] = fok[j], fused[j], fmats[j]
        g = qp[fok]
        if not g.size:
            return (have, used, mats), out
        sig_g, zg, tg = sigma[g], zs[g], ts[g]
        rhs = -r_d[g] + _bmtv(jh[g], -zg - sig_g * r_p[g])
        dx = _solve([mats[i] for i in g], rhs, -e[g])[0]
        dt = _bmv(jh[g], dx) + r_p[g]
        dz = -zg - sig_g * dt
        one = np.ones(g.size)
        a_t, a_z = _max_step(tg, dt, one), _max_step(zg, dz, one)
        mu_aff = _bdot(tg + a_t[:, None] * dt, zg + a_z[:, None] * dz) / max(self.rows.m, 1)
        sig = np.maximum(o.sigma_min, np.minimum((mu_aff / avg[pos][fok]) ** 3, 100.0))
        out[np.flatnonzero(pos)[fok]] = sig
        return (have, used, mats), out

    def _step(self, it, s, x, f, g, c, jc, h, t, z, y, mu, gf, jh, je, e, r_d, r_p, K, sigma,
              adaptive, n_filt, theta_max, theta_min, delta_last, status, done, eye,
              first=None):  # fmt: skip
        """One step of the designs ``s``: factorise, direction, filter line search, retries."""
        o, rows, free = self.o, self.rows, self.free
        ns = s.size
        mus = mu[s]
        ts, zs = t[s], z[s]
        pending = np.ones(ns, bool)
        accepted = np.zeros(ns, bool)
        failure = np.zeros(ns, bool)  # SINGULAR_KKT where True (else LINE_SEARCH_FAILED)
        delta_min = np.zeros(ns)
        delta_used = np.zeros(ns)
        acc_attempt = np.zeros(ns, int)
        new = {}  # local index -> (xt, ft, gt, ct, jct, ht, tt, alpha, a_z, dz, dy, augment, theta0, phi0)
        for attempt in range(o.step_retries + 1):
            p = np.flatnonzero(pending)
            if not p.size:
                break
            if attempt:
                self._point(x[s[p]], s[p])
                delta_min[p] = np.maximum(1e-2, 100 * np.maximum(delta_used[p], delta_min[p]))
            if attempt == 0 and first is not None:  # the oracle's, where it made them
                have, f_used, f_mats = first
                fok, used, mats = have[p].copy(), f_used[p].copy(), [f_mats[i] for i in p]
                rest = np.flatnonzero(~have[p])
                if rest.size:
                    r_ok, r_used, r_mats = _factorise(
                        K[p[rest]], je[p[rest]], delta_last[s[p[rest]]], delta_min[p[rest]], eye
                    )
                    fok[rest], used[rest] = r_ok, r_used
                    for j, m_ in zip(rest, r_mats, strict=True):
                        mats[j] = m_
            else:
                fok, used, mats = _factorise(K[p], je[p], delta_last[s[p]], delta_min[p], eye)
            failure[p[~fok]] = True
            pending[p[~fok]] = False
            delta_used[p[fok]] = used[fok]
            p, mats = p[fok], [mats[i] for i in np.flatnonzero(fok)]
            if not p.size:
                continue
            sp = s[p]
            jhp, sig_p, tp, zp, mup = jh[p], sigma[p], ts[p], zs[p], mus[p]
            w = mup[:, None] / tp - zp
            rhs = -r_d[p] + _bmtv(jhp, w - sig_p * r_p[p])
            dx, dy = _solve(mats, rhs, -e[p])
            dt = _bmv(jhp, dx) + r_p[p]
            dz = w - sig_p * dt
            tau = np.maximum(o.tau_min, 1.0 - mup)
            a_p = _max_step(tp, dt, tau)
            a_z = _max_step(zp, dz, tau)
            theta0 = _rowsum(np.abs(r_p[p])) + _rowsum(np.abs(e[p]))
            phi0 = f[sp] - mup * _rowsum(np.log(tp))
            d_phi = _bdot(gf[p], dx) - mup * _rowsum(dt / tp)
            unset = np.isnan(theta_max[sp])
            theta_max[sp[unset]] = 1e4 * np.maximum(1.0, theta0[unset])
            theta_min[sp[unset]] = 1e-4 * np.maximum(1.0, theta0[unset])
            alpha = a_p.copy()
            augment = np.ones(p.size, bool)
            xs = x[sp]
            tiny = _rowmax(np.abs(dx)) <= 10 * np.finfo(float).eps * (1 + _rowmax(np.abs(xs)))
            searching = np.ones(p.size, bool)
            for _ in range(o.max_backtracks):
                q = np.flatnonzero(searching)
                if not q.size:
                    break
                xt = xs[q].copy()
                xt[:, free] = xs[q][:, free] + alpha[q, None] * dx[q]
                self.evals[self.sel[sp[q]]] += 1
                okp = self._point(xt, sp[q])
                qo = q[okp]
                if qo.size:
                    ft, gt, ct, jct = self._trial_values(sp[qo])
                    xo = xt[okp]
                    ht = rows.h(ct, xo[:, free], sp[qo])
                    et = rows.e(ct, sp[qo])
                    tt = np.maximum(tp[qo] + alpha[qo, None] * dt[qo], ht)
                    theta = _rowsum(np.abs(ht - tt)) + _rowsum(np.abs(et))
                    phi = ft - mup[qo] * _rowsum(np.log(tt))
                    fl = self.filt[sp[qo]]
                    blocked = ((theta[:, None] >= fl[:, :, 0]) & (phi[:, None] >= fl[:, :, 1])).any(
                        1
                    )
                    good = np.isfinite(phi) & (theta <= theta_max[sp[qo]]) & ~blocked
                    th0, ph0, dph, al = theta0[qo], phi0[qo], d_phi[qo], alpha[qo]
                    with np.errstate(invalid="ignore", over="ignore"):
                        switching = (dph < 0) & (al * np.abs(dph) ** 2.3 > th0**1.1)
                    armijo = phi <= ph0 + o.armijo * al * dph
                    case_f = switching & (th0 <= theta_min[sp[qo]])
                    acc_f = armijo | tiny[qo]
                    acc_h = (theta <= (1 - 1e-5) * th0) | (phi <= ph0 - 1e-8 * th0) | tiny[qo]
                    acc = good & np.where(case_f, acc_f, acc_h)
                    aug = np.where(case_f, False, ~(switching & armijo))
                    augment[qo[good]] = aug[good]
                    if self.lazy and acc.any():  # where the derivatives are undefined: shorter
                        acc[acc] = self._derivatives(sp[qo[acc]])
                        _f, gt, _c, jct = self._values(sp[qo])
                    for j in np.flatnonzero(acc):
                        i = qo[j]
                        new[p[i]] = (xo[j], ft[j], gt[j], ct[j], jct[j], ht[j], tt[j], alpha[i],
                                     a_z[i], dz[i], dy[i], augment[i], theta0[i], phi0[i])  # fmt: skip
                        searching[i] = False
                        accepted[p[i]] = True
                        pending[p[i]] = False
                        acc_attempt[p[i]] = attempt
                alpha[searching] /= 2
        # designs with no acceptable step: back to x; monotone from here, or the end
        bad = np.flatnonzero(~accepted)
        if bad.size:
            self._point(x[s[bad]], s[bad])
            for i in bad:
                si = s[i]
                if adaptive[si]:
                    adaptive[si] = False
                    n_filt[si] = 0
                    self.filt[si] = np.inf
                    mu[si] = max(o.tol / 10, float(t[si] @ z[si]) / max(rows.m, 1))
                else:
                    status[si] = SINGULAR_KKT if failure[i] else LINE_SEARCH_FAILED
                    done[si] = True
        for i, (xt, ft, gt, ct, jct, ht, tt, al, az, dz, dy, aug, th0, ph0) in new.items():
            si = s[i]
            if acc_attempt[i] == 0:
                delta_last[si] = delta_used[i]
            if aug:
                if n_filt[si] == self.filt.shape[1]:
                    grown = np.full((self.filt.shape[0], 2 * self.filt.shape[1], 2), np.inf)
                    grown[:, : self.filt.shape[1]] = self.filt
                    self.filt = grown
                self.filt[si, n_filt[si]] = ((1 - 1e-5) * th0, ph0 - 1e-8 * th0)
                n_filt[si] += 1
            x[si], f[si], g[si], c[si], jc[si], h[si] = xt, ft, gt, ct, jct, ht
            t[si] = tt
            zn = z[si] + az * dz
            z[si] = np.clip(zn, mu[si] / (1e10 * tt), 1e10 * mu[si] / tt)
            y[si] = y[si] + al * dy


def _solve(mats, rhs, rhs_e):
    """Per design, the condensed (or KKT) system's solution with ``_factorise``'s factors:
    (dx [k x n], dy [k x me]), as ``ipm._factorise``'s ``solve`` gives them."""
    if rhs_e.shape[1] == 0:
        dx = np.stack([lapack.dpotrs(c_, r_, lower=0)[0] for c_, r_ in zip(mats, rhs)])
        return dx, np.zeros((rhs.shape[0], 0))
    rr = np.concatenate([rhs, rhs_e], axis=1)
    sol = np.stack([lapack.dgetrs(f_[0], f_[1], r_)[0] for f_, r_ in zip(mats, rr)])
    return sol[:, : rhs.shape[1]], -sol[:, rhs.shape[1] :]


def _factorise(K, je, delta_last, delta_min, eye):
    """``ipm._factorise`` per design of a stack: the regularisation that makes the condensed
    (or KKT) matrix right; returns (ok, delta used, the factors: ``dpotrf``'s for ``dpotrs``
    or ``dgetrf``'s for ``dgetrs``, the LAPACK calls ``ipm._factorise`` makes, so that each
    design's factors are its unbatched ones)."""
    ns, n = K.shape[0], K.shape[1]
    me = je.shape[1]
    mats: list = [None] * ns
    ok = np.zeros(ns, bool)
    used = np.zeros(ns)
    delta = delta_min.astype(float).copy()
    todo = np.arange(ns)
    for _ in range(30):
        if not todo.size:
            break
        Kd = K[todo] + delta[todo][:, None, None] * eye
        good = np.zeros(todo.size, bool)
        if me == 0:
            for j in range(todo.size):
                c, info = lapack.dpotrf(Kd[j], lower=0, clean=0)
                if info == 0 and np.all(np.isfinite(c)):
                    mats[todo[j]], good[j] = c, True
        else:
            M = np.zeros((todo.size, n + me, n + me))
            M[:, :n, :n] = Kd
            M[:, :n, n:] = je[todo].transpose(0, 2, 1)
            M[:, n:, :n] = je[todo]
            M[:, n:, n:] = -1e-10 * np.eye(me)
            ev = np.linalg.eigvalsh(M)
            good = ((ev > 0).sum(axis=1) == n) & ((ev < 0).sum(axis=1) == me)
            for j in np.flatnonzero(good):
                lu, piv, _ = lapack.dgetrf(M[j])
                mats[todo[j]] = (lu, piv)
        g_idx = todo[good]
        ok[g_idx] = True
        used[g_idx] = delta[g_idx]
        todo = todo[~good]
        d, dl = delta[todo], delta_last[todo]
        d = np.where(d == 0.0, np.where(dl == 0.0, 1e-4, np.maximum(1e-20, dl / 3)),
                     d * np.where(dl != 0.0, 8.0, 100.0))  # fmt: skip
        delta[todo] = d
        todo = todo[d <= 1e40]
    return ok, used, mats
