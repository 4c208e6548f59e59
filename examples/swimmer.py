r"""Three-link elastic swimmer tail: a driven body joint, a second joint, a flexure-mounted fin.

The tail hangs off a body held fixed (swimming along -x): link 1 (length L1) turns about the body
joint by ``theta1`` [rad], link 2 (length L2) about the second joint by ``theta2`` relative to
link 1, and the caudal fin about its flexure by ``theta3`` relative to link 2. The body joint is
driven by a linear actuator through the odd cubic transmission theta1 = tau1 x + tau2 x^3 / 3.
The second joint is either passive, a torsion spring k2 (``actuators=1``), or driven too, by its
own actuator through its own transmission (``tau1_b``, ``tau2_b``) with the spring k2 in parallel
(``actuators=2``). The fin joint is always passive: a flexure of stiffness k3. Every joint has a
little structural damping. The body actuator's own stiffness k_act holds the tail's mean angle
(without it a turn of the whole tail would cost nothing, and the cycle would not attract).

Water pushes on every link with a quasi-steady normal force at its centre of pressure::

    F_n,i = -1/2 rho C_n,i A_i |v_n,i| v_n,i,        v_n,i = v_cp,i . n_i,

with n_i the link's normal and v_cp,i the velocity of its centre of pressure (the middle of links
1 and 2, a distance d_cp behind the fin joint for the fin). Outputs: ``thrust`` (the -x component
of the water's force on the tail [mN]), ``hydro_power`` (the power the tail gives to the water
[mW]), ``side_force_sq`` (the square of the lateral force [mN^2]; the lateral force itself has a
zero cycle mean) and ``tip_excursion_sq`` (the square of the fin tip's lateral position [mm^2];
its cycle mean is the mean-square excursion). Fin mass and drag grow with its area.

Design vector: ``tau1`` [rad/mm], ``tau2`` [rad/mm^3], ``k2``, ``k3`` [mN mm/rad], ``A_fin``
[mm^2], ``delta`` [ms]; with two actuators also ``tau1_b`` [rad/mm] and ``tau2_b`` [rad/mm^3].
Units are the package's: mm, mg, ms, mN (1 mN = 1 mg mm / ms^2); water is 1 mg/mm^3.

The model is a quasi-steady one (no added mass, no wake memory); see docs/assumptions.md.
Solve it with::

    templatedesign optimize --config examples/swimmer.toml
    templatedesign optimize --config examples/swimmer.toml --set model.actuators=2
"""

from __future__ import annotations

import sympy as sp

from templatedesign import Actuator, ConfigError, CubicTransmission, Model, ModelBuilder

__all__ = ["swimmer", "SWIMMER_CONSTANTS"]

#: The fixed numbers of the tail [package units], by constant name.
SWIMMER_CONSTANTS = {
    "L1": 30.0,  # link 1 length [mm]
    "L2": 25.0,  # link 2 length [mm]
    "d_cp": 15.0,  # fin centre of pressure behind the fin joint [mm]
    "m1": 3000.0,  # link 1 mass (uniform rod) [mg]
    "m2": 2000.0,  # link 2 mass (uniform rod) [mg]
    "sigma_fin": 0.5,  # fin areal mass [mg/mm^2]
    "A1": 300.0,  # link 1 lateral area [mm^2]
    "A2": 250.0,  # link 2 lateral area [mm^2]
    "c_body": 1.2,  # normal-force coefficient of links 1 and 2 [-]
    "c_fin": 1.8,  # normal-force coefficient of the fin [-]
    "b1": 50.0,  # body joint damping [mN mm ms/rad]
    "b2": 100.0,  # second joint damping [mN mm ms/rad]
    "b3": 100.0,  # fin flexure damping [mN mm ms/rad]
    "m_act": 50.0,  # body actuator mass [mg]
    "k_act": 10.0,  # body actuator stiffness [mN/mm] (it also holds the tail's mean angle)
    "m_act_b": 30.0,  # second actuator mass [mg]
    "k_act_b": 10.0,  # second actuator stiffness [mN/mm]
}


