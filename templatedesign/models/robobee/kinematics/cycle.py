"""One smoothed flapping cycle: a truncated Fourier series of the stroke and hinge angles."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ....cycle.fourier import FourierSeries

__all__ = ["PeriodicKnots", "WingKinematics"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PeriodicKnots:
    """Kinematics at N evenly spaced knots over one period (k = 0..N-1; knot N is knot 0).

    Attributes
    ----------
    t_ms : ndarray, shape (N,)
        Knot times ``k T / N`` [ms].
    q : ndarray, shape (N, 2)
        ``(phi, psi)`` [rad].
    dq_dt : ndarray, shape (N, 2)
        ``(dphi/dt, dpsi/dt)`` [rad/ms].
    period_ms : float
        Period T [ms].
    """

    t_ms: FloatArray
    q: FloatArray
    dq_dt: FloatArray
    period_ms: float


@dataclass(frozen=True)
class WingKinematics:
    """Stroke and hinge angle over one measured cycle, smoothed by a Fourier series.

    Attributes
    ----------
    t_ms : ndarray, shape (n_frames,)
        Real time of the frames [ms], from 0 to one period.
    phi_measured, psi_measured : ndarray
        Per-frame stroke and hinge angles [rad] (NaN where a frame lacked the points).
    phi, psi, dphi_dt, dpsi_dt : ndarray
        Fourier series and its time derivatives at ``t_ms`` [rad], [rad/ms].
    phi_fourier, psi_fourier : ndarray, shape (2 H + 1,)
        Coefficients ``[a0, a1, b1, ..., aH, bH]`` of ``a0 + sum(a_h cos h w t + b_h sin h w t)``
        [rad] (``phi``'s ``a0`` is zero: the stroke is centred on its mean).
    frequency_hz, n_harmonics : float, int
        Drive frequency [Hz]; number of harmonics H.
    stroke_pp_deg, hinge_pp_deg : float
        Peak-to-peak stroke and hinge of the series [deg].
    centre_mm, centre_rms_mm : ndarray, float
        Centre of rotation in image coordinates [mm]; RMS distance of the spar lines from it [mm].
    point_names, spar_points, membrane_points : tuple
        Names of the tracked points; indices of those used as spar and membrane points.
    spar_distances_mm : tuple of float
        Distance from the spar of each membrane point used [mm].
    fit_rms_deg, n_clipped : tuple of float, int
        RMS residual of the Fourier fits of phi and psi [deg]; frames where the least-squares
        ``sin(psi)`` fell outside [-1, 1] and was clipped.
    report : tuple of str
        What was assumed, skipped, clipped or chosen.
    """

    t_ms: FloatArray
    phi_measured: FloatArray
    psi_measured: FloatArray
    phi: FloatArray
    psi: FloatArray
    dphi_dt: FloatArray
    dpsi_dt: FloatArray
    phi_fourier: FloatArray
    psi_fourier: FloatArray
    frequency_hz: float
    n_harmonics: int
    stroke_pp_deg: float
    hinge_pp_deg: float
    centre_mm: FloatArray
    centre_rms_mm: float
    point_names: tuple[str, ...]
    spar_points: tuple[int, int]
    membrane_points: tuple[int, ...]
    spar_distances_mm: tuple[float, ...]
    fit_rms_deg: tuple[float, float]
    n_clipped: int
    report: tuple[str, ...] = ()

    @property
    def period_ms(self) -> float:
        """Flapping period 1/f [ms]."""
        return 1000.0 / self.frequency_hz

    def evaluate(self, t_ms: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The smoothed kinematics at arbitrary times (periodic).

        Parameters
        ----------
        t_ms : array_like
            Times [ms].

        Returns
        -------
        phi, psi, dphi_dt, dpsi_dt : ndarray
            Angles [rad] and rates [rad/ms].
        """
        theta = 2 * np.pi * np.asarray(t_ms, dtype=float) / self.period_ms
        w = 2 * np.pi / self.period_ms
        return (
            fourier_eval(self.phi_fourier, theta),
            fourier_eval(self.psi_fourier, theta),
            w * fourier_eval(self.phi_fourier, theta, derivative=True),
            w * fourier_eval(self.psi_fourier, theta, derivative=True),
        )

    def resample(self, n_knots: int) -> PeriodicKnots:
        """The smoothed kinematics at ``n_knots`` periodic knots (e.g. a template, N = 80).

        Parameters
        ----------
        n_knots : int
            Number of knots N over one period.

        Returns
        -------
        PeriodicKnots
            Knots at ``t_k = k T / N``, k = 0..N-1.
        """
        if n_knots < 3:
            raise ValueError(f"n_knots must be at least 3, got {n_knots!r}")
        t = np.arange(n_knots) * self.period_ms / n_knots
        phi, psi, dphi, dpsi = self.evaluate(t)
        return PeriodicKnots(
            t_ms=t,
            q=np.stack([phi, psi], axis=1),
            dq_dt=np.stack([dphi, dpsi], axis=1),
            period_ms=self.period_ms,
        )


def fourier_fit(theta: FloatArray, y: FloatArray, n_harmonics: int) -> tuple[FloatArray, float]:
    """Least-squares series through samples at phases ``theta`` [rad] (NaN samples skipped).

    Parameters
    ----------
    theta : ndarray
        Phases [rad].
    y : ndarray
        Samples.
    n_harmonics : int
        Highest harmonic H.

    Returns
    -------
    (ndarray, float)
        Coefficients ``[c0, c1, s1, ..., cH, sH]`` and the RMS residual.
    """
    fs, rms = FourierSeries.fit(theta, y, n_harmonics)
    coef = np.empty(2 * n_harmonics + 1)
    coef[0] = fs.cos[0, 0]
    coef[1::2], coef[2::2] = fs.cos[1:, 0], fs.sin[1:, 0]
    return coef, rms


def fourier_eval(coef: FloatArray, theta: FloatArray, derivative: bool = False) -> FloatArray:
    """Series ``[c0, c1, s1, ...]`` at phases theta [rad]; with ``derivative`` its derivative.

    Parameters
    ----------
    coef : ndarray
        Coefficients as :func:`fourier_fit` returns them.
    theta : ndarray
        Phases [rad].
    derivative : bool
        The derivative in theta instead of the value.
    """
    coef = np.asarray(coef, float)
    c = np.concatenate([[coef[0]], coef[1::2]])[:, None]
    sn = np.concatenate([[0.0], coef[2::2]])[:, None]
    theta = np.asarray(theta, float)
    return FourierSeries(c, sn, 2 * np.pi)(theta, derivative=int(derivative))[:, 0].reshape(
        theta.shape
    )
