"""The odd cubic transmission q_a = tau(x) = tau1 x + tau2 x^3 / 3 and its inverse.

Two inverses are used: the truncated series of the model (paper eq. 11, as the dynamics use it)
and the exact inverse (the real root of the cubic), which is what the actuator actually travels.
For tau2 >= 0 the map is monotone, so |tau^-1(q_a)| <= x_max is exactly equivalent to the linear
condition tau1 x_max + tau2 x_max^3 / 3 >= max |q_a|. The paper's linearisation (25) of the series
constraint at (tau1_0, 0), tau1_0 = max|q_a| / x_max, reduces to the same line::

    tau2 >= 3 (tau1_0 - tau1) / x_max^2

so the linearised constraint is the exact displacement limit of the cubic.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "series_expressions",
    "tau",
    "tau_slope",
    "actuator_displacement",
    "actuator_displacement_series",
    "actuator_velocity",
]


def series_expressions(qa, tau1, tau2) -> dict:
    """The truncated series of the model in output coordinates (paper eq. 11, to the order kept).

    Works on numbers, arrays and symbolic expressions alike (SymPy, CasADi)::

        Dtau        = tau1 + tau2 qa^2 / tau1^2
        (Dtau)^-1   = 1/tau1 - tau2 qa^2 / tau1^4
        tau^-1(qa)  = qa/tau1 - tau2 qa^3 / (3 tau1^4)

    Returns
    -------
    dict
        ``Dtau``, ``Dtau_inv``, ``tau_inv``.
    """
    return {
        "Dtau": tau1 + tau2 * qa**2 / tau1**2,
        "Dtau_inv": 1 / tau1 - tau2 * qa**2 / tau1**4,
        "tau_inv": qa / tau1 - tau2 * qa**3 / (3 * tau1**4),
    }


def tau(x, tau1: float, tau2: float):
    """Output position tau(x) = tau1 x + tau2 x^3 / 3 [rad] of actuator position x [mm]."""
    x = np.asarray(x, dtype=float)
    return tau1 * x + tau2 * x**3 / 3


def tau_slope(x, tau1: float, tau2: float):
    """Transmission ratio D tau(x) = tau1 + tau2 x^2 [rad/mm]."""
    x = np.asarray(x, dtype=float)
    return tau1 + tau2 * x**2


def actuator_displacement(qa, tau1: float, tau2: float, *, iterations: int = 60) -> np.ndarray:
    """Exact actuator position x with tau(x) = qa [mm] (Newton from the linear guess).

    Parameters
    ----------
    qa : array_like
        Output positions [rad].
    tau1 : float
        Linear coefficient [rad/mm], > 0.
    tau2 : float
        Cubic coefficient [rad/mm^3].

    Returns
    -------
    ndarray
    """
    qa = np.asarray(qa, dtype=float)
    x = qa / tau1
    if tau2 == 0:
        return x
    for _ in range(iterations):
        f = tau(x, tau1, tau2) - qa
        d = tau_slope(x, tau1, tau2)
        d = np.where(np.abs(d) < 1e-12, 1e-12, d)
        step = f / d
        x = x - step
        if np.all(np.abs(step) <= 1e-15 * (1 + np.abs(x))):
            break
    return x


def actuator_displacement_series(qa, tau1: float, tau2: float) -> np.ndarray:
    """Truncated-series inverse q_a/tau1 - tau2 q_a^3 / (3 tau1^4) [mm] (paper eq. 11)."""
    return series_expressions(np.asarray(qa, dtype=float), tau1, tau2)["tau_inv"]


def actuator_velocity(qa, dqa, tau1: float, tau2: float) -> np.ndarray:
    """Actuator velocity (D tau)^-1 dq_a [mm/ms] with the model's series (D tau)^-1."""
    Dinv = series_expressions(np.asarray(qa, dtype=float), tau1, tau2)["Dtau_inv"]
    return Dinv * np.asarray(dqa, dtype=float)
