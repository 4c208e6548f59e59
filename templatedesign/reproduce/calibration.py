"""Calibration of the flapping-wing model to measured stroke-vs-frequency tables and kinematics.

**Data.** Stroke-vs-frequency tables (``normstroke``: peak-to-peak stroke [deg] per drive voltage
and frequency) and tracked cycles (``kinematics``: the stroke and hinge angles of one cycle). The
data manifest (:mod:`templatedesign.reproduce.manifest`) says which vehicle, model variant and
voltage coding each file is; a table it does not list is taken as the preset's own design.

**Model.** The model variant of each file (:data:`~templatedesign.reproduce.measured.VARIANTS`:
the preset with the file's transmission and wing), built by
:func:`~templatedesign.models.robobee.family.flapping_wing` with the given ``model.*``
overrides and the fitted constants made runtime
(:meth:`~templatedesign.model.model.Model.with_runtime_constants`), driven by
F = k V sin(2 pi f t) with k the actuator force per volt (:data:`FORCE_PER_VOLT`, start:
:func:`~templatedesign.reproduce.measured.force_per_volt`). Each table's points are simulated in
a frequency sweep upwards, each steady state starting from the previous one (as on the bench).

**Residuals** [deg]: per table row, model minus measured peak-to-peak stroke; per tracked cycle,
the stroke and hinge peak-to-peak and the hinge's first-harmonic phase relative to the stroke's.
One residual variance for all of them (all in degrees).

**Fit.** Levenberg–Marquardt (:func:`~templatedesign.verify.least_squares.levenberg_marquardt`),
positive constants in log space, with the exact Jacobian: the orbit's derivatives with respect
to the constants and the drive through the periodic solve
(:func:`~templatedesign.verify.sensitivity.orbit_sensitivities`), then those of the sampled peaks
(the parabola through the largest sample and its neighbours) and of the first harmonics.

**Report.** Estimates with 95 % intervals, identifiability, correlation, residuals per file, and
per table the resonance (frequency of the largest normalised stroke) and the peak normalised
stroke at the table's best voltage: measured, and of the model before and after, like for like
(``model_before``, ``model_after``: the model's orbits compared with the table, at the table's
frequencies; a table that stops on the rising flank gives its last frequency, for the data and
the model alike) and on a fine grid reaching 25 % beyond the table
(``model_*_fine_grid``: the largest of the sweeps up and down). The model curves are swept up and
down; where the two differ the model has a jump with hysteresis (``hysteresis_hz``).

**Branches.** Where the model has two stable orbits at a table point, the bench may have been on
either: with ``branch="nearest"`` (the default) each point is compared with the orbit of the sweep
up or of the sweep down, whichever is nearer the measurement; with ``branch="up"`` with the sweep
up's. **Starts.** The sum of squares can have several minima (a model with a jump and one
without); before iterating, each positive fitted constant's start is tried at 0.1, 0.3, 3 and
10 times its value (one at a time) and the best of these starts is kept (``scan_starts``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..models.robobee.family import flapping_wing
from ..verify.continuation import frequency_sweep
from ..verify.least_squares import LeastSquaresFit, levenberg_marquardt
from ..verify.sensitivity import DRIVE_SCALE, orbit_sensitivities
from ..verify.simulate import PeriodicDrive
from .calibration_data import TableData, load_calibration_data
from .measured import REFERENCE_VOLTAGE_V, VARIANTS, force_per_volt

__all__ = ["FORCE_PER_VOLT", "DEFAULT_FIT", "CalibrationResult", "calibrate", "fittable"]

#: The actuator force amplitude per volt [mN/V] (a drive quantity, not a model constant).
FORCE_PER_VOLT = "force_per_volt"
#: What ``calibrate`` fits unless told: the stroke stiffness, the force per volt and the hinge
#: stiffness per width.
DEFAULT_FIT = ("k_phi", FORCE_PER_VOLT, "k_psi_per_width")


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` returns.

    Attributes
    ----------
    preset : str
        The flapping-wing preset the variants start from.
    fit : LeastSquaresFit
        The least-squares fit (estimates, intervals, correlation, Fisher information); its
        ``initial`` is the start the iterations took (after the scan of starts).
    rms_before_deg : float
        RMS residual [deg] of the model as given (before calibration).
    units : dict
        Fitted name -> unit.
    model_overrides : dict
        The ``model.*`` overrides the model was built with (besides the fitted constants).
    residuals : dict
        Per data file: ``kind``, ``n``, ``rms_before_deg``, ``rms_after_deg`` and the rows.
    resonance_hz, peak_normalised_stroke_deg_per_V : dict
        ``measured``, ``model_before``, ``model_after`` of the first table, and ``by_table``.
    curves : dict
        Per table: frequencies [Hz] and normalised stroke [deg/V], model before and after, up
        and down.
    hysteresis_hz : dict
        Per table, ``before`` and ``after``: frequencies where the up and down sweeps differ.
    data : tuple of str
        The data files.
    """

    preset: str
    fit: LeastSquaresFit
    rms_before_deg: float
    units: dict[str, str]
    model_overrides: dict[str, Any]
    residuals: dict[str, dict[str, Any]]
    resonance_hz: dict[str, Any]
    peak_normalised_stroke_deg_per_V: dict[str, Any]
    curves: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    hysteresis_hz: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    data: tuple[str, ...] = ()

    @property
    def values(self) -> dict[str, float]:
        """Fitted name -> estimate."""
        return dict(self.fit.values)

    def model_values(self) -> dict[str, float]:
        """The ``model.*`` values of the calibration: the fitted constants, and the force per
        volt as ``force_amplitude`` (the drive amplitude at the 180 V reference voltage)."""
        out = {k: v for k, v in self.fit.values.items() if k != FORCE_PER_VOLT}
        if FORCE_PER_VOLT in self.fit.values:
            out["force_amplitude"] = self.fit.values[FORCE_PER_VOLT] * REFERENCE_VOLTAGE_V
        return out

    def to_json(self) -> dict[str, Any]:
        """The ``calibrate --json`` document (DESIGN §8)."""
        f = self.fit
        names = list(f.names)
        return {
            "estimates": {
                n: {
                    "value": f.values[n],
                    "unit": self.units.get(n, ""),
                    "ci95": list(f.ci95[n]),
                    "initial": f.initial[n],
                }
                for n in names
            },
            "identifiable": dict(f.identifiable),
            "not_identifiable_because": dict(f.why),
            "correlation": {
                a: {b: float(f.correlation[i, j]) for j, b in enumerate(names)}
                for i, a in enumerate(names)
            },
            "fisher_eigenvalues": [float(x) for x in f.fisher_eigenvalues],
            "residuals": self.residuals,
            "residual_rms_deg": {
                "before": self.rms_before_deg,
                "start": _rms(f.initial_residuals),
                "after": _rms(f.residuals),
            },
            "resonance_hz": self.resonance_hz,
            "peak_normalised_stroke_deg_per_V": self.peak_normalised_stroke_deg_per_V,
            "hysteresis_hz": self.hysteresis_hz,
            "model_curves": self.curves,
            "preset": self.preset,
            "model_overrides": dict(self.model_overrides),
            "calibration_values": self.model_values(),
            "data": list(self.data),
            "iterations": f.iterations,
            "converged": f.converged,
            "message": f.message,
        }

    def to_toml(self) -> str:
        """The calibration file (``calibrate --out``) that ``--calibration FILE`` reads."""
        from ..config.calibration_file import calibration_toml

        return calibration_toml(self)


