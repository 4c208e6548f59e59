"""Forward simulation: periodic steady states of a model under a periodic actuator force.

The full model (its own transmission series, no template, no perturbation) is driven by a
periodic force given as a trigonometric series. One period is integrated with a fixed-step
fourth-order Runge–Kutta scheme compiled as a CasADi loop; the periodic orbit is found by a few
periods of plain simulation followed by Newton's method on the period map (shooting), with the
period map's exact Jacobian from CasADi. The step count is chosen from the stiffness of the
linearised dynamics.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .lumped import compiled_functions
from .metrics import cycle_metrics
from .model import Model

__all__ = ["PeriodicDrive", "SteadyState", "periodic_steady_state", "simulate"]

_HARMONIC_BUCKETS = (1, 8, 24, 48, 96)


@dataclass(frozen=True)
class PeriodicDrive:
    """Periodic actuator force u_j(t) = sum_k a_kj cos(k w t) + b_kj sin(k w t), w = 2 pi / T.

    Parameters
    ----------
    period : float
        Period T [ms].
    cos, sin : ndarray, shape (H + 1, n_actuated)
        Coefficients [mN] of harmonics 0..H (``sin[0]`` is ignored).
    """

    period: float
    cos: np.ndarray
    sin: np.ndarray

    @classmethod
    def sinusoid(cls, amplitude: float, frequency_hz: float, phase: float = 0.0) -> PeriodicDrive:
        """u(t) = amplitude sin(2 pi f t + phase) [mN], one actuator.

        Parameters
        ----------
        amplitude : float
            Force amplitude [mN].
        frequency_hz : float
            Frequency [Hz].
        phase : float
            Phase [rad].
        """
        c = np.zeros((2, 1))
        s = np.zeros((2, 1))
        c[1, 0] = amplitude * np.sin(phase)
        s[1, 0] = amplitude * np.cos(phase)
        return cls(1000.0 / frequency_hz, c, s)

    @classmethod
    def from_samples(cls, u: np.ndarray, period: float) -> PeriodicDrive:
        """Trigonometric interpolation of N uniform samples u_k = u(k T / N) (exact at the knots).

        Parameters
        ----------
        u : ndarray, shape (N,) or (N, n_actuated)
            Force samples [mN].
        period : float
            Period T [ms].
        """
        u = np.asarray(u, dtype=float)
        u = u[:, None] if u.ndim == 1 else u
        n = u.shape[0]
        spec = np.fft.rfft(u, axis=0) / n
        c = 2 * spec.real
        s = -2 * spec.imag
        c[0] /= 2
        if n % 2 == 0:
            c[-1] /= 2
            s[-1] = 0.0
        return cls(float(period), c, s)

    @property
    def harmonics(self) -> int:
        """Highest harmonic H."""
        return self.cos.shape[0] - 1

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Force at times ``t`` [ms], shape (len(t), n_actuated) [mN]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.arange(self.cos.shape[0])
        arg = 2 * np.pi / self.period * np.outer(t, k)
        return np.cos(arg) @ self.cos + np.sin(arg) @ self.sin

    def padded(self, harmonics: int) -> tuple[np.ndarray, np.ndarray]:
        """Coefficients padded with zeros to ``harmonics``.

        Parameters
        ----------
        harmonics : int
            Highest harmonic of the padded coefficients (at least :attr:`harmonics`).

        Returns
        -------
        (ndarray, ndarray)
            ``cos`` and ``sin`` coefficients, shape (harmonics + 1, n_actuated) [mN].
        """
        c = np.zeros((harmonics + 1, self.cos.shape[1]))
        s = np.zeros_like(c)
        c[: self.cos.shape[0]] = self.cos
        s[: self.sin.shape[0]] = self.sin
        return c, s


@dataclass(frozen=True)
class SteadyState:
    """One period of a simulated periodic steady state.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Times [ms] from 0 to T (exclusive).
    q, dq : ndarray, shape (M, n)
        Positions and velocities [unit, unit/ms].
    u : ndarray, shape (M, n_actuated)
        Actuator force [mN].
    outputs : dict of ndarray
        The model's outputs (e.g. ``lift`` [mN]) along the cycle.
    period : float
        Period T [ms].
    converged : bool
        Whether the periodicity residual met the tolerance.
    residual : float
        max |x(T) - x(0)| of the final orbit.
    iterations : int
        Shooting (Newton) iterations used.
    steps : int
        Fixed RK4 steps per period.
    info : dict
        Free-form diagnostics.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray
    outputs: dict[str, np.ndarray]
    period: float
    converged: bool
    residual: float
    iterations: int
    steps: int
    info: dict = field(default_factory=dict)

    def amplitude(self, j: int) -> float:
        """Half the peak-to-peak excursion of coordinate ``j`` [unit].

        Parameters
        ----------
        j : int
            Coordinate index.
        """
        return float((self.q[:, j].max() - self.q[:, j].min()) / 2)


