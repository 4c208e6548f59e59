r"""A 1-DOF mass-spring-damper driven through the cubic transmission (fully actuated).

The output coordinate x [mm] carries a mass m [mg], a spring k [mN/mm] (a design parameter) and a
damper b [mN ms/mm]; an actuator of mass m_act [mg] and stiffness k_act [mN/mm] drives it through
x = tau1 x_act + tau2 x_act^3 / 3. Design vector: ``tau1`` [-], ``tau2`` [1/mm^2], ``k`` [mN/mm],
``delta`` [ms].

Closed-form optimum (the tests compare the solver against it)
-------------------------------------------------------------
Take a sinusoidal template x(t) = X sin(w t) and a linear transmission (tau2 = 0). The output
force is F = m xdd + b xd + k x and, from the actuated row of the paper's eq. (7),

.. math::

    u_{act} = \tau_1 F + \frac{m_{act}}{\tau_1}\ddot x + \frac{k_{act}}{\tau_1} x
            = X\left[\left(\tau_1 K + \frac{K_a}{\tau_1}\right)\sin wt + \tau_1 b w \cos wt\right],

with K = k - m w^2 and K_a = k_act - m_act w^2. Its amplitude (peak force, and sqrt(2) times the
RMS force) is

.. math::

    \hat u(\tau_1)^2 = X^2\left[\tau_1^2 (K^2 + b^2 w^2) + 2 K K_a + K_a^2 / \tau_1^2\right],

a convex function of tau1^2 with its minimum where the derivative in tau1^2 vanishes:

.. math::

    \tau_1^{*4} = \frac{K_a^2}{K^2 + b^2 w^2}, \qquad
    \hat u^{*2} = 2 X^2 \left(|K_a| \sqrt{K^2 + b^2 w^2} + K K_a\right).

This is impedance matching: the transmission makes the reflected actuator impedance |K_a|/tau1^2
equal to the load's |K + i b w|. If instead the spring is free and tau1 fixed, the derivative in
K, 2 tau1^2 K + 2 K_a, vanishes at K = -K_a / tau1^2: the spring tunes the whole system (load plus
reflected actuator) to resonance, k* = m w^2 - K_a / tau1^2, and only damping is left to drive,
u* = X tau1 b w.

On the discrete template (N knots per cycle, h = 2 pi / N) the difference operators of
:mod:`templatedesign.cycle.template` see a slightly different frequency: the central first difference
gives velocity amplitude w sin(h)/h, and the compact second difference acceleration amplitude
w^2 (sin(h/2)/(h/2))^2. :func:`resonator_optimum` evaluates the closed form with either.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ..model.builder import ModelBuilder
from ..model.declarations import Actuator, CubicTransmission
from ..model.family import ModelFamily
from ..model.model import Model

__all__ = ["ResonatorFamily", "resonator", "resonator_optimum"]


class ResonatorFamily(ModelFamily):
    """The resonator's family: the core's defaults and one preset, ``resonator``."""

    name = "resonator"

    def presets(self) -> dict[str, Callable[..., Model]]:
        """``resonator`` (:func:`resonator`)."""
        return {"resonator": resonator}


def resonator(
    *,
    m: float = 10.0,
    b: float = 2.0,
    k: float = 100.0,
    m_act: float = 2.0,
    k_act: float = 50.0,
    qact_max: float = 100.0,
    frequency_hz: float = 500.0,
    knots: int = 80,
) -> Model:
    """Build the resonator model.

    Parameters
    ----------
    m : float
        Output mass [mg].
    b : float
        Output damping [mN ms/mm].
    k : float
        Initial output stiffness [mN/mm] (a design parameter).
    m_act : float
        Actuator effective mass [mg].
    k_act : float
        Actuator stiffness [mN/mm].
    qact_max : float
        Actuator displacement limit [mm] (large by default: inactive).
    frequency_hz : float
        Initial cycle frequency [Hz]; sets the initial delta for ``knots`` knots.
    knots : int
        Knots per cycle the initial delta refers to.

    Returns
    -------
    Model
    """
    bld = ModelBuilder("resonator")
    x = bld.coordinate("x", unit="mm", actuated=True)
    bld.parameter("tau1", initial=1.0, lower=0.02, upper=50.0, unit="-", scale=1.0)
    bld.parameter("tau2", initial=0.0, lower=0.0, upper=10.0, unit="1/mm^2", scale=1.0)
    ks = bld.parameter("k", initial=k, lower=1e-3, upper=1e5, unit="mN/mm", scale=k)
    d0 = 1000.0 / (frequency_hz * knots)
    # the task fixes the cycle frequency by default; widen with bounds.delta to let it vary
    bld.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    ms = bld.constant("m", m, unit="mg", positive=True, description="output mass")
    bs = bld.constant("b", b, unit="mN ms/mm", lower=0.0, description="output damping")
    bld.constant("m_act", m_act, unit="mg", lower=0.0, description="actuator mass")
    bld.constant("k_act", k_act, unit="mN/mm", lower=0.0, description="actuator stiffness")
    bld.kinetic_energy(ms * x.dq**2 / 2)
    bld.potential_energy(ks * x.q**2 / 2)
    bld.dissipation(bs * x.dq**2 / 2)
    bld.actuator(
        "x",
        Actuator(
            mass="m_act",
            stiffness="k_act",
            max_displacement=qact_max,
            force_scale=max(abs(k_act), 1.0),
            transmission=CubicTransmission("tau1", "tau2"),
        ),
    )
    bld.time_scale("delta")
    bld.template_defaults(amplitudes=[1.0], drive_frequency_hz=frequency_hz)
    bld.family(ResonatorFamily())
    return bld.build()


def resonator_optimum(
    *,
    m: float,
    b: float,
    k: float,
    m_act: float,
    k_act: float,
    amplitude: float,
    omega: float,
    knots: int | None = None,
    tau1_fixed: float | None = None,
) -> dict[str, float]:
    """Closed-form optimal linear transmission of the resonator (see the module docstring).

    Parameters
    ----------
    m, b, k, m_act, k_act : float
        Model values [mg, mN ms/mm, mN/mm, mg, mN/mm].
    amplitude : float
        Template amplitude X [mm].
    omega : float
        Template angular frequency [rad/ms].
    knots : int, optional
        If given, use the frequencies the discrete difference operators see on N knots.
    tau1_fixed : float, optional
        Transmission ratio for the free-spring optimum (default: the optimal tau1).

    Returns
    -------
    dict
        ``tau1`` (optimal), ``peak_force`` [mN] at the optimum, ``k_resonant`` [mN/mm] (optimal
        spring for ``tau1_fixed``) and ``peak_force_resonant`` [mN] (its force).
    """
    w1 = w2 = omega
    if knots:
        h = 2 * math.pi / knots
        w1 = omega * math.sin(h) / h
        w2 = omega * math.sin(h / 2) / (h / 2)
    K = k - m * w2**2
    Ka = k_act - m_act * w2**2
    Z = math.sqrt(K**2 + (b * w1) ** 2)
    tau1 = math.sqrt(abs(Ka) / Z)
    peak = amplitude * math.sqrt(max(2 * (abs(Ka) * Z + K * Ka), 0.0))
    t_fix = tau1 if tau1_fixed is None else float(tau1_fixed)
    return {
        "tau1": tau1,
        "peak_force": peak,
        "k_resonant": m * w2**2 - Ka / t_fix**2,
        "peak_force_resonant": amplitude * t_fix * b * w1,
    }
