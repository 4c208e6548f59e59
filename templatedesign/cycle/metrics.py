"""Cycle metrics shared by predictions (optimiser) and simulations (verification).

Both paths call :func:`cycle_metrics` on one period of (q, dq, u, outputs), so that a prediction
and its simulation are compared with exactly the same definitions.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..model.model import Model
from ..model.transmission import (
    actuator_displacement,
    actuator_displacement_series,
    actuator_velocity,
)
from .fourier import FourierSeries

__all__ = [
    "ACTUATOR_FIELDS",
    "actuator_metrics",
    "actuator_rows",
    "cycle_metrics",
    "flat_metrics",
    "nested_metrics",
    "metric_rows",
    "verification_keys",
    "transmission_values",
]

#: The per-actuator metrics, ``actuators.NAME.FIELD`` in a metrics dict (``metrics.actuators.NAME
#: .FIELD`` in the JSON document, :func:`nested_metrics`), with their labels [unit].
ACTUATOR_FIELDS = {
    "peak_force_mN": "peak force [mN]",
    "peak_displacement_mm": "peak displacement [mm]",
    "peak_displacement_series_mm": "peak displacement, series [mm]",
    "displacement_limit_mm": "displacement limit [mm]",
    "mean_power_mW": "mean positive power [mW]",
    "net_power_mW": "net power [mW]",
}


def transmission_values(
    model: Model, params: Mapping[str, float], index: int
) -> tuple[float, float]:
    """(tau1, tau2) of the actuator of coordinate ``index`` for a design."""
    tr = model.actuator_of(index).transmission
    out = []
    for v in (tr.tau1, tr.tau2):
        if isinstance(v, str):
            if v in params:
                out.append(float(params[v]))
            elif v in model.param_names:
                out.append(model.parameter(v).initial)
            else:
                out.append(model.constant_values()[v])
        else:
            out.append(float(v))
    return out[0], out[1]


def cycle_metrics(
    model: Model,
    params: Mapping[str, float],
    *,
    q: np.ndarray,
    dq: np.ndarray,
    u: np.ndarray,
    outputs: Mapping[str, np.ndarray],
    period: float,
) -> dict[str, float]:
    """Metrics of one periodic cycle sampled uniformly.

    Parameters
    ----------
    model : Model
    params : mapping
        Design values by name.
    q, dq : ndarray, shape (M, n)
        Positions [unit] and physical velocities [unit/ms].
    u : ndarray, shape (M, n_actuated)
        Actuator force [mN].
    outputs : mapping
        Model outputs along the cycle (e.g. ``lift`` [mN]).
    period : float
        Cycle period [ms].

    Returns
    -------
    dict
        ``frequency_hz``, ``peak_actuator_force_mN``, ``peak_actuator_displacement_mm`` (exact
        inverse of the cubic), ``peak_actuator_displacement_series_mm`` (the model's truncated
        series), ``mean_mech_power_mW`` (mean positive actuator power), ``net_mech_power_mW``,
        ``actuators.<NAME>.<FIELD>`` (per actuator, by the name of its coordinate, each of
        :data:`ACTUATOR_FIELDS`: its own stroke, limit and power; the totals above are the
        largest peaks over the actuators and the power of all of them together),
        ``amplitude_<coordinate>`` [unit], ``phase_<coordinate>_deg`` (phase of the fundamental,
        :class:`~.fourier.FourierSeries`), ``mean_<output>``, ``peak_<output>`` (max |value|),
        and what the model's family derives (:meth:`.ModelFamily.metrics`; for the flapping
        wing the DESIGN §5 names ``mean_lift_mg``, ``specific_lift``, ...), also from the
        cycle itself (:meth:`.ModelFamily.trajectory_metrics`; for the flapping wing
        ``peak_aero_actuator_force_mN``).
    """
    q = np.asarray(q, float)
    u = np.asarray(u, float).reshape(q.shape[0], -1)
    out: dict[str, float] = {"frequency_hz": 1000.0 / period}
    power = np.zeros(q.shape[0])
    peak_x = peak_xs = 0.0
    actuators: dict[str, dict[str, float]] = {}
    for j, i in enumerate(model.actuated_indices):
        t1, t2 = transmission_values(model, params, i)
        p_j = u[:, j] * actuator_velocity(q[:, i], dq[:, i], t1, t2)
        power += p_j
        x_j = float(np.abs(actuator_displacement(q[:, i], t1, t2)).max())
        xs_j = float(np.abs(actuator_displacement_series(q[:, i], t1, t2)).max())
        peak_x, peak_xs = max(peak_x, x_j), max(peak_xs, xs_j)
        actuators[model.coordinate_names[i]] = {
            "peak_force_mN": float(np.abs(u[:, j]).max()),
            "peak_displacement_mm": x_j,
            "peak_displacement_series_mm": xs_j,
            "displacement_limit_mm": float(model.actuator_of(i).max_displacement),
            "mean_power_mW": float(np.mean(np.maximum(p_j, 0.0))),
            "net_power_mW": float(np.mean(p_j)),
        }
    out["peak_actuator_force_mN"] = float(np.abs(u).max())
    out["peak_actuator_displacement_mm"] = peak_x
    out["peak_actuator_displacement_series_mm"] = peak_xs
    out["mean_mech_power_mW"] = float(np.mean(np.maximum(power, 0.0)))
    out["net_mech_power_mW"] = float(np.mean(power))
    for name, fields in actuators.items():
        out.update({f"actuators.{name}.{k}": v for k, v in fields.items()})
    for j, name in enumerate(model.coordinate_names):
        out[f"amplitude_{name}"] = float((q[:, j].max() - q[:, j].min()) / 2)
        out[f"phase_{name}_deg"] = FourierSeries.from_samples(q[:, j], harmonics=1).phase_deg(1)
    for name, v in outputs.items():
        out[f"mean_{name}"] = float(np.mean(v))
        out[f"peak_{name}"] = float(np.max(np.abs(v)))
    out.update(model.family.metrics(model, params, out))
    out.update(model.family.trajectory_metrics(model, params, q=q, dq=dq, u=u, outputs=outputs))
    return out


def verification_keys(model: Model) -> tuple[str, ...]:
    """Metrics compared between prediction and simulation (the family's choice).

    The mean of an output declared with ``verify=False`` is left out.
    """
    skip = {f"mean_{n}" for n, o in model.outputs.items() if not o.verify}
    return tuple(k for k in model.family.verification_keys(model) if k not in skip)


def metric_rows(model: Model) -> list[tuple[str, str]]:
    """(metric key, label [unit]) rows for tables: the family's, then each output's mean and peak.

    Parameters
    ----------
    model : Model
    """
    rows = list(model.family.metric_rows(model))
    if len(model.actuated_indices) > 1:  # one actuator: the totals are its own metrics
        rows += actuator_rows(model)
    have = {k for k, _ in rows}
    for name, out in model.outputs.items():
        unit = f" [{out.unit}]" if out.unit else ""
        for key, label in ((f"mean_{name}", f"mean {name}"), (f"peak_{name}", f"peak |{name}|")):
            if key not in have:
                rows.append((key, label + unit))
    return rows


def actuator_rows(model: Model) -> list[tuple[str, str]]:
    """(flat key, label [unit]) rows of every actuator's metrics (see :func:`flat_metrics`).

    Parameters
    ----------
    model : Model
    """
    rows = []
    for i in model.actuated_indices:
        name = model.coordinate_names[i]
        for field, label in ACTUATOR_FIELDS.items():
            if field in ("net_power_mW", "peak_displacement_series_mm"):
                continue  # the displacement line and the full report show these
            rows.append((f"actuators.{name}.{field}", f"actuator {name}: {label}"))
    return rows


def flat_metrics(metrics: Mapping) -> dict[str, float]:
    """Metrics with nested ones flattened to dotted keys (``actuators.NAME.peak_force_mN``).

    A result's ``metrics`` are flat already; this reads the nested ``metrics`` of a JSON
    document (:func:`nested_metrics`) back. Tables use these keys, and sweeps as
    ``metric.actuators.NAME.peak_force_mN`` columns.

    Parameters
    ----------
    metrics : mapping
        A metrics dict, flat or nested.
    """
    out: dict[str, float] = {}
    for key, value in metrics.items():
        if isinstance(value, Mapping):
            for sub, v in flat_metrics(value).items():
                out[f"{key}.{sub}"] = v
        else:
            out[key] = value
    return out


def nested_metrics(metrics: Mapping[str, float]) -> dict:
    """The JSON form of a metrics dict: the ``actuators.NAME.FIELD`` keys nested.

    They become ``{"actuators": {NAME: {FIELD: value}}}``; every other key stays as it is.

    Parameters
    ----------
    metrics : mapping
        Flat metrics (:func:`cycle_metrics`).
    """
    out: dict = {}
    for key, value in metrics.items():
        if key.startswith("actuators.") and key.count(".") >= 2:
            _, name, field = key.split(".", 2)
            out.setdefault("actuators", {}).setdefault(name, {})[field] = value
        else:
            out[key] = value
    return out


def actuator_metrics(metrics: Mapping[str, float]) -> dict[str, dict[str, float]]:
    """Each actuator's metrics by name, ``{NAME: {FIELD: value}}`` (:data:`ACTUATOR_FIELDS`).

    Parameters
    ----------
    metrics : mapping
        Flat or nested metrics.
    """
    return nested_metrics(flat_metrics(metrics)).get("actuators", {})
