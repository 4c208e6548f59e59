"""Model-predicted lift and power from measured kinematics (paper Fig. 6 method)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ....model.transmission import actuator_displacement, tau
from ..aero import DEFAULT_AERO, AeroModel, SinusoidalCoefficients
from ..family import MG_PER_MN
from ..wing import WING_CONSTANTS

__all__ = ["LiftPowerEstimate", "predict_lift_power"]


@dataclass(frozen=True)
class LiftPowerEstimate:
    """Model-predicted lift and power from measured kinematics (paper Fig. 6).

    Attributes
    ----------
    predicted_lift_mN, predicted_lift_mg : float
        Cycle-mean quasi-steady lift [mN] and the same in mg
        (x :data:`~templatedesign.models.robobee.family.MG_PER_MN`).
    stroke_amplitude_rad : float
        Half the peak-to-peak stroke [rad].
    actuator_amplitude_mm : float
        Actuator amplitude ``tau^-1(stroke amplitude)`` [mm].
    predicted_power_mW : float or None
        Eq. (28): ``u_act q_act f`` [mW]; None without an actuator force amplitude.
    peak_power_sinusoid_mW : float or None
        Peak force times the peak velocity ``2 pi f q_act`` of a sinusoidal actuator motion [mW].
    assumptions : tuple of str
        What the estimates assume.
    """

    predicted_lift_mN: float
    predicted_lift_mg: float
    stroke_amplitude_rad: float
    actuator_amplitude_mm: float
    predicted_power_mW: float | None
    peak_power_sinusoid_mW: float | None
    assumptions: tuple[str, ...]


def _inverse_cubic(q: float, tau1: float, tau2: float) -> float:
    """The smallest x >= 0 with tau1 x + tau2 x^3 / 3 = q >= 0 (the transmission's exact inverse).

    Newton from the linear guess (:func:`templatedesign.model.transmission.actuator_displacement`)
    rises monotonically to the smallest root; with tau2 < 0 the stroke has a largest value
    ``tau(sqrt(-tau1/tau2))``, beyond which no displacement realises it.
    """
    x = float(actuator_displacement(q, tau1, tau2))
    if tau2 < 0:
        x_top = float(np.sqrt(-tau1 / tau2))
        if q > float(tau(x_top, tau1, tau2)) or not 0 <= x <= x_top:
            raise ValueError(f"no actuator displacement realises {q:g} rad with tau2 = {tau2:g}")
    if not (x >= 0 and abs(float(tau(x, tau1, tau2)) - q) <= 1e-12 * max(1.0, abs(q))):
        raise ValueError(f"no actuator displacement realises {q:g} rad with tau2 = {tau2:g}")
    return x


def _spectral_derivative(x: np.ndarray, period: float) -> np.ndarray:
    """d/dt of evenly sampled periodic samples (one period [ms], endpoint excluded) by FFT."""
    n = x.size
    k = np.fft.rfftfreq(n, d=period / n) * 2 * np.pi
    X = np.fft.rfft(x) * 1j * k
    if n % 2 == 0:
        X[-1] = 0.0  # the Nyquist term has no derivative of a real signal
    return np.fft.irfft(X, n)


def predict_lift_power(
    phi: ArrayLike,
    dphi_dt: ArrayLike,
    psi: ArrayLike,
    *,
    frequency_hz: float,
    wing_area_mm2: float,
    wing_length_mm: float,
    tau1: float,
    tau2: float = 0.0,
    actuator_force_amplitude_mN: float | None = None,
    air_density_mg_mm3: float | None = None,
    r2: float | None = None,
    cl_max: float | None = None,
    aero: AeroModel | None = None,
    dpsi_dt: ArrayLike | None = None,
    r1: float | None = None,
) -> LiftPowerEstimate:
    """Quasi-steady lift and resonance power from one cycle of kinematics.

    Lift (DESIGN.md 3, blade element, quasi-steady, no wind), averaged over the samples: the wing
    model's own lift, :func:`~templatedesign.models.robobee.aero.quasi_steady_forces`,
    ``F_z = (1/2) rho dphi^2 A_w L_w^2 r2^2 C_L(alpha) sign(-dphi)`` with ``alpha = pi/2 - psi``
    and ``C_L`` of the model's aerodynamic model (the paper's ``1.8 sin(2 alpha)`` by default).
    The ``sign(-dphi)`` makes the lift positive when the membrane trails the spar. With another
    aerodynamic model, its own lift (:meth:`~templatedesign.models.robobee.aero.AeroModel.cycle_lift`,
    the expressions of the model's ``lift`` output): the blade-element model's strip sum, whose
    rotational lift needs the hinge rate (``dpsi_dt``, else the spectral derivative of the
    periodic ``psi``) and whose added mass has no mean lift (no accelerations needed).

    Power, eq. (28), at resonance: ``P = u_act q_act f``, with ``u_act`` the actuator force
    amplitude and ``q_act = tau^-1(phi_amp)`` the actuator amplitude that produces the measured
    stroke amplitude ``phi_amp`` through the transmission (exact inverse of the cubic). As in
    the paper, ``q_act f`` stands for the peak actuator velocity. The factor ``2 pi`` of a
    sinusoidal motion is dropped, which does not change comparisons between designs; it is kept
    in ``peak_power_sinusoid_mW``. The estimate assumes resonance (force in phase with velocity)
    and that the force amplitude is the one given.

    Parameters
    ----------
    phi, dphi_dt, psi : array_like
        Stroke [rad], stroke rate [rad/ms] and hinge [rad], evenly sampled over one period.
    frequency_hz : float
        Flapping frequency [Hz].
    wing_area_mm2, wing_length_mm : float
        Wing area A_w [mm^2] and length L_w [mm].
    tau1, tau2 : float
        Transmission coefficients [rad/mm], [rad/mm^3].
    actuator_force_amplitude_mN : float, optional
        Actuator force amplitude [mN]; without it no power is estimated.
    air_density_mg_mm3 : float, optional
        Air density [mg/mm^3] (default: the wing model's ``rho_air``).
    r2 : float, optional
        Dimensionless second moment of wing area (default: the wing model's ``r2``).
    cl_max : float, optional
        Shorthand for ``aero=SinusoidalCoefficients(CLmax=cl_max)`` (not with ``aero``).
    aero : AeroModel, optional
        Aerodynamic model (default :data:`~templatedesign.models.robobee.aero.DEFAULT_AERO`, the
        wing model's; a model's own is ``model.family.aero``).
    dpsi_dt : array_like, optional
        Hinge rate [rad/ms] at the samples (default: the spectral derivative of ``psi`` over the
        period ``1000 / frequency_hz`` ms); only models with rotational terms use it.
    r1 : float, optional
        Dimensionless first moment of wing area (default: the wing model's ``r1``); only a strip
        model's chord distribution uses it.

    Returns
    -------
    LiftPowerEstimate
        Lift [mN, mg], amplitudes, power [mW] and the assumptions.
    """
    phi, dphi, psi = (np.asarray(a, dtype=float) for a in (phi, dphi_dt, psi))
    if not (phi.shape == dphi.shape == psi.shape and phi.ndim == 1 and phi.size >= 3):
        raise ValueError("phi, dphi_dt and psi must be 1-D arrays of the same length >= 3")
    if not (frequency_hz > 0 and wing_area_mm2 > 0 and wing_length_mm > 0 and tau1 > 0):
        raise ValueError("frequency, wing area, wing length and tau1 must be positive")
    if cl_max is not None:
        if aero is not None:
            raise ValueError("give cl_max or aero, not both")
        aero = SinusoidalCoefficients(CLmax=cl_max)
    aero = aero or DEFAULT_AERO
    rho = WING_CONSTANTS["rho_air"] if air_density_mg_mm3 is None else air_density_mg_mm3
    r2 = WING_CONSTANTS["r2"] if r2 is None else r2
    if dpsi_dt is None:
        dpsi = _spectral_derivative(psi, 1000.0 / frequency_hz)
    else:
        dpsi = np.asarray(dpsi_dt, dtype=float)
        if dpsi.shape != psi.shape:
            raise ValueError("dpsi_dt must have the shape of psi")
    lift = aero.cycle_lift(
        dphi, psi, dpsi, wing_area=wing_area_mm2, wing_length=wing_length_mm, air_density=rho,
        r2=r2, r1=WING_CONSTANTS["r1"] if r1 is None else r1,
    )  # fmt: skip
    lift_mN = float(np.mean(lift))
    amp = 0.5 * float(np.ptp(phi))
    q_act = _inverse_cubic(amp, tau1, tau2)
    f_khz = frequency_hz / 1000.0
    power = (
        None if actuator_force_amplitude_mN is None else actuator_force_amplitude_mN * q_act * f_khz
    )
    assumptions = [
        f"quasi-steady blade element: rho = {rho:g} mg/mm^3, r2 = {r2:g}, "
        f"{aero.describe()}, A_w = {wing_area_mm2:g} mm^2, L_w = {wing_length_mm:g} mm",
        f"actuator amplitude tau^-1({amp:.4g} rad) = {q_act:.4g} mm with tau1 = {tau1:g}, "
        f"tau2 = {tau2:g}",
    ]
    if power is None:
        assumptions.append("no actuator force amplitude: no power estimate")
    else:
        assumptions.append(
            f"eq. (28) at resonance: P = u_act q_act f with u_act = "
            f"{actuator_force_amplitude_mN:g} mN, f = {frequency_hz:g} Hz"
        )
    return LiftPowerEstimate(
        predicted_lift_mN=lift_mN,
        predicted_lift_mg=lift_mN * MG_PER_MN,
        stroke_amplitude_rad=amp,
        actuator_amplitude_mm=q_act,
        predicted_power_mW=power,
        peak_power_sinusoid_mW=None if power is None else 2 * np.pi * power,
        assumptions=tuple(assumptions),
    )
