"""How many span strips the blade-element model needs: its forces on a fixed SDAB cycle against N.

The cycle is the preset's template with the default aerodynamics (the paper's recipe: the initial
design driven open loop at the drive frequency, one steady cycle scaled to the template's stroke
and hinge; what ``optimize --preset`` realises), the same for every N, played at that frequency
at the initial design: the mean ``lift`` output and the peak actuator force
(inverse dynamics, :meth:`~templatedesign.model.model.Model.actuator_effort`) per strip count, and
their relative departures from the finest count. docs/models.md prints the table::

    python -m templatedesign.models.robobee.aero_convergence
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .family import MG_PER_MN, flapping_wing

__all__ = ["strip_convergence"]


def strip_convergence(
    preset: str = "sdab",
    strips: Sequence[int] = (5, 10, 20, 40, 80, 160, 1280),
    samples: int = 200,
) -> list[dict[str, float]]:
    """Mean lift [mg] and peak actuator force [mN] of the blade-element model against N.

    Parameters
    ----------
    preset : str
        The wing preset.
    strips : sequence of int
        Strip counts; the last is the reference ("converged").
    samples : int
        Knots of the template cycle.

    Returns
    -------
    list of dict
        ``strips``, ``mean_lift_mg``, ``peak_force_mN``, and ``lift_error``, ``force_error``
        relative to the last row.
    """
    base = flapping_wing(preset)
    rec = base.template_defaults
    tpl = base.family.template(base, {}, knots=samples)
    delta = 1000.0 / (rec["drive_frequency_hz"] * tpl.knots)  # [ms per knot]
    q, dq, ddq = tpl.q, tpl.qp / delta, tpl.qpp / delta**2
    rows = []
    for n in strips:
        model = flapping_wing(preset, aero="blade-element", aero_strips=float(n))
        p = model.initial_params()
        lift = float(np.mean(model.output("lift", q, dq, p))) * MG_PER_MN
        i = model.actuated_indices[0]
        force = float(np.max(np.abs(model.actuator_effort(q, dq, ddq, p)[:, i])))
        rows.append({"strips": n, "mean_lift_mg": lift, "peak_force_mN": force})
    ref = rows[-1]
    for r in rows:
        r["lift_error"] = r["mean_lift_mg"] / ref["mean_lift_mg"] - 1
        r["force_error"] = r["peak_force_mN"] / ref["peak_force_mN"] - 1
    return rows


def _table(rows: list[dict[str, float]]) -> str:
    lines = [
        "| strips N | mean lift [mg] | rel. to N = {0} | peak actuator force [mN] | rel. to N = {0} |"
        .format(rows[-1]["strips"]),
        "|---:|---:|---:|---:|---:|",
    ]  # fmt: skip
    for r in rows:
        lines.append(
            f"| {r['strips']} | {r['mean_lift_mg']:.3f} | {r['lift_error']:+.2e} | "
            f"{r['peak_force_mN']:.3f} | {r['force_error']:+.2e} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - the docs' command
    print(_table(strip_convergence()))
