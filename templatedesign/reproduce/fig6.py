"""Fig. 6: model-predicted lift against power, from measured motion and for optimised designs.

The paper's method (Sec. IV-C.3 and its footnote 12), :func:`templatedesign.models.robobee.kinematics.predict_lift_power`:
quasi-steady lift from the stroke ``phi(t)``, its rate and the hinge ``psi(t)`` with the wing
geometry (A_w, L_w), and the resonance power estimate of eq. (28), ``P = u_act q_act f`` with
``q_act`` the actuator amplitude that gives the measured stroke through the transmission.

Points:

- **tracked kinematics** (one cycle of markers): the Fourier-smoothed ``phi, psi`` of
  :func:`templatedesign.models.robobee.kinematics.load_wing_kinematics`;
- **stroke-vs-frequency rows with a measured pitch** (the paper's Fig. 6 points): ideal
  kinematics with the measured amplitudes, ``phi = (S/2) sin wt`` and ``psi = -P cos wt``
  (pitch at its extreme at mid-stroke, "zero pitch phase"), with ``S`` the peak-to-peak stroke
  and ``P`` the pitch amplitude from the two pitch columns (projected spar angles) under a
  *pitch reading* (:mod:`templatedesign.models.robobee.kinematics.pitch`): the authors'
  conversion ``acos(1 - tan a / tan a0)`` (the default) or the projected angle taken as the pitch
  (``"projected"``). The summary reports the lift gain and the footnote-12 comparison under both;
- **designs**: the presets' initial designs simulated open-loop at their drive, and the designs
  ``optimize`` finds for the presets, evaluated by the same method on their own cycle.

The actuator force amplitude of a measured point is ``k V`` (the force per volt of
:mod:`templatedesign.reproduce.measured`); a design's is its peak actuator force, and its
"voltage" is that force divided by ``k``. Voltage-normalised lift is lift / V^2 [ug/V^2].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..models import MG_PER_MN
from ..models.robobee.aero import DEFAULT_AERO, AeroModel
from ..models.robobee.data import load_stroke_frequency
from ..models.robobee.kinematics.lift_power import predict_lift_power
from ..models.robobee.kinematics.markers import load_wing_kinematics
from ..models.robobee.kinematics.pitch import (
    DEFAULT_PITCH_READING,
    PITCH_READINGS,
    table_pitch_amplitude,
)
from ..models.robobee.kinematics.presets import WING_PRESETS
from ..models.robobee.wing import WING_CONSTANTS
from .base import FigureOutput, write_table
from .manifest import FoundData, Manifest, load_manifest
from .measured import REFERENCE_VOLTAGE_V, VARIANTS, force_per_volt, robobee_data_dir

__all__ = [
    "run",
    "ideal_kinematics",
    "measured_rows",
    "lift_comparison",
    "pitch_reading_comparison",
    "AUTHORS_TAU",
    "FOOTNOTE12_MEASURED_LIFT_MG",
]

_N = 400

#: The transmission (tau1 [rad/mm], tau2 [rad/mm^3]) of the authors' parameter set for Fig. 6.
AUTHORS_TAU = (1.8, 4.4)
#: Lift measured per SDAB wing that the paper's footnote 12 compares its model with [mg].
FOOTNOTE12_MEASURED_LIFT_MG = 135.0


def ideal_kinematics(stroke_pp_deg: float, pitch_deg: float, frequency_hz: float):
    """``phi, dphi/dt, psi`` [rad, rad/ms, rad] of the ideal sinusoidal cycle (N = 400 samples)."""
    w = 2 * np.pi * frequency_hz / 1000.0
    th = 2 * np.pi * np.arange(_N) / _N
    a = np.radians(stroke_pp_deg) / 2
    return a * np.sin(th), a * w * np.cos(th), -np.radians(pitch_deg) * np.cos(th)


def _row(source, name, variant, voltage, frequency, stroke, hinge, est, **extra):
    return {
        "source": source, "name": name, "variant": variant, "voltage_V": voltage,
        "frequency_hz": frequency, "stroke_pp_deg": stroke, "hinge_pp_deg": hinge,
        "lift_mg": est.predicted_lift_mg, "power_mW": est.predicted_power_mW,
        "actuator_amplitude_mm": est.actuator_amplitude_mm,
        "lift_per_V2_ug": 1000.0 * est.predicted_lift_mg / voltage**2, **extra,
    }  # fmt: skip


def _estimate(phi, dphi, psi, f, variant, force, aero, wing_length_mm=None, tau=None):
    var = VARIANTS[variant]
    p = var.params()
    tau1, tau2 = (p["tau1"], p["tau2"]) if tau is None else tau
    return predict_lift_power(
        phi, dphi, psi, frequency_hz=f, wing_area_mm2=var.wing_area_mm2,
        wing_length_mm=wing_length_mm or var.wing_length_mm, tau1=tau1, tau2=tau2,
        actuator_force_amplitude_mN=force, aero=aero,
    )  # fmt: skip


def measured_rows(
    found: FoundData,
    aero: AeroModel | None = None,
    *,
    pitch_reading: str = DEFAULT_PITCH_READING,
    authors_wing_length: bool = False,
    tau: tuple[float, float] | None = None,
) -> tuple[list[dict], list[str]]:
    """Fig. 6 points from the tracked cycles and the tables' rows with a measured pitch.

    Parameters
    ----------
    found : FoundData
        The manifest's files in the data folder.
    aero : AeroModel, optional
        Aerodynamic model of the quasi-steady lift (default
        :data:`~templatedesign.models.robobee.aero.DEFAULT_AERO`, the presets').
    pitch_reading : {"authors", "projected"}
        How the tables' pitch columns become pitch amplitudes
        (:func:`~templatedesign.models.robobee.kinematics.pitch.table_pitch_amplitude`, with the
        manifest's ``spar_rest_angles_deg`` of the table).
    authors_wing_length : bool
        Use the manifest's ``authors_wing_length_mm`` of each table (where given) instead of the
        model variant's L_w (a one-change variant; the tracked cycles keep the variant's).
    tau : (float, float), optional
        Transmission (tau1 [rad/mm], tau2 [rad/mm^3]) for every table row instead of the
        variant's (a one-change variant: it enters the power, not the lift).

    Returns
    -------
    rows : list of dict
        One per point (the columns of ``fig6_points.csv``).
    skipped : list of str
        Ids of tables with a pitch but no model (wing unknown).
    """
    if pitch_reading not in PITCH_READINGS:
        raise ValueError(f"unknown pitch reading {pitch_reading!r}: use one of {PITCH_READINGS}")
    aero = aero or DEFAULT_AERO
    rows, skipped = [], []
    for entry, path in found.kinematics:
        preset = WING_PRESETS[entry.model]
        spar = entry.spar_distances_mm or preset.spar_distances_mm
        f, v = entry.frequency_hz, entry.voltage_V
        k = load_wing_kinematics(path, frequency_hz=f, spar_distances_mm=spar)
        kn = k.resample(_N)
        est = _estimate(kn.q[:, 0], kn.dq_dt[:, 0], kn.q[:, 1], f, entry.model,
                        force_per_volt(VARIANTS[entry.model].preset) * v, aero)  # fmt: skip
        rows.append(_row("tracked", entry.id, entry.model, v, f, k.stroke_pp_deg, k.hinge_pp_deg,
                         est, wing_side="", pitch_reading="tracked"))  # fmt: skip
    for entry, path in found.tables:
        t = load_stroke_frequency(path, voltage_codes=entry.voltage_codes, name=entry.id)
        have = np.isfinite(t.pitch1_deg) | np.isfinite(t.pitch2_deg)
        if not have.any():
            continue
        if entry.model is None:
            skipped.append(entry.id)
            continue
        kf = force_per_volt(VARIANTS[entry.model].preset)
        lw = entry.authors_wing_length_mm if authors_wing_length else None
        for i in np.flatnonzero(have):
            spars = [t.pitch1_deg[i], t.pitch2_deg[i]]
            pitch = table_pitch_amplitude(spars, entry.spar_rest_angles_deg, pitch_reading)
            v, f, s = float(t.voltage_V[i]), float(t.frequency_hz[i]), float(t.stroke_pp_deg[i])
            est = _estimate(*ideal_kinematics(s, pitch, f), f, entry.model, kf * v, aero, lw, tau)
            rows.append(_row("table", entry.id, entry.model, v, f, s, 2 * pitch, est,
                             line=int(t.lines[i]), wing_side=str(t.sides[i]),
                             pitch_reading=pitch_reading, pitch_deg=pitch))  # fmt: skip
    return rows, skipped


def lift_comparison(
    man: Manifest, found: FoundData, *, pitch_reading: str = DEFAULT_PITCH_READING, **options
) -> dict:
    """The paper's Fig. 6 comparison: modified against original SDAB (the manifest's fig6 pair).

    ``lift_gain``: largest predicted lift of the modified dataset over that of the original,
    minus 1; ``normalised_lift_gain``: mean lift / V^2 of the modified dataset's points over the
    original's, minus 1 (``max_normalised_lift_gain``: the same for the largest lift / V^2). All
    over the rows with a measured pitch, their pitch under ``pitch_reading``; ``options`` go to
    :func:`measured_rows`. None when the pair's files are not in the data folder.
    """
    pairs = man.pairs_for("fig6")
    if not pairs:
        return {}
    pair = pairs[0]
    rows, _ = measured_rows(found, pitch_reading=pitch_reading, **options)
    df = pd.DataFrame(rows)
    out: dict = {"original_dataset": pair.original, "modified_dataset": pair.modified}
    if df.empty or not {pair.original, pair.modified} <= set(df["name"]):
        out["lift_gain"] = out["normalised_lift_gain"] = None
        return out
    o, m = df[df["name"] == pair.original], df[df["name"] == pair.modified]
    out.update(
        lift_gain=float(m["lift_mg"].max() / o["lift_mg"].max() - 1.0),
        normalised_lift_gain=float(m["lift_per_V2_ug"].mean() / o["lift_per_V2_ug"].mean() - 1.0),
        max_normalised_lift_gain=float(m["lift_per_V2_ug"].max() / o["lift_per_V2_ug"].max() - 1.0),
        original_max_lift_mg=float(o["lift_mg"].max()),
        modified_max_lift_mg=float(m["lift_mg"].max()),
        original_max_lift_per_V2_ug=float(o["lift_per_V2_ug"].max()),
        modified_max_lift_per_V2_ug=float(m["lift_per_V2_ug"].max()),
        power_at_max_lift_ratio=float(
            m.loc[m["lift_mg"].idxmax(), "power_mW"] / o.loc[o["lift_mg"].idxmax(), "power_mW"]
        ),
    )
    return out


def pitch_reading_comparison(man: Manifest, found: FoundData) -> dict:
    """The Fig. 6 lift gain and the footnote-12 comparison under both pitch readings.

    Keys: ``lift_gain_<r>_pitch`` and ``normalised_lift_gain_<r>_pitch`` for ``r`` in
    ``authors``, ``projected``; ``predicted_lift_mg_<r>_pitch``, the original dataset's largest
    predicted lift per wing [mg], against ``footnote12_measured_lift_mg`` (135 mg, the paper's
    measured lift per SDAB wing); and the one-change variants under the authors' reading:
    ``..._authors_pitch_authors_wing_length`` (the manifest's ``authors_wing_length_mm``) and
    ``..._authors_pitch_authors_tau`` (tau = :data:`AUTHORS_TAU` for every row). Empty without
    the manifest's fig6 pair; values None when its files are missing.
    """
    pairs = man.pairs_for("fig6")
    if not pairs:
        return {}
    out: dict = {"footnote12_dataset": pairs[0].original,
                 "footnote12_measured_lift_mg": FOOTNOTE12_MEASURED_LIFT_MG}  # fmt: skip
    runs = {f"{r}_pitch": {"pitch_reading": r} for r in PITCH_READINGS}
    runs["authors_pitch_authors_wing_length"] = {"pitch_reading": "authors",
                                                 "authors_wing_length": True}  # fmt: skip
    runs["authors_pitch_authors_tau"] = {"pitch_reading": "authors", "tau": AUTHORS_TAU}
    for suffix, options in runs.items():
        c = lift_comparison(man, found, **options)
        out[f"lift_gain_{suffix}"] = c["lift_gain"]
        out[f"normalised_lift_gain_{suffix}"] = c["normalised_lift_gain"]
        out[f"predicted_lift_mg_{suffix}"] = c.get("original_max_lift_mg")
        out[f"power_at_max_lift_ratio_{suffix}"] = c.get("power_at_max_lift_ratio")
    return out


def _design_rows(notes: list[str], aero: AeroModel | None = None) -> list[dict]:
    """The presets' initial designs (built with ``aero``) and their optimised designs."""
    from ..config.files import build
    from ..config.schema import validate
    from ..design.solve import DesignProblem
    from ..models import PRESETS, flapping_wing
    from ..verify.simulate import simulate
    from .common import _with_formulation

    rows = []
    for preset in ("sdab", "bigbee"):
        kf = force_per_volt(preset)
        model = flapping_wing(preset, aero=aero)
        spec = PRESETS[preset]
        p0 = model.initial_params()
        ss, _ = simulate(model, p0, frequency_hz=spec["drive_frequency_hz"],
                         amplitude=spec["force_amplitude"])  # fmt: skip
        rows.append(_design_row(
            "initial design, open loop", preset, model, p0, ss.q, ss.dq, ss.u, ss.period, kf,
            model_lift=float(np.mean(ss.outputs["lift"])),
        ))  # fmt: skip
        try:
            raw = _with_formulation({"preset": preset})
            built = build(validate(raw, source=f"preset {preset}"), source=f"preset {preset}")
            res = DesignProblem(built.model, built.structure).solve(built.spec, verify=True)
        except Exception as exc:  # the optimised point is optional; say why it is missing
            notes.append(f"optimised {preset} design not evaluated: {exc}")
            continue
        tr = res.trajectory
        rows.append(_design_row(
            "optimised design", preset, built.model, res.params, np.asarray(tr["q"]),
            np.asarray(tr["dq"]), np.asarray(tr["u"]), float(tr["period"]), kf,
            model_lift=float(res.metrics["mean_lift"]),
            model_power_mW=float(res.metrics["mean_mech_power_mW"]),
            success=bool(res.success),
            verified=None if res.verification is None else bool(res.verification.ok),
        ))  # fmt: skip
    return rows


def _design_row(kind, preset, model, params, q, dq, u, period, kf, **extra):
    """A design's Fig. 6 point: the model's own aerodynamics and constants on its own cycle."""
    f = 1000.0 / period
    force = float(np.max(np.abs(u)))
    lw = params["Aw"] / np.sqrt(params["cbar2"])
    c = model.constant_values()
    est = predict_lift_power(
        q[:, 0], dq[:, 0], q[:, 1], frequency_hz=f, wing_area_mm2=params["Aw"], wing_length_mm=lw,
        tau1=params["tau1"], tau2=params["tau2"], actuator_force_amplitude_mN=force,
        air_density_mg_mm3=c["rho_air"], r2=c["r2"], aero=model.family.aero, dpsi_dt=dq[:, 1],
        r1=c["r1"],
    )  # fmt: skip
    extra["model_lift_mg"] = extra.pop("model_lift") * MG_PER_MN
    return _row(
        kind, f"{preset} {kind}", preset, force / kf, f,
        float(np.degrees(np.ptp(q[:, 0]))), float(np.degrees(np.ptp(q[:, 1]))), est,
        force_mN=force, **extra,
    )  # fmt: skip


def run(
    out_dir,
    *,
    quick: bool = False,
    workers: int | None = None,
    data_dir=None,
    manifest=None,
    pitch_reading: str = DEFAULT_PITCH_READING,
    **_: object,
) -> FigureOutput:
    """Reproduce Fig. 6 (``quick`` and ``workers`` change nothing: it takes seconds).

    Parameters
    ----------
    out_dir : str or Path
        Output folder.
    quick, workers
        Accepted for the common interface.
    data_dir : str or Path, optional
        Folder of measured data (default: see :func:`~.measured.robobee_data_dir`).
    manifest : str or Path, optional
        Data manifest (default: :func:`~.manifest.load_manifest`).
    pitch_reading : {"authors", "projected"}
        Pitch reading of the points, ``files`` and ``lift_gain`` (default the authors'); the
        summary reports both readings' gains and footnote-12 lifts whatever it is, and the
        figure draws the other reading's table points hollow.

    Returns
    -------
    FigureOutput
    """
    out = Path(out_dir)
    folder = robobee_data_dir(data_dir)
    man = load_manifest(manifest)
    found = man.find(folder)
    _require_pair(man, found, folder)
    notes: list[str] = []
    rows, skipped = measured_rows(found, pitch_reading=pitch_reading)
    rows += _design_rows(notes)
    df = pd.DataFrame(rows)
    (other,) = (r for r in PITCH_READINGS if r != pitch_reading)
    other_rows = [r for r in measured_rows(found, pitch_reading=other)[0] if r["source"] == "table"]
    files = [write_table(df, out, "fig6_points")]
    files += _figure(df, out, pd.DataFrame(other_rows), (pitch_reading, other))
    per_file = {}
    for (source, name), g in df.groupby(["source", "name"], sort=False):
        best = g.loc[g["lift_mg"].idxmax()]
        per_file[name] = {
            "source": source,
            "model": g["variant"].iloc[0],
            "n_points": int(len(g)),
            "voltages_V": sorted({float(v) for v in g["voltage_V"]}),
            "lift_mg": [float(v) for v in g["lift_mg"]],
            "power_mW": [float(v) for v in g["power_mW"]],
            "max_lift_mg": float(best["lift_mg"]),
            "power_at_max_lift_mW": float(best["power_mW"]),
            "voltage_at_max_lift_V": float(best["voltage_V"]),
            "mean_lift_per_V2_ug": float(g["lift_per_V2_ug"].mean()),
        }
        for key in ("model_lift_mg", "model_power_mW"):
            if key in g and g[key].notna().any():
                per_file[name][key] = float(g[key].dropna().iloc[0])
    summary = {
        "data_dir": str(folder),
        "manifest": man.path,
        "pitch_reading": pitch_reading,
        **lift_comparison(man, found, pitch_reading=pitch_reading),
        **pitch_reading_comparison(man, found),
        "n_points": int(len(df)),
        "files": per_file,
    }
    summary["comparisons"] = _comparisons(man, per_file)
    if skipped:
        notes.append(f"pitch measured but wing unknown, not plotted: {', '.join(skipped)}")
    notes += _notes(per_file, summary)
    return FigureOutput("fig6", summary, files, notes)


def _require_pair(man: Manifest, found: FoundData, folder: Path) -> None:
    """Refuse a manifest without a fig6 pair, or a data folder without the pair's tables (the
    figure's lift gain would be None)."""
    from ..errors import ConfigError

    pairs = man.pairs_for("fig6")
    if not pairs:
        raise ConfigError(
            'the manifest has no pair with figure = "fig6": Fig. 6 has nothing to compare',
            where=man.path,
            fix='add [pairs.NAME] with original, modified and figure = "fig6" (see the '
            "packaged manifest), or leave --manifest out",
        )
    pair = pairs[0]
    have = {e.id for e, _ in found.tables}
    missing = [t for t in (pair.original, pair.modified) if t not in have]
    if missing:
        names = "; ".join(f"{t}: {', '.join(man.tables[t].files)}" for t in missing)
        raise ConfigError(
            f"the data of the fig6 pair {pair.name!r} is not in {folder} (looked for {names}, "
            "in normstroke/ or the folder itself)",
            where=f"{man.path}: pairs.{pair.name}",
            fix="give --data-dir the folder holding these files, or leave --data-dir out to use "
            "the data shipped with the package",
        )


def _ratio(per_file, a, b, key):
    if a in per_file and b in per_file and per_file[b][key]:
        return per_file[a][key] / per_file[b][key]
    return None


def _comparisons(man: Manifest, per_file: dict) -> dict:
    pairs = {p.name: (p.modified, p.original) for p in man.pairs.values()}
    out = {}
    for label, (a, b) in pairs.items():
        lift = _ratio(per_file, a, b, "max_lift_mg")
        if lift is None:
            continue
        out[label] = {
            "pair": [a, b],
            "max_lift_ratio": lift,
            "power_at_max_lift_ratio": _ratio(per_file, a, b, "power_at_max_lift_mW"),
            "mean_lift_per_V2_ratio": _ratio(per_file, a, b, "mean_lift_per_V2_ug"),
        }
    return out


def _notes(per_file: dict, summary: dict) -> list[str]:
    notes = [
        f"Assumptions: force amplitude k V (SDAB {force_per_volt('sdab'):.3g} mN/V, BigBee "
        f"{force_per_volt('bigbee'):.3g} mN/V, preset force at {REFERENCE_VOLTAGE_V:g} V); the "
        "table's pitch columns are projected spar angles a, read as pitch amplitudes under the "
        f"{summary.get('pitch_reading', DEFAULT_PITCH_READING)!r} reading ('authors': "
        "acos(1 - tan a / tan a0) with the manifest's spar rest angles a0; 'projected': a "
        "itself), with ideal zero-phase timing; "
        "wing geometry per model variant (Table I); the wing model's quasi-steady lift "
        f"{DEFAULT_AERO.describe()}, r2 = {WING_CONSTANTS['r2']:g}.",
        "Eq. (28) P = u_act q_act f is the mean power of an in-phase sinusoid divided by pi "
        "(mean = pi u_act q_act f): compare the designs' model_power_mW with power_mW x pi.",
        "Paper (footnote 12): its model under-predicts the 135 mg measured per SDAB wing by "
        "about 30 % (about 95 mg).",
    ]
    if summary.get("lift_gain") is not None:
        notes.append(
            f"modified ({summary['modified_dataset']}) / original ({summary['original_dataset']}) "
            f"SDAB: largest lift {summary['lift_gain']:+.0%}, mean lift/V^2 "
            f"{summary['normalised_lift_gain']:+.0%} (power at the largest lift "
            f"x{summary['power_at_max_lift_ratio']:.2f}); paper: about 30-35 % higher lift and "
            "voltage-normalised lift."
        )
    notes += _pitch_notes(summary)
    tracked = [(n, d) for n, d in per_file.items() if d["source"] == "tracked"]
    for n, d in tracked:
        notes.append(
            f"{n}: {d['max_lift_mg']:.1f} mg, {d['power_at_max_lift_mW']:.2f} mW from the tracked "
            "cycle (Fourier series)"
        )
    return notes


def _pitch_notes(summary: dict) -> list[str]:
    """The two pitch readings' gains and footnote-12 lifts, and what the one-change runs show."""
    if summary.get("lift_gain_authors_pitch") is None:
        return []
    meas = summary["footnote12_measured_lift_mg"]
    parts = []
    for r in PITCH_READINGS:
        lift = summary[f"predicted_lift_mg_{r}_pitch"]
        parts.append(
            f"{r} reading: lift gain {summary[f'lift_gain_{r}_pitch']:+.1%}, "
            f"{summary['footnote12_dataset']} {lift:.1f} mg per wing "
            f"({'under' if lift < meas else 'over'}-predicts the {meas:g} mg of footnote 12 by "
            f"{abs(lift / meas - 1):.0%})"
        )
    lw = summary["lift_gain_authors_pitch_authors_wing_length"]
    tau = summary["lift_gain_authors_pitch_authors_tau"]
    return [
        "Pitch readings (default 'authors', the reading consistent with footnote 12's "
        "under-prediction): " + "; ".join(parts) + ".",
        "One change at a time under the authors' reading: the pitch reading moves the gain "
        f"from {summary['lift_gain_projected_pitch']:+.1%} to "
        f"{summary['lift_gain_authors_pitch']:+.1%}; the authors' wing lengths (manifest "
        f"authors_wing_length_mm, lift ~ L_w^2) give {lw:+.1%} "
        f"({summary['predicted_lift_mg_authors_pitch_authors_wing_length']:.1f} mg); their "
        f"tau = {AUTHORS_TAU} gives {tau:+.1%}: tau enters the power q_act = tau^-1(stroke), "
        "not the lift (power at the largest lift "
        f"x{summary['power_at_max_lift_ratio_authors_pitch_authors_tau']:.2f} instead of "
        f"x{summary['power_at_max_lift_ratio_authors_pitch']:.2f}).",
    ]


def _figure(
    df: pd.DataFrame, out: Path, other: pd.DataFrame | None = None, readings=("", "")
) -> list[Path]:
    """Lift and lift / V^2 against power; ``other``: the table points under the other reading."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..present.plots import save_figure

    fig, axes = plt.subplots(2, 2, figsize=(10, 8), squeeze=False)
    markers = {"tracked": "*", "table": "o", "initial design, open loop": "s",
               "optimised design": "D"}  # fmt: skip
    for r, platform in enumerate(("sdab", "bigbee")):
        sub = df[df["variant"].map(lambda v: VARIANTS[v].preset) == platform]
        colours = {}
        for i, ((source, name), g) in enumerate(sub.groupby(["source", "name"], sort=False)):
            colours[name] = f"C{i % 10}"
            style = dict(marker=markers.get(source, "o"), ls="none", color=colours[name],
                         ms=9 if source != "table" else 5, label=name)  # fmt: skip
            axes[r, 0].plot(g["power_mW"], g["lift_mg"], **style)
            axes[r, 1].plot(g["power_mW"], g["lift_per_V2_ug"], **style)
        if other is not None and not other.empty:
            for name, g in other[other["name"].isin(colours)].groupby("name", sort=False):
                style = dict(marker="o", ls="none", ms=5, mfc="none", color=colours[name])
                axes[r, 0].plot(g["power_mW"], g["lift_mg"], **style)
                axes[r, 1].plot(g["power_mW"], g["lift_per_V2_ug"], **style)
        if platform == "sdab":
            axes[r, 0].axhline(FOOTNOTE12_MEASURED_LIFT_MG, color="k", ls=":", lw=1,
                               label="135 mg measured per wing (footnote 12)")  # fmt: skip
        axes[r, 0].set_ylabel(f"{platform.upper()}: predicted lift [mg]")
        axes[r, 1].set_ylabel("lift / V^2 [ug/V^2]")
        axes[r, 0].legend(fontsize=6)
    for ax in axes.ravel():
        ax.set_xlabel("predicted power, eq. (28) [mW]")
        ax.grid(alpha=0.3)
    title = "Model-predicted lift vs. power from measured motion (paper Fig. 6 method)"
    if other is not None and not other.empty:
        title += (f"\ntable points: filled = pitch reading {readings[0]!r}, "
                  f"hollow = {readings[1]!r}")  # fmt: skip
    fig.suptitle(title)
    fig.tight_layout()
    paths = save_figure(fig, out, "fig6")
    plt.close(fig)
    return paths
