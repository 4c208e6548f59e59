"""Frequency sweeps by continuation, up and down, so that jumps and their hysteresis show.

Each periodic steady state starts from the one at the neighbouring frequency of the sweep (the
state at t = 0; the drive's phase is zero there at every frequency), as a frequency sweep on the
bench does. A nonlinear resonance can have two stable orbits over a band of frequencies: the sweep
up stays on the lower branch until it ends and jumps, the sweep down on the upper one, so the two
branches differ over the band (hysteresis).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..model.model import Model
from .simulate import PeriodicDrive, SteadyState, periodic_steady_state

__all__ = ["FrequencySweep", "frequency_sweep"]


@dataclass(frozen=True)
class FrequencySweep:
    """Steady states over a frequency grid, swept up and down.

    Attributes
    ----------
    frequency_hz : ndarray, shape (F,)
        Frequencies [Hz], ascending.
    up, down : tuple of SteadyState or None
        Orbits of the sweep up and the sweep down, per frequency (None where the shooting failed).
    """

    frequency_hz: np.ndarray
    up: tuple[SteadyState | None, ...]
    down: tuple[SteadyState | None, ...]

    def peak_to_peak(self, j: int, branch: str = "up") -> np.ndarray:
        """Peak-to-peak excursion of coordinate ``j`` per frequency [unit] (NaN: not converged).

        Parameters
        ----------
        j : int
            Coordinate index.
        branch : {"up", "down"}
            Sweep direction.
        """
        states = self.up if branch == "up" else self.down
        return np.array([2 * s.amplitude(j) if s is not None else np.nan for s in states])

    def hysteresis(self, j: int = 0, rtol: float = 0.02) -> np.ndarray:
        """Frequencies [Hz] where the two branches differ by more than ``rtol`` of coordinate
        ``j``'s larger peak-to-peak excursion."""
        a, b = self.peak_to_peak(j, "up"), self.peak_to_peak(j, "down")
        scale = np.nanmax(np.abs(np.concatenate([a, b]))) if np.isfinite(a).any() else 1.0
        differ = np.abs(a - b) > rtol * scale
        return self.frequency_hz[differ & np.isfinite(a) & np.isfinite(b)]


def frequency_sweep(
    model: Model,
    params: Mapping[str, float],
    frequencies_hz: Sequence[float],
    drive: Callable[[float], PeriodicDrive],
    *,
    directions: Sequence[str] = ("up", "down"),
) -> FrequencySweep:
    """Periodic steady states over a frequency grid, by continuation up and down.

    Parameters
    ----------
    model : Model
        The model.
    params : mapping
        Design values (and runtime constants) by name.
    frequencies_hz : sequence of float
        The grid [Hz] (sorted here).
    drive : callable
        Frequency [Hz] -> :class:`PeriodicDrive` (e.g. ``lambda f: PeriodicDrive.sinusoid(A, f)``).
    directions : sequence of {"up", "down"}
        Which sweeps to run (a missing one is left all None).

    Returns
    -------
    FrequencySweep
    """
    f = np.sort(np.asarray(frequencies_hz, float))
    out: dict[str, list[SteadyState | None]] = {"up": [None] * len(f), "down": [None] * len(f)}
    for direction in directions:
        order = range(len(f)) if direction == "up" else range(len(f) - 1, -1, -1)
        x0 = None
        for i in order:
            ss = periodic_steady_state(model, params, drive(float(f[i])), x0=x0)
            ok = bool(ss.converged and np.all(np.isfinite(ss.q)))
            out[direction][i] = ss if ok else None
            x0 = np.concatenate([ss.q[0], ss.dq[0]]) if ok else None
    return FrequencySweep(f, tuple(out["up"]), tuple(out["down"]))
