"""The data of a calibration: stroke-vs-frequency tables and tracked cycles, with their variants.

A table is found in the data manifest by its file name (its voltage coding and model variant);
one the manifest does not list is the preset's own design. A tracked cycle must be in the
manifest (its drive frequency and voltage). See :mod:`templatedesign.reproduce.calibration`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DataFormatError
from ..models.robobee.data import load_stroke_frequency
from .manifest import load_manifest
from .measured import VARIANTS

__all__ = ["TableData", "KinematicsData", "load_calibration_data"]


@dataclass(frozen=True)
class TableData:
    """Rows of a stroke-vs-frequency table (frequency [Hz], voltage [V], stroke pp [deg])."""

    id: str
    path: str
    variant: str
    f: np.ndarray
    volts: np.ndarray
    stroke: np.ndarray
    lines: np.ndarray


@dataclass(frozen=True)
class KinematicsData:
    """A tracked cycle: drive, stroke and hinge pp [deg], hinge phase from the stroke [deg]."""

    id: str
    path: str
    variant: str
    frequency_hz: float
    voltage_V: float
    stroke_pp_deg: float
    hinge_pp_deg: float
    hinge_phase_deg: float


def _is_table(path: Path) -> bool:
    with path.open(encoding="utf-8-sig") as fh:
        return fh.readline().strip().lower().startswith("voltage")


def load_calibration_data(
    data: Sequence[str | Path], manifest=None, preset: str | None = None, voltages=None
):
    """(preset, tables, tracked cycles) of the data files (see :mod:`.calibration`).

    ``voltages``: keep only the table rows at these drive voltages [V] (None: all).
    """
    from ..models.robobee.kinematics import load_wing_kinematics

    man = load_manifest(manifest)
    by_name_t = {n: e for e in man.tables.values() for n in e.files}
    by_name_k = {n: e for e in man.kinematics.values() for n in e.files}
    tables, kins = [], []
    for item in data:
        path = Path(item)
        if not path.is_file():
            raise DataFormatError(
                "data file not found", where=str(path), fix="give stroke-vs-frequency tables or "
                "tracked kinematics (CSV)"
            )  # fmt: skip
        try:
            is_table = _is_table(path)
        except (OSError, UnicodeDecodeError) as exc:
            raise DataFormatError(f"cannot read the file ({exc})", where=f"{path}:1") from None
        if is_table:
            entry = by_name_t.get(path.name)
            codes = entry.voltage_codes if entry else None
            t = load_stroke_frequency(path, voltage_codes=codes, name=entry.id if entry else None)
            variant = (entry.model if entry else None) or preset or "sdab"
            if entry is not None and entry.model is None:
                raise DataFormatError(
                    f"table {entry.id!r} ({entry.wing}) has no model variant in the manifest: the "
                    "geometry of its wing is not known",
                    where=str(path),
                    fix="calibrate on tables whose wing the manifest names a model for",
                )
            keep = np.ones(len(t.lines), bool)
            if voltages:
                keep = np.isin(np.round(t.voltage_V, 6), np.round(np.asarray(voltages, float), 6))
                if not keep.any():
                    raise DataFormatError(
                        f"no rows at {', '.join(f'{v:g}' for v in voltages)} V "
                        f"(the table has {', '.join(f'{v:g}' for v in t.voltages)} V)",
                        where=str(path),
                        fix="give --voltage values the table has",
                    )
            tables.append(
                TableData(t.name, str(path), variant, t.frequency_hz[keep], t.voltage_V[keep],
                          t.stroke_pp_deg[keep], t.lines[keep])
            )  # fmt: skip
        else:
            entry = by_name_k.get(path.name)
            if entry is None:
                raise DataFormatError(
                    "not a stroke-vs-frequency table (no Voltage column) and not a tracked "
                    "cycle of the data manifest (its drive frequency and voltage are unknown)",
                    where=f"{path}:1",
                    fix="list the tracked cycle in a manifest (reproduce --manifest layout) and "
                    "pass --manifest, or give a table with columns Voltage,Frequency,Angle",
                )
            k = load_wing_kinematics(
                path, frequency_hz=entry.frequency_hz,
                **({"spar_distances_mm": entry.spar_distances_mm}
                   if entry.spar_distances_mm else {}),
            )  # fmt: skip
            c_phi = complex(k.phi_fourier[1], -k.phi_fourier[2])
            c_psi = complex(k.psi_fourier[1], -k.psi_fourier[2])
            rel = math.degrees(np.angle(c_psi / c_phi))
            kins.append(
                KinematicsData(entry.id, str(path), entry.model, entry.frequency_hz,
                            entry.voltage_V, k.stroke_pp_deg, k.hinge_pp_deg, rel)
            )  # fmt: skip
    presets = {VARIANTS[x.variant].preset for x in [*tables, *kins]}
    if preset is not None:
        presets.add(preset)
    if len(presets) > 1:
        raise ConfigError(
            f"the data are of different vehicles (presets {sorted(presets)}): one calibration "
            "fits one set of constants",
            where="DATA",
            fix="calibrate each vehicle's files separately",
        )
    if not tables and not kins:
        raise DataFormatError("no data given", where="DATA", fix="give at least one file")
    return presets.pop(), tables, kins