def _rms(r) -> float:
    """RMS of the finite entries (NaN: no orbit there; see ``n_no_orbit``)."""
    r = np.asarray(r, float)
    r = r[np.isfinite(r)]
    return float(np.sqrt(np.mean(r**2))) if r.size else math.nan


def fittable(model) -> dict[str, str]:
    """Names :func:`calibrate` can fit for ``model``, name -> unit: its constants and
    :data:`FORCE_PER_VOLT`."""
    return {**{c.name: c.unit for c in model.constants}, FORCE_PER_VOLT: "mN/V"}


def _first_harmonic_phase(y: np.ndarray) -> complex:
    k = np.arange(y.shape[0])
    return np.exp(-2j * np.pi * k / y.shape[0]) @ y


def _peak_to_peak(y: np.ndarray, dy: np.ndarray) -> tuple[float, np.ndarray]:
    """max - min of periodic samples, each refined by the parabola through the extreme sample
    and its neighbours, and its derivative (dy: shape (M, p))."""

    def vertex(sign: float):
        k = int(np.argmax(sign * y))
        i = np.array([k - 1, k, (k + 1) % len(y)])
        ym, y0, yp = y[i]
        dm, d0, dp = dy[i]
        a, b = yp - ym, yp - 2 * y0 + ym
        if b == 0:
            return y0, d0
        val = y0 - a * a / (8 * b)
        dval = d0 - (2 * a * (dp - dm) * b - a * a * (dp - 2 * d0 + dm)) / (8 * b * b)
        return val, dval

    hi, dhi = vertex(1.0)
    lo, dlo = vertex(-1.0)
    return hi - lo, dhi - dlo


