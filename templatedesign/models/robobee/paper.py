"""The flapping wing's part of the ``paper`` formulation (:mod:`templatedesign.design.formulation`).

The authors' formulation of the wing problem, as far as the paper (Sec. III-A.3) and their public
code (repository avikde/robobee3d, ``flapopt/w2d_paramopt.jl``, function ``opt1``) define it:

- **Minimum lift** as the linear constraint ``A_w >= alpha delta`` (III-A.3.e), ``alpha``
  calibrated at the initial design for the smallest admissible aspect ratio, as their
  ``minLiftConstraintLin`` does (``solver.lift = "linear"``), instead of the exact mean lift.
- **Wing density** ``rho_min A_w <= m_w <= rho_max A_w`` with ``rho_min = 0.01 mg/mm^2``: the
  lower value of the density limits their Fig. 4C sweep runs over (``wdens = 0.01 ... 0.013``);
  their code's default is 0.009 (``estimateWingDensity``, "from param0 = 0.5/54.4"), the value of
  the presets. ``rho_max = 0.02``.
- **Aspect ratio** 4 <= A_w / cbar^2 <= 6 (``wingARconstraintLin(maxAR=6, minAR=4)``).
- **Transmission nonlinearity** 0 <= tau2 <= 2 tau1 (``opt1``'s ``τ21ratiolim = 2.0``).

The generic part (every coordinate perturbed) is in the formulation module. The wing's family
gives these values for every model of the family
(:meth:`~templatedesign.models.robobee.family.FlappingWingFamily.formulation`): both presets (the
BigBee runs the same ``opt1`` in the authors' code) and a wing built through ``model_factory``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["PAPER_WING_OVERRIDES"]

#: Dotted config overrides of the ``paper`` formulation for the flapping wing.
PAPER_WING_OVERRIDES: dict[str, Any] = {
    "solver.lift": "linear",
    "constraints.density_min": 0.01,
    "constraints.density_max": 0.02,
    "constraints.ar_min": 4.0,
    "constraints.ar_max": 6.0,
    "constraints.tau2_max_ratio": 2.0,
}
