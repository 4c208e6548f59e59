"""Planar model of the RoboBee-style transmission and synthesis of its link lengths.

The RoboBee transmission turns the nearly straight motion of the piezoelectric actuator's tip
into rotation of the wing through a slider-crank-like linkage (paper Sec. IV-B.1). We model it as
an **offset slider-crank** seen from above (lengths [mm], angles [rad])::

        y
        ^        C (crank tip)              P (actuator tip)
        |        o--------------------------o------>  x      line of motion y = l1
        |       /          coupler l2
        |      / crank l3
        |     /  (rigid with the wing)
        +----o-------------------------------------->
             O (wing axis)

- the wing axis O is the origin; the crank of length ``l3`` is rigid with the wing and its tip is
  ``C = l3 (sin phi, cos phi)``: the stroke angle ``phi`` is measured clockwise from +y;
- the actuator tip ``P = (s0 + x, l1)`` moves on the straight line ``y = l1`` (``l1`` is the
  perpendicular distance between the actuator's line of motion and the wing axis); ``x`` is the
  actuator displacement;
- a coupler of length ``l2`` joins P and C.

The configuration at ``x = 0`` is the mid-stroke one, with the crank perpendicular to the line of
motion (``phi = 0``); then ``s0 = sqrt(l2^2 - (l1 - l3)^2)``. It is symmetric when ``l1 = l3``
(the coupler then lies along the line of motion); otherwise the coupler is tilted and the
transmission function ``tau(x) = phi`` picks up even terms. The loop closure is closed-form: with
``s = s0 + x`` and ``d = |OP| = sqrt(s^2 + l1^2)``::

    tau(x) = atan2(s, l1) - arccos((l3^2 + d^2 - l2^2) / (2 l3 d))

To the orders kept by :func:`taylor_coefficients` (``tau = tau1 x + c2 x^2 + tau2 x^3/3 + c4 x^4``),
``tau1 = 1 / l3`` exactly, and ``tau2 = 1/(2 l3^3) + 3 (l1 - l3)^2 / (2 s0^2 l3^3)``: a short
crank gives a large transmission ratio and a growing EMA towards the stroke ends, an offset
``l1 != l3`` adds nonlinearity but also asymmetry (``c2 = (l3 - l1) / (2 s0 l3^2)``).

The paper's link lengths in this model
---------------------------------------
Taking the paper's ``l1 = 0.5, l2 = 0.8, l3 = 0.55`` mm as (offset, coupler, crank) gives, at
``x = 0``, ``tau1 = 1.818 rad/mm`` and ``tau2 = 3.04 rad/mm^3`` (even terms ``c2 = -0.104
rad/mm^2``, ``c4 = 0.686 rad/mm^4``). Over the stroke ``|x| <= 0.3`` mm the least-squares cubic of
the slope ``dtau/dx`` is ``tau1 = 1.81, tau2 = 3.76`` (of ``tau`` itself: ``1.81, 3.55``): the
higher-order terms of the linkage stiffen the slope near the stroke ends, so over the stroke it
behaves like the paper's ``tau1 = 1.8, tau2 = 3.6``. Its EMA deviates from that cubic's by at most
5.1 % over ±0.3 mm (at the stroke end ``x = +0.3`` mm; -1.0 % at mid-stroke, +1.0 % at
``x = -0.3`` mm: the asymmetry). The stroke is -33.1 deg to +33.0 deg over ±0.3 mm.
:func:`synthesize_linkage` for ``(1.8, 3.6)`` finds ``l1 = 0.50, l2 = 2.00`` (the upper bound: a
longer coupler is more symmetric), ``l3 = 0.55`` mm with a maximum EMA error of 2.1 %; with the
coupler limited to 0.8 mm it finds ``(0.499, 0.800, 0.554)`` mm, the paper's design (EMA error
3.5 %). See ``docs/mechanism.md``; the tests check these numbers.

Layout: :mod:`.linkage` (loop closure, slope, EMA, poses, Taylor coefficients) and
:mod:`.synthesis` (cubic fit over the stroke, analysis against a target, synthesis).
"""

from __future__ import annotations

from .linkage import (
    PAPER_LINKAGE,
    Linkage,
    LinkagePose,
    TaylorCoefficients,
    linkage_dtau_dx,
    linkage_ema,
    linkage_pose,
    linkage_tau,
    taylor_coefficients,
)
from .synthesis import CubicFit, LinkageResult, analyse_linkage, fit_cubic, synthesize_linkage

__all__ = [
    "Linkage",
    "LinkagePose",
    "TaylorCoefficients",
    "CubicFit",
    "LinkageResult",
    "PAPER_LINKAGE",
    "linkage_tau",
    "linkage_dtau_dx",
    "linkage_ema",
    "linkage_pose",
    "taylor_coefficients",
    "fit_cubic",
    "analyse_linkage",
    "synthesize_linkage",
]
