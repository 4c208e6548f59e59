"""Cycle metrics shared by predictions (optimiser) and simulations (verification).

Both paths call :func:`cycle_metrics` on one period of (q, dq, u, outputs), so that a prediction
and its simulation are compared with exactly the same definitions.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .fourier import FourierSeries
from .model import Model
from .transmission import actuator_displacement, actuator_displacement_series, actuator_velocity

__all__ = ["cycle_metrics", "metric_rows", "verification_keys", "transmission_values"]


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
        ``amplitude_<coordinate>`` [unit], ``phase_<coordinate>_deg`` (phase of the fundamental,
        :class:`~.fourier.FourierSeries`), ``mean_<output>``, ``peak_<output>`` (max |value|),
        and what the model's family derives (:meth:`.ModelFamily.metrics`; for the flapping
        wing the DESIGN §5 names ``mean_lift_mg``, ``specific_lift``, ...).
    """
    q = np.asarray(q, float)
    out: dict[str, float] = {"frequency_hz": 1000.0 / period}
    power = np.zeros(q.shape[0])
    peak_x = peak_xs = 0.0
    for j, i in enumerate(model.actuated_indices):
        t1, t2 = transmission_values(model, params, i)
        power += u[:, j] * actuator_velocity(q[:, i], dq[:, i], t1, t2)
        peak_x = max(peak_x, float(np.abs(actuator_displacement(q[:, i], t1, t2)).max()))
        peak_xs = max(peak_xs, float(np.abs(actuator_displacement_series(q[:, i], t1, t2)).max()))
    out["peak_actuator_force_mN"] = float(np.abs(u).max())
    out["peak_actuator_displacement_mm"] = peak_x
    out["peak_actuator_displacement_series_mm"] = peak_xs
    out["mean_mech_power_mW"] = float(np.mean(np.maximum(power, 0.0)))
    out["net_mech_power_mW"] = float(np.mean(power))
    for j, name in enumerate(model.coordinate_names):
        out[f"amplitude_{name}"] = float((q[:, j].max() - q[:, j].min()) / 2)
        out[f"phase_{name}_deg"] = FourierSeries.from_samples(q[:, j], harmonics=1).phase_deg(1)
    for name, v in outputs.items():
        out[f"mean_{name}"] = float(np.mean(v))
        out[f"peak_{name}"] = float(np.max(np.abs(v)))
    out.update(model.family.metrics(model, params, out))
    return out


def verification_keys(model: Model) -> tuple[str, ...]:
    """Metrics compared between prediction and simulation (the family's choice)."""
    return model.family.verification_keys(model)


def metric_rows(model: Model) -> list[tuple[str, str]]:
    """(metric key, label [unit]) rows for tables: the family's, then each output's mean and peak.

    Parameters
    ----------
    model : Model
    """
    rows = list(model.family.metric_rows(model))
    have = {k for k, _ in rows}
    for name, out in model.outputs.items():
        unit = f" [{out.unit}]" if out.unit else ""
        for key, label in ((f"mean_{name}", f"mean {name}"), (f"peak_{name}", f"peak |{name}|")):
            if key not in have:
                rows.append((key, label + unit))
    return rows
