"""The energy balance of a predicted cycle: what the actuators put in is what the model loses.

Over one period of a periodic motion the kinetic and potential energies return to their start,
so the mean power the actuators deliver equals the mean power the model takes out of the motion:
dissipation (the Rayleigh function, ``dq . dR/d(dq)``) and the work done on the surroundings by
the external forces (``-Q . dq``, aerodynamic or hydrodynamic drag, point forces through their
Jacobians). A design whose predicted cycle breaks this balance gets energy from nowhere: the
truncated transmission series used far outside its range (a strongly stiffening cubic at a long
stroke), or a model term that is not what it should be. Such a design is not a success, whatever
the solver says; :func:`energy_balance` measures it from the predicted cycle with the model's
own sympy expressions (independent of the derived and compiled functions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ..model.model import Model

__all__ = ["ENERGY_TOLERANCE", "EnergyBalance", "energy_balance", "loss_power", "series_departure"]

#: Largest relative mismatch of the mean actuator power and the mean power lost, as a fraction of
#: the power lost (or of the actuator's power for a model that loses next to none).
ENERGY_TOLERANCE = 0.05

_loss: dict[str, Any] = {}


@dataclass(frozen=True)
class EnergyBalance:
    """Mean powers over the predicted cycle [mW] and whether they balance.

    Attributes
    ----------
    actuator_mW : float
        Mean net power delivered by the actuators (force times actuator velocity) [mW].
    lost_mW : float
        Mean power taken out of the motion by dissipation and external forces [mW].
    relative_error : float
        ``|actuator_mW - lost_mW|`` over the scale of the powers.
    tolerance : float
        The largest relative error of a balanced cycle.
    """

    actuator_mW: float
    lost_mW: float
    relative_error: float
    tolerance: float = ENERGY_TOLERANCE

    @property
    def ok(self) -> bool:
        """The powers balance (and a dissipative cycle is not driven by negative power)."""
        if not math.isfinite(self.relative_error):
            return False
        backwards = self.lost_mW > 0 and self.actuator_mW < -self.tolerance * self.lost_mW
        return self.relative_error <= self.tolerance and not backwards

    def describe(self) -> str:
        """One line with both powers."""
        return (
            f"mean actuator power {self.actuator_mW:.4g} mW against {self.lost_mW:.4g} mW lost to "
            f"dissipation and external forces ({self.relative_error:.3g} of it apart, tolerance "
            f"{self.tolerance:g})"
        )


def loss_power(model: Model):
    """A numpy function ``(q, dq, p, c) -> power lost [mW]`` per sample (columns of q, dq).

    Parameters
    ----------
    model : Model
        The model.
    """
    key = model.content_hash
    if key not in _loss:
        dq = model.dq_symbols
        R = model.bake(model.dissipation)
        Q = model.generalised_force_vector
        expr = sum(
            (dq[i] * sp.diff(R, dq[i]) - Q[i] * dq[i] for i in range(model.n)), sp.Integer(0)
        )
        args = model.q_symbols + dq + model.p_symbols + model.c_symbols
        _loss[key] = sp.lambdify(args, expr, modules="numpy")
    return _loss[key]


def energy_balance(
    model: Model,
    params: dict[str, float],
    q: np.ndarray,
    dq: np.ndarray,
    actuator_power: np.ndarray,
    *,
    tolerance: float = ENERGY_TOLERANCE,
) -> EnergyBalance:
    """The energy balance of one predicted cycle.

    Parameters
    ----------
    model : Model
        The model.
    params : dict
        Design parameters and runtime constants [unit].
    q, dq : ndarray, shape (N, n)
        Positions and physical-time velocities at the knots.
    actuator_power : ndarray, shape (N,)
        Net actuator power at the knots (sum over actuators of force times actuator velocity)
        [mW].
    tolerance : float
        Largest relative mismatch of a balanced cycle.

    Returns
    -------
    EnergyBalance
    """
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    p = model.param_vector({k: v for k, v in params.items() if k in model.param_names})
    c = model.constant_vector(params)
    cols = [q[:, i] for i in range(model.n)] + [dq[:, i] for i in range(model.n)]
    with np.errstate(all="ignore"):
        lost = np.broadcast_to(np.asarray(loss_power(model)(*cols, *p, *c), float), (q.shape[0],))
        act = np.asarray(actuator_power, float)
        a, d = float(np.mean(act)), float(np.mean(lost))
        # relative to the power lost where the model loses any, else to the actuator's
        floor = 1e-3 * float(np.mean(np.abs(act)))
        scale = abs(d) if abs(d) > floor else max(abs(a), floor, 1e-300)
        err = abs(a - d) / scale
    return EnergyBalance(a, d, err if math.isfinite(err) else math.inf, tolerance)


def series_departure(metrics: dict) -> str:
    """A sentence when the transmission's truncated series puts the actuator stroke more than 5 %
    away from the exact inverse of the cubic (the series used outside its range), else ``""``.

    Parameters
    ----------
    metrics : dict
        A result's metrics (``peak_actuator_displacement_mm`` and ``..._series_mm``).
    """
    exact = metrics.get("peak_actuator_displacement_mm")
    series = metrics.get("peak_actuator_displacement_series_mm")
    if exact and series and abs(series - exact) > 0.05 * abs(exact):
        return (
            f"the cubic transmission is used outside the range of its series (actuator stroke "
            f"{exact:.4g} mm exactly, {series:.4g} mm by the series the model uses)"
        )
    return ""