def swimmer(*, actuators: int = 1, knots: int = 80, rho: float = 1.0) -> Model:
    """Build the three-link swimmer tail.

    Parameters
    ----------
    actuators : int
        1: only the body joint is driven (the second joint is a passive spring); 2: the second
        joint is driven too, by its own actuator (stroke limit 6 mm) with the spring in parallel.
    knots : int
        Knots per cycle the initial time scale refers to (about 2 Hz).
    rho : float
        Water density [mg/mm^3].

    Returns
    -------
    Model
        Coordinates ``theta1`` (driven), ``theta2`` (driven with ``actuators=2``), ``theta3``
        (passive); outputs ``thrust`` [mN], ``hydro_power`` [mW], ``side_force_sq`` [mN^2] and
        ``tip_excursion_sq`` [mm^2].
    """
    if actuators not in (1, 2):
        raise ConfigError(
            f"the swimmer has 1 or 2 actuators, not {actuators!r}",
            where="model.actuators",
            fix="use 1 (the body joint only) or 2 (the second joint driven too)",
        )
    two = actuators == 2
    b = ModelBuilder("swimmer3" if not two else "swimmer3-2act")
    t1 = b.coordinate("theta1", unit="rad", actuated=True)
    t2 = b.coordinate("theta2", unit="rad", actuated=two)
    t3 = b.coordinate("theta3", unit="rad")

    b.parameter("tau1", initial=0.04, lower=0.005, upper=1.0, unit="rad/mm", scale=0.04,
                description="body transmission, linear coefficient")  # fmt: skip
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1e-3, unit="rad/mm^3", scale=1e-4,
                description="body transmission, cubic coefficient")  # fmt: skip
    k2 = b.parameter("k2", initial=3000.0, lower=10.0, upper=1e5, unit="mN mm/rad", scale=1000.0,
                     description="second joint stiffness")  # fmt: skip
    k3 = b.parameter("k3", initial=2000.0, lower=10.0, upper=1e5, unit="mN mm/rad", scale=1000.0,
                     description="fin flexure stiffness")  # fmt: skip
    A = b.parameter("A_fin", initial=1500.0, lower=200.0, upper=6000.0, unit="mm^2",
                    scale=1000.0, description="fin area")  # fmt: skip
    b.parameter("delta", initial=1000.0 / (2.0 * knots), lower=1.0, upper=50.0, unit="ms",
                scale=5.0, description="time per template knot")  # fmt: skip
    if two:
        b.parameter("tau1_b", initial=0.06, lower=0.005, upper=1.0, unit="rad/mm", scale=0.05,
                    description="second transmission, linear coefficient")  # fmt: skip
        b.parameter("tau2_b", initial=0.0, lower=0.0, upper=1e-3, unit="rad/mm^3", scale=1e-4,
                    description="second transmission, cubic coefficient")  # fmt: skip

    c = {name: b.constant(name, value, unit=_UNITS[name], lower=0.0, description=_DESC[name])
         for name, value in SWIMMER_CONSTANTS.items()}  # fmt: skip
    rho_s = b.constant("rho", rho, unit="mg/mm^3", positive=True, description="water density")

    L1, L2, d = c["L1"], c["L2"], c["d_cp"]
    q = sp.Matrix([t1.q, t2.q, t3.q])
    dq = sp.Matrix([t1.dq, t2.dq, t3.dq])
    phi = [t1.q, t1.q + t2.q, t1.q + t2.q + t3.q]  # absolute angles from the x axis
    e = [sp.Matrix([sp.cos(a), sp.sin(a)]) for a in phi]
    n = [sp.Matrix([-sp.sin(a), sp.cos(a)]) for a in phi]
    joint2, joint3 = L1 * e[0], L1 * e[0] + L2 * e[1]
    centres = [L1 / 2 * e[0], joint2 + L2 / 2 * e[1], joint3 + d * e[2]]  # centres of pressure
    m_fin = c["sigma_fin"] * A
    masses = [c["m1"], c["m2"], m_fin]
    inertias = [c["m1"] * L1**2 / 12, c["m2"] * L2**2 / 12, 0]  # about the centres; fin: a point
    w = [t1.dq, t1.dq + t2.dq, t1.dq + t2.dq + t3.dq]
    areas = [c["A1"] * c["c_body"], c["A2"] * c["c_body"], A * c["c_fin"]]

    kinetic, thrust, side, power = 0, 0, 0, 0
    for p, m, inertia, wi, ni, area in zip(centres, masses, inertias, w, n, areas, strict=True):
        v = p.jacobian(q) * dq
        kinetic += m * v.dot(v) / 2 + inertia * wi**2 / 2
        vn = sp.expand(v.dot(ni))
        Fn = -rho_s * area * sp.Abs(vn) * vn / 2
        b.point_force(p, Fn * ni)
        thrust += -Fn * ni[0]
        side += Fn * ni[1]
        power += -Fn * vn
    b.kinetic_energy(kinetic)
    b.potential_energy(k2 * t2.q**2 / 2 + k3 * t3.q**2 / 2)
    b.dissipation((c["b1"] * t1.dq**2 + c["b2"] * t2.dq**2 + c["b3"] * t3.dq**2) / 2)
    tip_y = (joint3 + 2 * d * e[2])[1]
    b.output("thrust", thrust, unit="mN")
    b.output("hydro_power", power, unit="mW")
    b.output("side_force_sq", side**2, unit="mN^2")
    b.output("tip_excursion_sq", tip_y**2, unit="mm^2")

    b.actuator(
        "theta1",
        Actuator(mass="m_act", stiffness="k_act", max_displacement=8.0, force_scale=500.0,
                 transmission=CubicTransmission("tau1", "tau2")),
    )  # fmt: skip
    if two:
        b.actuator(
            "theta2",
            Actuator(mass="m_act_b", stiffness="k_act_b", max_displacement=6.0, force_scale=200.0,
                     transmission=CubicTransmission("tau1_b", "tau2_b")),
        )  # fmt: skip
    b.time_scale("delta")
    b.metadata(kind="swimmer", actuators=actuators)
    b.template_defaults(amplitudes=[0.3, 0.25, 0.45], phases_deg=[0.0, -135.0, -140.0])
    return b.build()


_UNITS = {
    "L1": "mm", "L2": "mm", "d_cp": "mm", "m1": "mg", "m2": "mg", "sigma_fin": "mg/mm^2",
    "A1": "mm^2", "A2": "mm^2", "c_body": "-", "c_fin": "-", "b1": "mN mm ms/rad",
    "b2": "mN mm ms/rad", "b3": "mN mm ms/rad", "m_act": "mg", "k_act": "mN/mm", "m_act_b": "mg",
    "k_act_b": "mN/mm",
}  # fmt: skip
_DESC = {
    "L1": "link 1 length", "L2": "link 2 length", "d_cp": "fin centre of pressure behind its joint",
    "m1": "link 1 mass", "m2": "link 2 mass", "sigma_fin": "fin areal mass",
    "A1": "link 1 lateral area", "A2": "link 2 lateral area",
    "c_body": "normal-force coefficient of links 1 and 2", "c_fin": "normal-force coefficient "
    "of the fin", "b1": "body joint damping", "b2": "second joint damping",
    "b3": "fin flexure damping", "m_act": "body actuator mass", "k_act": "body actuator stiffness",
    "m_act_b": "second actuator mass", "k_act_b": "second actuator stiffness",
}  # fmt: skip
