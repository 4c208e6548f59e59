"""The 7-parameter 2-DOF passive-rotation flapping wing (paper Sec. III, DESIGN §3).

Units: mm, mg, ms, mN (1 mN = 1 mg mm / ms^2), rad. Coordinates q = (phi, psi): stroke (actuated
through the cubic transmission) and passive hinge pitch. Design vector, in order::

    cbar2 [mm^2]  tau1 [rad/mm]  mw [mg]  w_hinge [mm]  tau2 [rad/mm^3]  Aw [mm^2]  delta [ms]

Geometry: span along y, chord hanging down -z in the stroke frame; a point at chordwise distance d
below the spar and span position y is at R_z(phi) (-d sin psi, y, -d cos psi). The lumped wing mass
sits at (y_cp, r_m cbar) with pitch inertia I_xx = m_w (r_m cbar)^2 (eq. 24); the centre of
pressure at (y_cp, r_cp cbar), y_cp = r1 L_w, L_w = A_w / cbar. Hinge stiffness and damping are
linear in the hinge width. Aerodynamics are quasi-steady blade-element forces at the centre of
pressure (replaceable, :mod:`templatedesign.models.robobee.aero`; by name ``aero =
"sinusoidal" | "dickinson1999" | "blade-element"``, the last integrated over span strips with
rotational lift, added mass and rotational damping,
:mod:`templatedesign.models.robobee.blade_element`).

That is the default planform, ``planform = "lumped"``. With ``planform = "beta"`` (design
parameter ``rhat1``, Ellington's r^1, appended to the design vector) or ``"rectangle"`` the wing is
a flat plate of areal density m_w / A_w with the planform's chord distribution
(:mod:`templatedesign.models.robobee.planform`): its kinetic energy is the integral of
(1/2) sigma |v|^2 over the plate (the velocity of :func:`point` at depth d and span r), the force
magnitude takes the planform's r^2, and the force acts at span (r^3^3 / r^2^2) L_w and chordwise
depth r_cp cbar int r^2 c^2 / int r^2 c (the point where a strip-distributed quasi-steady force
has its resultant stroke and hinge torques). The constants r1, r2 and r_m belong to the lumped
planform only.

With the model key ``frozen_aero_arms = 1`` the aerodynamic force acts through the moment arms of
the initial design, as in the authors' code (``flapopt/w2d_model.jl``: the aerodynamic torque
``Jaero' Faero`` is evaluated at the initial parameters and scaled by ``A_w^2 AR``): the force
magnitude (1/2) rho dphi^2 A_w L_w^2 r2^2 is still that of the design, but the point it acts at
(spanwise r1 L_w0, chordwise r_cp cbar0) is the initial design's, so both torques scale as
A_w L_w^2 (= A_w^2 AR), not as A_w L_w^3 (stroke) and A_w L_w^2 cbar (hinge). The initial design
is the model's (its declared initial values, ``cbar2`` and ``Aw`` overrides included), not a
solve's ``initial`` table. Default 0: the centre of pressure moves with the design.

:func:`wing_builder` declares the model of a preset; the wing's family
(:mod:`templatedesign.models.robobee.family`) attaches itself and builds it
(:func:`~templatedesign.models.robobee.family.flapping_wing`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import sympy as sp

from ...errors import ModelError
from ...model.builder import ModelBuilder
from ...model.declarations import Actuator, CubicTransmission
from .aero import AeroModel, WingGeometry
from .aero_choice import AERO_KEYS, aero_model
from .planform import PLANFORMS, RHAT1_BOUNDS, RHAT1_INITIAL, Planform, make_planform

__all__ = ["wing_builder", "PRESETS", "WING_CONSTANTS"]

#: Constants of every preset's wing (each may be overridden by name in :func:`flapping_wing`).
WING_CONSTANTS: dict[str, float] = {
    "r1": 0.49,  # spanwise centre of pressure / L_w (DESIGN §3)
    "r2": 0.551,  # second moment of area, dimensionless (DESIGN §3)
    "r_m": 0.5,  # chordwise position of the lumped mass / cbar (paper III-A.1)
    "r_cp": 0.25,  # chordwise centre of pressure / cbar (paper footnote 9)
    "rho_air": 1.225e-3,  # air density [mg/mm^3]
    "k_psi_per_width": 3.0,  # hinge stiffness per width [mN mm / rad / mm]
    "b_psi_per_width": 1.8,  # hinge damping per width [mN mm ms / rad / mm]
}

PRESETS: dict[str, dict[str, Any]] = {
    "sdab": {
        "description": "split dual-actuator bee (SDAB), one wing and its actuator",
        "initial": {
            "cbar2": 3.2**2,
            "tau1": 2.6666,
            "mw": 0.55,
            "w_hinge": 2.5,
            "tau2": 0.0,
            "Aw": 54.4,
            "delta": 0.0758,
        },
        "constants": {
            "k_phi": 30.0,  # stroke stiffness [mN mm/rad]
            "m_act": 6.0,  # actuator effective mass [mg]
            "k_act": 240.0,  # actuator stiffness [mN/mm]
        },
        "qact_max": 0.3,  # actuator displacement limit [mm]
        "force_amplitude": 75.0,  # open-loop drive amplitude used for the template [mN]
        "drive_frequency_hz": 160.0,
        "template": {"stroke_pp_deg": 90.0, "hinge_pp_deg": 140.0, "knots": 80},
        "constraints": {
            "density_min": 0.009,  # wing areal density [mg/mm^2]
            "density_max": 0.02,
            "ar_min": 4.0,
            "ar_max": 6.0,
            "tau2_max_ratio": 2.0,
            "frequency_min_hz": 50.0,
            "frequency_max_hz": 300.0,
            "min_lift_mg": 180.0,
        },
        "sources": "DESIGN §3 (values of the authors' code and paper Sec. III, Table I)",
    },
    "bigbee": {
        "description": "BigBee, one wing and its actuator (paper Table I)",
        "initial": {
            # L_w = 25.5 mm, A_w = 179 mm^2 (Table I): cbar = A_w / L_w = 7.02 mm
            "cbar2": (179.0 / 25.5) ** 2,
            "tau1": 3.28,
            "mw": 179.0 * 0.0145,  # mid-range areal density 0.0145 mg/mm^2
            "w_hinge": 10.0,  # hinge resonance above the stroke's (positive lift), docs/models.md
            "tau2": 0.0,
            "Aw": 179.0,
            "delta": 1000.0 / (80.0 * 80),  # 80 Hz, near the measured BigBee resonance
        },
        # actuator: 4x the SDAB stiffness, mass for a ~1 kHz actuator resonance (docs/models.md)
        "constants": {"k_phi": 30.0, "m_act": 24.0, "k_act": 960.0},
        "qact_max": 0.3,
        "force_amplitude": 250.0,
        "drive_frequency_hz": 80.0,
        "template": {"stroke_pp_deg": 90.0, "hinge_pp_deg": 140.0, "knots": 80},
        "constraints": {
            "density_min": 0.009,
            "density_max": 0.02,
            "ar_min": 3.0,
            "ar_max": 6.0,
            "tau2_max_ratio": 2.0,
            "frequency_min_hz": 50.0,
            "frequency_max_hz": 300.0,
            "min_lift_mg": 250.0,
        },
        "sources": "Table I geometry and tau1; actuator and hinge: docs/models.md",
    },
}

_BOUNDS: dict[str, tuple[float, float, str, float, str]] = {
    # name: (lower, upper, unit, scale, description)
    "cbar2": (1.0, 150.0, "mm^2", 10.0, "squared mean chord"),
    "tau1": (0.3, 15.0, "rad/mm", 2.0, "linear transmission coefficient"),
    "mw": (0.05, 10.0, "mg", 0.5, "lumped wing mass"),
    "w_hinge": (0.1, 30.0, "mm", 2.0, "hinge flexure width"),
    "tau2": (0.0, 100.0, "rad/mm^3", 2.0, "cubic transmission coefficient"),
    "Aw": (5.0, 600.0, "mm^2", 50.0, "wing area"),
    "delta": (0.01, 1.0, "ms", 0.08, "time per template knot"),
    # the beta planform's design parameter (Ellington's r^1, appended to the design vector)
    "rhat1": (*RHAT1_BOUNDS, "", 0.05, "non-dimensional radius of the first moment of area"),
}

#: Constants of the lumped planform only (the point mass and its centre of pressure).
_LUMPED_CONSTANTS = ("r1", "r2", "r_m")


def wing_builder(
    preset: str = "sdab",
    *,
    aero: AeroModel | str | None = None,
    planform: str = "lumped",
    **overrides: float,
) -> ModelBuilder:
    """Declare the 2-DOF flapping-wing model of a preset (everything but its family).

    Parameters
    ----------
    preset : {"sdab", "bigbee"}
        Vehicle preset (initial design, actuator, constraint data).
    aero : AeroModel or str, optional
        Aerodynamic model or its name in
        :data:`~templatedesign.models.robobee.aero_choice.AERO_MODELS` (``"sinusoidal"``, the
        default :data:`~templatedesign.models.robobee.aero.DEFAULT_AERO`, the paper's;
        ``"dickinson1999"``; ``"blade-element"``, its span strips those of the planform); the
        model's family keeps it (``model.family.aero``) for the estimates that use the same lift.
    planform : {"lumped", "beta", "rectangle"}
        The wing's planform (:mod:`templatedesign.models.robobee.planform`; config key
        ``model.planform``). ``"lumped"`` (default) is the paper's point mass; ``"beta"`` adds
        the design parameter ``rhat1`` (bounds [0.4, 0.6], initial 0.49; ``rhat1`` among the
        overrides sets its initial value); ``"rectangle"`` is a uniform chord.
    **overrides : float
        Any constant by name (``k_phi``, ``m_act``, ``k_act``, ``r1``, ``r2``, ``r_m``, ``r_cp``,
        ``rho_air``, ``k_psi_per_width``, ``b_psi_per_width``, ``qact_max``, ``force_amplitude``),
        any initial parameter value by name (``cbar2``, ``tau1``, ...), or ``frozen_aero_arms``
        (1: the aerodynamic moment arms of the initial design, as the authors' code; 0, the
        default: those of the design; see the module docstring), or the blade-element model's
        keys ``aero_strips``, ``aero_rotational``, ``aero_added_mass``,
        ``aero_rotational_damping``, ``aero_moving_cop``, ``aero_x0`` (with ``aero =
        "blade-element"``; :mod:`templatedesign.models.robobee.blade_element`).

    Returns
    -------
    ModelBuilder
        With outputs ``lift`` and ``drag`` [mN], the preset's default constraint data
        (``constraint_defaults``) and template settings (``template_defaults``).
    """
    if preset not in PRESETS:
        raise ModelError(f"unknown preset {preset!r}", fix=f"use one of {sorted(PRESETS)}")
    spec = PRESETS[preset]
    shape = make_planform(planform) if planform in PLANFORMS else _unknown_planform(planform)
    consts: dict[str, float] = {**WING_CONSTANTS, **spec["constants"]}
    initial = dict(spec["initial"])
    if not shape.lumped:
        consts = {k: v for k, v in consts.items() if k not in _LUMPED_CONSTANTS}
        lumped_only = sorted(set(overrides) & set(_LUMPED_CONSTANTS))
        if lumped_only:
            raise ModelError(
                f"{lumped_only[0]} is a constant of the lumped planform, not of {planform!r}",
                where=f"model.{lumped_only[0]}",
                fix='drop it, or set model.planform = "lumped"',
            )
    if shape.name == "beta":
        initial["rhat1"] = RHAT1_INITIAL
    qact_max = float(overrides.pop("qact_max", spec["qact_max"]))
    force_amp = float(overrides.pop("force_amplitude", spec["force_amplitude"]))
    frozen = overrides.pop("frozen_aero_arms", 0.0)
    aero = aero_model(aero, **{k: overrides.pop(k) for k in AERO_KEYS if k in overrides})
    if frozen not in (0, 1):
        raise ModelError(
            f"frozen_aero_arms = {frozen} is neither 0 nor 1",
            where="model.frozen_aero_arms",
            fix="give 1 (moment arms of the initial design) or 0 (of the design, the default)",
        )
    for key, value in overrides.items():
        if key in consts:
            consts[key] = float(value)
        elif key in initial:
            initial[key] = float(value)
        else:
            known = [*consts, *initial, "qact_max", "force_amplitude", "frozen_aero_arms", "aero"]
            known += [*AERO_KEYS, "planform"]
            raise ModelError(
                f"unknown flapping-wing override {key!r}", fix=f"use one of {sorted(known)}"
            )
    for key, value in (("qact_max", qact_max), ("force_amplitude", force_amp)):
        if not value > 0 or value == float("inf"):
            raise ModelError(
                f"{key} = {value} must be a positive number",
                where=f"model.{key}",
                fix="give a value > 0",
            )
    return _build(
        preset, spec, consts, initial, qact_max, force_amp, aero, frozen=bool(frozen), shape=shape
    )


def _unknown_planform(name: Any) -> Planform:
    raise ModelError(
        f"unknown planform {name!r}", where="model.planform", fix=f"use one of {list(PLANFORMS)}"
    )


def _build(
    preset: str,
    spec: Mapping[str, Any],
    consts: Mapping[str, float],
    initial: Mapping[str, float],
    qact_max: float,
    force_amp: float,
    aero: AeroModel,
    *,
    frozen: bool = False,
    shape: Planform | None = None,
) -> ModelBuilder:
    b = ModelBuilder(f"flapping_wing[{preset}]")
    phi = b.coordinate("phi", unit="rad", actuated=True)
    psi = b.coordinate("psi", unit="rad")
    shape = shape or make_planform("lumped")
    P = {}
    names = ("cbar2", "tau1", "mw", "w_hinge", "tau2", "Aw", "delta")
    for name in (*names, "rhat1") if "rhat1" in initial else names:
        lo, hi, unit, scale, desc = _BOUNDS[name]
        P[name] = b.parameter(
            name,
            initial=initial[name],
            lower=lo,
            upper=hi,
            unit=unit,
            scale=scale,
            description=desc,
        )
    units = {"k_phi": "mN mm/rad", "m_act": "mg", "k_act": "mN/mm", "rho_air": "mg/mm^3"}
    C = {
        k: b.constant(k, v, unit=units.get(k, ""), runtime=(k == "k_phi"), positive=True)
        for k, v in consts.items()
    }
    cbar = sp.sqrt(P["cbar2"])
    Lw = P["Aw"] / cbar
    if shape.lumped:  # the paper's point mass and centre of pressure
        r2, ycp, dcp = C["r2"], C["r1"] * Lw, C["r_cp"] * cbar
    else:
        shape = make_planform(shape.name, rhat1=P.get("rhat1"), strips=shape.strips)
        r2, ycp, dcp = shape.r2(), shape.span_cp() * Lw, C["r_cp"] * cbar * shape.chord_cp()

    def point(d: sp.Expr, span: sp.Expr = ycp) -> sp.Matrix:
        local = sp.Matrix([-d * sp.sin(psi.q), span, -d * sp.cos(psi.q)])
        Rz = sp.Matrix(
            [
                [sp.cos(phi.q), -sp.sin(phi.q), 0],
                [sp.sin(phi.q), sp.cos(phi.q), 0],
                [0, 0, 1],
            ]
        )
        return Rz * local

    q = sp.Matrix([phi.q, psi.q])
    dq = sp.Matrix([phi.dq, psi.dq])
    if shape.lumped:
        p_w = point(C["r_m"] * cbar)
        v_w = p_w.jacobian(q) * dq
        I_xx = P["mw"] * (C["r_m"] * cbar) ** 2
        b.kinetic_energy(P["mw"] * (v_w.T * v_w)[0] / 2 + I_xx * psi.dq**2 / 2)
    else:
        b.kinetic_energy(_plate_kinetic_energy(point, q, dq, P["mw"], cbar, Lw, shape))
    k_psi = C["k_psi_per_width"] * P["w_hinge"]
    b_psi = C["b_psi_per_width"] * P["w_hinge"]
    b.potential_energy(C["k_phi"] * phi.q**2 / 2 + k_psi * psi.q**2 / 2)
    b.dissipation(b_psi * psi.dq**2 / 2)

    frozen_point = None
    if frozen:  # the moment arms of the initial design (numbers), the force of the design
        cbar0 = sp.Float(initial["cbar2"]) ** sp.Rational(1, 2)
        Lw0 = sp.Float(initial["Aw"]) / cbar0
        if shape.lumped:
            frozen_point = point(C["r_cp"] * cbar0, C["r1"] * Lw0)
        else:
            s0 = shape.at(initial.get("rhat1", RHAT1_INITIAL))
            frozen_point = point(C["r_cp"] * cbar0 * s0.chord_cp(), s0.span_cp() * Lw0)
    wing = WingGeometry(
        phi=phi, psi=psi, cbar=cbar, wing_length=Lw, wing_area=P["Aw"], constants=C,
        values=consts, point=point, frozen_point=frozen_point, r2=r2, cp_point=point(dcp, ycp),
        planform=None if shape.lumped else shape,
    )  # fmt: skip
    lift, drag = aero.declare(b, wing)
    b.output("lift", lift, unit="mN")
    b.output("drag", drag, unit="mN")

    b.actuator(
        "phi",
        Actuator(
            mass="m_act",
            stiffness="k_act",
            max_displacement=qact_max,
            force_scale=force_amp,
            transmission=CubicTransmission("tau1", "tau2"),
        ),
    )
    b.time_scale("delta")
    # the wing's own design constraints (paper III-A.3 (b), (c)): areal density and aspect ratio,
    # with limits that solves and sweeps may change (constraints.density_min etc.)
    lim = spec["constraints"]
    rho_min = b.constraint_data(
        "density_min",
        lim["density_min"],
        unit="mg/mm^2",
        lower=0.0,
        description="min areal density",
    )
    rho_max = b.constraint_data(
        "density_max",
        lim["density_max"],
        unit="mg/mm^2",
        lower=0.0,
        description="max areal density",
    )
    ar_min = b.constraint_data("ar_min", lim["ar_min"], lower=0.0, description="min aspect ratio")
    ar_max = b.constraint_data("ar_max", lim["ar_max"], lower=0.0, description="max aspect ratio")
    b.constraint("wing_density_min", P["mw"] - rho_min * P["Aw"], lower=0.0,
                 description="m_w >= rho_min A_w")  # fmt: skip
    b.constraint("wing_density_max", rho_max * P["Aw"] - P["mw"], lower=0.0,
                 description="m_w <= rho_max A_w")  # fmt: skip
    b.constraint("aspect_ratio_min", P["Aw"] - ar_min * P["cbar2"], lower=0.0,
                 description="A_w >= AR_min cbar^2")  # fmt: skip
    b.constraint("aspect_ratio_max", ar_max * P["cbar2"] - P["Aw"], lower=0.0,
                 description="A_w <= AR_max cbar^2")  # fmt: skip
    b.constraint_defaults(**spec["constraints"])
    b.template_defaults(
        stroke_pp_deg=spec["template"]["stroke_pp_deg"],
        hinge_pp_deg=spec["template"]["hinge_pp_deg"],
        drive_frequency_hz=spec["drive_frequency_hz"],
        force_amplitude_mN=force_amp,
    )
    extra = {"frozen_aero_arms": True} if frozen else {}
    if not shape.lumped:  # the lumped default's metadata (and content hash) stay as they were
        extra["planform"] = shape.name
    b.metadata(preset=preset, description=spec["description"], sources=spec["sources"], **extra)
    return b


def _plate_kinetic_energy(point, q, dq, mw, cbar, Lw, shape: Planform) -> sp.Expr:
    """Kinetic energy of the flat-plate wing: (1/2) sigma |v|^2 over the planform [mg mm^2/ms^2].

    The velocity of a point at span r and chordwise depth d is v = r a + d b (``point`` is linear
    in both), so with sigma = m_w / A_w the integral over 0 <= d <= c(r), 0 <= r <= L_w is
    (m_w / 2) [L_w^2 r^2^2 a.a + cbar L_w J_21 a.b + cbar^2 J_3 / 3 b.b]
    (:meth:`~templatedesign.models.robobee.planform.Planform.inertia_moments`).
    """
    r, d = sp.symbols("r_span d_chord", real=True)
    v = point(d, r).jacobian(q) * dq
    a, bv = v.diff(r), v.diff(d)
    aa, ab, bb = (sp.trigsimp(sp.expand(x.dot(y))) for x, y in ((a, a), (a, bv), (bv, bv)))
    r2sq, j21, j3 = shape.inertia_moments()
    return mw * (Lw**2 * r2sq * aa + cbar * Lw * j21 * ab + cbar**2 * j3 / 3 * bb) / 2
