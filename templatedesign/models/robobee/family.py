"""What the flapping wing adds to the core (:class:`~templatedesign.model.family.ModelFamily`).

- ``constraints.min_lift_mg``: the wing's spelling of a floor on the mean of its ``lift`` output
  [mg]. With the structural option ``lift = "exact"`` (default) it is the core's output bound
  ``outputs.lift.min_mean`` (in mN); with ``lift = "linear"`` it is the paper's approximate form
  A_w >= alpha delta (Sec. III-A.3.e), alpha calibrated per solve at the initial design (the lift
  of the template at the knot time ``constraints.min_lift_calibration_delta`` if given, else at
  the initial design's own); with ``lift = "off"`` it is ignored.
- Derived metrics with the DESIGN §5 names (``mean_lift_mg``, ``specific_lift``, ``aspect_ratio``,
  ``wing_length_mm``, ``stroke_amplitude_deg``, ``hinge_amplitude_deg``) and the verification's
  compared quantities (stroke and hinge amplitude, mean lift).
- The template recipe of the paper: the initial design driven open loop, one steady cycle scaled to
  the requested peak-to-peak stroke and hinge (``template.stroke_pp_deg``, ``hinge_pp_deg``).

- Its part of the ``authors`` formulation (:mod:`templatedesign.models.robobee.paper`), its drawing
  (:class:`~templatedesign.models.robobee.draw.WingSection`) and its presets, the named models
  ``sdab`` and ``bigbee`` of :func:`flapping_wing`.

The wing's areal density and aspect-ratio limits are constraints the model itself declares
(:func:`templatedesign.models.robobee.wing.wing_builder`); a preset's default constraint data and
template settings are declared fields of its model (``constraint_defaults``,
``template_defaults``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import sympy as sp

from ...design.constraints import Constraint, ConstraintContext
from ...errors import ConfigError, SuspiciousUnitWarning
from ...model.declarations import ConstraintData
from ...model.family import MetricBound, ModelFamily, Outline, OutputBounds
from ...model.model import Model
from .aero import DEFAULT_AERO, AeroModel
from .aero_choice import AERO_KEYS, aero_model
from .paper import paper_wing_overrides
from .planform import model_planform
from .wing import wing_builder

__all__ = [
    "FlappingWingFamily",
    "MG_PER_MN",
    "aero_actuator_force",
    "bigbee",
    "flapping_wing",
    "sdab",
]

MG_PER_MN = 1000.0 / 9.81
"""Weight in mg of a force of 1 mN (g = 9.81 m/s^2)."""


_AERO_FORCE: dict[str, Any] = {}


def _aero_force_function(model: Model):
    """``(q..., dq..., p..., c...) -> [-Dtau Q_a per actuated coordinate]``, compiled once."""
    key = model.content_hash
    if key not in _AERO_FORCE:
        Q = model.generalised_force_vector
        series = model.transmission_series
        exprs = [-series[i]["Dtau"] * Q[i] for i in model.actuated_indices]
        args = model.q_symbols + model.dq_symbols + model.p_symbols + model.c_symbols
        _AERO_FORCE[key] = sp.lambdify(args, [model.bake(e) for e in exprs], modules="numpy")
    return _AERO_FORCE[key]


def aero_actuator_force(model: Model, params: Mapping[str, float], q, dq) -> np.ndarray:
    """The aerodynamic part of each actuator's force along a motion [mN].

    The wing's external forces are its aerodynamic forces (one point force at the centre of
    pressure, :func:`~templatedesign.models.robobee.wing.wing_builder`); their generalised force
    on the actuated stroke, Q_phi = J^T F, reaches the actuator through the transmission as
    ``-D tau(phi) Q_phi`` (the model's series D tau = tau1 + tau2 phi^2 / tau1^2, as in its
    dynamics, :attr:`~templatedesign.model.model.Model.effort`): the part of the actuator force
    that balances aerodynamic drag. Its peak over the cycle is the authors' ``FD∞`` (their Fig. 3
    actuator "mass" FD∞ x delta_act, their Fig. 4C specific lift lift / FD∞).

    Parameters
    ----------
    model : Model
        A flapping-wing model.
    params : mapping
        Design parameters (missing ones take their initial value) and runtime constants.
    q, dq : array_like, shape (M, n)
        Positions [rad] and physical velocities [rad/ms].

    Returns
    -------
    ndarray, shape (M, n_actuated)
    """
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    p = model.param_vector({k: v for k, v in params.items() if k in model.param_names})
    c = model.constant_vector(params)
    cols = [q[:, i] for i in range(model.n)] + [dq[:, i] for i in range(model.n)]
    rows = _aero_force_function(model)(*cols, *p, *c)
    return np.stack([np.broadcast_to(np.asarray(r, float), (q.shape[0],)) for r in rows], axis=1)


def _linear_lift(ctx: ConstraintContext):
    # A_w >= alpha delta (paper III-A.3.e), alpha calibrated per solve from the template
    return ctx.P["Aw"] - ctx.data["min_lift_alpha"] * ctx.P["delta"], 0.0, math.inf


class FlappingWingFamily(ModelFamily):
    """The 2-DOF passive-rotation flapping wing of :func:`~templatedesign.models.flapping_wing`.

    Parameters
    ----------
    aero : AeroModel, optional
        The aerodynamic model the wing's forces and ``lift`` output are built with (default
        :data:`~templatedesign.models.robobee.aero.DEFAULT_AERO`), kept for the estimates that
        use the same quasi-steady lift (the paper's Fig. 6). It enters the model's content hash
        through the forces it builds, so the fingerprint need not name it.
    """

    name = "flapping_wing"
    options = {"lift": ("exact", "linear", "off")}
    template_keys = ("stroke_pp_deg", "hinge_pp_deg", "drive_frequency_hz", "force_amplitude_mN")
    bound_spellings = (("min_lift_mg", "lift.min_mean"),)

    def __init__(self, aero: AeroModel | None = None) -> None:
        self.aero: AeroModel = aero or DEFAULT_AERO

    def data(self, options: Mapping[str, str]) -> tuple[ConstraintData, ...]:
        floor = ConstraintData("min_lift_mg", 0.0, "mg", lower=0.0, description="mean lift floor")
        # read by the linear form only; accepted with every form, so that a formulation giving it
        # holds when a config chooses another lift form
        calibration = ConstraintData(
            "min_lift_calibration_delta",
            0.0,
            "ms",
            lower=0.0,
            description="knot time of the template lift that calibrates alpha (0: delta0)",
        )
        if options.get("lift") == "linear":
            alpha = ConstraintData("min_lift_alpha", 0.0, "mm^2/ms", lower=0.0, computed=True)
            return (floor, alpha, calibration)
        return (floor, calibration)

    def translate(self, model, data, outputs, options):
        data, outputs = dict(data), dict(outputs)
        mode = options.get("lift", "exact")
        if mode == "exact":
            mg = data.pop("min_lift_mg", None)
            if mg is not None and mg > 0:
                floor = OutputBounds(min_mean=float(mg) / MG_PER_MN)
                outputs["lift"] = floor.merged(outputs["lift"]) if "lift" in outputs else floor
        elif mode == "off":
            data.pop("min_lift_mg", None)
        return data, outputs

    def constraints(self, model, options) -> list[Constraint]:
        if options.get("lift") != "linear":
            return []
        return [
            Constraint(
                "min_lift",
                _linear_lift,
                description="lift >= min_lift_mg in the paper's linear form A_w >= alpha delta",
            )
        ]

    def prepare(
        self,
        model,
        data: Mapping[str, float],
        *,
        initial: Mapping[str, float],
        initial_output_means: Callable[[], Mapping[str, float]],
        options: Mapping[str, str],
    ) -> dict[str, float]:
        """alpha of A_w >= alpha delta (linear lift form only).

        At fixed kinematics the quasi-steady lift grows as (A_w / delta)^2 AR, so
        alpha = (A_w0 / delta0) sqrt(min_lift / lift0 * AR0 / AR_min): calibrated at the initial
        design and made conservative for the smallest admissible aspect ratio (as the authors did).

        ``lift0`` is the mean lift of the template at the initial design. By default the template
        is played at the initial design's knot time delta0, so lift0 and A_w0 / delta0 belong to
        one cycle. With ``min_lift_calibration_delta`` = delta_L > 0 [ms] the lift is the one at
        knot time delta_L, lift0 (delta0 / delta_L)^2 (exact: the quasi-steady lift is quadratic
        in the rates), while A_w0 / delta0 keeps delta0. That is the authors' calibration
        (:mod:`.paper`): their ``avgLift0`` is the lift of their 160 Hz template, their ``dt`` the
        0.0758 ms (164.9 Hz) of the initial design, which makes alpha larger by delta_L / delta0.
        """
        if options.get("lift") != "linear":
            return {}
        want = float(data.get("min_lift_mg", 0.0))
        if want <= 0:
            return {"min_lift_alpha": 0.0}
        lift0 = float(initial_output_means()["lift"]) * MG_PER_MN
        if lift0 <= 0:
            return {"min_lift_alpha": 0.0}
        delta_l = float(data.get("min_lift_calibration_delta", 0.0))
        if delta_l > 0:
            lift0 *= (initial["delta"] / delta_l) ** 2
        ar0 = initial["Aw"] / initial["cbar2"]
        ar_min = float(data.get("ar_min", 0.0)) or ar0
        alpha = initial["Aw"] / initial["delta"] * math.sqrt(want / lift0 * max(ar0 / ar_min, 1.0))
        return {"min_lift_alpha": alpha}

    def metrics(self, model, params, base) -> dict[str, float]:
        """Flapping-wing metrics (DESIGN §5 names) from a design and the generic cycle metrics.

        ``specific_lift`` is the force-specific mean lift of the paper's Fig. 4C, mean lift [mg]
        per peak actuator force [mN].
        """
        cbar = math.sqrt(params["cbar2"])
        lift_mg = base.get("mean_lift", float("nan")) * MG_PER_MN
        peak = base["peak_actuator_force_mN"]
        return {
            "mean_lift_mg": lift_mg,
            "specific_lift": lift_mg / peak if peak > 0 else float("nan"),
            "aspect_ratio": params["Aw"] / params["cbar2"],
            "wing_length_mm": params["Aw"] / cbar,
            "stroke_amplitude_deg": math.degrees(base["amplitude_phi"]),
            "hinge_amplitude_deg": math.degrees(base["amplitude_psi"]),
        }

    def trajectory_metrics(self, model, params, *, q, dq, u, outputs) -> dict[str, float]:
        """``peak_aero_actuator_force_mN``: the peak over the cycle of the aerodynamic part of
        the actuator force [mN] (:func:`aero_actuator_force`; the authors' ``FD∞``)."""
        fd = aero_actuator_force(model, params, q, dq)
        return {"peak_aero_actuator_force_mN": float(np.abs(fd).max()) if fd.size else 0.0}

    def metric_rows(self, model) -> list[tuple[str, str]]:
        return [
            ("frequency_hz", "frequency [Hz]"),
            ("mean_lift_mg", "mean lift [mg]"),
            ("peak_actuator_force_mN", "peak actuator force [mN]"),
            ("peak_actuator_displacement_mm", "peak actuator displacement [mm]"),
            ("mean_mech_power_mW", "mean mech. power [mW]"),
            ("specific_lift", "specific lift [mg/mN]"),
            ("aspect_ratio", "aspect ratio [-]"),
            ("wing_length_mm", "wing length L_w [mm]"),
            ("stroke_amplitude_deg", "stroke amplitude [deg]"),
            ("hinge_amplitude_deg", "hinge amplitude [deg]"),
        ]

    def requested_lines(self, model, requested, metrics) -> list[str]:
        """The lift floor in mg, as the wing's users spell it (other output bounds as usual)."""
        lines = []
        mg = requested.get("min_lift_mg")
        if mg:
            lines.append(f"lift requested {mg:.1f} mg, attained {metrics['mean_lift_mg']:.1f} mg")
        others = {k: v for k, v in requested.get("outputs", {}).items() if not (mg and k == "lift")}
        return lines + super().requested_lines(model, {"outputs": others}, metrics)

    def metric_bounds(self, model, requested) -> list[MetricBound]:
        """The lift floor in mg (``constraints.min_lift_mg``), other output bounds as usual."""
        mg = requested.get("min_lift_mg")
        out = []
        if mg:
            out.append(
                MetricBound(
                    "lift", "mean_lift_mg", "min", float(mg), "mg", "constraints.min_lift_mg"
                )
            )
        given = requested.get("outputs", {})
        if mg and "lift" in given:  # the floor translated into outputs.lift.min_mean, not twice
            given = {**given, "lift": {k: v for k, v in given["lift"].items() if k != "min_mean"}}
        return out + super().metric_bounds(model, {"outputs": given})

    def spelling_conflicts(self, model, data, outputs, options) -> list[str]:
        """``constraints.min_lift_mg`` and ``outputs.lift.min_mean`` both given."""
        mg = data.get("min_lift_mg")
        lift = outputs.get("lift")
        if not mg or lift is None or lift.min_mean is None:
            return []
        given = (
            f"constraints.min_lift_mg = {mg:g} mg and outputs.lift.min_mean = "
            f"{lift.min_mean:g} mN ({lift.min_mean * MG_PER_MN:.4g} mg) both bound the mean lift"
        )
        mode = options.get("lift", "exact")
        if mode == "exact":
            return [f"{given}: outputs.lift.min_mean wins; give only one of them"]
        if mode == "off":
            return [
                f"{given}: lift = 'off' drops constraints.min_lift_mg, "
                "outputs.lift.min_mean holds; give only one of them"
            ]
        return [
            f"{given}: both hold (min_lift_mg in the linear lift form, outputs.lift.min_mean "
            "on the predicted cycle); give only one of them"
        ]

    def verification_keys(self, model) -> tuple[str, ...]:
        return ("stroke_amplitude_deg", "hinge_amplitude_deg", "mean_lift_mg")

    def formulation(self, name: str, model) -> dict[str, Any]:
        """The wing's part of the ``authors`` formulation (:func:`.paper.paper_wing_overrides`)."""
        return paper_wing_overrides(model) if name == "authors" else {}

    def presets(self) -> dict[str, Callable[..., Model]]:
        """``sdab`` and ``bigbee`` (:func:`flapping_wing` of each preset)."""
        return {"sdab": sdab, "bigbee": bigbee}

    def outline(self, model, params) -> Outline:
        """The wing seen from above: spar (leading edge) along the span, the chord below it.

        The planform of the model (``model.planform``; the lumped wing is drawn with the beta
        chord at r^1 = 0.49, whose r^2 is the lumped model's 0.551) scaled to the design's span
        L_w = A_w / cbar and mean chord cbar [mm].
        """
        shape = model_planform(model, params)
        name = shape.name
        rhat1 = float(shape.r1())
        cbar = math.sqrt(float(params["cbar2"]))
        span = float(params["Aw"]) / cbar
        r, c = shape.outline()
        x = np.concatenate([r * span, r[::-1] * span])
        y = np.concatenate([np.zeros_like(r), -c[::-1] * cbar])
        note = {
            "lumped": "lumped wing (drawn with the beta chord at r\u03021 = 0.49)",
            "beta": f"beta planform, r\u03021 = {rhat1:.3f}, r\u03022 = {float(shape.r2()):.3f}",
            "rectangle": "rectangular planform",
        }[name]
        return Outline(
            tuple(float(v) for v in x),
            tuple(float(v) for v in y),
            xlabel="span from the stroke axis [mm]",
            ylabel="chord below the spar [mm]",
            note=f"{note}, A_w = {float(params['Aw']):.1f} mm^2, L_w = {span:.2f} mm",
        )

    def geometry_artist(self, model):
        """The chord section at the centre of pressure, seen from the tip."""
        from .draw import WingSection

        return WingSection

    def _peak_to_peak(self, model, settings: Mapping[str, Any]) -> list[float]:
        rec = model.template_defaults
        for key in ("stroke_pp_deg", "hinge_pp_deg"):
            _check_degrees(key, settings.get(key))
        return [
            math.radians(settings.get("stroke_pp_deg") or rec["stroke_pp_deg"]),
            math.radians(settings.get("hinge_pp_deg") or rec["hinge_pp_deg"]),
        ]

    def template(self, model, settings, *, knots: int):
        """The paper's recipe: the initial design driven open loop, one cycle scaled."""
        from ...verify.simulate import simulated_template

        pp = self._peak_to_peak(model, settings)
        rec = model.template_defaults
        _check_drive(settings, rec)
        return simulated_template(
            model,
            model.initial_params(),
            frequency_hz=settings.get("drive_frequency_hz") or rec["drive_frequency_hz"],
            force_amplitude=settings.get("force_amplitude_mN") or rec["force_amplitude_mN"],
            knots=knots,
            peak_to_peak=dict(zip(model.coordinate_names, pp, strict=True)),
        )

    def sinusoid_defaults(self, model, settings):
        """Stroke and hinge amplitudes of the preset; the hinge leads by a quarter cycle."""
        amps = [v / 2 for v in self._peak_to_peak(model, settings)]
        return amps, [0.0, math.pi / 2]


def flapping_wing(
    preset: str = "sdab",
    *,
    aero: AeroModel | str | None = None,
    **overrides: float,
) -> Model:
    """Build the 2-DOF flapping-wing model of a preset, of the :class:`FlappingWingFamily`.

    Parameters
    ----------
    preset, aero, **overrides
        As :func:`~templatedesign.models.robobee.wing.wing_builder`: the preset's name, the
        aerodynamic model or its name (``"sinusoidal"``, the default
        :data:`~templatedesign.models.robobee.aero.DEFAULT_AERO`; ``"dickinson1999"``;
        ``"blade-element"`` with its ``aero_*`` keys; the family keeps the model as
        ``model.family.aero`` for the estimates that use the same lift), and constants or
        initial parameter values by name.

    Returns
    -------
    Model
        With outputs ``lift`` and ``drag`` [mN] and the preset's default constraint data and
        template settings.
    """
    aero = aero_model(aero, **{k: overrides.pop(k) for k in AERO_KEYS if k in overrides})
    b = wing_builder(preset, aero=aero, **overrides)
    b.family(FlappingWingFamily(aero))
    return b.build()


def sdab(**overrides: float) -> Model:
    """The SDAB preset (:func:`flapping_wing` with ``preset="sdab"``)."""
    return flapping_wing("sdab", **overrides)


def bigbee(**overrides: float) -> Model:
    """The BigBee preset (:func:`flapping_wing` with ``preset="bigbee"``)."""
    return flapping_wing("bigbee", **overrides)


def _check_degrees(key: str, value: Any) -> None:
    """Warn about a peak-to-peak angle [deg] that looks like radians or is beyond a full turn."""
    if value is None or not isinstance(value, (int, float)) or value <= 0:
        return
    where = f"template.{key} = {value:g}"
    if value <= 2 * math.pi:
        msg = (
            f"{where}: a swing of {value:g} deg peak to peak, which looks like radians "
            f"({math.degrees(value):.4g} deg); the key is in degrees"
        )
    elif value > 360.0:
        raise ConfigError(
            f"{value:g} deg peak to peak is more than a full turn: not a wing's swing",
            where=f"template.{key}",
            fix=f"give template.{key} in degrees, in (0, 360] (the paper's SDAB: stroke 90, "
            "hinge 140)",
        )
    else:
        return
    warnings.warn(msg, SuspiciousUnitWarning, stacklevel=4)


#: How far [factor] the template's drive may be from the preset's (its frequency and force): far
#: outside, the open-loop simulation of the initial design needs more steps than can be taken, or
#: no wing moves so.
DRIVE_FACTOR = 100.0


def _check_drive(settings: Mapping[str, Any], rec: Mapping[str, Any]) -> None:
    """Refuse a template drive (frequency [Hz], force [mN]) far from the preset's."""
    for key, unit in (("drive_frequency_hz", "Hz"), ("force_amplitude_mN", "mN")):
        value = settings.get(key)
        if value is None or not isinstance(value, (int, float)):
            continue
        lo, hi = rec[key] / DRIVE_FACTOR, rec[key] * DRIVE_FACTOR
        if not lo <= value <= hi:
            raise ConfigError(
                f"{value:g} {unit} is implausible for the open-loop drive of this wing (its "
                f"preset's is {rec[key]:g} {unit})",
                where=f"template.{key}",
                fix=f"give template.{key} in [{lo:g}, {hi:g}] {unit}, or leave it out",
            )