class _Problem:
    """The residuals of the data and their exact Jacobian for values of the fitted names."""

    def __init__(self, preset, tables, kins, fit, overrides, fpv0, branch="up"):
        self.preset, self.tables, self.kins = preset, tables, kins
        self.branch = branch
        self.fit = tuple(fit)
        base = flapping_wing(preset, **overrides)
        known = fittable(base)
        unknown = [n for n in self.fit if n not in known]
        if unknown:
            raise ConfigError(
                f"{unknown[0]!r} is not a constant the calibration can fit",
                where="--fit",
                fix=f"use names among {', '.join(sorted(known))}",
            )
        self.constants = [n for n in self.fit if n != FORCE_PER_VOLT]
        self.model = base.with_runtime_constants(self.constants)
        self.units = {n: known[n] for n in self.fit}
        self.positive = [
            n for n in self.fit if n == FORCE_PER_VOLT or any(
                c.name == n and (c.positive or c.value > 0) for c in base.constants)
        ]  # fmt: skip
        self.initial = {n: (fpv0 if n == FORCE_PER_VOLT else base.constant_values()[n])
                        for n in self.fit}  # fmt: skip
        self.fpv0 = fpv0
        self.wrt = [DRIVE_SCALE if n == FORCE_PER_VOLT else n for n in self.fit]
        self._x0: dict[tuple, np.ndarray] = {}
        self.stroke_i = self.model.actuated_indices[0]
        self.hinge_i = self.model.passive_indices[0] if self.model.passive_indices else None

    def params(self, variant: str, values: Mapping[str, float]) -> dict[str, float]:
        return {**VARIANTS[variant].params(), **{n: values[n] for n in self.constants}}

    def fpv(self, values: Mapping[str, float]) -> float:
        return float(values.get(FORCE_PER_VOLT, self.fpv0))

    def _orbit(self, key, variant, values, f, v, x0):
        k = self.fpv(values)
        drive = PeriodicDrive.sinusoid(k * v, f)
        sens = orbit_sensitivities(self.model, self.params(variant, values), drive, self.wrt, x0=x0)
        if not sens.steady_state.converged:
            raise FloatingPointError(f"no periodic steady state at {f:g} Hz, {v:g} V")
        dx = sens.dx.copy()
        if FORCE_PER_VOLT in self.fit:  # d/dk = d/ds * V / (k V)
            dx[:, :, self.fit.index(FORCE_PER_VOLT)] /= k
        if key is not None:
            self._x0[key] = sens.x[0]
        return sens.x, dx

    def evaluate(self, values: Mapping[str, float]):
        """Residuals [deg], Jacobian, and per-file rows (model values)."""
        r, J, rows = [], [], {}
        for t in self.tables:
            model_pp = np.full(len(t.f), np.nan)
            for v in np.unique(t.volts):
                at_v = np.isclose(t.volts, v)
                freqs = np.unique(t.f[at_v])
                sweeps = [self._sweep(t, v, freqs, values, "up")]
                if self.branch == "nearest":
                    sweeps.append(self._sweep(t, v, freqs, values, "down"))
                for f, *found in zip(freqs, *sweeps, strict=True):
                    hit = at_v & np.isclose(t.f, f)
                    options = [o for o in found if o is not None]
                    if not options:  # no orbit (a NaN residual: LM rejects such a step)
                        options = [(math.nan, np.zeros(len(self.fit)))]
                    pp, dpp = min(options, key=lambda o: float(np.sum((o[0] - t.stroke[hit]) ** 2)))
                    model_pp[hit] = pp
                    J.extend([dpp] * int(hit.sum()))
                    r.extend((pp - t.stroke[hit]).tolist())
            rows[t.id] = model_pp
        for k in self.kins:
            x0 = self._x0.get((k.id,))
            try:
                x, dx = self._orbit((k.id,), k.variant, values, k.frequency_hz, k.voltage_V, x0)
            except FloatingPointError:
                r += [math.nan] * 3
                J += [np.zeros(len(self.fit))] * 3
                rows[k.id] = np.full(3, math.nan)
                continue
            spp, dspp = _peak_to_peak(x[:, self.stroke_i], dx[:, self.stroke_i])
            hpp, dhpp = _peak_to_peak(x[:, self.hinge_i], dx[:, self.hinge_i])
            cphi = _first_harmonic_phase(x[:, self.stroke_i])
            cpsi = _first_harmonic_phase(x[:, self.hinge_i])
            dcphi = _first_harmonic_phase(dx[:, self.stroke_i])
            dcpsi = _first_harmonic_phase(dx[:, self.hinge_i])
            rel = math.degrees(np.angle(cpsi / cphi))
            drel = np.degrees(
                np.imag(dcpsi * np.conj(cpsi)) / abs(cpsi) ** 2
                - np.imag(dcphi * np.conj(cphi)) / abs(cphi) ** 2
            )
            dphase = (rel - k.hinge_phase_deg + 180.0) % 360.0 - 180.0
            r += [math.degrees(spp) - k.stroke_pp_deg, math.degrees(hpp) - k.hinge_pp_deg, dphase]
            J += [np.degrees(dspp), np.degrees(dhpp), drel]
            rows[k.id] = np.array([math.degrees(spp), math.degrees(hpp), rel])
        return np.array(r), np.array(J).reshape(len(r), len(self.fit)), rows

    def _sweep(self, t: TableData, v: float, freqs, values, direction: str):
        """(stroke pp [deg], its derivative) per frequency of a sweep up or down (None where
        the sweep down finds no orbit)."""
        order = list(range(len(freqs)))[:: 1 if direction == "up" else -1]
        out: list = [None] * len(freqs)
        x0 = self._x0.get((t.id, v, direction))  # the sweep's first orbit of the last call
        for j, i in enumerate(order):
            key = (t.id, v, direction) if j == 0 else None
            try:
                x, dx = self._orbit(key, t.variant, values, freqs[i], v, x0)
            except (FloatingPointError, np.linalg.LinAlgError):
                x0 = None
                continue
            x0 = x[0]
            pp, dpp = _peak_to_peak(x[:, self.stroke_i], dx[:, self.stroke_i])
            out[i] = (math.degrees(pp), np.degrees(dpp))
        return out

    def residual(self, values):
        r, J, _ = self.evaluate(values)
        return r, J

    def curves(self, values, table: TableData, step_hz: float):
        v = _best_voltage(table)
        lo, hi = float(table.f.min()), float(table.f.max())
        grid = np.arange(max(lo * 0.75, 1.0), hi * 1.25 + 0.5 * step_hz, step_hz)
        k = self.fpv(values)
        sw = frequency_sweep(
            self.model, self.params(table.variant, values), grid,
            lambda f: PeriodicDrive.sinusoid(k * v, f),
        )  # fmt: skip
        up = np.degrees(sw.peak_to_peak(self.stroke_i, "up")) / v
        down = np.degrees(sw.peak_to_peak(self.stroke_i, "down")) / v
        hyst = sw.hysteresis(self.stroke_i)
        return grid, up, down, hyst, v


