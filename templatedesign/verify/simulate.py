"""Forward simulation: periodic steady states of a model under a periodic actuator force.

The full model (its own transmission series, no template, no perturbation) is driven by a
periodic force given as a trigonometric series. One period is integrated with a fixed-step
fourth-order Runge–Kutta scheme compiled as a CasADi loop; the periodic orbit is found by a few
periods of plain simulation followed by Newton's method on the period map (shooting), with the
period map's exact Jacobian from CasADi. The step count is chosen from the stiffness of the
linearised dynamics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..cycle.fourier import FourierSeries
from ..cycle.metrics import cycle_metrics
from ..cycle.template import Template, periodic_resample
from ..errors import ConfigError
from ..lumped.form import compiled_functions
from ..model.model import Model

__all__ = [
    "PeriodicDrive",
    "SimulationResult",
    "SteadyState",
    "drive_stage_forces",
    "periodic_steady_state",
    "simulate",
    "simulated_template",
]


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
        fs = FourierSeries.from_samples(u, float(period))
        return cls(fs.period, fs.cos, fs.sin)

    @property
    def harmonics(self) -> int:
        """Highest harmonic H."""
        return self.cos.shape[0] - 1

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Force at times ``t`` [ms], shape (len(t), n_actuated) [mN]."""
        return FourierSeries(self.cos, self.sin, self.period)(t)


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
    floquet_multiplier : float
        Largest modulus of the eigenvalues of the period map's Jacobian (the monodromy matrix) at
        the orbit: below 1 the orbit attracts nearby motions (the robot settles on it), above 1
        it repels them; NaN when not computed.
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
    floquet_multiplier: float = float("nan")

    @property
    def stable(self) -> bool:
        """The orbit attracts nearby motions (largest Floquet multiplier below 1 - 1e-3)."""
        return bool(self.floquet_multiplier < 1.0 - 1e-3)

    def amplitude(self, j: int) -> float:
        """Half the peak-to-peak excursion of coordinate ``j`` [unit].

        Parameters
        ----------
        j : int
            Coordinate index.
        """
        return float((self.q[:, j].max() - self.q[:, j].min()) / 2)


_MAPS: dict = {}


def _period_map(model: Model, steps: int):
    key = (model.content_hash, steps)
    if key not in _MAPS:
        _MAPS[key] = _build_period_map(model, steps)
    return _MAPS[key]


def rk4_step(model: Model):
    """One RK4 step of the state (q, dq) as CasADi expressions, forces given per stage.

    Returns
    -------
    tuple
        The symbols ``x`` (state), ``U`` (actuator force at the stage times t, t + h/2, t + h:
        columns), ``p`` (design), ``c`` (runtime constants), ``h`` (step), the right-hand side
        ``rhs(x, u)`` on those ``p``, ``c``, and the next state ``xn``.
    """
    fns = compiled_functions(model)
    n, na = model.n, len(model.actuated_indices)
    x = ca.SX.sym("x", 2 * n)
    U = ca.SX.sym("U", na, 3)
    p = ca.SX.sym("p", len(model.param_names))
    c = ca.SX.sym("c", len(model.runtime_constant_names))
    h = ca.SX.sym("h")

    def rhs(xx, u):
        return ca.vertcat(xx[n:], fns["ddq"](xx[:n], xx[n:], u, p, c))

    k1 = rhs(x, U[:, 0])
    k2 = rhs(x + h / 2 * k1, U[:, 1])
    k3 = rhs(x + h / 2 * k2, U[:, 1])
    k4 = rhs(x + h * k3, U[:, 2])
    return x, U, p, c, h, rhs, x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _step_functions(model: Model) -> dict[str, ca.Function]:
    """RK4 step (and step with state sensitivities) of the state (q, dq), forces given per stage.

    ``U`` holds the actuator force at the three RK4 stage times t, t + h/2 and t + h (columns), so
    no trigonometric series is evaluated inside the integration loop.
    """
    key = (model.content_hash, "rk4")
    if key in _MAPS:
        return _MAPS[key]
    x, U, p, c, h, rhs, xn = rk4_step(model)
    n, na = model.n, len(model.actuated_indices)
    S = ca.SX.sym("S", 2 * n, 2 * n)
    z = ca.vertcat(x, ca.vec(S))
    zn = ca.vertcat(xn, ca.vec(ca.mtimes(ca.jacobian(xn, x), S)))
    ua = ca.SX.sym("u", na)
    out = {
        "rk4": ca.Function("rk4", [x, U, p, c, h], [xn]),
        "rk4_sens": ca.Function("rk4_sens", [z, U, p, c, h], [zn]),
        "linearised_rhs": ca.Function(
            "linearised_rhs", [x, ua, p, c], [ca.jacobian(rhs(x, ua), x)]
        ),
    }
    out.update(_compiled_steps(model, out))
    _MAPS[key] = out
    return out