_MAPS: dict = {}


def _period_map(model: Model, steps: int, harmonics: int):
    key = (model.content_hash, steps, harmonics)
    if key not in _MAPS:
        _MAPS[key] = _build_period_map(model, steps, harmonics)
    return _MAPS[key]


def _build_period_map(model: Model, steps: int, harmonics: int):
    fns = compiled_functions(model)
    n, na = model.n, len(model.actuated_indices)
    x = ca.SX.sym("x", 2 * n + 1)
    p = ca.SX.sym("p", len(model.param_names))
    c = ca.SX.sym("c", len(model.runtime_constant_names))
    A = ca.SX.sym("A", harmonics + 1, na)
    B = ca.SX.sym("B", harmonics + 1, na)
    w = ca.SX.sym("w")
    h = ca.SX.sym("h")

    def rhs(xx):
        t = xx[2 * n]
        k = ca.DM(np.arange(harmonics + 1)).T
        u = ca.mtimes(ca.cos(w * t * k), A) + ca.mtimes(ca.sin(w * t * k), B)
        acc = fns["ddq"](xx[:n], xx[n : 2 * n], u.T, p, c)
        return ca.vertcat(xx[n : 2 * n], acc, 1)

    k1 = rhs(x)
    k2 = rhs(x + h / 2 * k1)
    k3 = rhs(x + h / 2 * k2)
    k4 = rhs(x + h * k3)
    step = ca.Function("rk4", [x, p, c, A, B, w, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    acc = step.mapaccum("period", steps)
    X0 = ca.MX.sym("x0", 2 * n + 1)
    args = [ca.MX.sym(nm, s.sparsity()) for nm, s in zip("pcABwh", (p, c, A, B, w, h))]
    Xs = acc(X0, *args)
    xT = Xs[:, -1]
    traj = ca.Function("traj", [X0, *args], [ca.horzcat(X0, Xs[:, :-1])])
    jac = ca.Function("period_jacobian", [X0, *args], [xT, ca.jacobian(xT, X0)])
    lin = ca.Function("linearised_rhs", [x, p, c, A, B, w], [ca.jacobian(rhs(x), x)])
    return traj, jac, lin


def _choose_steps(lin, x_guesses, args, period: float, min_steps: int) -> int:
    lam = 0.0
    for xg in x_guesses:
        J = np.array(lin(xg, *args[:-1]))
        lam = max(lam, float(np.abs(np.linalg.eigvals(J)).max()))
    needed = period * lam / 0.8  # h |lambda| <= 0.8: stable and accurate for RK4
    steps = min_steps
    while steps < needed:
        steps *= 2
    return steps


def periodic_steady_state(
    model: Model,
    params: Mapping[str, float],
    drive: PeriodicDrive,
    *,
    x0: np.ndarray | None = None,
    min_steps: int = 320,
    transient_periods: int = 6,
    newton_iterations: int = 20,
    tol: float = 1e-9,
) -> SteadyState:
    """Find the periodic steady state of ``model`` driven by ``drive``.

    Parameters
    ----------
    model : Model
        The model.
    params : mapping
        Design parameter (and runtime constant) values by name.
    drive : PeriodicDrive
        Periodic actuator force [mN].
    x0 : ndarray, shape (2 n,), optional
        Initial guess of the state (q, dq) at t = 0.
    min_steps : int
        Minimum RK4 steps per period (doubled until the step resolves the fastest mode).
    transient_periods : int
        Periods simulated before the Newton iterations.
    newton_iterations : int
        Maximum shooting iterations.
    tol : float
        Periodicity tolerance on max |x(T) - x(0)| (positions [unit], velocities [unit/ms]).

    Returns
    -------
    SteadyState
    """
    n = model.n
    H = next((b for b in _HARMONIC_BUCKETS if b >= drive.harmonics), drive.harmonics)
    A, B = drive.padded(H)
    p = model.param_vector({k: v for k, v in params.items() if k in model.param_names})
    c = model.constant_vector(params)
    w = 2 * np.pi / drive.period
    x = np.zeros(2 * n + 1) if x0 is None else np.concatenate([np.asarray(x0, float), [0.0]])
    _, _, lin = _period_map(model, min_steps, H)
    args = [p, c, A, B, w]
    steps = _choose_steps(lin, [x, np.zeros(2 * n + 1)], [*args, 0.0], drive.period, min_steps)
    traj, jac, _ = _period_map(model, steps, H)
    args = [p, c, A, B, w, drive.period / steps]
    resid = np.inf
    it = 0
    for _ in range(transient_periods):
        xT, _J = jac(x, *args)
        xT = np.array(xT).ravel()
        resid = float(np.abs(xT[: 2 * n] - x[: 2 * n]).max())
        x = np.concatenate([xT[: 2 * n], [0.0]])
        if resid < 1e-3:
            break
    for it in range(1, newton_iterations + 1):  # noqa: B007
        xT, J = jac(x, *args)
        xT = np.array(xT).ravel()
        r = xT[: 2 * n] - x[: 2 * n]
        resid = float(np.abs(r).max())
        if not np.isfinite(resid):
            break
        if resid <= tol:
            break
        M = np.array(J)[: 2 * n, : 2 * n] - np.eye(2 * n)
        try:
            dx = np.linalg.solve(M, -r)
        except np.linalg.LinAlgError:
            dx = r
        x = np.concatenate([x[: 2 * n] + dx, [0.0]])
    X = np.array(traj(x, *args))
    t = np.arange(steps) * drive.period / steps
    q, dq = X[:n].T, X[n : 2 * n].T
    u = drive(t)
    out_fn = compiled_functions(model)["outputs"]
    names = list(model.output_exprs)
    outputs: dict[str, np.ndarray] = {}
    if names:
        vals = np.array(out_fn.map(steps)(q.T, dq.T, p, c))
        outputs = {nm: vals[i] for i, nm in enumerate(names)}
    return SteadyState(
        t=t,
        q=q,
        dq=dq,
        u=u,
        outputs=outputs,
        period=drive.period,
        converged=bool(np.isfinite(resid) and resid <= max(tol, 1e-7)),
        residual=resid,
        iterations=it,
        steps=steps,
    )


def steady_state_metrics(model: Model, params: Mapping[str, float], ss: SteadyState) -> dict:
    """Cycle metrics of a steady state (see :func:`templatedesign.metrics.cycle_metrics`)."""
    return cycle_metrics(
        model, params, q=ss.q, dq=ss.dq, u=ss.u, outputs=ss.outputs, period=ss.period
    )


def simulate(
    model: Model,
    params: Mapping[str, float],
    *,
    frequency_hz: float,
    amplitude: float,
    phase: float = 0.0,
) -> tuple[SteadyState, dict]:
    """Steady state under a sinusoidal actuator force, and its metrics.

    Parameters
    ----------
    model : Model
        The model.
    params : mapping
        Design values by name.
    frequency_hz : float
        Drive frequency [Hz].
    amplitude : float
        Force amplitude [mN].
    phase : float
        Drive phase [rad].

    Returns
    -------
    (SteadyState, dict)
        The cycle and :func:`steady_state_metrics` of it.
    """
    drive = PeriodicDrive.sinusoid(amplitude, frequency_hz, phase)
    ss = periodic_steady_state(model, params, drive)
    return ss, steady_state_metrics(model, params, ss)
