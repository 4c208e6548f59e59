"""Checks of a model's declarations that :meth:`ModelBuilder.build` runs before anything is derived.

Three kinds, each naming the declaration it is about:

- names: an actuator's mass, stiffness and transmission coefficients must name a declared design
  parameter or constant (:class:`~templatedesign.errors.ModelError`, with the valid names);
- restoring forces: a passive coordinate that nothing holds at rest (the potential energy does
  not curve in it and no generalised force depends on it at zero velocity) is warned about
  (:class:`~templatedesign.errors.ModelWarning`);
- units: a constant whose value is far outside the typical range of its declared unit (a density
  of 1000 mg/mm^3, water given in kg/m^3 by mistake) is warned about, with the likely confusion.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import sympy as sp

from ..errors import ModelError, SuspiciousUnitWarning, UnrestoredCoordinateWarning, did_you_mean

if TYPE_CHECKING:  # pragma: no cover
    from .model import Model

__all__ = [
    "UNIT_RANGES",
    "check_model",
    "check_names",
    "check_restoring",
    "check_units",
    "unrestored",
    "warn_unit",
]

#: Typical magnitudes of a constant, per declared unit of the library's unit system (mg, mm, ms,
#: mN): (lowest, highest |value|, what a value outside most likely is). Zero is never flagged.
UNIT_RANGES: dict[str, tuple[float, float, str]] = {
    "mg/mm^3": (
        1e-5,
        30.0,
        "a density in kg/m^3 (1 kg/m^3 = 1e-3 mg/mm^3: water is 1 mg/mm^3, air 1.2e-3)",
    ),
    "mg/mm^2": (1e-5, 100.0, "an areal density in g/m^2 (1 g/m^2 = 1e-3 mg/mm^2)"),
    "mg/mm": (1e-7, 1e4, "a linear density in g/m (1 g/m = 1 mg/mm) or kg/m (1 kg/m = 1e3 mg/mm)"),
    "mg": (1e-4, 1e8, "a mass in kg or g (1 g = 1e3 mg, 1 kg = 1e6 mg)"),
    "mm": (1e-4, 1e5, "a length in m or um (1 m = 1e3 mm)"),
    "mm^2": (1e-8, 1e8, "an area in m^2 (1 m^2 = 1e6 mm^2)"),
    "ms": (1e-5, 1e6, "a time in s or us (1 s = 1e3 ms)"),
    "mN": (1e-7, 1e7, "a force in N or uN (1 N = 1e3 mN)"),
    "mN/mm": (1e-7, 1e8, "a stiffness in N/mm (1 N/mm = 1e3 mN/mm; 1 N/m = 1 mN/mm)"),
    "mm/ms^2": (
        1e-6,
        1.0,
        "an acceleration in m/s^2 (1 m/s^2 = 1e-3 mm/ms^2: gravity is 9.81e-3 mm/ms^2)",
    ),
    "mm/ms": (1e-7, 1e2, "a speed in mm/s (1 mm/s = 1e-3 mm/ms; 1 m/s = 1 mm/ms)"),
}


def check_model(model: Model) -> None:
    """All the checks of this module on ``model`` (errors raise, doubts warn).

    Parameters
    ----------
    model : Model
    """
    check_names(model)
    check_restoring(model)
    check_units(model)


def _declared(model: Model) -> list[str]:
    return [p.name for p in model.parameters] + [c.name for c in model.constants]


def check_names(model: Model) -> None:
    """Every name an actuator uses is a declared design parameter or constant.

    Parameters
    ----------
    model : Model

    Raises
    ------
    ModelError
        Naming the actuator's coordinate and field, with the names that would do.
    """
    valid = _declared(model)
    for coord, act in model.actuators.items():
        fields = {
            "mass": act.mass,
            "stiffness": act.stiffness,
            "transmission.tau1": act.transmission.tau1,
            "transmission.tau2": act.transmission.tau2,
        }
        for field, value in fields.items():
            if isinstance(value, str) and value not in valid:
                coords = set(model.coordinate_names)
                kind = "a coordinate, not a parameter or constant" if value in coords else None
                raise ModelError(
                    f"{value!r} is neither a design parameter nor a constant"
                    + (f" ({value!r} is {kind})" if kind else ""),
                    where=f"model {model.name!r}: actuator of coordinate {coord!r}, {field}",
                    fix=did_you_mean(value, valid)
                    + f"name one of {valid}, give a number, or declare it with "
                    "builder.parameter(...) or builder.constant(...)",
                )


def unrestored(model: Model) -> tuple[str, ...]:
    """The passive coordinates that no force restores at rest.

    A passive coordinate q_i is restored at rest when the potential energy curves in it
    (d^2 V / d q_i^2 not identically zero: a spring, gravity, a coupling spring to another
    coordinate) or a generalised force at zero velocity depends on it.

    Parameters
    ----------
    model : Model

    Returns
    -------
    tuple of str
        Their names, in declaration order.
    """
    if not model.passive_indices:
        return ()
    V = model.bake(model.potential)
    rest = {s: sp.Integer(0) for s in model.dq_symbols}
    Q = model.generalised_force_vector
    out = []
    for i in model.passive_indices:
        q = model.coordinates[i].q
        if q in sp.diff(V, q).free_symbols:
            continue
        try:
            q_rest = sp.sympify(Q[i]).xreplace(rest)
        except (TypeError, ValueError, ZeroDivisionError):  # pragma: no cover - exotic forces
            continue
        if q_rest.has(sp.nan, sp.zoo, sp.oo, -sp.oo) or q in q_rest.free_symbols:
            continue
        out.append(model.coordinates[i].name)
    return tuple(out)


def check_restoring(model: Model) -> None:
    """Warn about a passive coordinate that no force restores at rest (:func:`unrestored`).

    Without a restoring force its mean position is held only by velocity-dependent forces, if
    at all: solves tend to end infeasible or stall, and the simulation drifts (the fish tail of
    ``examples/fishtail.py`` without its fin spring: 203 iterations, then
    ``Infeasible_Problem_Detected``). Models where the motion restores it by design
    (aerodynamic moments) can ignore the warning, so this is a
    :class:`~templatedesign.errors.ModelWarning`, not an error.

    Parameters
    ----------
    model : Model
    """
    units = {c.name: c.unit for c in model.coordinates}
    for name in unrestored(model):
        warnings.warn(
            f"model {model.name!r}: passive coordinate {name!r} has no restoring force: the "
            f"potential energy does not curve in it (d^2V/d{name}^2 = 0) and no generalised "
            f"force depends on {name} at rest. Its mean position is then held by nothing but "
            "the motion: solves tend to end infeasible or stall after hundreds of iterations, "
            "and the simulation to drift instead of settling on a periodic cycle.\n  -> add a "
            f"spring on it, e.g. potential_energy(... + k * {name}**2 / 2) with k a parameter "
            f"or constant [{_stiffness_unit(units[name])}]; if velocity-dependent forces "
            "restore it by design, ignore this warning",
            UnrestoredCoordinateWarning,
            stacklevel=4,
        )


def _stiffness_unit(unit: str) -> str:
    return "mN mm/rad" if unit == "rad" else f"mN mm/{unit}^2" if unit != "mm" else "mN/mm"


def _normal(unit: str) -> str:
    return " ".join(unit.replace("**", "^").split())


def check_units(model: Model) -> None:
    """Warn about constants far outside the typical range of their declared unit.

    Units outside :data:`UNIT_RANGES` (and zero values) are not checked.

    Parameters
    ----------
    model : Model
    """
    for c in model.constants:
        warn_unit(model, c, c.value, stacklevel=5)


def warn_unit(
    model: Model, constant, value: float, *, where: str | None = None, stacklevel: int = 3
) -> bool:
    """Warn when ``value`` of ``constant`` is far outside the typical range of its unit.

    Parameters
    ----------
    model : Model
        The constant's model (named in the message).
    constant : Constant
        The declaration (its name and unit).
    value : float
        The value to check [unit] (its default, or a value a config gives a runtime constant).
    where : str, optional
        Where the value was given (a config key), when not in the model.
    stacklevel : int
        Passed to :func:`warnings.warn`.

    Returns
    -------
    bool
        Whether it warned.
    """
    rng = UNIT_RANGES.get(_normal(constant.unit))
    v = abs(float(value))
    if rng is None or v == 0 or not math.isfinite(v):
        return False
    lo, hi, likely = rng
    if lo <= v <= hi:
        return False
    side = "above" if v > hi else "below"
    unit = constant.unit
    at = f" ({where})" if where else ""
    warnings.warn(
        f"model {model.name!r}: constant {constant.name!r} = {value:g} {unit}{at} is far {side} "
        f"the typical range of {unit} ({lo:g} to {hi:g}); it may be {likely}.\n  -> give "
        f"{constant.name} in {unit} (the library's units are mg, mm, ms, mN), or ignore this "
        "warning if the value is meant",
        SuspiciousUnitWarning,
        stacklevel=stacklevel,
    )
    return True