def _compiled_steps(model: Model, fns: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """The step functions compiled to C where a compiler is available (else unchanged)."""
    from ..lumped.cache import compiled_external

    ext = compiled_external(f"rk4-{model.content_hash[:24]}", [fns["rk4"], fns["rk4_sens"]])
    return ext or {}


def drive_stage_forces(drive: PeriodicDrive, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The drive at the half steps of ``steps`` RK4 steps over one period, and per RK4 stage.

    Parameters
    ----------
    drive : PeriodicDrive
        Periodic actuator force [mN].
    steps : int
        RK4 steps per period.

    Returns
    -------
    (uh, U)
        ``uh`` shape (2 steps + 1, n_actuated): force at t = k h / 2 [mN]; ``U`` shape
        (n_actuated, 3 steps): per step the forces at t, t + h/2, t + h (the ``U`` argument of
        the step functions, stacked).
    """
    h = drive.period / steps
    uh = drive(np.arange(2 * steps + 1) * (h / 2))
    U = np.empty((uh.shape[1], 3 * steps))
    U[:, 0::3] = uh[0:-1:2].T
    U[:, 1::3] = uh[1::2].T
    U[:, 2::3] = uh[2::2].T
    return uh, U


def _build_period_map(model: Model, steps: int):
    """Period maps over ``steps`` RK4 steps: states along the period, and final state with the
    period map's Jacobian (forward sensitivities, packed with the state)."""
    fns = _step_functions(model)
    traj = fns["rk4"].mapaccum("period", steps)
    sens = fns["rk4_sens"].mapaccum("period_sens", steps)
    return traj, sens, fns["linearised_rhs"]


#: Most RK4 steps per period simulated without ``--yes`` (a drive far slower than the model's
#: fastest mode: 1e-6 Hz would need billions); the presets need 320 to a few thousand.
MAX_STEPS_PER_PERIOD = 2**18


def _choose_steps(lin, x_guesses, u0, p, c, period: float, min_steps: int) -> int:
    """RK4 steps per period: ``min_steps`` doubled until h |lambda_max| <= 0.8; refused
    (:class:`~templatedesign.errors.WorkTooLargeError`) above :data:`MAX_STEPS_PER_PERIOD`."""
    from ..errors import check_work_size

    lam = 0.0
    for xg in x_guesses:
        J = np.array(lin(xg, u0, p, c))
        lam = max(lam, float(np.abs(np.linalg.eigvals(J)).max()))
    needed = period * lam / 0.8  # h |lambda| <= 0.8: stable and accurate for RK4
    steps = min_steps
    if needed > 4 * MAX_STEPS_PER_PERIOD:  # beyond any limit: do not count up to it
        steps = needed
    else:
        while steps < needed:
            steps *= 2
    check_work_size(
        f"RK4 steps per period for a drive period of {period:g} ms ({1000.0 / period:.3g} Hz; "
        f"the model's fastest mode takes {1.0 / lam if lam > 0 else math.inf:.3g} ms)",
        steps,
        MAX_STEPS_PER_PERIOD,
        where="drive frequency",
        announce_above=MAX_STEPS_PER_PERIOD / 8,
        fix="give a drive frequency (--frequency-hz, template.drive_frequency_hz) nearer the "
        "model's own (the presets' 80 to 300 Hz)",
    )
    if not steps < 2**31:  # with --yes too: more than CasADi can count
        raise ConfigError(
            f"{steps:.3g} RK4 steps per period for a drive period of {period:g} ms: more than "
            "can be simulated",
            where="drive frequency",
            fix="give a drive frequency nearer the model's own",
        )
    return int(steps)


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

    Plain periods are simulated while the periodicity residual is above 1e-3 (at most
    ``transient_periods``), then Newton's method on the period map takes over; its Jacobian is
    re-used while the residual falls at least fivefold per step (chord steps cost one plain period).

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
        Most periods simulated before the Newton iterations.
    newton_iterations : int
        Maximum shooting iterations.
    tol : float
        Periodicity tolerance on max |x(T) - x(0)| (positions [unit], velocities [unit/ms]).

    Returns
    -------
    SteadyState
    """
    n = model.n
    nx = 2 * n
    p = model.param_vector({k: v for k, v in params.items() if k in model.param_names})
    c = model.constant_vector(params)
    x = np.zeros(nx) if x0 is None else np.asarray(x0, float).copy()
    lin = _step_functions(model)["linearised_rhs"]
    u0 = drive(np.zeros(1))[0]
    steps = _choose_steps(lin, [x, np.zeros(nx)], u0, p, c, drive.period, min_steps)
    traj, sens, _ = _period_map(model, steps)
    h = drive.period / steps
    uh, U = drive_stage_forces(drive, steps)
    eye = np.eye(nx)

    def period(xs):
        X = np.array(traj(xs, U, p, c, h))
        return X, X[:, -1] - xs

    X, r = period(x)
    resid = float(np.abs(r).max())
    for _ in range(transient_periods):
        if not resid >= 1e-3:
            break
        x = X[:, -1].copy()
        X, r = period(x)
        resid = float(np.abs(r).max())
    M = None
    it = 0
    last = np.inf
    for it in range(1, newton_iterations + 1):  # noqa: B007
        if not np.isfinite(resid) or resid <= tol:
            break
        if M is None or resid > 0.2 * last:
            z = np.array(sens(np.concatenate([x, eye.ravel(order="F")]), U, p, c, h))[:, -1]
            M = z[nx:].reshape(nx, nx, order="F") - eye
        last = resid
        try:
            dx = np.linalg.solve(M, -r)
        except np.linalg.LinAlgError:
            dx = r
        x = x + dx
        X, r = period(x)
        resid = float(np.abs(r).max())
    floquet = float("nan")
    if np.isfinite(resid):
        # Stability of the orbit: eigenvalues of the monodromy matrix at the final state.
        z = np.array(sens(np.concatenate([x, eye.ravel(order="F")]), U, p, c, h))[:, -1]
        monodromy = z[nx:].reshape(nx, nx, order="F")
        if np.all(np.isfinite(monodromy)):
            floquet = float(np.abs(np.linalg.eigvals(monodromy)).max())
    t = np.arange(steps) * h
    Xp = np.concatenate([x[:, None], X[:, :-1]], axis=1)
    q, dq = Xp[:n].T, Xp[n:nx].T
    u = uh[0:-1:2]
    fns = compiled_functions(model)
    names = list(model.output_exprs)
    outputs: dict[str, np.ndarray] = {}
    if names:
        # accelerations of the orbit (from the dynamics and the drive), for outputs that use
        # them or the actuator force
        ddq = (
            np.array(fns["ddq"].map(steps)(q.T, dq.T, np.atleast_2d(u.T), p, c))
            if model.outputs_with_accelerations
            else np.zeros((n, steps))
        )
        vals = np.array(fns["outputs"].map(steps)(q.T, dq.T, ddq, p, c))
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
        floquet_multiplier=floquet,
    )


def steady_state_metrics(model: Model, params: Mapping[str, float], ss: SteadyState) -> dict:
    """Cycle metrics of a steady state (see :func:`templatedesign.cycle.metrics.cycle_metrics`)."""
    return cycle_metrics(
        model, params, q=ss.q, dq=ss.dq, u=ss.u, outputs=ss.outputs, period=ss.period
    )


@dataclass(frozen=True)
class SimulationResult:
    """A simulated periodic steady state and its cycle metrics (what :func:`simulate` returns).

    Attributes
    ----------
    steady_state : SteadyState
        One period of the orbit.
    metrics : dict
        :func:`~templatedesign.cycle.metrics.cycle_metrics` of it.

    Notes
    -----
    It unpacks as ``steady_state, metrics = simulate(...)``.
    """

    steady_state: SteadyState
    metrics: dict

    @property
    def ok(self) -> bool:
        """The shooting method found the periodic orbit."""
        return self.steady_state.converged

    def __iter__(self):
        return iter((self.steady_state, self.metrics))


def simulate(
    model: Model,
    params: Mapping[str, float],
    *,
    frequency_hz: float,
    amplitude: float,
    phase: float = 0.0,
) -> SimulationResult:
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
    SimulationResult
        The cycle and :func:`steady_state_metrics` of it.
    """
    from ..errors import ConfigError

    for name, v in (("frequency_hz", frequency_hz), ("amplitude", amplitude)):
        if not (math.isfinite(float(v)) and float(v) > 0):
            raise ConfigError(
                f"{name} = {v}: need a positive finite number", where=f"--{name.replace('_', '-')}"
            )
    drive = PeriodicDrive.sinusoid(amplitude, frequency_hz, phase)
    ss = periodic_steady_state(model, params, drive)
    return SimulationResult(ss, steady_state_metrics(model, params, ss))


def simulated_template(
    model,
    params: Mapping[str, float],
    *,
    frequency_hz: float,
    force_amplitude: float,
    knots: int = 80,
    peak_to_peak: Mapping[str, float] | None = None,
) -> Template:
    """One steady cycle of an open-loop simulation, resampled to N knots and scaled.

    The model is driven by u(t) = force_amplitude sin(2 pi f t) [mN]; its periodic steady state
    is resampled to ``knots`` knots and each named coordinate scaled to the requested
    peak-to-peak value (the SDAB recipe of the paper: 160 Hz, 75 mN, N = 80, 90 deg stroke,
    140 deg hinge).

    Parameters
    ----------
    model : Model
        Model to simulate.
    params : mapping
        Design to simulate, by name.
    frequency_hz : float
        Drive frequency [Hz].
    force_amplitude : float
        Drive amplitude [mN].
    knots : int
        Template knots N.
    peak_to_peak : mapping, optional
        Coordinate name -> peak-to-peak value [unit].

    Returns
    -------
    Template
    """
    ss, _ = simulate(model, params, frequency_hz=frequency_hz, amplitude=force_amplitude)
    if not ss.converged:
        raise ConfigError(
            f"the open-loop simulation for the template did not reach a periodic steady state "
            f"(residual {ss.residual:.2e})",
            fix="check the drive frequency and amplitude, or give a template explicitly",
        )
    q = periodic_resample(ss.q, knots)
    t = Template(
        q,
        tuple(model.coordinate_names),
        source=f"open-loop simulation, {frequency_hz:g} Hz, {force_amplitude:g} mN",
        delta=ss.period / knots,
    )
    return t.scaled(peak_to_peak) if peak_to_peak else t
