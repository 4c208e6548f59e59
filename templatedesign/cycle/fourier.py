"""Truncated Fourier series of periodic signals: one value object for every use.

y(theta) = c_0 + sum_h (c_h cos(h theta) + s_h sin(h theta)), theta = 2 pi t / T. Built from N
uniform samples of one period (trigonometric interpolation, exact at the samples) or by least
squares from samples at arbitrary phases; evaluated with its time derivatives; the amplitude and
phase of a harmonic follow the convention of the templates, y_h = A_h sin(h theta + phase_h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FourierSeries", "phase_difference_deg"]


@dataclass(frozen=True)
class FourierSeries:
    """Coefficients of a truncated Fourier series, one column per signal.

    Attributes
    ----------
    cos, sin : ndarray, shape (H + 1, m)
        c_h and s_h for h = 0..H (``sin[0]`` is zero).
    period : float
        Period T [ms] (1 for a series in phase only).
    """

    cos: np.ndarray
    sin: np.ndarray
    period: float = 1.0

    @classmethod
    def from_samples(
        cls, y: np.ndarray, period: float = 1.0, *, harmonics: int | None = None
    ) -> FourierSeries:
        """Trigonometric interpolation of N uniform samples y_k = y(k T / N).

        Parameters
        ----------
        y : ndarray, shape (N,) or (N, m)
            Samples of one period (the end point excluded).
        period : float
            Period T [ms].
        harmonics : int, optional
            Keep harmonics up to this one (default: all, N // 2).
        """
        y = np.asarray(y, dtype=float)
        y = y[:, None] if y.ndim == 1 else y
        n = y.shape[0]
        spec = np.fft.rfft(y, axis=0) / n
        c = 2 * spec.real
        s = -2 * spec.imag
        c[0] /= 2
        s[0] = 0.0
        if n % 2 == 0:
            c[-1] /= 2
            s[-1] = 0.0
        if harmonics is not None:
            c, s = c[: harmonics + 1], s[: harmonics + 1]
        return cls(c, s, float(period))

    @classmethod
    def fit(cls, theta: np.ndarray, y: np.ndarray, harmonics: int) -> tuple[FourierSeries, float]:
        """Least-squares series through samples at phases ``theta`` [rad] (NaN samples skipped).

        Returns
        -------
        (FourierSeries, float)
            The series (period 2 pi, in phase) and the RMS residual of the fit.
        """
        theta = np.asarray(theta, float)
        y = np.asarray(y, float)
        ok = np.isfinite(y)
        cols = [np.ones_like(theta[ok])]
        for h in range(1, harmonics + 1):
            cols += [np.cos(h * theta[ok]), np.sin(h * theta[ok])]
        A = np.stack(cols, axis=1)
        coef, *_ = np.linalg.lstsq(A, y[ok], rcond=None)
        rms = float(np.sqrt(np.mean((A @ coef - y[ok]) ** 2)))
        c = np.concatenate([[coef[0]], coef[1::2]])[:, None]
        s = np.concatenate([[0.0], coef[2::2]])[:, None]
        return cls(c, s, 2 * math.pi), rms

    @property
    def harmonics(self) -> int:
        """Highest harmonic H."""
        return self.cos.shape[0] - 1

    def __call__(self, t: np.ndarray, *, derivative: int = 0) -> np.ndarray:
        """Values (or the ``derivative``-th time derivative) at times ``t``, shape (len(t), m)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2 * np.pi / self.period
        k = np.arange(self.cos.shape[0])
        arg = w * np.outer(t, k)
        c, s = self.cos, self.sin
        for _ in range(derivative):  # d/dt (c cos + s sin) = k w (s cos - c sin)
            c, s = (k * w)[:, None] * s, -(k * w)[:, None] * c
        return np.cos(arg) @ c + np.sin(arg) @ s

    def amplitude(self, h: int = 1) -> np.ndarray:
        """Amplitude A_h of harmonic ``h`` per signal."""
        return np.hypot(self.cos[h], self.sin[h])

    def phase_deg(self, h: int = 1) -> float | np.ndarray:
        """Phase of harmonic ``h`` in the sine convention A sin(h theta + phase) [deg].

        A scalar for a single signal.
        """
        ph = np.degrees(np.arctan2(self.cos[h], self.sin[h]))
        return float(ph[0]) if ph.size == 1 else ph


def phase_difference_deg(a: float, b: float) -> float:
    """a - b wrapped into (-180, 180] [deg]."""
    d = (float(a) - float(b) + 180.0) % 360.0 - 180.0
    return 180.0 if d == -180.0 else d
