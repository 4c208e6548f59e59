"""Nonlinear least squares with an exact Jacobian: Levenberg–Marquardt and its statistics.

Minimises ||r(theta)||^2 over named quantities, positive ones in log space (u = log theta, so the
step is relative and the estimate stays positive). The residual function returns the residuals
and their exact Jacobian with respect to theta (no finite differences here).

Statistics at the estimate (the Gauss–Newton linearisation): residual variance
s^2 = ||r||^2 / (m - p), covariance s^2 (J^T J)^-1 in the fitted coordinates, 95 % intervals
u +- t_{0.975, m-p} se (mapped back through exp for positive quantities), the correlation matrix,
and the eigen-analysis of the Fisher information F = J^T J / s^2 in the fitted coordinates
(relative for positive quantities): a quantity with a large share in an eigen-direction whose
eigenvalue is below ``null_ratio`` of the largest is not identifiable (the data do not tell that
combination apart), nor is one whose relative standard error exceeds ``max_relative_se``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["LeastSquaresFit", "levenberg_marquardt"]


@dataclass(frozen=True)
class LeastSquaresFit:
    """The result of :func:`levenberg_marquardt`.

    Attributes
    ----------
    names : tuple of str
        Fitted quantities.
    values, initial : dict
        Estimate and start, name -> value.
    ci95 : dict
        name -> (low, high) 95 % interval (NaN when there are no residual degrees of freedom or
        the quantity lies in a null direction of the Fisher information).
    standard_error : dict
        name -> standard error in the fitted coordinate (relative for positive quantities).
    correlation : ndarray, shape (p, p)
        Correlation matrix of the estimates.
    fisher_eigenvalues : ndarray, shape (p,)
        Eigenvalues of the Fisher information, ascending.
    fisher_eigenvectors : ndarray, shape (p, p)
        Their eigenvectors (columns).
    identifiable : dict
        name -> bool.
    why : dict
        name -> reason it is not identifiable (absent when it is).
    residuals : ndarray, shape (m,)
        Residuals at the estimate.
    initial_residuals : ndarray, shape (m,)
        Residuals at the start.
    residual_variance : float
        s^2 = ||r||^2 / (m - p) (NaN when m <= p).
    iterations : int
        Levenberg–Marquardt iterations.
    converged : bool
        Whether a stopping test (relative decrease, step size) was met.
    message : str
        How it stopped.
    positive : dict
        name -> whether it was fitted in log space.
    """

    names: tuple[str, ...]
    values: dict[str, float]
    initial: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    standard_error: dict[str, float]
    correlation: np.ndarray
    fisher_eigenvalues: np.ndarray
    fisher_eigenvectors: np.ndarray
    identifiable: dict[str, bool]
    why: dict[str, str]
    residuals: np.ndarray
    initial_residuals: np.ndarray
    residual_variance: float
    iterations: int
    converged: bool
    message: str
    positive: dict[str, bool] = field(default_factory=dict)


def _t975(dof: int) -> float:
    try:
        from scipy.stats import t

        return float(t.ppf(0.975, dof))
    except ImportError:  # pragma: no cover
        return 1.959964


def levenberg_marquardt(
    residual: Callable[[Mapping[str, float]], tuple[np.ndarray, np.ndarray]],
    initial: Mapping[str, float],
    *,
    positive: Sequence[str] = (),
    max_iterations: int = 30,
    rtol: float = 1e-8,
    null_ratio: float = 1e-8,
    max_relative_se: float = 0.5,
    max_log_step: float = 1.0,
    callback: Callable[[int, Mapping[str, float], float], None] | None = None,
) -> LeastSquaresFit:
    """Fit named quantities by Levenberg–Marquardt with the exact Jacobian.

    Parameters
    ----------
    residual : callable
        values (name -> value) -> (r, J): residuals, shape (m,), and dr/dtheta, shape (m, p), in
        the order of ``initial``.
    initial : mapping
        Start, name -> value.
    positive : sequence of str
        Names fitted in log space (must start positive).
    max_iterations : int
        Most iterations.
    rtol : float
        Stop when ||r||^2 falls by less than this fraction, or the step (in fitted coordinates)
        is below it.
    null_ratio : float
        Fisher eigenvalues below this fraction of the largest mark non-identifiable directions.
    max_relative_se : float
        A standard error above this (in the fitted coordinate) marks a quantity not identifiable.
    max_log_step : float
        Largest change of a log-space quantity per step (a factor e^max_log_step).
    callback : callable, optional
        Called as ``callback(iteration, values, sum_of_squares)`` after each accepted step.

    Returns
    -------
    LeastSquaresFit
    """
    names = tuple(initial)
    pos = np.array([n in set(positive) for n in names])
    th0 = np.array([float(initial[n]) for n in names])
    if np.any(th0[pos] <= 0):
        raise ValueError("a quantity fitted in log space must start positive")

    def to_theta(u):
        return np.where(pos, np.exp(np.where(pos, u, 0.0)), u)

    def evaluate(u):
        th = to_theta(u)
        r, J = residual(dict(zip(names, th.tolist(), strict=True)))
        r, J = np.asarray(r, float), np.asarray(J, float)
        return r, J * np.where(pos, th, 1.0)[None, :]  # chain rule to the fitted coordinates

    u = np.where(pos, np.log(np.where(pos, th0, 1.0)), th0)
    r, J = evaluate(u)
    r0 = r.copy()
    cost = float(r @ r)
    lam = 1e-3
    it, converged = 0, False
    message = "iteration limit" if max_iterations > 0 else "no iterations: the start's residuals"
    if not math.isfinite(cost):
        max_iterations = 0
        message = "the residuals at the start are not all finite (no solution there)"
    for it in range(1, max_iterations + 1):  # noqa: B007
        A, g = J.T @ J, J.T @ r
        D = np.diag(np.maximum(np.diag(A), 1e-12 * max(np.diag(A).max(), 1e-300)))
        accepted = False
        for _ in range(12):
            try:
                step = -np.linalg.solve(A + lam * D, g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            big = float(np.abs(step[pos]).max(initial=0.0))
            if big > max_log_step:  # at most a factor e^max_log_step per step
                step = step * (max_log_step / big)
            un = u + step
            try:
                rn, Jn = evaluate(un)
            except (
                ArithmeticError,
                np.linalg.LinAlgError,
                ValueError,
                RuntimeError,
                NotImplementedError,
            ):  # fmt: skip  (no orbit there: a smaller step)
                lam *= 10
                continue
            cn = float(rn @ rn) if np.all(np.isfinite(rn)) else math.inf
            if cn < cost:
                accepted = True
                break
            lam *= 10
        if not accepted:
            converged, message = True, "no step lowers the sum of squares further"
            break
        small_step = float(np.abs(step).max()) < rtol
        small_drop = (cost - cn) <= rtol * cost
        u, r, J, cost = un, rn, Jn, cn
        lam = max(lam / 10, 1e-12)
        if callback is not None:
            callback(it, dict(zip(names, to_theta(u).tolist(), strict=True)), cost)
        if small_step or small_drop:
            converged, message = True, "converged"
            break
    th = to_theta(u)
    m, p = r.size, len(names)
    dof = m - p
    s2 = cost / dof if dof > 0 else math.nan
    A = J.T @ J
    w, V = np.linalg.eigh(A / s2 if dof > 0 and s2 > 0 else A)
    cutoff = null_ratio * max(float(w.max()), 1e-300)
    null = w <= cutoff
    cov = np.full((p, p), np.nan)
    if dof > 0:
        inv_w = np.where(null, 0.0, 1.0 / np.where(null, 1.0, w))
        cov = (V * inv_w) @ V.T  # pseudo-inverse of the Fisher information
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    tq = _t975(dof) if dof > 0 else math.nan
    values = dict(zip(names, th.tolist(), strict=True))
    ci, ident, why, sed = {}, {}, {}, {}
    for i, n in enumerate(names):
        reasons = []
        share = np.abs(V[i, null])
        if null.any() and share.max(initial=0.0) > 0.3:
            partners = [names[k] for k in range(p) if k != i and np.abs(V[k, null]).max() > 0.3]
            reasons.append(
                "the data do not determine it"
                + (f" apart from {', '.join(partners)}" if partners else "")
                + f" (Fisher information eigenvalue {w[null].min():.2g} of largest {w.max():.2g})"
            )
        if dof <= 0:
            reasons.append(f"{m} residuals for {p} quantities: no residual degrees of freedom")
        elif se[i] > max_relative_se:
            kind = "relative standard error" if pos[i] else "standard error"
            reasons.append(f"{kind} {se[i]:.0%} above {max_relative_se:.0%}")
        ident[n] = not reasons
        if reasons:
            why[n] = "; ".join(reasons)
        sed[n] = float(se[i]) if dof > 0 else math.nan
        in_null = bool(null.any() and share.max(initial=0.0) > 0.3)
        if dof > 0 and not in_null:  # (wide when poorly determined; flagged in ``why``)
            lo, hi = u[i] - tq * se[i], u[i] + tq * se[i]
            ci[n] = (math.exp(lo), math.exp(hi)) if pos[i] else (float(lo), float(hi))
        else:
            ci[n] = (math.nan, math.nan)
    return LeastSquaresFit(
        names=names,
        values=values,
        initial={n: float(initial[n]) for n in names},
        ci95=ci,
        standard_error=sed,
        correlation=corr,
        fisher_eigenvalues=w,
        fisher_eigenvectors=V,
        identifiable=ident,
        why=why,
        residuals=r,
        initial_residuals=r0,
        residual_variance=s2,
        iterations=it,
        converged=converged,
        message=message,
        positive={n: bool(pos[i]) for i, n in enumerate(names)},
    )