def _best_voltage(t: TableData) -> float:
    norm = t.stroke / t.volts
    return float(t.volts[int(np.argmax(norm))])


def _peak(f: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    if not np.isfinite(y).any():
        return math.nan, math.nan
    i = int(np.nanargmax(y))
    return float(f[i]), float(y[i])


def calibrate(
    data: Sequence[str | Path],
    *,
    preset: str | None = None,
    fit: Sequence[str] = DEFAULT_FIT,
    model_overrides: Mapping[str, Any] | None = None,
    manifest: str | Path | None = None,
    curves_step_hz: float | None = None,
    max_iterations: int = 30,
    branch: str = "nearest",
    scan_starts: bool = True,
    voltages: Sequence[float] | None = None,
) -> CalibrationResult:
    """Fit named model constants to measured stroke-vs-frequency tables and tracked cycles.

    Parameters
    ----------
    data : sequence of str or Path
        Stroke-vs-frequency tables (normstroke CSV) and tracked cycles (kinematics CSV of the
        data manifest).
    preset : str, optional
        Flapping-wing preset (default: that of the data's model variants).
    fit : sequence of str
        Constants of the model (e.g. ``k_phi``, ``k_psi_per_width``, ``b_psi_per_width``,
        ``r_cp``, ``rho_air`` as the aerodynamic force scale) and :data:`FORCE_PER_VOLT`
        [mN/V].
    model_overrides : mapping, optional
        ``model.*`` overrides of the model (a fitted one is its start).
    manifest : str or Path, optional
        Data manifest (default: :func:`~templatedesign.reproduce.manifest.load_manifest`).
    curves_step_hz : float, optional
        Frequency step of the model curves (default: about 1/40 of the table's range).
    max_iterations : int
        Most Levenberg–Marquardt iterations (0: no fit, the residuals of the start: a
        prediction of the data by the given constants).
    branch : {"nearest", "up"}
        Which orbit a table point is compared with: of the sweeps up and down, the one nearer
        the measurement (default: where the model has two stable orbits, the bench may have
        been on either), or that of the sweep up.
    voltages : sequence of float, optional
        Keep only the table rows at these drive voltages [V] (default: all).
    scan_starts : bool
        Try each positive fitted constant's start at 0.1, 0.3, 3 and 10 times its value (one at
        a time) and iterate from the best (see the module doc).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ConfigError
        An unknown name to fit (the message lists the fittable ones), data of several vehicles.
    DataFormatError
        A data file that cannot be read (file and line), or is neither kind.
    """
    fit = tuple(dict.fromkeys(fit))
    if not fit:
        raise ConfigError("nothing to fit", where="--fit", fix="name at least one constant")
    overrides = dict(model_overrides or {})
    preset, tables, kins = load_calibration_data(data, manifest, preset, voltages)
    fpv0 = float(overrides.pop(FORCE_PER_VOLT, 0.0)) or None
    if fpv0 is None:
        amp = overrides.get("force_amplitude")
        fpv0 = float(amp) / REFERENCE_VOLTAGE_V if amp else force_per_volt(preset)
    if branch not in ("up", "nearest"):
        raise ConfigError(f"branch {branch!r}", where="--branch", fix="use up or nearest")
    prob = _Problem(preset, tables, kins, fit, overrides, fpv0, branch)
    initial = dict(prob.initial)
    r0, _, rows0 = prob.evaluate(initial)
    start = (
        _scan_starts(prob, initial, float(r0 @ r0)) if scan_starts and max_iterations else initial
    )
    res = levenberg_marquardt(
        prob.residual, start, positive=prob.positive, max_iterations=max_iterations
    )
    _, _, rows1 = prob.evaluate(res.values)
    residuals: dict[str, dict[str, Any]] = {}
    for t in tables:
        b, a = rows0[t.id] - t.stroke, rows1[t.id] - t.stroke
        residuals[t.id] = {
            "kind": "stroke_vs_frequency",
            "file": t.path,
            "variant": t.variant,
            "n": int(len(t.f)),
            "rms_before_deg": _rms(b),
            "rms_after_deg": _rms(a),
            "rms_after_deg_per_V": _rms(a / t.volts),
            "n_no_orbit": {"before": int(np.isnan(b).sum()), "after": int(np.isnan(a).sum())},
            "rows": [
                {"line": int(ln), "voltage_V": float(v), "frequency_hz": float(f),
                 "measured_pp_deg": float(s), "model_before_pp_deg": float(m0),
                 "model_after_pp_deg": float(m1)}
                for ln, v, f, s, m0, m1 in zip(
                    t.lines, t.volts, t.f, t.stroke, rows0[t.id], rows1[t.id], strict=True)
            ],
        }  # fmt: skip
    for k in kins:
        meas = np.array([k.stroke_pp_deg, k.hinge_pp_deg, k.hinge_phase_deg])
        names = ("stroke_pp_deg", "hinge_pp_deg", "hinge_phase_deg")
        residuals[k.id] = {
            "kind": "kinematics",
            "file": k.path,
            "variant": k.variant,
            "n": 3,
            "frequency_hz": k.frequency_hz,
            "voltage_V": k.voltage_V,
            "measured": dict(zip(names, meas.tolist(), strict=True)),
            "model_before": dict(zip(names, rows0[k.id].tolist(), strict=True)),
            "model_after": dict(zip(names, rows1[k.id].tolist(), strict=True)),
            "rms_before_deg": _rms(_wrap(rows0[k.id] - meas)),
            "rms_after_deg": _rms(_wrap(rows1[k.id] - meas)),
        }
    curves, hysteresis, reso, peak = {}, {}, {}, {}
    for t in tables:
        step = curves_step_hz or max(1.0, round((t.f.max() - t.f.min()) / 40.0 * 2) / 2)
        g, up0, dn0, h0, v = prob.curves(initial, t, step)
        _, up1, dn1, h1, _ = prob.curves(res.values, t, step)
        norm = t.stroke / t.volts
        i = int(np.argmax(norm))
        curves[t.id] = {
            "voltage_V": v, "frequency_hz": g.tolist(),
            "before_up_deg_per_V": up0.tolist(), "before_down_deg_per_V": dn0.tolist(),
            "after_up_deg_per_V": up1.tolist(), "after_down_deg_per_V": dn1.tolist(),
        }  # fmt: skip
        hysteresis[t.id] = {"before": h0.tolist(), "after": h1.tolist()}
        # like for like: the model's orbits compared with the table, at its frequencies and
        # the best voltage; and on the fine grid (25 % beyond the table), both sweeps
        at_v = np.isclose(t.volts, v)
        fb, pb = _peak(t.f[at_v], rows0[t.id][at_v] / v)
        fa, pa = _peak(t.f[at_v], rows1[t.id][at_v] / v)
        fbf, pbf = _peak(np.concatenate([g, g]), np.concatenate([up0, dn0]))
        faf, paf = _peak(np.concatenate([g, g]), np.concatenate([up1, dn1]))
        reso[t.id] = {"measured": float(t.f[i]), "model_before": fb, "model_after": fa,
                      "model_before_fine_grid": fbf, "model_after_fine_grid": faf,
                      "fine_grid_hz": [float(g[0]), float(g[-1])]}  # fmt: skip
        peak[t.id] = {"measured": float(norm[i]), "model_before": pb, "model_after": pa,
                      "model_before_fine_grid": pbf, "model_after_fine_grid": paf}  # fmt: skip
    first = tables[0].id if tables else None
    nan3 = {"measured": math.nan, "model_before": math.nan, "model_after": math.nan}
    return CalibrationResult(
        preset=preset,
        fit=res,
        rms_before_deg=_rms(r0),
        units=prob.units,
        model_overrides=overrides,
        residuals=residuals,
        resonance_hz={**(reso[first] if first else nan3), "by_table": reso},
        peak_normalised_stroke_deg_per_V={**(peak[first] if first else nan3), "by_table": peak},
        curves=curves,
        hysteresis_hz=hysteresis,
        data=tuple(str(p) for p in data),
    )


def _scan_starts(prob: _Problem, initial: dict[str, float], cost: float) -> dict[str, float]:
    """The best start among ``initial`` and each positive constant scaled by 0.1, 0.3, 3, 10."""
    best, best_cost = dict(initial), cost
    for name in prob.positive:
        for factor in (0.1, 0.3, 3.0, 10.0):
            trial = {**initial, name: initial[name] * factor}
            try:
                r, _ = prob.residual(trial)
            except (ArithmeticError, ValueError, RuntimeError, NotImplementedError):
                continue
            c = float(r @ r)
            if np.isfinite(c) and c < best_cost:
                best, best_cost = trial, c
    return best


def _wrap(d: np.ndarray) -> np.ndarray:
    d = np.array(d, float)
    d[2] = (d[2] + 180.0) % 360.0 - 180.0
    return d
