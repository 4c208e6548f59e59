"""Verification of a design by simulation: the optimal force drives the full model."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cycle.energy import series_departure
from ..cycle.fourier import FourierSeries, phase_difference_deg
from ..cycle.metrics import cycle_metrics, verification_keys
from ..model.model import Model
from .simulate import PeriodicDrive, SteadyState, periodic_steady_state

if TYPE_CHECKING:
    from ..design.results import DesignResult

__all__ = [
    "ATTRACTING",
    "PHASE_MIN_FUNDAMENTAL",
    "PHASE_TOLERANCE_DEG",
    "VERIFY_TOLERANCE",
    "Verification",
    "comparison_scales",
    "verify_design",
]

#: Largest relative error of a compared metric in a verified design.
VERIFY_TOLERANCE = 0.05
#: Largest phase error of a coordinate's fundamental in a verified design [deg].
PHASE_TOLERANCE_DEG = 3.0
#: An orbit counts as attracting when its largest Floquet multiplier is below this (1 minus a
#: margin for the integrator's own numerical damping, so an undamped orbit is not passed).
ATTRACTING = 1.0 - 1e-3

#: A coordinate's phase is compared when its fundamental is at least this share of its amplitude.
PHASE_MIN_FUNDAMENTAL = 0.05


@dataclass(frozen=True)
class Verification:
    """Simulation of the optimal actuator force against the optimiser's prediction.

    Attributes
    ----------
    ok : bool
        The simulation converged to a periodic orbit that attracts nearby motions and every
        compared metric is within its tolerance (``tolerances``).
    converged : bool
        The shooting method found a periodic orbit.
    tolerance : float
        Largest acceptable relative error.
    relative_errors : dict
        |simulated - predicted| / scale per compared metric (``scales``).
    predicted, simulated : dict
        The compared metrics.
    residual : float
        Periodicity residual max |x(T) - x(0)| of the simulated orbit.
    message : str
        What the comparison found and, on failure, what to try.
    simulated_metrics : dict
        All cycle metrics of the simulated steady state (same names as ``DesignResult.metrics``).
    trajectory : dict of ndarray
        The simulated cycle: ``t`` [ms], ``q``, ``dq``, ``u`` [mN], ``outputs``.
    floquet_multiplier : float
        Largest modulus of the orbit's Floquet multipliers (below 1: the orbit is attracting).
    phase_errors_deg : dict
        Per coordinate: phase of the simulated fundamental minus the predicted one [deg].
    phases_deg : dict
        Per coordinate: phase of the fundamental of the ``template``, the ``predicted`` and the
        ``simulated`` motion [deg] (sine convention, A sin(2 pi t / T + phase)).
    phase_tolerance_deg : float
        Largest acceptable phase error [deg].
    scales : dict
        Per compared metric, the denominator of its relative error: |predicted|, and for the
        mean of a declared output the larger of that and the output's scale (declared
        ``scale=``, else the predicted cycle amplitude), so a zero-mean output is compared
        with its size (:func:`~templatedesign.verify.verification.comparison_scales`).
    tolerances : dict
        Per compared metric, the largest acceptable |simulated - predicted| [its unit]:
        ``tolerance * scale``, or the output's ``verify_atol``.
    coordinates : tuple of str
        The model's coordinate names, in the order of the columns of ``trajectory["q"]``.
    coordinate_units : tuple of str
        Their units (``rad`` coordinates are shown in degrees).
    predicted_trajectory : dict of ndarray
        The optimiser's predicted cycle (``t`` [ms], ``q``), drawn beside the simulated one.
    """

    ok: bool
    converged: bool
    tolerance: float
    relative_errors: dict[str, float]
    predicted: dict[str, float]
    simulated: dict[str, float]
    residual: float
    message: str
    simulated_metrics: dict[str, float] = field(default_factory=dict)
    trajectory: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    floquet_multiplier: float = float("nan")
    phase_errors_deg: dict[str, float] = field(default_factory=dict)
    phases_deg: dict[str, dict[str, float]] = field(default_factory=dict)
    phase_tolerance_deg: float = PHASE_TOLERANCE_DEG
    scales: dict[str, float] = field(default_factory=dict)
    tolerances: dict[str, float] = field(default_factory=dict)
    coordinates: tuple[str, ...] = ()
    coordinate_units: tuple[str, ...] = ()
    predicted_trajectory: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "ok": self.ok,
            "converged": self.converged,
            "floquet_multiplier": self.floquet_multiplier,
            "tolerance": self.tolerance,
            "relative_errors": self.relative_errors,
            "scales": self.scales,
            "tolerances": self.tolerances,
            "phase_errors_deg": self.phase_errors_deg,
            "phase_tolerance_deg": self.phase_tolerance_deg,
            "phases_deg": self.phases_deg,
            "predicted": self.predicted,
            "simulated": self.simulated,
            "periodicity_residual": self.residual,
            "message": self.message,
            "coordinates": list(self.coordinates),
            "coordinate_units": list(self.coordinate_units),
        }

    def __repr__(self) -> str:
        from ..present.display import verification_repr

        return verification_repr(self)

    def _repr_html_(self) -> str:
        from ..present.display import verification_html

        return verification_html(self)


def verify_design(
    model: Model,
    result: DesignResult,
    *,
    tolerance: float = VERIFY_TOLERANCE,
    phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
) -> Verification:
    """Drive the full model with the optimal force and compare its steady state with the prediction.

    Parameters
    ----------
    model : Model
    result : DesignResult
    tolerance : float
        Largest acceptable relative error.
    phase_tolerance_deg : float
        Largest acceptable phase error of a coordinate's fundamental [deg].

    Returns
    -------
    Verification
    """
    traj = result.trajectory
    drive = PeriodicDrive.from_samples(traj["u"], traj["period"])
    x0 = np.concatenate([traj["q"][0], traj["dq"][0]])
    params = _with_constants(model, result)
    try:
        ss = periodic_steady_state(model, params, drive, x0=x0)
    except Exception as exc:  # a simulation failure is a failed verification, not a crash
        return _failed(exc, tolerance, phase_tolerance_deg)
    return _compare(model, result, params, ss, tolerance, phase_tolerance_deg)


def _failed(exc: Exception, tolerance: float, phase_tolerance_deg: float) -> Verification:
    """The verification of a design whose simulation raised ``exc``."""
    return Verification(
        False,
        False,
        tolerance,
        {},
        {},
        {},
        float("nan"),
        f"simulation failed: {exc}",
        phase_tolerance_deg=phase_tolerance_deg,
    )


def _compare(
    model: Model,
    result: DesignResult,
    params: Mapping[str, float],
    ss: SteadyState,
    tolerance: float,
    phase_tolerance_deg: float,
    sim: Mapping[str, float] | None = None,
) -> Verification:
    """The verification of ``result`` from the simulated steady state ``ss`` of its design
    (``sim``: its cycle metrics, when already computed)."""
    if sim is None:
        sim = cycle_metrics(
            model, params, q=ss.q, dq=ss.dq, u=ss.u, outputs=ss.outputs, period=ss.period
        )
    keys = verification_keys(model)
    pred = {k: result.metrics[k] for k in keys}
    simv = {k: sim[k] for k in keys}
    scales, atols = comparison_scales(model, result, pred, tolerance)
    diff = {k: abs(simv[k] - pred[k]) for k in keys}
    errs = {k: diff[k] / scales[k] for k in keys}
    excess = {k: diff[k] / atols[k] if np.isfinite(diff[k]) else np.inf for k in keys}
    phases, phase_errs = _phases(model, result, sim)
    agree = all(v <= 1.0 for v in excess.values())
    in_phase = all(abs(v) <= phase_tolerance_deg for v in phase_errs.values())
    stable = not np.isfinite(ss.floquet_multiplier) or ss.floquet_multiplier < ATTRACTING
    ok = ss.converged and agree and in_phase and stable
    worst = max(excess, key=excess.get) if excess else ""
    if not ss.converged:
        msg = _no_steady_state(result, ss.residual)
    elif not agree:
        msg = (
            f"simulation disagrees with the prediction: {_off_by(model, worst, errs, scales)}"
            f" (predicted {pred[worst]:.4g}, simulated {simv[worst]:.4g}); the design is not "
            "trustworthy. Try a larger dy weight, a smaller dy step bound or more knots"
        )
    elif not in_phase:
        c = max(phase_errs, key=lambda k: abs(phase_errs[k]))
        msg = (
            f"simulation is out of phase with the prediction: {c} by {phase_errs[c]:+.1f} deg "
            f"(tolerance {phase_tolerance_deg:g} deg); the design is not trustworthy. Try more "
            "knots or a smaller dy step bound"
        )
    elif not stable:
        msg = (
            "the simulated periodic orbit matches the prediction but does not attract nearby "
            f"motions (largest Floquet multiplier {ss.floquet_multiplier:.4f} >= 1): the robot "
            "would not settle on it. Add damping to the passive joints or change the template"
        )
    else:
        big = max((abs(v) for v in phase_errs.values()), default=0.0)
        msg = (
            f"simulation agrees with the prediction (largest error {errs.get(worst, 0.0):.2%} "
            f"in {worst or 'nothing compared'}; "
            f"phases within {big:.2f} deg; orbit attracting, Floquet multiplier "
            f"{ss.floquet_multiplier:.3f})"
        )
    traj_sim = {"t": ss.t, "q": ss.q, "dq": ss.dq, "u": ss.u, "outputs": ss.outputs}
    return Verification(
        ok,
        ss.converged,
        tolerance,
        errs,
        pred,
        simv,
        ss.residual,
        msg,
        sim,
        traj_sim,
        ss.floquet_multiplier,
        phase_errs,
        phases,
        phase_tolerance_deg,
        scales,
        atols,
        coordinates=tuple(model.coordinate_names),
        coordinate_units=tuple(c.unit for c in model.coordinates),
        predicted_trajectory={
            k: result.trajectory[k] for k in ("t", "q") if k in result.trajectory
        },
    )


def comparison_scales(
    model: Model, result: DesignResult, predicted: Mapping[str, float], tolerance: float
) -> tuple[dict[str, float], dict[str, float]]:
    """Per compared metric: the scale of its relative error and its absolute tolerance.

    The mean of a declared output is measured against the larger of |predicted mean| and the
    output's scale (its declared ``scale``, else half the peak-to-peak value of its predicted
    samples), so an output whose mean is zero (a lateral force, a lateral position) is held to
    ``tolerance`` times its size, not to a mean that is only round-off; an output declared with
    ``verify_atol`` is held to that absolute tolerance instead. Every other metric (amplitudes,
    the family's metrics) is measured against |predicted|.

    Parameters
    ----------
    model : Model
    result : DesignResult
    predicted : mapping
        The compared metrics of the prediction.
    tolerance : float
        Largest acceptable relative error.

    Returns
    -------
    scales, tolerances : dict
        Denominator of each relative error, and the largest acceptable |simulated - predicted|
        [the metric's unit].
    """
    outs = result.trajectory.get("outputs", {})
    scales, atols = {}, {}
    for key, value in predicted.items():
        scale = abs(value)
        atol = None
        name = key.removeprefix("mean_")
        if key.startswith("mean_") and name in model.outputs:
            decl = model.outputs[name]
            size = decl.scale
            if size is None and name in outs:
                size = float(np.ptp(np.asarray(outs[name], float))) / 2
            scale = max(scale, size or 0.0)
            atol = decl.verify_atol
        scales[key] = max(scale, 1e-12)
        atols[key] = atol if atol is not None else tolerance * scales[key]
    return scales, atols


def _off_by(model: Model, key: str, errs, scales) -> str:
    """How far ``key`` is off, against what it was measured."""
    name = key.removeprefix("mean_")
    decl = model.outputs.get(name) if key.startswith("mean_") else None
    if decl is None:
        return f"{key} off by {errs[key]:.1%}"
    unit = f" {decl.unit}" if decl.unit else ""
    if decl.verify_atol is not None:
        return (
            f"{key} off by {errs[key] * scales[key]:.4g}{unit} (absolute tolerance "
            f"{decl.verify_atol:g}{unit})"
        )
    return f"{key} off by {errs[key]:.1%} of its scale {scales[key]:.4g}{unit}"


def _phases(model: Model, result: DesignResult, sim: Mapping[str, float]):
    """Phases of each coordinate's fundamental (template, prediction, simulation) and errors.

    A coordinate whose predicted fundamental is below :data:`PHASE_MIN_FUNDAMENTAL` of its
    amplitude has no phase to compare (it is reported in ``phases_deg``, not in the errors).
    """
    phases: dict[str, dict[str, float]] = {}
    errs: dict[str, float] = {}
    Y = result.trajectory.get("template")
    q = np.asarray(result.trajectory["q"])
    for j, c in enumerate(model.coordinate_names):
        entry = {
            "predicted": result.metrics[f"phase_{c}_deg"],
            "simulated": sim[f"phase_{c}_deg"],
        }
        if Y is not None:
            entry["template"] = FourierSeries.from_samples(np.asarray(Y)[:, j]).phase_deg(1)
        phases[c] = entry
        fund = float(FourierSeries.from_samples(q[:, j]).amplitude(1)[0])
        amp = float(np.ptp(q[:, j])) / 2
        # a motion made mostly of higher harmonics has no meaningful phase of its fundamental
        if amp > 0 and fund > PHASE_MIN_FUNDAMENTAL * amp:
            errs[c] = phase_difference_deg(entry["simulated"], entry["predicted"])
    return phases, errs


def _with_constants(model: Model, result: DesignResult) -> dict[str, float]:
    params = dict(result.params)
    params.update(result.solver.get("constants", {}))
    return params


def _no_steady_state(result, residual: float) -> str:
    """Why the simulation found no periodic motion, as far as the result tells, and what to do."""
    msg = f"the simulation found no periodic steady state (residual {residual:.2e})"
    extra = getattr(result.solver, "extra", {}) or {}
    bal = extra.get("energy_balance") or {}
    causes = []
    if bal and not bal.get("ok", True):
        causes.append(
            f"the predicted cycle breaks the energy balance (actuator {bal['actuator_mW']:.4g} mW "
            f"against {bal['lost_mW']:.4g} mW lost)"
        )
    series = series_departure(result.metrics)
    if series:
        causes.append(f"{series}: lower constraints.tau2_max_epsilon")
    if not causes and not np.isfinite(residual):
        causes.append(
            "the motion diverged: the drive pushes a coordinate the model does not restore, or "
            "the design is far from the one the prediction describes"
        )
    elif not causes:
        causes.append(
            "the motion did not settle: a weakly damped or non-attracting orbit (check the "
            "passive coordinates' damping and restoring forces)"
        )
    return (
        f"{msg}: {'; '.join(causes)}. The design is not trustworthy; simulate it open loop "
        "(templatedesign simulate --param NAME=VALUE ...) to see the motion, or hold it closer to "
        "the template (a larger dy weight)"
    )
