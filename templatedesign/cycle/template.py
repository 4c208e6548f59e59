"""Template trajectories: one periodic cycle of the coordinates at N knots.

Time is non-dimensional, one unit per knot (paper Sec. II-C.1); the design's time scale delta
[ms] turns it into physical time, so the cycle frequency is 1 / (N delta). Derivatives are periodic
finite differences (the template wraps around the cycle)::

    q'_k  = (q_{k+1} - q_{k-1}) / 2          (central; a one-sided difference shifts the phase)
    q''_k = q_{k+1} - 2 q_k + q_{k-1}        (compact central second difference)

The compact form couples neighbouring knots, so it has no odd/even (checkerboard) null mode;
the design problem applies the same operators to perturbed positions, which keeps perturbed
velocities and accelerations consistent with the perturbed positions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConfigError

__all__ = [
    "Template",
    "central_difference",
    "second_difference",
    "sinusoid_template",
    "measured_template",
    "periodic_resample",
]


def central_difference(q: np.ndarray) -> np.ndarray:
    """Periodic central difference along axis 0, per knot."""
    return (np.roll(q, -1, axis=0) - np.roll(q, 1, axis=0)) / 2


def second_difference(q: np.ndarray) -> np.ndarray:
    """Periodic compact second difference along axis 0, per knot squared."""
    return np.roll(q, -1, axis=0) - 2 * q + np.roll(q, 1, axis=0)


def periodic_resample(values: np.ndarray, knots: int) -> np.ndarray:
    """Resample one period of uniformly spaced samples to ``knots`` samples (Fourier).

    Parameters
    ----------
    values : ndarray, shape (M, ...)
        One period, sample M not repeating sample 0.
    knots : int
        Number of output samples.

    Returns
    -------
    ndarray, shape (knots, ...)
    """
    values = np.asarray(values, dtype=float)
    m = values.shape[0]
    spec = np.fft.rfft(values, axis=0)
    keep = min(spec.shape[0], knots // 2 + 1)
    out_spec = np.zeros((knots // 2 + 1,) + values.shape[1:], dtype=complex)
    out_spec[:keep] = spec[:keep]
    if knots % 2 == 0 and keep == knots // 2 + 1 and m > knots:
        out_spec[-1] = out_spec[-1].real  # Nyquist bin of the output must be real
    return np.fft.irfft(out_spec, n=knots, axis=0) * (knots / m)


@dataclass(frozen=True)
class Template:
    """One periodic cycle of positions at N knots.

    Parameters
    ----------
    q : ndarray, shape (N, n)
        Positions at the knots [unit of each coordinate]; knot N would repeat knot 0.
    coordinate_names : tuple of str
        Name of each column.
    source : str
        How the template was made (for reports).
    delta : float or None
        Physical time per knot of the source motion [ms], when it has one.
    info : mapping
        Free-form numbers about the source (for reports).
    velocities : ndarray, shape (N + 1, n), optional
        Velocities at N + 1 knots [unit per knot], for the whole-state perturbation (its
        positions and velocities are independent); a template fitted to a design under it
        carries them. Default: the positions' periodic central differences. Dropped by
        :meth:`scaled` and :meth:`resampled`.
    """

    q: np.ndarray
    coordinate_names: tuple[str, ...]
    source: str = "user"
    delta: float | None = None
    info: Mapping[str, float] = field(default_factory=dict)
    velocities: np.ndarray | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2 or q.shape[1] != len(self.coordinate_names):
            raise ConfigError(
                f"template positions have shape {q.shape}, expected (knots, "
                f"{len(self.coordinate_names)})"
            )
        if q.shape[0] < 8:
            raise ConfigError(f"a template needs at least 8 knots, got {q.shape[0]}")
        if not np.all(np.isfinite(q)):
            raise ConfigError("template positions contain NaN or infinite values")
        object.__setattr__(self, "q", q)
        if self.velocities is not None:
            v = np.asarray(self.velocities, dtype=float)
            if v.shape != (q.shape[0] + 1, q.shape[1]) or not np.all(np.isfinite(v)):
                raise ConfigError(
                    f"template velocities have shape {v.shape}, expected finite values of shape "
                    f"({q.shape[0] + 1}, {q.shape[1]}) (knots + 1, coordinates)"
                )
            object.__setattr__(self, "velocities", v)

    @property
    def knots(self) -> int:
        """Number of knots N."""
        return self.q.shape[0]

    @property
    def qp(self) -> np.ndarray:
        """Non-dimensional velocities q' (per knot), central differences."""
        return central_difference(self.q)

    @property
    def qpp(self) -> np.ndarray:
        """Non-dimensional accelerations q'' (per knot squared), compact differences."""
        return second_difference(self.q)

    def peak_to_peak(self) -> np.ndarray:
        """Peak-to-peak amplitude of each coordinate [unit]."""
        return self.q.max(axis=0) - self.q.min(axis=0)

    def scaled(self, peak_to_peak: Mapping[str, float]) -> Template:
        """Scale named coordinates about their cycle mean to the given peak-to-peak values.

        Parameters
        ----------
        peak_to_peak : mapping
            Coordinate name -> peak-to-peak value [unit].

        Returns
        -------
        Template
        """
        q = self.q.copy()
        for name, pp in peak_to_peak.items():
            if name not in self.coordinate_names:
                raise ConfigError(f"template has no coordinate {name!r}")
            j = self.coordinate_names.index(name)
            cur = q[:, j].max() - q[:, j].min()
            if cur <= 0:
                raise ConfigError(f"cannot scale coordinate {name!r}: it does not move")
            mean = q[:, j].mean()
            q[:, j] = mean + (q[:, j] - mean) * (pp / cur)
        return replace(self, q=q, source=f"{self.source}, scaled", velocities=None)

    def resampled(self, knots: int) -> Template:
        """The same cycle at a different number of knots (Fourier resampling).

        Parameters
        ----------
        knots : int
            Number of knots of the new template.

        Returns
        -------
        Template
        """
        d = None if self.delta is None else self.delta * self.knots / knots
        return replace(self, q=periodic_resample(self.q, knots), delta=d, velocities=None)


