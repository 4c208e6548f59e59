"""The data manifest: which measured file is which vehicle, wing, transmission and voltage coding.

A manifest is a TOML file (the package ships ``datasets/robobee/manifest.toml``; a user's own is
given with ``reproduce --manifest FILE`` or ``TEMPLATEDESIGN_ROBOBEE_MANIFEST`` and replaces it).
Every file is found by the exact names listed under its ``files`` key, so the short names of the
packaged copy and the authors' original names (``Param opt manuf 2 - sdab1.csv``) both work;
nothing is inferred from a file name. Layout::

    [tables.sdab1]                      # a stroke-vs-frequency table
    files = ["sdab1.csv", "Param opt manuf 2 - sdab1.csv"]
    vehicle = "SDAB"                    # or "BigBee"
    actuator = "original"
    transmission = "linear"             # or "cubic"
    wing = "1A1 (SDAB wing)"
    model = "sdab"                      # a key of measured.VARIANTS; omit if the wing is unknown
    spar_rest_angles_deg = [45.45, 45.8]  # the pitch columns' spars on the flat wing [deg]
    authors_wing_length_mm = 18.0       # L_w the authors' code gives this wing [mm] (optional)
    [tables.sdab1.voltage_codes]        # table voltage -> drive voltage and wing side
    181 = { voltage_V = 180.0, side = "right" }

    [kinematics.mod1_static_155hz_180v] # a tracked cycle
    files = ["mod1_static_155hz_180v.csv"]
    model = "sdab-nonlinear"
    frequency_hz = 155.0
    voltage_V = 180.0

    [pairs.sdab_lift]                   # original / modified pair compared by a figure
    original = "sdab1"
    modified = "mod4_b_h2"
    figure = "fig6"
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = [
    "PACKAGED_MANIFEST",
    "TableEntry",
    "KinematicsEntry",
    "Pair",
    "Manifest",
    "FoundData",
    "load_manifest",
]

#: The manifest of the data shipped with the package.
PACKAGED_MANIFEST = (
    Path(__file__).resolve().parents[1]
    / "models"
    / "robobee"
    / "datasets"
    / "robobee"
    / "manifest.toml"
)

_TABLE_KEYS = {
    "files", "description", "vehicle", "actuator", "transmission", "wing", "model",
    "voltage_codes", "spar_rest_angles_deg", "authors_wing_length_mm",
}  # fmt: skip
_KIN_KEYS = {
    "files", "description", "vehicle", "transmission", "wing", "model", "frequency_hz",
    "voltage_V", "spar_distances_mm",
}  # fmt: skip
_PAIR_KEYS = {"original", "modified", "figure"}
_SUBFOLDERS = {"tables": "normstroke", "kinematics": "kinematics", "transmission": "transmission"}


@dataclass(frozen=True)
class TableEntry:
    """A stroke-vs-frequency table of the manifest.

    Attributes
    ----------
    id : str
        Dataset name used in summaries and plots.
    files : tuple of str
        File names it goes by.
    description, vehicle, actuator, transmission, wing : str
        What was measured.
    model : str or None
        Model variant drawn against it (None: wing geometry not known).
    voltage_codes : dict
        Table voltage [V] -> (drive voltage [V], wing side).
    spar_rest_angles_deg : tuple of float or None
        The angles of the spars of the pitch columns (``spar1``, ``spar2``) on the flat wing
        [deg], for the authors' pitch reading
        (:func:`~templatedesign.models.robobee.kinematics.pitch.pitch_from_spar_projection`);
        None: 45 deg each (the authors' default).
    authors_wing_length_mm : float or None
        The wing length L_w the authors' code gives this wing [mm] (Fig. 6 reports the lift gain
        with it as a one-change variant); None: not known.
    """

    id: str
    files: tuple[str, ...]
    description: str = ""
    vehicle: str = "unknown"
    actuator: str = ""
    transmission: str = "unknown"
    wing: str = "unknown"
    model: str | None = None
    voltage_codes: dict[float, tuple[float, str]] = field(default_factory=dict)
    spar_rest_angles_deg: tuple[float, float] | None = None
    authors_wing_length_mm: float | None = None

    @property
    def variant(self) -> str | None:
        """The model variant (alias of ``model``)."""
        return self.model

    @property
    def platform(self) -> str:
        """The vehicle (alias of ``vehicle``)."""
        return self.vehicle


@dataclass(frozen=True)
class KinematicsEntry:
    """A tracked cycle of the manifest (drive frequency [Hz] and voltage [V] given, not parsed)."""

    id: str
    files: tuple[str, ...]
    frequency_hz: float
    voltage_V: float
    model: str
    description: str = ""
    vehicle: str = "SDAB"
    transmission: str = "unknown"
    wing: str = "unknown"
    spar_distances_mm: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Pair:
    """An original / modified pair of table ids compared by ``figure``."""

    name: str
    original: str
    modified: str
    figure: str


@dataclass(frozen=True)
class FoundData:
    """The manifest's files present in a data folder.

    Attributes
    ----------
    tables : list of (TableEntry, Path)
    kinematics : list of (KinematicsEntry, Path)
    transmission : list of (str, Path)
    unlisted : list of Path
        Stroke-vs-frequency tables in the folder that the manifest does not list.
    """

    tables: list[tuple[TableEntry, Path]]
    kinematics: list[tuple[KinematicsEntry, Path]]
    transmission: list[tuple[str, Path]]
    unlisted: list[Path]


@dataclass(frozen=True)
class Manifest:
    """A parsed manifest (see the module doc)."""

    path: str
    tables: dict[str, TableEntry]
    kinematics: dict[str, KinematicsEntry]
    transmission: dict[str, tuple[str, ...]]
    pairs: dict[str, Pair]

    def pairs_for(self, figure: str) -> list[Pair]:
        """The pairs a figure compares, in manifest order."""
        return [p for p in self.pairs.values() if p.figure == figure]

    def find(self, folder: str | Path) -> FoundData:
        """Locate the listed files in ``folder`` (its subfolders or the folder itself)."""
        folder = Path(folder)

        def locate(section: str, names: tuple[str, ...]) -> Path | None:
            for base in (folder / _SUBFOLDERS[section], folder):
                for n in names:
                    if (base / n).is_file():
                        return base / n
            return None

        tables = [(e, p) for e in self.tables.values() if (p := locate("tables", e.files))]
        kin = [(e, p) for e in self.kinematics.values() if (p := locate("kinematics", e.files))]
        tr = [
            (k, p) for k, names in self.transmission.items() if (p := locate("transmission", names))
        ]
        used = {p.resolve() for _, p in tables} | {p.resolve() for _, p in kin}
        used |= {p.resolve() for _, p in tr}
        sub = folder / "normstroke"
        candidates = sorted((sub if sub.is_dir() else folder).glob("*.csv"))
        unlisted = [p for p in candidates if p.resolve() not in used and _is_table(p)]
        return FoundData(tables, kin, tr, unlisted)


def _is_table(path: Path) -> bool:
    try:
        with path.open(encoding="utf-8-sig") as fh:
            return fh.readline().strip().lower().startswith("voltage")
    except (OSError, UnicodeDecodeError):
        return False


def _err(path: str, key: str, what: str, fix: str) -> ConfigError:
    return ConfigError(what, where=f"{path}: {key}", fix=fix)


def _str(d: Mapping[str, Any], k: str, path: str, where: str, default: str | None = None) -> Any:
    v = d.get(k, default)
    if v is not None and not isinstance(v, str):
        raise _err(path, f"{where}.{k}", f"expected text, got {v!r}", "quote the value")
    return v


def _files(d: Mapping[str, Any], path: str, where: str) -> tuple[str, ...]:
    f = d.get("files")
    if not isinstance(f, list) or not f or not all(isinstance(x, str) and x for x in f):
        raise _err(path, f"{where}.files", f"expected a list of file names, got {f!r}",
                   'give files = ["name.csv", ...]')  # fmt: skip
    return tuple(f)


def _number(d: Mapping[str, Any], k: str, path: str, where: str) -> float:
    v = d.get(k)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < math.inf:
        raise _err(path, f"{where}.{k}", f"expected a finite positive number, got {v!r}",
                   f"set {k}")  # fmt: skip
    return float(v)


def _unknown(d: Mapping[str, Any], allowed: set[str], path: str, where: str) -> None:
    extra = sorted(set(d) - allowed)
    if extra:
        raise _err(path, f"{where}.{extra[0]}", "unknown key",
                   f"use only {', '.join(sorted(allowed))}")  # fmt: skip


def _voltage_codes(d: Any, path: str, where: str) -> dict[float, tuple[float, str]]:
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise _err(path, where, f"expected a table, got {d!r}",
                   '181 = { voltage_V = 180.0, side = "right" }')  # fmt: skip
    out = {}
    for code, spec in d.items():
        key = f"{where}.{code}"
        try:
            c = float(code)
        except ValueError:
            raise _err(path, key, f"{code!r} is not a voltage", "use the table's voltage") from None
        if not isinstance(spec, dict) or set(spec) - {"voltage_V", "side"}:
            raise _err(path, key, f"expected {{voltage_V, side}}, got {spec!r}",
                       '181 = { voltage_V = 180.0, side = "right" }')  # fmt: skip
        out[c] = (_number(spec, "voltage_V", path, key), str(spec.get("side", "")))
    return out


def _rest_angles(d: Mapping[str, Any], path: str, where: str) -> tuple[float, float] | None:
    v = d.get("spar_rest_angles_deg")
    if v is None:
        return None
    ok = isinstance(v, list) and len(v) == 2
    ok = ok and all(not isinstance(x, bool) and isinstance(x, (int, float)) for x in v)
    if not ok or not all(0 < x < 90 for x in v):
        raise _err(path, f"{where}.spar_rest_angles_deg",
                   f"expected two angles in (0, 90) deg, got {v!r}",
                   "give spar_rest_angles_deg = [spar1, spar2] in degrees")  # fmt: skip
    return float(v[0]), float(v[1])


def _section(raw: Mapping[str, Any], name: str, path: str) -> list[tuple[str, dict]]:
    """The entries of a ``[name]`` section, each a table (else a :class:`ConfigError`)."""
    sec = raw.get(name, {})
    layout = f"[{name}.ID] tables, e.g. [{name}.mine] with its keys (see the packaged manifest)"
    if not isinstance(sec, dict):
        raise _err(path, name, f"expected a section of [{name}.ID] tables, got {sec!r}",
                   f"write {layout}")  # fmt: skip
    for k, d in sec.items():
        if not isinstance(d, dict):
            raise _err(path, f"{name}.{k}", f"expected a table, got {d!r}", f"write {layout}")
    return list(sec.items())


def _spar_distances(d: Mapping[str, Any], path: str, where: str) -> tuple[float, ...] | None:
    from ..models.robobee.kinematics.presets import SPAR_DISTANCE_RANGE_MM

    v = d.get("spar_distances_mm")
    if v is None:
        return None
    lo, hi = SPAR_DISTANCE_RANGE_MM
    ok = isinstance(v, list) and len(v) > 0
    ok = ok and all(not isinstance(x, bool) and isinstance(x, (int, float)) for x in v)
    if not ok or not all(lo <= x <= hi for x in v):
        raise _err(path, f"{where}.spar_distances_mm",
                   f"expected a list of distances in [{lo:g}, {hi:g}] mm, got {v!r}",
                   "give spar_distances_mm = [DC, DD] in mm, e.g. [5.345, 4.047]")  # fmt: skip
    return tuple(float(x) for x in v)


def _check_model(model: str | None, path: str, where: str) -> None:
    from .measured import VARIANTS

    if model is not None and model not in VARIANTS:
        raise _err(path, f"{where}.model", f"unknown model variant {model!r}",
                   f"use one of {', '.join(VARIANTS)} or leave it out")  # fmt: skip


def load_manifest(path: str | Path | None = None) -> Manifest:
    """Read a manifest (default: ``TEMPLATEDESIGN_ROBOBEE_MANIFEST``, else the packaged one).

    Raises
    ------
    ConfigError
        For a missing or unreadable file, an unknown key, a wrong value or a pair naming a table
        the manifest does not have.
    """
    if path is None:
        path = os.environ.get("TEMPLATEDESIGN_ROBOBEE_MANIFEST") or PACKAGED_MANIFEST
    p = str(path)
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("manifest not found", where=p, fix="check the path") from None
    except IsADirectoryError:
        raise ConfigError(
            "the manifest is a folder", where=p, fix="give --manifest a TOML file"
        ) from None
    except PermissionError:
        raise ConfigError(
            "cannot read the manifest", where=p, fix="check its permissions"
        ) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"not a TOML file ({exc})", where=p, fix="correct the TOML") from None
    _unknown(raw, {"tables", "kinematics", "transmission", "pairs"}, p, "manifest")
    tables: dict[str, TableEntry] = {}
    for k, d in _section(raw, "tables", p):
        w = f"tables.{k}"
        _unknown(d, _TABLE_KEYS, p, w)
        model = _str(d, "model", p, w)
        _check_model(model, p, w)
        tables[k] = TableEntry(
            id=k, files=_files(d, p, w), description=_str(d, "description", p, w, ""),
            vehicle=_str(d, "vehicle", p, w, "unknown"), actuator=_str(d, "actuator", p, w, ""),
            transmission=_str(d, "transmission", p, w, "unknown"),
            wing=_str(d, "wing", p, w, "unknown"), model=model,
            voltage_codes=_voltage_codes(d.get("voltage_codes"), p, f"{w}.voltage_codes"),
            spar_rest_angles_deg=_rest_angles(d, p, w),
            authors_wing_length_mm=(
                _number(d, "authors_wing_length_mm", p, w)
                if "authors_wing_length_mm" in d else None
            ),
        )  # fmt: skip
    kinematics: dict[str, KinematicsEntry] = {}
    for k, d in _section(raw, "kinematics", p):
        w = f"kinematics.{k}"
        _unknown(d, _KIN_KEYS, p, w)
        model = _str(d, "model", p, w)
        if model is None:
            raise _err(p, f"{w}.model", "a tracked cycle needs a model variant", "set model")
        _check_model(model, p, w)
        spar = _spar_distances(d, p, w)
        kinematics[k] = KinematicsEntry(
            id=k, files=_files(d, p, w), frequency_hz=_number(d, "frequency_hz", p, w),
            voltage_V=_number(d, "voltage_V", p, w), model=model,
            description=_str(d, "description", p, w, ""), vehicle=_str(d, "vehicle", p, w, "SDAB"),
            transmission=_str(d, "transmission", p, w, "unknown"),
            wing=_str(d, "wing", p, w, "unknown"),
            spar_distances_mm=spar,
        )  # fmt: skip
    transmission = {}
    for k, d in _section(raw, "transmission", p):
        _unknown(d, {"files", "description"}, p, f"transmission.{k}")
        transmission[k] = _files(d, p, f"transmission.{k}")
    pairs = {}
    for k, d in _section(raw, "pairs", p):
        w = f"pairs.{k}"
        _unknown(d, _PAIR_KEYS, p, w)
        for role in ("original", "modified"):
            if not isinstance(d.get(role), str) or d[role] not in tables:
                raise _err(p, f"{w}.{role}", f"{d.get(role)!r} is not a table of the manifest",
                           f"use one of {', '.join(tables)}")  # fmt: skip
        pairs[k] = Pair(k, d["original"], d["modified"], _str(d, "figure", p, w, ""))
    return Manifest(p, tables, kinematics, transmission, pairs)
