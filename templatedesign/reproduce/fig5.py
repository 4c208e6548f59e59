"""Fig. 5: voltage-normalised stroke against drive frequency, measured and simulated.

Measured: every stroke-vs-frequency table (``Angle / Voltage`` [deg/V] against ``Frequency``,
one curve per voltage). The measured resonance of a curve is the frequency of its largest
normalised stroke (a grid point of the table, no interpolation).

Model: for the datasets whose design is known (:mod:`templatedesign.reproduce.measured`), the
flapping-wing model of the matching variant driven open-loop by a sinusoidal force
``F = k V`` with ``k`` the assumed force per volt (preset force amplitude at 180 V), over a
frequency grid, at a few voltages; the periodic steady state's peak-to-peak stroke divided by
``V``. The sweep goes up and then down in frequency, each steady state starting from its
neighbour's, so that a jump and its hysteresis show (the branches are reported where they
differ). The model's resonance is the grid frequency of its largest normalised stroke on the
sweep up. ``model.*`` overrides of the figures (``--set``, ``--calibration``) build the model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataFormatError
from ..models.robobee.data import load_stroke_frequency
from .base import FigureOutput, write_table
from .common import current_model_overrides
from .manifest import TableEntry, load_manifest
from .measured import REFERENCE_VOLTAGE_V, VARIANTS, force_per_volt, robobee_data_dir

__all__ = ["run", "measured_table", "model_sweep"]

_GRIDS = {  # platform: (f_min, f_max) [Hz]
    "sdab": (80.0, 280.0),
    "bigbee": (20.0, 180.0),
}


def measured_table(tables: list[tuple[TableEntry, Path]]) -> pd.DataFrame:
    """One row per measured point: dataset, voltage (decoded), wing side, frequency, stroke and
    normalised stroke."""
    rows = []
    for entry, path in tables:
        t = load_stroke_frequency(path, voltage_codes=entry.voltage_codes, name=entry.id)
        for v, side, f, s in zip(
            t.voltage_V, t.sides, t.frequency_hz, t.stroke_pp_deg, strict=True
        ):
            rows.append((t.name, float(v), str(side), float(f), float(s), float(s / v)))
    cols = ["dataset", "voltage_V", "wing_side", "frequency_hz", "stroke_pp_deg"]
    return pd.DataFrame(rows, columns=[*cols, "stroke_deg_per_V"])


def _peaks(df: pd.DataFrame, value: str) -> dict[float, tuple[float, float]]:
    """Voltage -> (frequency of the largest ``value``, that value)."""
    out = {}
    for v, g in df.groupby("voltage_V"):
        i = int(np.argmax(g[value].to_numpy()))
        out[float(v)] = (float(g["frequency_hz"].iloc[i]), float(g[value].iloc[i]))
    return out


def model_sweep(variant: str, voltages, frequencies, overrides=None) -> pd.DataFrame:
    """Simulated normalised stroke of a model variant over frequencies, at each voltage.

    Swept up and down by continuation (:func:`~templatedesign.verify.continuation.
    frequency_sweep`): where the branches differ the model jumps, with hysteresis.

    Parameters
    ----------
    variant : str
        Key of :data:`templatedesign.reproduce.measured.VARIANTS`.
    voltages, frequencies : sequence of float
        Drive voltages [V] and frequencies [Hz].
    overrides : mapping, optional
        ``model.*`` overrides of the flapping-wing model (``--set``, ``--calibration``); a
        ``force_amplitude`` sets the force per volt (force_amplitude / 180 V).

    Returns
    -------
    DataFrame
        One row per (branch, voltage, frequency): ``branch`` (``up``, ``down``), force [mN],
        stroke and hinge peak-to-peak [deg], normalised stroke [deg/V], whether the steady
        state converged.
    """
    from ..models import flapping_wing
    from ..verify.continuation import frequency_sweep
    from ..verify.simulate import PeriodicDrive

    var = VARIANTS[variant]
    overrides = dict(overrides or {})
    model = flapping_wing(var.preset, **overrides)
    params = var.params()
    k = (
        float(overrides["force_amplitude"]) / REFERENCE_VOLTAGE_V
        if "force_amplitude" in overrides
        else force_per_volt(var.preset)
    )
    rows = []
    freqs = np.sort(np.asarray(frequencies, float))
    for v in voltages:
        sw = frequency_sweep(model, params, freqs, lambda f, v=v: PeriodicDrive.sinusoid(k * v, f))
        for branch in ("up", "down"):
            states = sw.up if branch == "up" else sw.down
            for f, ss in zip(sw.frequency_hz, states, strict=True):
                ok = ss is not None
                stroke = float(np.degrees(2 * ss.amplitude(0))) if ok else float("nan")
                hinge = float(np.degrees(2 * ss.amplitude(1))) if ok else float("nan")
                rows.append(
                    (variant, branch, float(v), float(f), k * v, stroke, hinge, stroke / v, ok)
                )
    cols = ["variant", "branch", "voltage_V", "frequency_hz", "force_mN", "stroke_pp_deg"]
    return pd.DataFrame(rows, columns=[*cols, "hinge_pp_deg", "stroke_deg_per_V", "converged"])


def run(
    out_dir,
    *,
    quick: bool = False,
    workers: int | None = None,
    data_dir=None,
    manifest=None,
    **_: object,
) -> FigureOutput:
    """Reproduce Fig. 5 (``workers`` is not used: the sweeps take seconds).

    Parameters
    ----------
    out_dir : str or Path
        Output folder.
    quick : bool
        20 Hz frequency grid and one model voltage (180 V) instead of 10 Hz and 120-200 V.
    workers : int, optional
        Unused.
    data_dir : str or Path, optional
        Folder of measured data (default: see :func:`~.measured.robobee_data_dir`).
    manifest : str or Path, optional
        Data manifest (default: :func:`~.manifest.load_manifest`).

    Returns
    -------
    FigureOutput
    """
    out = Path(out_dir)
    folder = robobee_data_dir(data_dir)
    man = load_manifest(manifest)
    found = man.find(folder)
    unlisted = [(TableEntry(p.stem, (p.name,)), p) for p in found.unlisted]
    if not found.tables and not unlisted:
        raise DataFormatError(
            "no stroke-vs-frequency tables",
            where=str(folder),
            fix="give a folder with normstroke/*.csv (Voltage, Frequency, Angle columns)",
        )
    meas = measured_table(found.tables + unlisted)
    infos = {e.id: e for e, _ in found.tables + unlisted}
    voltages = (REFERENCE_VOLTAGE_V,) if quick else (120.0, 150.0, 180.0, 200.0)
    step = 20.0 if quick else 10.0
    used = sorted({i.variant for i in infos.values() if i.variant})
    sims = []
    overrides = current_model_overrides()
    for name in used:
        lo, hi = _GRIDS[VARIANTS[name].preset]
        sims.append(model_sweep(name, voltages, np.arange(lo, hi + 0.5 * step, step), overrides))
    model = pd.concat(sims, ignore_index=True) if sims else pd.DataFrame()

    datasets, models = {}, {}
    for name in used:
        mine = model[model["variant"] == name]
        g = mine[mine["converged"] & (mine["branch"] == "up")]
        gd = mine[mine["converged"] & (mine["branch"] == "down")]
        down = _peaks(gd, "stroke_deg_per_V")
        by_v = {}
        for v, (f, s) in _peaks(g, "stroke_deg_per_V").items():
            by_v[v] = {"resonance_hz": f, "peak_deg_per_V": s}
            if v in down and not np.allclose(down[v], (f, s), rtol=1e-6):  # branches differ
                by_v[v]["down"] = {"resonance_hz": down[v][0], "peak_deg_per_V": down[v][1]}
        models[name] = {
            "description": VARIANTS[name].description,
            "force_per_volt_mN_per_V": float(mine["force_mN"].iloc[0] / mine["voltage_V"].iloc[0]),
            "by_voltage": by_v,
            "hysteresis_hz": _hysteresis(mine),
            "n_simulations": int((mine["branch"] == "up").sum()),
            "n_converged": int(len(g)),
        }
    for name, info in infos.items():
        peaks = _peaks(meas[meas["dataset"] == name], "stroke_deg_per_V")
        best_v = max(peaks, key=lambda v: peaks[v][1])
        d = {
            "file": next(p.name for e, p in found.tables + unlisted if e.id == name),
            "in_manifest": name in man.tables,
            "platform": info.platform,
            "transmission": info.transmission,
            "wing": info.wing,
            "model": info.variant,
            "voltages_V": sorted(peaks),
            "measured_by_voltage": {
                v: {"resonance_hz": f, "peak_deg_per_V": s} for v, (f, s) in peaks.items()
            },
            "best_voltage_V": best_v,
            "measured_resonance_hz": peaks[best_v][0],
            "measured_peak_deg_per_V": peaks[best_v][1],
        }
        if info.variant and models[info.variant]["by_voltage"]:
            mv = models[info.variant]["by_voltage"]
            v_m = min(mv, key=lambda v: abs(v - best_v))
            d.update(
                model_voltage_V=v_m,
                model_resonance_hz=mv[v_m]["resonance_hz"],
                model_peak_deg_per_V=mv[v_m]["peak_deg_per_V"],
                measured_over_model_peak=peaks[best_v][1] / mv[v_m]["peak_deg_per_V"],
            )
        datasets[name] = d

    files = [write_table(meas, out, "fig5_measured")]
    if len(model):
        files.append(write_table(model, out, "fig5_model"))
    files += _figure(meas, model, infos, out)
    matched = {n: d for n, d in datasets.items() if "model_resonance_hz" in d}
    pairs = {}
    for pair in man.pairs_for("fig5"):
        if pair.original in datasets and pair.modified in datasets:
            o, m = datasets[pair.original], datasets[pair.modified]
            pairs[pair.name] = {
                "original_dataset": pair.original,
                "modified_dataset": pair.modified,
                "original_peak_deg_per_V": o["measured_peak_deg_per_V"],
                "modified_peak_deg_per_V": m["measured_peak_deg_per_V"],
                "normalised_stroke_gain": m["measured_peak_deg_per_V"]
                / o["measured_peak_deg_per_V"]
                - 1.0,
                "original_resonance_hz": o["measured_resonance_hz"],
                "modified_resonance_hz": m["measured_resonance_hz"],
            }
    from .fig6 import lift_comparison

    summary = {
        "data_dir": str(folder),
        "manifest": man.path,
        **lift_comparison(man, found),
        "pairs": pairs,
        "unlisted_files": [p.name for p in found.unlisted],
        "n_datasets": len(datasets),
        "n_with_model": len(matched),
        "reference_voltage_V": REFERENCE_VOLTAGE_V,
        "force_per_volt_mN_per_V": {p: force_per_volt(p) for p in ("sdab", "bigbee")},
        "model_voltages_V": list(voltages),
        "frequency_step_hz": step,
        "datasets": datasets,
        "models": models,
    }
    notes = _notes(matched)
    for name, d in pairs.items():
        notes.append(
            f"{name}: {d['modified_dataset']} / {d['original_dataset']} peak normalised stroke "
            f"{d['modified_peak_deg_per_V']:.3f} / {d['original_peak_deg_per_V']:.3f} deg/V "
            f"({d['normalised_stroke_gain']:+.0%}), at {d['modified_resonance_hz']:g} / "
            f"{d['original_resonance_hz']:g} Hz"
        )
    if found.unlisted:
        notes.append(
            "not in the manifest (plotted without a model): "
            + ", ".join(p.name for p in found.unlisted)
        )
    return FigureOutput("fig5", summary, files, notes)


def _hysteresis(rows: pd.DataFrame, rtol: float = 0.02) -> dict[float, list[float]]:
    """Voltage -> frequencies where the up and down sweeps' strokes differ (by > rtol of the
    largest)."""
    out = {}
    for v, g in rows.groupby("voltage_V"):
        up = g[g["branch"] == "up"].set_index("frequency_hz")["stroke_pp_deg"]
        dn = g[g["branch"] == "down"].set_index("frequency_hz")["stroke_pp_deg"]
        d = (up - dn).abs()
        scale = float(np.nanmax(np.abs(up.to_numpy()))) if up.notna().any() else 1.0
        hit = d[d > rtol * scale].index
        if len(hit):
            out[float(v)] = [float(f) for f in hit]
    return out


def _notes(matched: dict) -> list[str]:
    notes = [
        "Assumption: actuator force amplitude proportional to voltage, the preset's force at "
        "180 V (SDAB 75 mN -> 0.417 mN/V, BigBee 250 mN -> 1.39 mN/V); the model's normalised "
        "stroke is its peak-to-peak stroke divided by that voltage. The model has no actuator "
        "electromechanics and a fixed stroke stiffness k_phi.",
        "Measured resonance = table frequency of the largest Angle/Voltage (grid of 5-20 Hz); "
        "model resonance = simulation grid frequency of the largest normalised stroke.",
    ]
    for name, d in matched.items():
        notes.append(
            f"{name} ({d['transmission']}, {d['wing']}): measured {d['measured_peak_deg_per_V']:.3f}"
            f" deg/V at {d['measured_resonance_hz']:g} Hz ({d['best_voltage_V']:g} V); model "
            f"{d['model_peak_deg_per_V']:.3f} deg/V at {d['model_resonance_hz']:g} Hz "
            f"({d['model_voltage_V']:g} V)"
        )
    notes.append(
        "Paper Fig. 5: the modified SDAB resonates at a higher normalised stroke than the original "
        "for both wings, at lower voltages for the high-AR wing; smaller BigBee wings resonate at "
        "higher frequencies. Compare the measured and model columns above; nothing is fitted."
    )
    return notes


def _figure(meas: pd.DataFrame, model: pd.DataFrame, infos: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..present.plots import save_figure

    order = sorted(infos, key=lambda n: (infos[n].platform != "SDAB", infos[n].variant is None, n))
    ncols = min(5, len(order))
    nrows = -(-len(order) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 2.7 * nrows), squeeze=False)
    cmap = plt.get_cmap("viridis")

    def colour(v: float):
        return cmap(np.clip((v - 110.0) / 100.0, 0.0, 1.0))

    for ax, name in zip(axes.ravel(), order, strict=False):
        info = infos[name]
        g = meas[meas["dataset"] == name]
        for (v, side), gv in g.groupby(["voltage_V", "wing_side"]):
            gv = gv.sort_values("frequency_hz")
            ax.plot(gv["frequency_hz"], gv["stroke_deg_per_V"], "o-" if side != "right" else "s:",
                    ms=3, lw=1.2, color=colour(v),
                    label=f"{v:g} V" + (f" {side}" if side else ""))  # fmt: skip
        if info.variant and len(model):
            gm = model[(model["variant"] == info.variant) & model["converged"]]
            for v, gv in gm[gm["branch"] == "up"].groupby("voltage_V"):
                ax.plot(gv["frequency_hz"], gv["stroke_deg_per_V"], "--", lw=1.2, color=colour(v),
                        label=f"model {v:g} V")  # fmt: skip
            for v, gv in gm[gm["branch"] == "down"].groupby("voltage_V"):
                ax.plot(gv["frequency_hz"], gv["stroke_deg_per_V"], ":", lw=1.0, color=colour(v))
        ax.set_title(f"{name}\n{info.transmission}, {info.wing}", fontsize=7)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=5, loc="best")
    for ax in axes.ravel()[len(order) :]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("stroke / voltage [deg/V]", fontsize=7)
    for ax in axes[-1, :]:
        ax.set_xlabel("frequency [Hz]", fontsize=7)
    fig.suptitle(
        "Voltage-normalised stroke: measured (solid) and model (dashed, force = k V)", fontsize=9
    )
    fig.tight_layout()
    paths = save_figure(fig, out, "fig5")
    plt.close(fig)
    return paths