def sinusoid_template(
    coordinate_names: Sequence[str],
    amplitudes: Sequence[float],
    phases: Sequence[float] | None = None,
    *,
    knots: int = 80,
) -> Template:
    """Analytic template q_i(k) = A_i sin(2 pi k / N + phase_i).

    Parameters
    ----------
    coordinate_names : sequence of str
        Coordinate names, in model order.
    amplitudes : sequence of float
        Amplitude of each coordinate [unit] (half the peak-to-peak value).
    phases : sequence of float, optional
        Phase of each coordinate [rad] (default 0).
    knots : int
        Number of knots N.

    Returns
    -------
    Template
    """
    from ..errors import ConfigError

    names = tuple(coordinate_names)
    amplitudes = np.atleast_1d(np.asarray(amplitudes, dtype=float))
    phases = (
        np.zeros_like(amplitudes) if phases is None else np.atleast_1d(np.asarray(phases, float))
    )
    for what, vals in (("amplitudes", amplitudes), ("phases", phases)):
        if vals.ndim != 1 or len(vals) != len(names):
            raise ConfigError(
                f"{len(vals)} {what} for {len(names)} coordinates {list(names)}",
                where=f"template.{what}",
                fix="give one value per coordinate, in the model's order",
            )
        if not np.all(np.isfinite(vals)):
            raise ConfigError(
                f"{what} {vals.tolist()} are not all finite", where=f"template.{what}"
            )
    if int(knots) != knots or knots < 3:
        raise ConfigError(f"knots = {knots}: need an integer >= 3", where="template.knots")
    theta = 2 * np.pi * np.arange(knots) / knots
    q = amplitudes[None, :] * np.sin(theta[:, None] + phases[None, :])
    return Template(q, tuple(coordinate_names), source="sinusoid")


def measured_template(
    t: np.ndarray,
    q: np.ndarray,
    coordinate_names: Sequence[str],
    *,
    knots: int = 80,
    period: float | None = None,
) -> Template:
    """Template from measured samples (t, q) of one cycle, resampled periodically.

    Parameters
    ----------
    t : ndarray, shape (M,)
        Sample times [ms], increasing.
    q : ndarray, shape (M, n)
        Measured positions.
    coordinate_names : sequence of str
        Names of the columns of ``q``.
    knots : int
        Number of knots N of the template.
    period : float, optional
        Cycle period [ms]; default: the span of ``t`` plus one sample interval.

    Returns
    -------
    Template
        With ``delta`` = period / N [ms].
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float).reshape(len(t), -1)
    if np.any(np.diff(t) <= 0):
        raise ConfigError("measured template: sample times must be strictly increasing")
    T = float(period) if period is not None else float(t[-1] - t[0] + np.mean(np.diff(t)))
    # uniform resampling over one period by periodic linear interpolation, then Fourier
    m = max(4 * knots, len(t))
    tu = t[0] + T * np.arange(m) / m
    tt = np.concatenate([t, [t[0] + T]])
    cols = []
    for j in range(q.shape[1]):
        qq = np.concatenate([q[:, j], [q[0, j]]])
        cols.append(np.interp(tu, tt, qq))
    qu = np.stack(cols, axis=1)
    return Template(
        periodic_resample(qu, knots), tuple(coordinate_names), source="measured", delta=T / knots
    )
