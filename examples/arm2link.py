r"""Two-link planar arm: a driven shoulder and a passive elastic elbow, designed to swing.

The shoulder is driven by a linear actuator (mass m_act, stiffness k_act, stroke limit qact_max)
through the odd cubic transmission shoulder = tau1 x + tau2 x^3 / 3; the elbow is a passive torsion
spring k2 with viscous damping b2. The task is a swing: one cycle of

    shoulder(t) = 0.5 sin(w t)            [rad]
    elbow(t)    = 0.6 sin(w t - pi / 3)   [rad]   (the forearm lags the upper arm, like a whip)

at a cycle frequency between 20 and 30 Hz. The design that realises it with the least actuator
effort (mean positive power plus peak force) is found over

    mu2 [-]          share of the arm's total mass in link 2 (link mass distribution)
    c2 [mm]          centre of mass of link 2, measured from the elbow (mass distribution)
    k2 [mN mm/rad]   elbow stiffness
    tau1 [rad/mm]    linear transmission coefficient
    tau2 [rad/mm^3]  cubic transmission coefficient
    delta [ms]       time per template knot (the cycle frequency is 1 / (N delta))

and verified by simulating the full model driven by the optimal actuator force.

Units are the package's: mm, mg, ms, mN (1 mN = 1 mg mm / ms^2), rad; a millimetre-scale arm
(8 mm links, 40 mg) behind a piezoelectric-bender-like actuator. The arm moves in a horizontal
plane (no gravity) by default; ``--vertical`` hangs it in a vertical plane (gravity 9.81e-3
mm/ms^2, swinging about the hanging position). See docs/guide.md for a step-by-step account of
how this model is written, and docs/assumptions.md for its limits.

Run ``python examples/arm2link.py`` (``--json`` for one JSON document on stdout, ``--sweep`` for
a sweep over the cycle frequency, ``--plot DIR`` for the cycle figure).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np
import sympy as sp

from templatedesign import (
    Actuator,
    CubicTransmission,
    DesignProblem,
    DesignResult,
    DesignSpec,
    Model,
    ModelBuilder,
    Structure,
    Template,
    Weights,
    sinusoid_template,
)

KNOTS = 80
GRAVITY_MM_PER_MS2 = 9.81e-3
TASK = {"frequency_min_hz": 20.0, "frequency_max_hz": 30.0}
WEIGHTS = Weights(power=1.0, peak=1.0, dy=1000.0)


def arm_model(*, vertical: bool = False, b1: float = 2.0, b2: float = 20.0) -> Model:
    """Build the two-link arm.

    Parameters
    ----------
    vertical : bool
        Hang the arm in a vertical plane (gravity along -y, angles from the hanging position)
        instead of moving it in a horizontal plane.
    b1, b2 : float
        Shoulder and elbow damping [mN mm ms/rad].

    Returns
    -------
    Model
        Coordinates ``shoulder`` (actuated) and ``elbow`` (passive, relative to link 1); output
        ``dissipation`` [mW], the power lost in the joint dampers.
    """
    b = ModelBuilder("arm2link")
    sh = b.coordinate("shoulder", unit="rad", actuated=True)
    el = b.coordinate("elbow", unit="rad")

    # design parameters: mass distribution, elbow stiffness, transmission, time scale
    mu2 = b.parameter(
        "mu2",
        initial=0.5,
        lower=0.05,
        upper=0.95,
        unit="-",
        scale=0.5,
        description="share of the total mass in link 2",
    )
    c2 = b.parameter(
        "c2",
        initial=0.6,
        lower=0.5,
        upper=8.0,
        unit="mm",
        scale=1.0,
        description="centre of mass of link 2 from the elbow",
    )
    k2 = b.parameter(
        "k2",
        initial=4.0,
        lower=0.1,
        upper=500.0,
        unit="mN mm/rad",
        scale=5.0,
        description="elbow stiffness",
    )
    b.parameter(
        "tau1",
        initial=2.5,
        lower=0.5,
        upper=20.0,
        unit="rad/mm",
        scale=2.0,
        description="linear transmission coefficient",
    )
    b.parameter(
        "tau2",
        initial=0.0,
        lower=0.0,
        upper=50.0,
        unit="rad/mm^3",
        scale=1.0,
        description="cubic transmission coefficient",
    )
    b.parameter(
        "delta",
        initial=0.5,
        lower=0.05,
        upper=5.0,
        unit="ms",
        scale=0.5,
        description="time per template knot",
    )

    # fixed numbers of the arm and its actuator
    m_total = b.constant("m_total", 40.0, unit="mg", description="mass of both links")
    l1 = b.constant("l1", 8.0, unit="mm", description="length of link 1 (uniform rod)")
    rg2 = b.constant("rg2", 2.0, unit="mm", description="radius of gyration of link 2")
    b1 = b.constant("b1", float(b1), unit="mN mm ms/rad", description="shoulder joint damping")
    b2 = b.constant("b2", float(b2), unit="mN mm ms/rad", description="elbow damping")
    g = b.constant("g", GRAVITY_MM_PER_MS2 if vertical else 0.0, unit="mm/ms^2")
    b.constant("m_act", 6.0, unit="mg", description="actuator effective mass")
    b.constant("k_act", 240.0, unit="mN/mm", description="actuator stiffness")

    # kinematics: centres of mass in the plane of motion (y up; angles from the -y axis)
    m1, m2 = m_total * (1 - mu2), m_total * mu2
    a1, a12 = sh.q, sh.q + el.q
    p1 = sp.Matrix([l1 / 2 * sp.sin(a1), -l1 / 2 * sp.cos(a1)])
    p2 = sp.Matrix([l1 * sp.sin(a1) + c2 * sp.sin(a12), -l1 * sp.cos(a1) - c2 * sp.cos(a12)])
    q = sp.Matrix([sh.q, el.q])
    dq = sp.Matrix([sh.dq, el.dq])
    v1, v2 = p1.jacobian(q) * dq, p2.jacobian(q) * dq
    w1, w12 = sh.dq, sh.dq + el.dq

    b.kinetic_energy(
        m1 * v1.dot(v1) / 2
        + m1 * l1**2 / 12 * w1**2 / 2
        + m2 * v2.dot(v2) / 2
        + m2 * rg2**2 * w12**2 / 2
    )
    b.potential_energy(k2 * el.q**2 / 2 + g * (m1 * p1[1] + m2 * p2[1]))
    b.dissipation(b1 * sh.dq**2 / 2 + b2 * el.dq**2 / 2)
    b.output("dissipation", b1 * sh.dq**2 + b2 * el.dq**2, unit="mW")

    b.actuator(
        "shoulder",
        Actuator(
            mass="m_act",
            stiffness="k_act",
            max_displacement=0.3,
            force_scale=10.0,
            transmission=CubicTransmission("tau1", "tau2"),
        ),
    )
    b.time_scale("delta")
    b.metadata(kind="arm2link", plane="vertical" if vertical else "horizontal")
    return b.build()


def swing_template(
    *,
    knots: int = KNOTS,
    shoulder_amplitude: float = 0.5,
    elbow_amplitude: float = 0.6,
    elbow_lag: float = math.pi / 3,
) -> Template:
    """The swing: sinusoids of the shoulder and of the lagging elbow.

    Parameters
    ----------
    knots : int
        Knots per cycle N.
    shoulder_amplitude, elbow_amplitude : float
        Amplitudes [rad].
    elbow_lag : float
        Phase by which the elbow lags the shoulder [rad].

    Returns
    -------
    Template
    """
    return sinusoid_template(
        ["shoulder", "elbow"],
        [shoulder_amplitude, elbow_amplitude],
        [0.0, -elbow_lag],
        knots=knots,
    )


def design(
    model: Model,
    template: Template,
    *,
    problem: DesignProblem | None = None,
    task: dict[str, float] | None = None,
    verify: bool = True,
    warm: bool = False,
) -> DesignResult:
    """Optimise (and verify) the arm for a swing template.

    Parameters
    ----------
    model : Model
        From :func:`arm_model`.
    template : Template
        From :func:`swing_template`.
    problem : DesignProblem, optional
        A compiled problem to re-use (sweeps); built when omitted.
    task : dict, optional
        Constraint data; default :data:`TASK` (the cycle frequency band [Hz]).
    verify : bool
        Verify the design by simulation.
    warm : bool
        Start from the problem's previous solution.

    Returns
    -------
    DesignResult
    """
    problem = problem or DesignProblem(model, Structure(knots=template.knots))
    spec = DesignSpec(template=template, weights=WEIGHTS, data=dict(task or TASK))
    return problem.solve(spec, verify=verify, warm=warm)


def frequency_sweep(
    model: Model, template: Template, frequencies_hz: list[float]
) -> list[dict[str, float]]:
    """Optimal design at each fixed cycle frequency, one compiled problem, warm-started.

    Parameters
    ----------
    model : Model
        From :func:`arm_model`.
    template : Template
        The swing.
    frequencies_hz : list of float
        Cycle frequencies [Hz].

    Returns
    -------
    list of dict
        Per frequency: the design, peak force [mN], mean power [mW], peak actuator displacement
        [mm] and whether the solve succeeded.
    """
    problem = DesignProblem(model, Structure(knots=template.knots))
    rows = []
    for f in frequencies_hz:
        r = design(
            model,
            template,
            problem=problem,
            task={"frequency_min_hz": f, "frequency_max_hz": f},
            verify=False,
            warm=True,
        )
        rows.append(
            {
                "frequency_hz": f,
                **r.params,
                "peak_actuator_force_mN": r.metrics["peak_actuator_force_mN"],
                "mean_mech_power_mW": r.metrics["mean_mech_power_mW"],
                "peak_actuator_displacement_mm": r.metrics["peak_actuator_displacement_mm"],
                "success": r.success,
            }
        )
    return rows


def summary(result: DesignResult, template: Template) -> dict:
    """The numbers a reader of the example wants, as a JSON-ready dict."""
    v = result.verification
    dy = np.asarray(result.trajectory["q"]) - template.q
    return {
        "success": result.success,
        "status": result.status,
        "iterations": result.solver["iterations"],
        "solve_time_s": result.solver["time_s"],
        "params": result.params,
        "initial_params": result.initial_params,
        "metrics": {k: float(x) for k, x in result.metrics.items()},
        "initial_metrics": {k: float(x) for k, x in result.initial_metrics.items()},
        "active_constraints": result.active_constraints,
        "max_abs_dy_rad": float(np.abs(dy).max()),
        "verification": None if v is None else v.to_dict(),
        "simulated_metrics": {}
        if v is None
        else {k: float(x) for k, x in v.simulated_metrics.items()},
    }


def _print_human(model: Model, doc: dict, sweep: list[dict] | None) -> None:
    print(
        f"two-link arm ({model.metadata['plane']} plane): {doc['status']}, "
        f"{doc['iterations']} iterations, {doc['solve_time_s'] * 1e3:.0f} ms"
    )
    print(f"{'parameter':<22}{'initial':>12}{'optimal':>12}")
    for p in model.parameters:
        name = f"{p.name} [{p.unit}]"
        print(f"{name:<22}{doc['initial_params'][p.name]:>12.4g}{doc['params'][p.name]:>12.4g}")
    for key in (
        "frequency_hz",
        "peak_actuator_force_mN",
        "mean_mech_power_mW",
        "net_mech_power_mW",
        "mean_dissipation",
        "peak_actuator_displacement_mm",
        "amplitude_shoulder",
        "amplitude_elbow",
    ):
        print(
            f"{key:<30}{doc['initial_metrics'].get(key, float('nan')):>12.4g}"
            f"{doc['metrics'][key]:>12.4g}"
        )
    print("active constraints: " + (", ".join(doc["active_constraints"]) or "none"))
    print(f"largest elbow perturbation |dy|: {doc['max_abs_dy_rad']:.4f} rad")
    v = doc["verification"]
    if v is not None:
        errs = ", ".join(f"{k} {e:.2%}" for k, e in v["relative_errors"].items())
        print(f"verification: {'OK' if v['ok'] else 'FAILED'} ({errs})")
    if sweep:
        print(
            f"\n{'f [Hz]':>8}{'tau1':>9}{'tau2':>9}{'k2':>9}{'peak u [mN]':>13}"
            f"{'power [mW]':>12}{'x_act [mm]':>12}"
        )
        for row in sweep:
            print(
                f"{row['frequency_hz']:>8.1f}{row['tau1']:>9.3f}{row['tau2']:>9.3f}"
                f"{row['k2']:>9.3f}{row['peak_actuator_force_mN']:>13.3f}"
                f"{row['mean_mech_power_mW']:>12.4f}{row['peak_actuator_displacement_mm']:>12.3f}"
            )


def main(argv: list[str] | None = None) -> int:
    """Command line: optimise, verify, print; exit code 0 when solved and verified."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertical", action="store_true", help="hang the arm under gravity")
    parser.add_argument("--json", action="store_true", help="one JSON document on stdout")
    parser.add_argument("--sweep", action="store_true", help="also sweep the cycle frequency")
    parser.add_argument("--plot", metavar="DIR", help="write the cycle figure to DIR")
    args = parser.parse_args(argv)

    model = arm_model(vertical=args.vertical)
    template = swing_template()
    result = design(model, template)
    doc = summary(result, template)
    sweep = frequency_sweep(model, template, [20.0, 30.0, 40.0, 45.0, 50.0]) if args.sweep else None
    doc["sweep"] = sweep
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from templatedesign.present.plots import plot_cycle, save_figure

        doc["figures"] = [
            str(p) for p in save_figure(plot_cycle(model, result), args.plot, "arm2link_cycle")
        ]
    if args.json:
        print(json.dumps(doc, indent=2, default=float))
    else:
        _print_human(model, doc, sweep)
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
