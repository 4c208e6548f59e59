"""The wing's part of the ``authors`` formulation (:mod:`templatedesign.design.formulation`).

The authors' formulation of the wing problem as their public code computes it (repository
avikde/robobee3d, folder ``flapopt/``: ``w2d_model.jl`` the model, ``w2d_paramopt.jl`` the
design problem ``opt1``, ``run_w2d.jl`` the settings the runs use), each setting a dotted config
override (:func:`paper_wing_overrides`; a key the config gives keeps its value):

- **Minimum lift** as the linear constraint ``A_w >= alpha delta`` (paper III-A.3.e;
  ``minLiftConstraintLin``), ``solver.lift = "linear"``, instead of the exact mean lift.
- **Calibration of alpha**: ``constraints.min_lift_calibration_delta = 1000 / (80 f_drive)`` [ms]
  (0.078125 ms for the SDAB's 160 Hz). Their ``Aw_dtmin = (Aw/dt) sqrt(AR0/newAR)
  sqrt(minlift/avgLift0)`` takes ``avgLift0 = avgLift(m, opt, traj0, param0)``, the lift of the
  template ``traj0`` that ``initTraj`` simulates at ``freq = 0.16`` kHz with ``N = 80`` knots (knot
  time 1/(N freq) = 0.078125 ms), but ``dt = param0[7] = 0.0758`` ms, the initial design's knot
  time (164.9 Hz). So the lift enters at 160 Hz and ``A_w0 / delta`` at 164.9 Hz, an alpha
  0.078125 / 0.0758 = 1.031 times the one of a single cycle (:meth:`~.family.FlappingWingFamily.
  prepare`); ``newAR = 4.0`` is the ``ar_min`` below.
- **Wing density** ``rho_min A_w <= m_w <= rho_max A_w`` with ``rho_min = 0.009`` and
  ``rho_max = 0.02`` mg/mm^2: ``estimateWingDensity`` returns ``rholims = [0.009, 0.02]`` ("from
  param0 = 0.5/54.4"), which ``opt1`` uses unless its argument ``wingdens1`` is given; only their
  Fig. 4C sweep gives it (``nonlinBenefit`` of ``w2d_nlbenefit.jl``, ``wdens = 0.01 ... 0.013``).
- **Aspect ratio** 4 <= A_w / cbar^2 <= 6 (``wingARconstraintLin(maxAR=6, minAR=4)``).
- **Transmission nonlinearity** 0 <= tau2 <= 2 tau1 (``opt1``'s ``τ21ratiolim = 2.0``).
- **Parameter bounds** (``POPTS.plimsL`` / ``plimsU`` of ``run_w2d.jl``, "These are the actual
  lims"): cbar^2 [0.1, 50] mm^2, tau1 [1, 3.5] rad/mm, m_w [0.1, 100] mg, hinge width [0.5, 20]
  mm, tau2 [0, 100] rad/mm^3, A_w [20, 500] mm^2 (``bounds.NAME``). Their bounds on the knot time
  are ``dtlims = 1 / (N cycleFreqLims)`` with ``cycleFreqLims = [0.3, 0.05]`` kHz: the cycle
  frequency in [50, 300] Hz, ``constraints.frequency_min_hz`` / ``frequency_max_hz`` (the presets'
  values; an earlier version of the script has [0.3, 0.1] kHz).
- **Chordwise centre of pressure** ``r_cp = 0.4`` (``rcopnondim(Ψ) = 0.4`` in ``w2d_model.jl``, the
  Chen (2016) formula commented out; the paper's footnote 9 and the model's default say 0.25):
  ``model.r_cp``.
- **Frozen aerodynamic moment arms** ``model.frozen_aero_arms = 1``
  (:mod:`~templatedesign.models.robobee.wing`): their parameter-affine dynamics
  (``cu.paramAffine``, ``HF``) take the aerodynamic torque ``Jaero' Faero`` at the parameters of
  the initial design and scale it by the design's ``Aw^2 AR`` (the lumped parameter
  ``paramLumped[4]``, "ignore dependence of COP moving"): the force magnitude follows the design,
  the moment arms r1 L_w (stroke) and r_cp cbar (hinge) stay the initial design's.

The generic part (every coordinate perturbed, ...) is in the formulation module. The wing's family
gives these values for every model of the family
(:meth:`~templatedesign.models.robobee.family.FlappingWingFamily.formulation`): both presets (the
BigBee runs the same ``opt1`` and ``POPTS`` in the authors' code) and a wing built through
``model_factory`` (its factory must accept the model keys ``r_cp`` and ``frozen_aero_arms``, as
:func:`~templatedesign.models.robobee.family.flapping_wing` does).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ...model.model import Model

__all__ = ["AUTHORS_KNOTS", "PAPER_WING_OVERRIDES", "paper_wing_overrides"]

#: Knots of the authors' template (``initTraj(...; N=80)``).
AUTHORS_KNOTS = 80

#: Dotted config overrides of the ``authors`` formulation for every flapping wing (the one that
#: depends on the model, the lift calibration, is added by :func:`paper_wing_overrides`).
PAPER_WING_OVERRIDES: dict[str, Any] = {
    "solver.lift": "linear",
    "constraints.density_min": 0.009,
    "constraints.density_max": 0.02,
    "constraints.ar_min": 4.0,
    "constraints.ar_max": 6.0,
    "constraints.tau2_max_ratio": 2.0,
    "constraints.frequency_min_hz": 50.0,
    "constraints.frequency_max_hz": 300.0,
    "bounds.cbar2": (0.1, 50.0),
    "bounds.tau1": (1.0, 3.5),
    "bounds.mw": (0.1, 100.0),
    "bounds.w_hinge": (0.5, 20.0),
    "bounds.tau2": (0.0, 100.0),
    "bounds.Aw": (20.0, 500.0),
    "model.r_cp": 0.4,
    "model.frozen_aero_arms": 1.0,
}


def paper_wing_overrides(model: Model) -> dict[str, Any]:
    """The wing's dotted overrides of the ``authors`` formulation for ``model``.

    Parameters
    ----------
    model : Model
        A flapping wing; its template's drive frequency [Hz] (``template_defaults``) gives the
        knot time of the lift that calibrates alpha, 1000 / (80 f_drive) [ms].

    Returns
    -------
    dict
        :data:`PAPER_WING_OVERRIDES` and ``constraints.min_lift_calibration_delta``.
    """
    f_drive = float(model.template_defaults["drive_frequency_hz"])
    delta_l = 1000.0 / (AUTHORS_KNOTS * f_drive)
    return {**PAPER_WING_OVERRIDES, "constraints.min_lift_calibration_delta": delta_l}
