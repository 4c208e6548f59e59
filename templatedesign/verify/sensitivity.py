"""Exact derivatives of a periodic orbit with respect to design values, constants and the drive.

A periodic steady state x0 = Phi(x0, theta) of the period map Phi (the RK4 integration of one
period, :mod:`templatedesign.verify.simulate`) moves with the quantities theta it depends on by
the implicit function theorem::

    dx0/dtheta = (I - dPhi/dx0)^-1 dPhi/dtheta

The period map's derivatives come from forward sensitivities of the RK4 scheme, propagated step
by step with the state (exact derivatives of the discrete map, compiled with CasADi, no finite
differences): with S_k = dx_k/dx0 and G_k = dx_k/dtheta at fixed x0 (S_0 = I, G_0 = 0),
dPhi/dx0 = S_N and dPhi/dtheta = G_N, and every sample of the orbit moves as
dx_k/dtheta = S_k dx0/dtheta + G_k.

theta may name design parameters, runtime constants of the model (make a constant runtime with
:meth:`~templatedesign.model.model.Model.with_runtime_constants`) and :data:`DRIVE_SCALE`, a
factor multiplying the whole drive (at 1: the derivative with respect to the drive amplitude A is
that with respect to DRIVE_SCALE divided by A).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ModelError
from ..lumped.form import compiled_functions
from ..model.model import Model
from .simulate import PeriodicDrive, SteadyState, drive_stage_forces, periodic_steady_state

__all__ = ["DRIVE_SCALE", "OrbitSensitivity", "orbit_sensitivities"]

#: Name of the factor multiplying the drive (a quantity :func:`orbit_sensitivities` accepts).
DRIVE_SCALE = "drive_scale"

_FUNCTIONS: dict = {}


@dataclass(frozen=True)
class OrbitSensitivity:
    """A periodic orbit and the derivatives of its samples.

    Attributes
    ----------
    steady_state : SteadyState
        The orbit (samples t_k = k h, k = 0..steps-1).
    names : tuple of str
        What each derivative column is taken with respect to.
    x : ndarray, shape (steps, 2 n)
        The state (q, dq) at the samples [unit, unit/ms].
    dx : ndarray, shape (steps, 2 n, len(names))
        d x(t_k) / d theta_j [unit / unit of theta_j].
    dx0 : ndarray, shape (2 n, len(names))
        d x(0) / d theta (the implicit function of the periodic solve).
    monodromy : ndarray, shape (2 n, 2 n)
        dPhi/dx0 at the orbit.
    """

    steady_state: SteadyState
    names: tuple[str, ...]
    x: np.ndarray
    dx: np.ndarray
    dx0: np.ndarray
    monodromy: np.ndarray

    def column(self, name: str) -> int:
        """Index of the derivative with respect to ``name``.

        Parameters
        ----------
        name : str
            One of :attr:`names`.
        """
        return self.names.index(name)


def _step_with_theta(model: Model) -> ca.Function:
    """RK4 step of (x, S, G): the state, its sensitivity to x0 and to theta = (p, c, drive scale)."""
    key = model.content_hash
    if key in _FUNCTIONS:
        return _FUNCTIONS[key]
    fns = compiled_functions(model)
    n, na = model.n, len(model.actuated_indices)
    npar, nc = len(model.param_names), len(model.runtime_constant_names)
    nth = npar + nc + 1
    x = ca.SX.sym("x", 2 * n)
    U = ca.SX.sym("U", na, 3)
    p = ca.SX.sym("p", npar)
    c = ca.SX.sym("c", nc)
    s = ca.SX.sym("s")
    h = ca.SX.sym("h")

    def rhs(xx, u):
        return ca.vertcat(xx[n:], fns["ddq"](xx[:n], xx[n:], s * u, p, c))

    k1 = rhs(x, U[:, 0])
    k2 = rhs(x + h / 2 * k1, U[:, 1])
    k3 = rhs(x + h / 2 * k2, U[:, 1])
    k4 = rhs(x + h * k3, U[:, 2])
    xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    theta = ca.vertcat(p, c, s)
    S = ca.SX.sym("S", 2 * n, 2 * n)
    G = ca.SX.sym("G", 2 * n, nth)
    A = ca.jacobian(xn, x)
    B = ca.jacobian(xn, theta)
    z = ca.vertcat(x, ca.vec(S), ca.vec(G))
    zn = ca.vertcat(xn, ca.vec(ca.mtimes(A, S)), ca.vec(ca.mtimes(A, G) + B))
    f = ca.Function("rk4_theta", [z, U, p, c, s, h], [zn])
    from ..lumped.cache import compiled_external

    # compiled to C where a compiler is available (the same function; else interpreted)
    f = (compiled_external(f"rk4theta-{key[:24]}", [f]) or {}).get("rk4_theta", f)
    _FUNCTIONS[key] = f
    return f


def orbit_sensitivities(
    model: Model,
    params: Mapping[str, float],
    drive: PeriodicDrive,
    wrt: Sequence[str],
    *,
    steady_state: SteadyState | None = None,
    x0: np.ndarray | None = None,
) -> OrbitSensitivity:
    """The periodic orbit under ``drive`` and the exact derivatives of its samples.

    Parameters
    ----------
    model : Model
        The model.
    params : mapping
        Design parameter and runtime constant values by name (missing: their defaults).
    drive : PeriodicDrive
        Periodic actuator force [mN].
    wrt : sequence of str
        Design parameters, runtime constants or :data:`DRIVE_SCALE`.
    steady_state : SteadyState, optional
        The orbit if already found (same model, params and drive); else it is solved here.
    x0 : ndarray, optional
        Initial guess of the orbit's state at t = 0 (when it is solved here).

    Returns
    -------
    OrbitSensitivity

    Raises
    ------
    ModelError
        A name in ``wrt`` that is neither a design parameter, a runtime constant nor the drive
        scale (a constant that is baked in: make it runtime first).
    """
    names = tuple(wrt)
    pnames, cnames = list(model.param_names), list(model.runtime_constant_names)
    cols = []
    for nm in names:
        if nm in pnames:
            cols.append(pnames.index(nm))
        elif nm in cnames:
            cols.append(len(pnames) + cnames.index(nm))
        elif nm == DRIVE_SCALE:
            cols.append(len(pnames) + len(cnames))
        else:
            baked = nm in {c.name for c in model.constants}
            raise ModelError(
                f"cannot differentiate with respect to {nm!r}"
                + (" (its value is baked into the compiled model)" if baked else ""),
                fix="make it runtime with model.with_runtime_constants([...])"
                if baked
                else f"use a parameter {pnames}, a runtime constant {cnames} or {DRIVE_SCALE!r}",
            )
    ss = steady_state or periodic_steady_state(model, params, drive, x0=x0)
    n = model.n
    nx = 2 * n
    nth = len(pnames) + len(cnames) + 1
    p = model.param_vector({k: v for k, v in params.items() if k in model.param_names})
    c = model.constant_vector(params)
    steps = ss.steps
    h = drive.period / steps
    _, U = drive_stage_forces(drive, steps)
    x0v = np.concatenate([ss.q[0], ss.dq[0]])
    z0 = np.concatenate([x0v, np.eye(nx).ravel(order="F"), np.zeros(nx * nth)])
    run = _step_with_theta(model).mapaccum("period_theta", steps)
    Z = np.array(run(z0, U, p, c, 1.0, h))
    Z = np.concatenate([z0[:, None], Z], axis=1)  # samples 0..steps
    S = Z[nx : nx + nx * nx].reshape(nx, nx, steps + 1, order="F")
    G = Z[nx + nx * nx :].reshape(nx, nth, steps + 1, order="F")
    M = S[:, :, -1]
    dx0_all = np.linalg.solve(np.eye(nx) - M, G[:, :, -1])
    dx_all = np.einsum("ijk,jl->kil", S[:, :, :-1], dx0_all) + np.moveaxis(G[:, :, :-1], 2, 0)
    x = np.concatenate([ss.q, ss.dq], axis=1)
    return OrbitSensitivity(
        steady_state=ss,
        names=names,
        x=x,
        dx=dx_all[:, :, cols],
        dx0=dx0_all[:, cols],
        monodromy=M,
    )
