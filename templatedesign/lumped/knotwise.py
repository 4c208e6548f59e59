"""Exact derivatives of a knot-separable NLP, derived for one knot and assembled by constant maps.

The design NLP (paper eq. 21, :mod:`templatedesign.design.problem`) has the form::

    f(x) = sum_k f_k(x[I_k]) + f_G(x[I_G], M)          M = sum_k m_k(x[I_k])
    g(x) = [g_0(x[I_0]); ...; g_{N-1}(x[I_{N-1}]); g_G(x[I_G], M)]

where every knot k uses the *same* functions (the template enters as knot data), ``I_k`` are the
decision variables knot k sees (the design, the slacks and the perturbation at knots k-1, k, k+1)
and ``M`` are a few sums over the knots (cycle means of the outputs, the log-sum-exp peak).

Deriving the constraint Jacobian and the Hessian of the Lagrangian of the whole expression graph
costs about half a second for N = 80, and almost all of it repeats one knot's derivation N times.
Here each derivative is derived once, for one knot (a function of a dozen variables) and once for
the global part, then evaluated at all knots by ``Function.map`` and scattered into the NLP's
sparse Jacobian and Hessian by constant sparse matrices (entries that several knots share, such
as the design-design block of the Hessian, are summed). The chain rule through the sums ``M``::

    d g_G / dx   = dg_G/dx_G P_G + dg_G/dM sum_k dm_k/dx
    grad f       = sum_k P_k' grad(f_k + mu_f' m_k) + P_G' grad_G f_G,      mu_f = df_G/dM
    hess L       = sum_k P_k' hess(sigma f_k + lam_k' g_k + mu' m_k) P_k + W' hess_G(l_G) W

with ``l_G = sigma f_G + lam_G' g_G``, ``mu = dl_G/dM`` and ``W = d(x_G, M)/dx``; when ``l_G`` is
affine in ``M`` (the usual case: mean lift enters the lift constraint linearly) the last term
involves ``x_G`` only and keeps the Hessian as sparse as the knots make it.

The result is a set of functions with the signatures IPOPT's CasADi interface expects
(``grad_f``, ``jac_g``, ``hess_lag``), passed to ``nlpsol`` so that it derives nothing itself.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

__all__ = ["KnotSeparable"]


def _scatter(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
    """Sparsity of ``shape`` with entries (rows[i], cols[i]) and the matrix A mapping the source
    values (one per triplet, duplicates summed) to the sparsity's nonzeros."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    key = cols * shape[0] + rows  # column-major order = CasADi's nonzero order
    uniq, inv = np.unique(key, return_inverse=True)
    sp = ca.Sparsity.triplet(
        shape[0], shape[1], (uniq % shape[0]).tolist(), (uniq // shape[0]).tolist()
    )
    n_src = len(rows)
    A = ca.DM(
        ca.Sparsity.triplet(len(uniq), n_src, inv.ravel().tolist(), list(range(n_src))),
        np.ones(n_src),
    )
    return sp, A


def _nz(expr: ca.SX) -> ca.SX:
    """The structural nonzeros of ``expr`` as a column."""
    return expr.nz[:] if expr.nnz() else ca.SX.zeros(0, 1)


def _triplet(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    r, c = sp.get_triplet()
    return np.asarray(r, dtype=np.int64), np.asarray(c, dtype=np.int64)


class KnotSeparable:
    """A knot-separable NLP and its exactly derived, structure-exploiting derivative functions.

    Parameters
    ----------
    knot : casadi.Function
        ``(xk[d], tk[e], theta, phi) -> (f_k[1], g_k[r], m_k[nm], ...)``, SX, where ``phi`` are
        quantities shared by all knots, ``phi = shared(xg, theta)`` (without ``shared``, ``knot``
        has the first three inputs only). Outputs after the third are per-knot results that
        :meth:`expressions` returns along with f and g.
    glob : casadi.Function
        ``(xg[dg], M[nm], theta) -> (f_G[1], g_G[rG])``, SX.
    knot_index : ndarray of int, shape (N, d)
        Decision-vector index of each local variable of each knot.
    glob_index : ndarray of int, shape (dg,)
        Decision-vector index of each global variable.
    knot_theta : ndarray of int, shape (N, e)
        Parameter-vector index of each knot datum.
    n_x, n_theta : int
        Sizes of the decision and parameter vectors.
    shared : casadi.Function, optional
        ``(xg, theta) -> phi``: what every knot needs of the global variables (the lumped vectors
        f(p) of the design problem). The whole-cycle expressions compute it once; the per-knot
        derivatives are taken of the composition ``knot(xk, tk, theta, shared(xg(xk), theta))``.
    """

    def __init__(
        self,
        knot: ca.Function,
        glob: ca.Function,
        knot_index: np.ndarray,
        glob_index: np.ndarray,
        knot_theta: np.ndarray,
        n_x: int,
        n_theta: int,
        shared: ca.Function | None = None,
    ) -> None:
        self.glob, self.shared, self.knot_shared = glob, shared, knot
        self.I = np.asarray(knot_index, dtype=np.int64)
        self.Ig = np.asarray(glob_index, dtype=np.int64)
        # a variable seen twice by one knot would make an off-diagonal local Hessian entry land
        # on a global diagonal entry (counted once, not twice): refuse (N >= 3 for k-1, k, k+1)
        if any(len(set(row.tolist())) < len(row) for row in self.I):
            raise ValueError("a knot sees one decision variable twice (too few knots?)")
        xk = ca.SX.sym("xk", self.I.shape[1])
        tk, th = ca.SX.sym("tk", knot.size1_in(1)), ca.SX.sym("theta", n_theta)
        if shared is not None:  # the knot as a function of its own variables only
            local = {int(j): a for a, j in enumerate(self.I[0])}
            if not all(int(j) in local for j in self.Ig):
                raise ValueError("with shared quantities every knot must see the global variables")
            pos = [local[int(j)] for j in self.Ig]
            if not np.array_equal(self.I[:, pos], np.tile(self.Ig, (len(self.I), 1))):
                raise ValueError("the global variables must sit at the same place in every knot")
            xg = xk[pos]
            outs = knot(xk, tk, th, shared(xg, th))
        else:
            outs = knot(xk, tk, th)
        self.knot = ca.Function("knot", [xk, tk, th], outs[:3])  # extra outputs: expressions()
        self.T = np.asarray(knot_theta, dtype=np.int64)
        self.N, self.d = self.I.shape
        self.n_x, self.n_theta = n_x, n_theta
        self.r = knot.size1_out(1)
        self.nm = knot.size1_out(2)
        self.rG = glob.size1_out(1)
        self.n_g = self.N * self.r + self.rG
        self._derive()

    # ------------------------------------------------------------------ one-knot derivatives
    def _derive(self) -> None:
        d, e, nm, r, rG = self.d, self.T.shape[1], self.nm, self.r, self.rG
        dg = len(self.Ig)
        xk, tk, th = ca.SX.sym("xk", d), ca.SX.sym("tk", e), ca.SX.sym("theta", self.n_theta)
        fk, gk, mk = self.knot(xk, tk, th)
        mu = ca.SX.sym("mu", nm)
        sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", r)

        self.k_m = ca.Function("knot_m", [xk, tk, th], [mk])
        self.k_grad = ca.Function(
            "knot_grad", [xk, tk, th, mu], [fk, ca.gradient(fk + ca.dot(mu, mk), xk)]
        )
        Jg, Jm = ca.jacobian(gk, xk), ca.jacobian(mk, xk)
        self.sp_jg, self.sp_jm = Jg.sparsity(), Jm.sparsity()
        self.k_jac = ca.Function("knot_jac", [xk, tk, th], [gk, _nz(Jg), mk, _nz(Jm)])
        Hk = ca.triu(ca.hessian(sigma * fk + ca.dot(lam, gk) + ca.dot(mu, mk), xk)[0])
        self.sp_hk = Hk.sparsity()
        self.k_hess = ca.Function("knot_hess", [xk, tk, th, sigma, lam, mu], [_nz(Hk)])

        xg, M = ca.SX.sym("xg", dg), ca.SX.sym("M", nm)
        fG, gG = self.glob(xg, M, th)
        self.g_grad = ca.Function(
            "glob_grad", [xg, M, th], [fG, ca.gradient(fG, xg), ca.gradient(fG, M)]
        )
        JGx, JGm = ca.jacobian(gG, xg), ca.jacobian(gG, M)
        self.sp_jgx = JGx.sparsity()
        self.g_jac = ca.Function("glob_jac", [xg, M, th], [gG, _nz(JGx), JGm])
        lamG = ca.SX.sym("lam", rG)
        lG = sigma * fG + ca.dot(lamG, gG)
        z = ca.vertcat(xg, M)
        HG = ca.hessian(lG, z)[0]
        # affine in M: no second derivative involves M, so W' HG W reduces to the x_G block
        self.affine_in_M = HG[:, dg:].nnz() == 0
        HGx = ca.triu(HG[:dg, :dg]) if self.affine_in_M else HG
        self.sp_hg = HGx.sparsity()
        self.g_hess = ca.Function(
            "glob_hess", [xg, M, th, sigma, lamG], [ca.gradient(lG, M), _nz(HGx)]
        )
        self._maps()

    # ------------------------------------------------------------------ constant maps
    def _maps(self) -> None:
        N, r, rG, n_x = self.N, self.r, self.rG, self.n_x
        I, Ig = self.I, self.Ig
        knots = np.arange(N)
        # gradient: local entry a of knot k -> x index I[k, a]; global b -> Ig[b]
        self.sp_grad_k, self.A_grad_k = _scatter(I.ravel(), np.zeros(I.size), (n_x, 1))
        self.sp_grad_g, self.A_grad_g = _scatter(Ig, np.zeros(len(Ig)), (n_x, 1))
        # Jacobian, knot rows: local nonzero (i, j) of knot k -> (k r + i, I[k, j])
        ri, cj = _triplet(self.sp_jg)
        rows = (knots[:, None] * r + ri[None, :]).ravel()
        cols = I[:, cj].ravel()
        self.sp_jk, self.A_jk = _scatter(rows, cols, (N * r, n_x))
        # Jacobian of the sums M: local nonzero (i, j) of knot k -> (i, I[k, j]), summed over k
        mi, mj = _triplet(self.sp_jm)
        self.sp_jM, self.A_jM = _scatter(np.tile(mi, N), I[:, mj].ravel(), (self.nm, n_x))
        # Jacobian, global rows
        gi, gj = _triplet(self.sp_jgx)
        self.sp_jG, self.A_jG = _scatter(gi, Ig[gj], (rG, n_x))
        # Hessian, knot terms: local upper entry (a, b) -> (min, max) of (I[k, a], I[k, b])
        ha, hb = _triplet(self.sp_hk)
        ga, gb = I[:, ha].ravel(), I[:, hb].ravel()
        self.sp_hk_x, self.A_hk = _scatter(np.minimum(ga, gb), np.maximum(ga, gb), (n_x, n_x))
        if self.affine_in_M:
            a, b = _triplet(self.sp_hg)
            ga, gb = Ig[a], Ig[b]
            self.sp_hg_x, self.A_hg = _scatter(np.minimum(ga, gb), np.maximum(ga, gb), (n_x, n_x))
        # selection of the global variables, W = [P_G; dM/dx]
        self.P_G = ca.DM(
            ca.Sparsity.triplet(len(Ig), n_x, list(range(len(Ig))), Ig.tolist()),
            np.ones(len(Ig)),
        )

    # ------------------------------------------------------------------ evaluation graphs
    def gather(self, x, th):
        """Per-knot variables (d x N), per-knot data (e x N) and the global variables.

        Parameters
        ----------
        x, th : casadi.SX or casadi.MX
            Decision and parameter vectors.
        """
        N, d = self.N, self.d
        Xk = ca.reshape(x[self.I.ravel().tolist()], d, N)
        Tk = ca.reshape(th[self.T.ravel().tolist()], self.T.shape[1], N)
        return Xk, Tk, x[self.Ig.tolist()]

    def _sums(self, Xk, Tk, th):
        if not self.nm:
            return type(Xk).zeros(0, 1)
        return ca.sum2(self.k_m.map(self.N)(Xk, Tk, th))

    def expressions(self, x, th) -> tuple[Any, Any]:
        """Objective and constraints as expressions of ``x`` and ``th``.

        Parameters
        ----------
        x, th : casadi.SX or casadi.MX
            Decision and parameter vectors.

        Returns
        -------
        f, g, extra
            Objective, constraints, and the knot function's outputs after the third (one column
            per knot), computed along with them.
        """
        Xk, Tk, xg = self.gather(x, th)
        if self.shared is None:
            fk, gk, mk, *extra = self.knot_shared.map(self.N)(Xk, Tk, th)
        else:  # shared quantities once, not at every knot
            fk, gk, mk, *extra = self.knot_shared.map(self.N)(Xk, Tk, th, self.shared(xg, th))
        M = ca.sum2(mk) if self.nm else type(x).zeros(0, 1)
        fG, gG = self.glob(xg, M, th)
        return ca.sum2(fk) + fG, ca.vertcat(ca.vec(gk), gG), extra

    def functions(self, hessian: bool = True) -> dict[str, ca.Function]:
        """``grad_f``, ``jac_g`` and (with ``hessian``) ``hess_lag`` for ``nlpsol``'s options.

        Parameters
        ----------
        hessian : bool
            Also build the Hessian of the Lagrangian (not needed with a limited-memory Hessian).
        """
        N = self.N
        x, th = ca.MX.sym("x", self.n_x), ca.MX.sym("p", self.n_theta)
        Xk, Tk, xg = self.gather(x, th)
        M = self._sums(Xk, Tk, th)

        fG, dfG_x, dfG_M = self.g_grad(xg, M, th)
        fk, gk = self.k_grad.map(N)(Xk, Tk, th, dfG_M)
        grad = ca.MX(self.sp_grad_k, ca.mtimes(self.A_grad_k, ca.vec(gk)))
        grad = grad + ca.MX(self.sp_grad_g, ca.mtimes(self.A_grad_g, dfG_x))
        out = {
            "grad_f": ca.Function(
                "nlp_grad_f",
                [x, th],
                [ca.sum2(fk) + fG, ca.densify(grad)],
                ["x", "p"],
                ["f", "grad_f_x"],
            )
        }

        gk, Jgk, mk, Jmk = self.k_jac.map(N)(Xk, Tk, th)
        gG, JGx, JGm = self.g_jac(xg, M, th)
        JM = ca.MX(self.sp_jM, ca.mtimes(self.A_jM, ca.vec(Jmk)))
        J_glob = ca.MX(self.sp_jG, ca.mtimes(self.A_jG, JGx))
        if self.nm:
            J_glob = J_glob + ca.mtimes(JGm, JM)
        J_knots = ca.MX(self.sp_jk, ca.mtimes(self.A_jk, ca.vec(Jgk)))
        out["jac_g"] = ca.Function(
            "nlp_jac_g",
            [x, th],
            [ca.vertcat(ca.vec(gk), gG), ca.vertcat(J_knots, J_glob)],
            ["x", "p"],
            ["g", "jac_g_x"],
        )
        if not hessian:
            return out

        sigma, lam = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.n_g)
        lam_k = ca.reshape(lam[: N * self.r], self.r, N)
        lam_G = lam[N * self.r :]
        mu, HG = self.g_hess(xg, M, th, sigma, lam_G)
        Hk = self.k_hess.map(N)(Xk, Tk, th, sigma, lam_k, mu)
        H = ca.MX(self.sp_hk_x, ca.mtimes(self.A_hk, ca.vec(Hk)))
        if self.affine_in_M:
            H = H + ca.MX(self.sp_hg_x, ca.mtimes(self.A_hg, HG))
        else:
            W = ca.vertcat(ca.MX(self.P_G), JM)
            H = H + ca.triu(ca.mtimes(W.T, ca.mtimes(ca.MX(self.sp_hg, HG), W)))
        out["hess_lag"] = ca.Function(
            "nlp_hess_l",
            [x, th, sigma, lam],
            [H],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        )
        return out

    def projected_hessian(self, n_dir: int) -> ca.Function:
        """``V' (hess L) V`` for ``n_dir`` directions V, by forward-over-reverse products per knot.

        The Hessian of the Lagrangian is never formed: at every knot the reverse-mode gradient of
        ``sigma f_k + lam_k' g_k + mu' m_k`` is differentiated forward along the knot's rows of V
        (``jtimes``), the global part likewise along ``W V`` with ``W = d(x_G, M)/dx``; the
        products are summed over the knots. It equals the projection of :meth:`functions`'
        ``hess_lag`` to rounding. Measured for the SDAB (N = 80, n_dir = 8, compiled): 3.4 ms per
        evaluation against 0.3 ms for ``hess_lag`` itself, since a knot sees d = 11 variables and
        8 directions of forward-over-reverse cost 14319 instructions against the 4464 of the
        knot's whole Hessian (``benchmarks/projected_hessian.py``); the reduced path keeps
        ``hess_lag``.

        Parameters
        ----------
        n_dir : int
            Number of directions (columns of V).

        Returns
        -------
        casadi.Function
            ``(x, p, lam_f, lam_g, V) -> R`` with V [n_x x n_dir] and R [n_dir x n_dir].
        """
        N, d, nm, r, rG = self.N, self.d, self.nm, self.r, self.rG
        dg = len(self.Ig)
        xk, tk = ca.SX.sym("xk", d), ca.SX.sym("tk", self.T.shape[1])
        th = ca.SX.sym("theta", self.n_theta)
        fk, gk, mk = self.knot(xk, tk, th)
        mu, sigma, lam = ca.SX.sym("mu", nm), ca.SX.sym("sigma"), ca.SX.sym("lam", r)
        Vk = ca.SX.sym("Vk", d, n_dir)
        grad_k = ca.gradient(sigma * fk + ca.dot(lam, gk) + ca.dot(mu, mk), xk)
        k_proj = ca.Function(
            "knot_proj",
            [xk, tk, th, sigma, lam, mu, Vk],
            [ca.vec(Vk.T @ ca.jtimes(grad_k, xk, Vk))],
        )
        xg, M, lamG = ca.SX.sym("xg", dg), ca.SX.sym("M", nm), ca.SX.sym("lam", rG)
        fG, gG = self.glob(xg, M, th)
        lG = sigma * fG + ca.dot(lamG, gG)
        z, Wz = ca.vertcat(xg, M), ca.SX.sym("Wz", dg + nm, n_dir)
        g_proj = ca.Function(
            "glob_proj",
            [xg, M, th, sigma, lamG, Wz],
            [ca.gradient(lG, M), Wz.T @ ca.jtimes(ca.gradient(lG, z), z, Wz)],
        )
        x, p = ca.MX.sym("x", self.n_x), ca.MX.sym("p", self.n_theta)
        s, L, V = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.n_g), ca.MX.sym("V", self.n_x, n_dir)
        Xk, Tk, xgm = self.gather(x, p)
        Mm = self._sums(Xk, Tk, p)
        WV = V[self.Ig.tolist(), :]
        if nm:
            _gk, _Jgk, _mk, Jmk = self.k_jac.map(N)(Xk, Tk, p)
            JM = ca.MX(self.sp_jM, ca.mtimes(self.A_jM, ca.vec(Jmk)))
            WV = ca.vertcat(WV, ca.mtimes(JM, V))
        mu_v, RG = g_proj(xgm, Mm, p, s, L[N * r :], WV)
        Vks = ca.horzcat(*[V[self.I[k].tolist(), :] for k in range(N)])
        Rk = k_proj.map(N)(Xk, Tk, p, s, ca.reshape(L[: N * r], r, N), mu_v, Vks)
        R = ca.reshape(ca.sum2(Rk), n_dir, n_dir) + RG
        return ca.Function(
            "nlp_projected_hess", [x, p, s, L, V], [R], ["x", "p", "lam_f", "lam_g", "V"], ["R"]
        )
