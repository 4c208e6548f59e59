"""Cycle metrics of many simulated steady states at once (the verification of a batch).

:func:`cycle_metrics_batch` gives, per steady state, the dictionary
:func:`~templatedesign.cycle.metrics.cycle_metrics` gives (same keys, same order, same
definitions), with the array work of the designs of one step count done together: actuator
power, strokes, amplitudes, phases of the fundamentals, means and peaks of the outputs. What
the model's family derives is asked of it design by design, as there.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..cycle.metrics import transmission_values
from ..model.model import Model
from ..model.transmission import (
    actuator_displacement,
    actuator_displacement_series,
    actuator_velocity,
)
from .simulate import SteadyState

__all__ = ["cycle_metrics_batch"]


def cycle_metrics_batch(
    model: Model, params: Sequence[Mapping[str, float]], states: Sequence[SteadyState]
) -> list[dict[str, float]]:
    """:func:`~templatedesign.cycle.metrics.cycle_metrics` of each steady state.

    Parameters
    ----------
    model : Model
    params : sequence of mapping
        Per steady state, the design values by name.
    states : sequence of SteadyState
        The simulated cycles.

    Returns
    -------
    list of dict
        In the order of ``states``.
    """
    out: list[dict[str, float] | None] = [None] * len(states)
    steps = np.array([s.q.shape[0] for s in states])
    for m in np.unique(steps):
        idx = np.flatnonzero(steps == m)
        for i, d in zip(idx, _group(model, [params[i] for i in idx], [states[i] for i in idx])):
            out[i] = d
    return out  # type: ignore[return-value]


def _group(model: Model, params, states) -> list[dict[str, float]]:
    B = len(states)
    q = np.stack([np.asarray(s.q, float) for s in states])
    dq = np.stack([np.asarray(s.dq, float) for s in states])
    u = np.stack([np.asarray(s.u, float).reshape(s.q.shape[0], -1) for s in states])
    M = q.shape[1]
    names = list(states[0].outputs)
    power = np.zeros((B, M))
    peak_x = np.zeros(B)
    peak_xs = np.zeros(B)
    actuators: list[dict[str, dict[str, float]]] = [{} for _ in range(B)]
    for j, i in enumerate(model.actuated_indices):
        tv = np.array([transmission_values(model, p, i) for p in params], float)
        t1, t2 = tv[:, :1], tv[:, 1:]
        p_j = u[:, :, j] * actuator_velocity(q[:, :, i], dq[:, :, i], t1, t2)
        power += p_j
        x_j = np.array(
            [np.abs(actuator_displacement(q[b, :, i], tv[b, 0], tv[b, 1])).max() for b in range(B)]
        )
        xs_j = np.abs(actuator_displacement_series(q[:, :, i], t1, t2)).max(axis=1)
        peak_x, peak_xs = np.maximum(peak_x, x_j), np.maximum(peak_xs, xs_j)
        force = np.abs(u[:, :, j]).max(axis=1)
        mean_pos = np.mean(np.maximum(p_j, 0.0), axis=1)
        net = np.mean(p_j, axis=1)
        limit = float(model.actuator_of(i).max_displacement)
        name = model.coordinate_names[i]
        for b in range(B):
            actuators[b][name] = {
                "peak_force_mN": float(force[b]),
                "peak_displacement_mm": float(x_j[b]),
                "peak_displacement_series_mm": float(xs_j[b]),
                "displacement_limit_mm": limit,
                "mean_power_mW": float(mean_pos[b]),
                "net_power_mW": float(net[b]),
            }
    peak_u = np.abs(u).max(axis=(1, 2))
    mean_power = np.mean(np.maximum(power, 0.0), axis=1)
    net_power = np.mean(power, axis=1)
    amplitude = (q.max(axis=1) - q.min(axis=1)) / 2  # (B, n)
    # phase of each coordinate's fundamental, as FourierSeries.from_samples(..., harmonics=1)
    first = np.fft.rfft(q, axis=1)[:, 1, :] / M
    phase = np.degrees(np.arctan2(2 * first.real, -2 * first.imag))
    means = {nm: np.array([np.mean(s.outputs[nm]) for s in states]) for nm in names}
    peaks = {nm: np.array([np.max(np.abs(s.outputs[nm])) for s in states]) for nm in names}
    result = []
    for b, s in enumerate(states):
        d: dict[str, float] = {"frequency_hz": 1000.0 / s.period}
        d["peak_actuator_force_mN"] = float(peak_u[b])
        d["peak_actuator_displacement_mm"] = float(peak_x[b])
        d["peak_actuator_displacement_series_mm"] = float(peak_xs[b])
        d["mean_mech_power_mW"] = float(mean_power[b])
        d["net_mech_power_mW"] = float(net_power[b])
        for name, fields in actuators[b].items():
            d.update({f"actuators.{name}.{k}": v for k, v in fields.items()})
        for j, name in enumerate(model.coordinate_names):
            d[f"amplitude_{name}"] = float(amplitude[b, j])
            d[f"phase_{name}_deg"] = float(phase[b, j])
        for nm in names:
            d[f"mean_{nm}"] = float(means[nm][b])
            d[f"peak_{nm}"] = float(peaks[nm][b])
        d.update(model.family.metrics(model, params[b], d))
        d.update(
            model.family.trajectory_metrics(
                model, params[b], q=s.q, dq=s.dq, u=u[b], outputs=s.outputs
            )
        )
        result.append(d)
    return result
