r"""Robotic fish tail: a driven peduncle and a passive, flexure-mounted caudal fin.

The peduncle angle ``theta`` [rad] is driven by a linear actuator through the odd cubic
transmission theta = tau1 x + tau2 x^3 / 3; the fin pitches by ``alpha`` [rad] relative to the
peduncle on a flexure of stiffness k_fin (a design parameter) with a little structural damping.
The water pushes on the fin with a quasi-steady normal force at its centre of pressure,

    F_n = -1/2 rho C_n A_fin |v_n| v_n,        v_n = v_cp . n,

with n the fin's normal and v_cp the velocity of the centre of pressure, a distance d_cp behind
the fin hinge, which sits at the end of a peduncle of length L. The fish swims along -x: the
``thrust`` output is the -x component of the fin force [mN], ``hydro_power`` the power the fin
gives to the water [mW]. Fin mass grows with its area (areal density ``sigma_fin``).

Design vector: ``tau1`` [rad/mm], ``tau2`` [rad/mm^3], ``A_fin`` [mm^2], ``k_fin``
[mN mm/rad], ``delta`` [ms]. Units are the package's: mm, mg, ms, mN.

Constraining the thrust (the guide's section "Constraining and weighting your own outputs")::

    templatedesign optimize --config examples/fishtail.toml --set outputs.thrust.min_mean=20
"""

from __future__ import annotations

import sympy as sp

from templatedesign import Actuator, CubicTransmission, Model, ModelBuilder

__all__ = ["fish_tail"]


def fish_tail(*, knots: int = 80, rho: float = 1.0, c_n: float = 1.8) -> Model:
    """Build the fish-tail model.

    Parameters
    ----------
    knots : int
        Knots per cycle the initial time scale refers to (about 2 Hz).
    rho : float
        Water density [mg/mm^3].
    c_n : float
        Normal-force coefficient of the fin [-].

    Returns
    -------
    Model
        Coordinates ``theta`` (actuated) and ``alpha`` (passive); outputs ``thrust`` [mN] and
        ``hydro_power`` [mW].
    """
    b = ModelBuilder("fish_tail")
    th = b.coordinate("theta", unit="rad", actuated=True)
    al = b.coordinate("alpha", unit="rad")
    b.parameter("tau1", initial=0.1, lower=0.01, upper=2.0, unit="rad/mm", scale=0.1)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1.0, unit="rad/mm^3", scale=0.01)
    A = b.parameter("A_fin", initial=1500.0, lower=200.0, upper=6000.0, unit="mm^2", scale=1000.0)
    k = b.parameter("k_fin", initial=2000.0, lower=10.0, upper=1e5, unit="mN mm/rad", scale=1000.0)
    b.parameter(
        "delta", initial=1000.0 / (2.0 * knots), lower=1.0, upper=50.0, unit="ms", scale=5.0
    )

    L = b.constant("L", 40.0, unit="mm", positive=True, description="peduncle length")
    d = b.constant("d_cp", 15.0, unit="mm", positive=True, description="fin centre behind hinge")
    sig = b.constant("sigma_fin", 0.5, unit="mg/mm^2", positive=True, description="fin areal mass")
    I_p = b.constant("I_ped", 2e5, unit="mg mm^2", positive=True, description="peduncle inertia")
    b_f = b.constant("b_fin", 200.0, unit="mN mm ms/rad", lower=0.0, description="fin damping")
    rho_s = b.constant("rho", rho, unit="mg/mm^3", positive=True, description="water density")
    cn = b.constant("c_n", c_n, positive=True, description="normal-force coefficient")
    b.constant("m_act", 50.0, unit="mg", lower=0.0, description="actuator mass")
    b.constant("k_act", 0.0, unit="mN/mm", lower=0.0, description="actuator stiffness")

    a = th.q + al.q  # fin angle from the x axis (swimming along -x)
    p_cp = sp.Matrix([L * sp.cos(th.q) + d * sp.cos(a), L * sp.sin(th.q) + d * sp.sin(a)])
    q = sp.Matrix([th.q, al.q])
    dq = sp.Matrix([th.dq, al.dq])
    v = p_cp.jacobian(q) * dq
    n = sp.Matrix([-sp.sin(a), sp.cos(a)])
    vn = sp.expand(sp.simplify(v.dot(n)))
    m_fin = sig * A
    b.kinetic_energy(I_p * th.dq**2 / 2 + m_fin * v.dot(v) / 2)
    b.potential_energy(k * al.q**2 / 2)
    b.dissipation(b_f * al.dq**2 / 2)
    Fn = -rho_s * cn * A * sp.Abs(vn) * vn / 2
    b.point_force(p_cp, Fn * n)
    b.output("thrust", -Fn * n[0], unit="mN")
    b.output("hydro_power", -Fn * vn, unit="mW")
    b.actuator(
        "theta",
        Actuator(
            mass="m_act",
            stiffness="k_act",
            max_displacement=10.0,
            force_scale=500.0,
            transmission=CubicTransmission("tau1", "tau2"),
        ),
    )
    b.time_scale("delta")
    b.template_defaults(amplitudes=[0.35, 0.5], phases_deg=[0.0, -90.0])
    return b.build()
