"""The measured RoboBee data used by Figs. 5 and 6: where it is, what each file is, which model fits.

**Where.** ``data_dir`` argument, else the ``TEMPLATEDESIGN_ROBOBEE_DATA`` environment variable,
else ``../shared/data/robobee`` next to the checkout, else the copy shipped with the package
(``templatedesign/models/robobee/datasets/robobee``).
A folder may hold ``normstroke/`` and ``kinematics/`` subfolders (the shared layout) or the files
directly (the test data layout: tables are recognised by their ``Voltage`` column, tracked
kinematics by a ``<f>hz_<V>v`` file name).

**What.** A data manifest (:mod:`templatedesign.reproduce.manifest`; the package ships
``datasets/robobee/manifest.toml``) says which file is which vehicle, wing, transmission and
voltage coding, and which original / modified pairs Figs. 5 and 6 compare. The shipped pairing is
that of the authors' final plotting code (repository avikde/robobee3d, ``flapopt/w2d_pplots.jl``):
the original SDAB at its best recorded performance is ``sdab1``; Fig. 5 pairs it with
``mod1_a1_redo`` (wing 1A1) and ``halfbee1_4b1`` with ``mod4_b_h2`` (high-AR wing 4B1); Fig. 6
compares ``sdab1`` with ``mod4_b_h2``.

**Which model.** :data:`VARIANTS` (:mod:`templatedesign.models.robobee.variants`) are the
flapping-wing presets with the Table I changes. The BigBee wings other than the original have no
known geometry per file, so they get no model.

**Voltage.** The model is driven by a force, the vehicle by a voltage. We assume the actuator
force amplitude is proportional to the voltage, with the preset's force amplitude at 180 V:
75 mN / 180 V = 0.417 mN/V for the SDAB actuator (the factor the authors' public code uses for
its lift/power estimate) and, by analogy, the BigBee preset's 250 mN at 180 V = 1.39 mN/V (the
BigBee actuator force is itself an assumption, docs/models.md).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import DataFormatError
from ..models import PRESETS
from ..models.robobee.variants import VARIANTS, ModelVariant

__all__ = [
    "REFERENCE_VOLTAGE_V",
    "ModelVariant",
    "VARIANTS",
    "robobee_data_dir",
    "force_per_volt",
]

#: Voltage at which the actuator delivers the preset's force amplitude (assumption, see above).
REFERENCE_VOLTAGE_V = 180.0

_ROOT = Path(__file__).resolve().parents[2]


def force_per_volt(preset: str) -> float:
    """Assumed actuator force amplitude per volt [mN/V] (preset force at 180 V)."""
    return float(PRESETS[preset]["force_amplitude"]) / REFERENCE_VOLTAGE_V


#: The copy of the measured data shipped with the package.
PACKAGED = Path(__file__).resolve().parents[1] / "models" / "robobee" / "datasets" / "robobee"


def robobee_data_dir(data_dir: str | Path | None = None) -> Path:
    """The folder of measured data (see the module doc).

    Raises
    ------
    DataFormatError
        If none of the candidate folders exists.
    """
    candidates = [Path(data_dir)] if data_dir is not None else []
    if data_dir is None:
        env = os.environ.get("TEMPLATEDESIGN_ROBOBEE_DATA")
        if env:
            candidates.append(Path(env))
        candidates += [_ROOT.parent / "shared" / "data" / "robobee", PACKAGED]
    for c in candidates:
        if c.is_dir():
            return c
    raise DataFormatError(
        f"no measured data folder (tried {', '.join(str(c) for c in candidates)})",
        where="data folder",
        fix="give --data-dir DIR or set TEMPLATEDESIGN_ROBOBEE_DATA to a folder with "
        "normstroke/, kinematics/ (the layout of the packaged copy)",
    )
