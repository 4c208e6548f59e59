r"""Resonator: the optimal transmission of a driven mass-spring-damper, against its closed form.

A mass m on a spring k and damper b is driven through the cubic transmission by an actuator of
mass m_act and stiffness k_act (``templatedesign.models.resonator``). For a sinusoidal template
x(t) = X sin(w t) and a linear transmission the least-RMS-force design has a closed form
(derived in the model's module docstring):

* with the spring fixed, the optimal ratio matches impedances, tau1^4 = K_a^2 / (K^2 + b^2 w^2),
  K = k - m w^2, K_a = k_act - m_act w^2;
* with the ratio fixed and the spring free, the spring tunes the whole system to resonance,
  k* = m w^2 - K_a / tau1^2, and only the damping is left to drive, u* = X tau1 b w.

This script solves both design problems, verifies each design by simulation and prints the
solver's numbers next to the closed form. Run ``python examples/resonator.py`` (``--json`` for
one JSON document on stdout).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from templatedesign import Structure, Weights, optimize_design, sinusoid_template
from templatedesign.models import resonator, resonator_optimum

VALUES = {"m": 10.0, "b": 2.0, "k": 100.0, "m_act": 2.0, "k_act": 50.0}
FREQUENCY_HZ = 500.0
KNOTS = 80
AMPLITUDE_MM = 1.0


def solve_both() -> dict:
    """Solve the fixed-spring and the free-spring problems and their closed forms.

    Returns
    -------
    dict
        ``impedance_matching`` and ``resonance``, each with the solver's design and peak force,
        the closed-form values, the verification and the solver status.
    """
    model = resonator(**VALUES, frequency_hz=FREQUENCY_HZ, knots=KNOTS)
    template = sinusoid_template(["x"], [AMPLITUDE_MM], knots=KNOTS)
    delta = 1000.0 / (FREQUENCY_HZ * KNOTS)
    omega = 2 * math.pi * FREQUENCY_HZ / 1000.0  # [rad/ms]
    rms_only = Weights(power=0.0, peak=0.0, rms=1.0, dy=0.0)
    out = {}
    tau1_fixed = 1.3
    cases = {
        "impedance_matching": {"k": VALUES["k"]},
        "resonance": {"tau1": tau1_fixed},
    }
    for name, fixed in cases.items():
        r = optimize_design(
            model,
            template,
            structure=Structure(knots=KNOTS),
            weights=rms_only,
            fixed={"delta": delta, "tau2": 0.0, **fixed},
        )
        closed = resonator_optimum(
            **VALUES,
            amplitude=AMPLITUDE_MM,
            omega=omega,
            knots=KNOTS,
            tau1_fixed=tau1_fixed if name == "resonance" else None,
        )
        out[name] = {
            "success": r.success,
            "status": r.status,
            "iterations": r.solver["iterations"],
            "params": r.params,
            "peak_actuator_force_mN": r.metrics["peak_actuator_force_mN"],
            "closed_form": closed,
            "verification": r.verification.to_dict(),
            "ok": r.ok,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: solve, compare, print; exit code 0 when both designs solve and verify."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="one JSON document on stdout")
    args = parser.parse_args(argv)
    out = solve_both()
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    else:
        a, b = out["impedance_matching"], out["resonance"]
        print(f"resonator at {FREQUENCY_HZ:g} Hz, amplitude {AMPLITUDE_MM:g} mm, N = {KNOTS}")
        print("spring fixed, transmission free (impedance matching):")
        print(
            f"  tau1   solver {a['params']['tau1']:.6f}   closed form "
            f"{a['closed_form']['tau1']:.6f}"
        )
        print(
            f"  peak force [mN]   solver {a['peak_actuator_force_mN']:.4f}   closed form "
            f"{a['closed_form']['peak_force']:.4f}"
        )
        print("transmission fixed, spring free (resonance):")
        print(
            f"  k [mN/mm]   solver {b['params']['k']:.4f}   closed form "
            f"{b['closed_form']['k_resonant']:.4f}"
        )
        print(
            f"  peak force [mN]   solver {b['peak_actuator_force_mN']:.4f}   closed form "
            f"{b['closed_form']['peak_force_resonant']:.4f}"
        )
        for name, case in out.items():
            v = case["verification"]
            print(
                f"{name}: {case['status']}, {case['iterations']} iterations; verification "
                f"{'OK' if v['ok'] else 'FAILED'}: {v['message']}"
            )
    return 0 if all(case["ok"] for case in out.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
